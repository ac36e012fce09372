"""Projection of a two-person motion toward physical plausibility, measured in the MuJoCo scene.

``project(joints (P, T, 22, 3), fps)`` returns corrected joints and diagnostics.

* The kinematic projection (the default). Passes, repeated ``iterations`` times, in the order
  2, 3, 1 (so the last pass leaves all fixed):

  1. **Person-person penetration** - MuJoCo contacts between the persons give the deepest
     penetrating pair per frame, its depth and normal; both persons are translated apart
     horizontally along that normal, half the depth each (plus ``separation_slack_m``; a person
     that is not ``movable``, a held partner, stays and the other moves the whole way),
     until no pair is deeper than ``penetration_tolerance_m``. The per-frame offsets are
     smoothed over time (Gaussian, ``smooth_sigma_frames``) so the persons do not jitter,
     then any frame still penetrating is resolved again without smoothing. Touching
     (distance ~0) is allowed: a handshake's hands may meet, not pass through each other.
  2. **Ground** - each person is shifted vertically so that the lowest body point is on the
     floor when it is more than ``ground_tolerance_m`` (1 cm) below it, or more than
     ``float_tolerance_m`` (5 mm) above it while a foot is planted or for longer than
     ``max_flight_s`` (0.4 s; floating); shorter flights with no foot planted (a running
     stride, a hop) are left alone.
  3. **Foot skating** - during each detected contact (toe joint below ``contact_height_m``
     and slower than ``contact_speed_mps``; or within ``planted_height_m`` of the floor and
     slower than ``planted_speed_mps``, a foot on the ground that slides; or the clip's
     contact labels when given; gaps of ``contact_gap_frames`` closed) the toe and ankle are
     held horizontally where they are when the contact begins (a toe sliding into it over the
     floor is eased toward that spot over the ``ease_in_frames`` before it) and, when it ends,
     returned to the clip's toe at most ``release_speed_mps`` faster than the clip's toe moves
     (:class:`.pins.FootPins`: a foot the clip slides during the contact does not snap back
     after it; a swing that catches up far is lifted over the floor); with ``stepping.lag_m``
     set (off by default here, on in the rigid solve), a held foot the clip's toe outruns by that
     much steps ahead, lifted, while the other bears the person on the floor
     (:class:`.pins.Stepping`: a glide, or a person a control slides, becomes steps); all as far
     as the leg reaches; the knee follows by two-bone IK with the clip's own thigh and shin
     lengths.

  Whole-person translations, pinned feet moved as one piece and two-bone IK keep every bone
  length as the clip has it, frame by frame.

* The simulation-based projection (``strength="simulation"``, slower): passes 2 and 3 as
  above give a grounded target with pinned feet, then PD-controlled humanoids track it in
  MuJoCo physics (:mod:`.track`): MuJoCo's contact dynamics push interpenetrating bodies
  apart and hold the feet out of the floor, the motion keeps momentum, and friction acts on
  the feet. Bone lengths are restored to the clip's own afterwards. Should MuJoCo report a
  divergence, that clip gets the kinematic projection instead and the diagnostics say so
  (``"method": "kinematic", "simulation_unstable": true``).

* The rigid projection (``strength="rigid"``, :mod:`.rigid`): one constrained solve per frame
  over both humanoids (mink differential IK with the daqp QP solver, warm-started from the
  previous frame): track the clip's joints, keep planted toes planted (contacts from geometry
  and the labels), no floor or person-person penetration beyond the tolerances (collision
  avoidance limits; touching allowed), bounded joint speeds, a held person frozen. The
  output is the scene's rigid bodies: one set of bone lengths per person (the clip's medians,
  or ``rest_lengths``). With ``RigidParams.settle_sliding_stances`` (the sampling finish's) the
  stances the audit sees sliding in the solved clip (:func:`.metrics.sliding_stances`) are
  solved again, their frames that no contact pinned held at the person's planted toe height:
  what the ``slide`` flag judges is a foot the body stands on, whatever the clip's toe height or
  noise said.

Deterministic: no randomness anywhere; time is bounded by ``iterations``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from intergen_phys.errors import IntergenPhysError
from intergen_phys.motion.skeleton import ANKLES, FPS, HIPS, KNEES, TOES, bone_lengths, check_joints
from intergen_phys.physics.frame import to_yup
from intergen_phys.physics.ground import lowest_points
from intergen_phys.physics.metrics import MetricParams, foot_skate, ground_penetration, sliding_stances
from intergen_phys.physics.pins import FootPins, Stepping, fill_gaps
from intergen_phys.physics.retarget import retarget, scene_for
from intergen_phys.physics.rigid import RigidParams, ankle_orientations
from intergen_phys.physics.rigid import solve as rigid_solve
from intergen_phys.physics.scene import PoseResult, Scene, build_scene, run_poses
from intergen_phys.physics.track import TrackingParams, track

STRENGTHS = ("kinematic", "simulation", "rigid")


@dataclass(frozen=True)
class ProjectionParams:
    strength: str = "kinematic"  # or "simulation" or "rigid" (see the module docstring)
    tracking: TrackingParams = TrackingParams()  # the simulation's controller
    rigid: RigidParams = RigidParams()  # the rigid solve's costs and limits
    iterations: int = 2
    penetration_tolerance_m: float = 0.005
    separation_slack_m: float = 0.002
    max_separation_steps: int = 20
    smooth_sigma_frames: float = 2.0
    float_tolerance_m: float = 0.005
    ground_tolerance_m: float = 0.01
    max_flight_s: float = 0.4
    contact_height_m: float = 0.03
    contact_speed_mps: float = 0.5
    # A toe this close to the floor in adjacent frames and slower than this is on the ground
    # and must not slide (it catches feet that skate, which a speed test would let through).
    planted_height_m: float = 0.02
    planted_speed_mps: float = 2.0
    # A toe let go after a contact returns to the clip's toe at most this much faster than the
    # clip's toe moves (m/s), so it does not snap there (the rigid solve's catch_up_mps). 1.5, not
    # the rigid solve's 0.5: in sampling, slower releases kept feet behind long enough for the
    # network to answer with gliding feet (skate flag on 11 of 64 samples at 0.5, 5 at 1.5).
    release_speed_mps: float = 1.5
    # Frames before a contact in which a toe sliding in over the floor (within contact_height_m)
    # is moved toward where it will be held (2/3, 1/3 of the way): it does not slide into its
    # contact. A toe landing from the air is left as the clip has it.
    ease_in_frames: int = 2
    # A held foot the clip's toe outruns by more than lag_m steps (lifted) instead of being held
    # until the leg runs out and dragged (:class:`.pins.Stepping`). Off here (lag_m=0; swings
    # that catch up far are still lifted): measured on 64 default samples, steps in the kinematic
    # steps as well as in the rigid finish put a foot faster than plain's in 45 (30 without) and
    # float on 17 % (12 %), and on controlled close-contact samples, where this strength is the
    # last, feet stepped into the partner (penetration frames 0 -> 0.4 %); the rigid solve, which
    # keeps the persons apart, steps.
    stepping: Stepping = Stepping(lag_m=0.0)
    # Gaps of at most this many frames between two contacts of a toe are closed: a contact that
    # flickers off for a frame is still the same stance (the rigid solve's contact_gap_frames).
    contact_gap_frames: int = 2
    fix_penetration: bool = True
    fix_ground: bool = True
    fix_skate: bool = True


@dataclass
class ProjectionResult:
    joints: np.ndarray
    diagnostics: dict


# ------------------------------------------------------------------ measuring

def _evaluate(joints: np.ndarray, scene: Scene) -> PoseResult:
    return run_poses(scene, retarget(scene, joints))


def _deepest_between(scene: Scene, poses: PoseResult, frames: int):
    """Per frame: depth (m, 0 if none), unit normal (Z-up, from person 0 to person 1) and the
    geoms of the deepest pair ``(T, 2)`` (person 0's, person 1's; -1 where none). Hands are left
    to bend as the audit lets them (:mod:`.hands`): only their forearms are pushed apart."""
    gp = scene.geom_person
    g1, g2 = poses.contact_geom[:, 0], poses.contact_geom[:, 1]
    between = scene.between_bodies(poses.contact_geom) & (poses.contact_dist < 0)
    depth = np.zeros(frames)
    normal = np.zeros((frames, 3))
    pair = -np.ones((frames, 2), dtype=int)
    for t, a, b, dist, n in zip(poses.contact_frame[between], g1[between], g2[between], poses.contact_dist[between],
                                poses.contact_normal[between]):
        if -dist > depth[t]:
            depth[t] = -dist
            first = gp[a] == 0
            normal[t] = n if first else -n  # MuJoCo's normal points from geom1 to geom2
            pair[t] = (a, b) if first else (b, a)
    return depth, normal, pair


def _toe_speed(joints: np.ndarray, fps: float) -> np.ndarray:
    """Horizontal toe speed (m/s) ``(P, T, 2)``, frame t from the step into it (frame 0: the first step)."""
    toes = joints[:, :, list(TOES)]
    speed = np.zeros(toes.shape[:3])
    speed[:, 1:] = np.linalg.norm(np.diff(toes[..., [0, 2]], axis=1), axis=-1) * fps
    speed[:, 0] = speed[:, 1]
    return speed


def _on_the_ground(joints: np.ndarray, fps: float, params: ProjectionParams) -> np.ndarray:
    """Toes within ``planted_height_m`` of the floor and slower than ``planted_speed_mps`` ``(P, T, 2)``."""
    low = joints[:, :, list(TOES), 1] < params.planted_height_m
    return low & (_toe_speed(joints, fps) < params.planted_speed_mps)


def toe_contacts(joints: np.ndarray, fps: float, params: ProjectionParams) -> np.ndarray:
    """Toe contacts ``(P, T, 2)``: below ``contact_height_m`` and slower than ``contact_speed_mps``."""
    low = joints[:, :, list(TOES), 1] < params.contact_height_m
    return low & (_toe_speed(joints, fps) < params.contact_speed_mps)


# ------------------------------------------------------------------ the passes

#: Limbs the separation can bend out of the way instead of moving the whole person: for each,
#: its root, middle and end joint (SMPL indices), the joints that move with the end, and the
#: capsules (distal ones: a collision at the upper arm or thigh moves the person instead).
LIMBS: dict[str, tuple[int, int, int, tuple[int, ...], tuple[str, ...]]] = {
    "L_arm": (16, 18, 20, (), ("L_forearm", "L_hand")),
    "R_arm": (17, 19, 21, (), ("R_forearm", "R_hand")),
    "L_leg": (1, 4, 7, (10,), ("L_shin", "L_foot")),
    "R_leg": (2, 5, 8, (11,), ("R_shin", "R_foot")),
}
MAX_LIMB_SHIFT_M = 0.3


def _limb_of(scene: Scene) -> np.ndarray:
    """For every geom, the index in :data:`LIMBS` of the limb it bends, or -1."""
    names = list(LIMBS)
    out = -np.ones(scene.model.ngeom, dtype=int)
    for g, name in enumerate(scene.geom_names):
        for i, limb in enumerate(names):
            if name[2:] in LIMBS[limb][4]:
                out[g] = i
    return out


def _bend_limbs(joints: np.ndarray, shifts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Joints ``(P, T, 22, 3)`` with each limb's end moved by ``shifts`` ``(P, L, T, 3)`` (as far
    as the limb reaches), its middle joint by two-bone IK (bone lengths kept, bending as before)."""
    out = joints.copy()
    for p in range(joints.shape[0]):
        for i, (root, middle, end, carried, _) in enumerate(LIMBS.values()):
            shift = shifts[p, i]
            if not np.any(shift):
                continue
            upper, lower = lengths[p, :, middle - 1], lengths[p, :, end - 1]
            reach = (upper + lower) * 0.9999
            shift = shift * _reachable_fraction(out[p, :, root], out[p, :, end], shift, reach)[:, None]
            new_end = out[p, :, end] + shift
            out[p, :, middle] = _two_bone_knee(out[p, :, root], new_end, out[p, :, middle], upper, lower)
            for j in (end, *carried):
                out[p, :, j] += shift
    return out


def _separate(joints: np.ndarray, params: ProjectionParams, scene: Scene,
              movable: tuple[bool, bool] = (True, True)) -> np.ndarray:
    """Resolve person-person penetration: bend the limb that collides (forearm, hand, shin, foot)
    out of the way, otherwise translate the persons apart horizontally (a person that is not
    ``movable`` stays; the other moves or bends the whole way)."""
    frames = joints.shape[1]
    offset = np.zeros((frames, 3))  # the separation of person 1 from person 0, Y-up metres
    share = np.array([float(movable[0]), float(movable[1])])
    share = share / share.sum()  # how much of the separation each person takes
    limb_of = _limb_of(scene)
    lengths = bone_lengths(joints)
    vertical_ok = np.array([limb.endswith("arm") for limb in LIMBS])  # arms may move up or down, legs not

    def compose(off: np.ndarray, shifts: np.ndarray) -> np.ndarray:
        return _bend_limbs(_apply_offset(joints, off, share), shifts, lengths)

    def step(off: np.ndarray, shifts: np.ndarray, smooth: bool) -> tuple[np.ndarray, np.ndarray]:
        off, shifts = off.copy(), shifts.copy()
        for _ in range(params.max_separation_steps):
            moved = compose(off, shifts)
            poses = _evaluate(moved, scene)
            depth, normal, pair = _deepest_between(scene, poses, frames)
            bad = depth > params.penetration_tolerance_m
            if not bad.any():
                break
            amount = depth + params.separation_slack_m
            for t in np.flatnonzero(bad):
                limbs = [(p, limb_of[pair[t, p]]) for p in range(2)
                         if movable[p] and limb_of[pair[t, p]] >= 0
                         and np.linalg.norm(shifts[p, limb_of[pair[t, p]], t]) < MAX_LIMB_SHIFT_M]
                for p, limb in limbs:  # person 0 moves against the normal, person 1 along it
                    push = to_yup(normal[t]) * (amount[t] / len(limbs)) * (1.0 if p == 1 else -1.0)
                    if not vertical_ok[limb]:
                        push[1] = 0.0
                    shifts[p, limb, t] += push
                if not limbs:
                    off[t] += amount[t] * _body_direction(moved[:, t], normal[t])
        if smooth and params.smooth_sigma_frames > 0:
            off = gaussian_filter1d(off, params.smooth_sigma_frames, axis=0, mode="nearest")
            shifts = gaussian_filter1d(shifts, params.smooth_sigma_frames, axis=2, mode="nearest")
        return off, shifts

    off, shifts = step(offset, np.zeros((2, len(LIMBS), frames, 3)), smooth=True)
    off, shifts = step(off, shifts, smooth=False)  # smoothing shaved the peaks: resolve what is left
    return compose(off, shifts)


def _body_direction(pair_joints: np.ndarray, normal_zup: np.ndarray) -> np.ndarray:
    """The horizontal direction to move person 1 from person 0 at one frame (Y-up): the contact
    normal, or the pelvis-to-pelvis line for a vertical normal (one person above the other) and
    when a deep overlap's normal points back across (its sign is ambiguous inside the other
    body and would make the push oscillate)."""
    horizontal = to_yup(normal_zup) * [1.0, 0.0, 1.0]
    norm = np.linalg.norm(horizontal)
    between = (pair_joints[1, 0] - pair_joints[0, 0]) * [1.0, 0.0, 1.0]
    length = np.linalg.norm(between)
    between = between / length if length > 1e-6 else np.array([1.0, 0.0, 0.0])
    if norm > 1e-6 and horizontal @ between > 0:
        return horizontal / norm
    return between


def _apply_offset(joints: np.ndarray, offset: np.ndarray, share: np.ndarray) -> np.ndarray:
    out = joints.copy()
    out[0] -= share[0] * offset[:, None]
    out[1] += share[1] * offset[:, None]
    return out


def _ground(joints: np.ndarray, fps: float, params: ProjectionParams, scene: Scene,
            movable: tuple[bool, ...]) -> np.ndarray:
    """Vertical shift per person and frame: lowest point onto the floor (below, or floating while planted)."""
    poses = _evaluate(joints, scene)
    lowest = lowest_points(scene, poses)  # (P, T)
    planted = _toe_speed(joints, fps).min(-1) < params.contact_speed_mps  # (P, T): a foot is still
    # Within the tolerances the capsule body's sole is as good as the data (a captured clip's
    # lowest point scatters by about a centimetre around the floor): leave those frames alone.
    shift = np.where(lowest < -params.ground_tolerance_m, -lowest, 0.0)
    above = lowest > params.float_tolerance_m
    floating = above & (planted | _long_runs(above, int(round(params.max_flight_s * fps))))
    shift = np.where(floating, -lowest, shift)
    shift[~np.asarray(movable)] = 0.0
    out = joints.copy()
    out[..., 1] += shift[:, :, None]
    return out


def _reachable_fraction(hip: np.ndarray, ankle: np.ndarray, shift: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Largest ``a`` in [0, 1] with ``|ankle + a shift - hip| <= reach`` (per frame).

    The original ankle is within reach (its own bone lengths), so a solution exists; the
    pinned foot then stops where the leg runs out instead of being lifted toward the hip.
    """
    d = ankle - hip
    a2 = (shift * shift).sum(-1)
    b = 2 * (d * shift).sum(-1)
    c = (d * d).sum(-1) - reach**2  # <= 0
    disc = np.sqrt(np.clip(b * b - 4 * a2 * c, 0, None))
    root = np.where(a2 > 1e-18, (-b + disc) / (2 * np.maximum(a2, 1e-18)), 1.0)
    return np.clip(root, 0.0, 1.0)


def _long_runs(mask: np.ndarray, longest: int) -> np.ndarray:
    """Frames of ``mask`` (P, T) inside runs of consecutive True longer than ``longest`` frames."""
    out = np.zeros_like(mask)
    for p in range(mask.shape[0]):
        t = 0
        while t < mask.shape[1]:
            if mask[p, t]:
                start = t
                while t < mask.shape[1] and mask[p, t]:
                    t += 1
                if t - start > longest:
                    out[p, start:t] = True
            else:
                t += 1
    return out


def _two_bone_knee(hip: np.ndarray, ankle: np.ndarray, knee_hint: np.ndarray, thigh: np.ndarray, shin: np.ndarray
                   ) -> np.ndarray:
    """Knee positions for a hip->ankle reach (within ``thigh + shin``), bending toward the hint."""
    d = ankle - hip
    dist = np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    axis = d / dist
    # distance from hip along the axis to the knee's foot point, and the knee's offset from the axis
    along = (dist**2 + thigh[..., None] ** 2 - shin[..., None] ** 2) / (2 * dist)
    height = np.sqrt(np.clip(thigh[..., None] ** 2 - along**2, 0, None))
    bend = knee_hint - hip
    bend = bend - (bend * axis).sum(-1, keepdims=True) * axis
    bend_norm = np.linalg.norm(bend, axis=-1, keepdims=True)
    forward = np.where(bend_norm > 1e-9, bend / np.maximum(bend_norm, 1e-12), 0.0)
    return hip + axis * along + forward * height


def _pin_feet(joints: np.ndarray, contact: np.ndarray, fps: float, params: ProjectionParams,
              movable: tuple[bool, ...]) -> np.ndarray:
    """Hold each toe (and its ankle) still horizontally during its contact runs, where it is
    shown when the run begins, let it go at most ``release_speed_mps`` faster than the clip's
    toe moves, and step a held foot the clip's toe outruns (:class:`.pins.FootPins`, lifted over
    the floor while it swings); knees by two-bone IK, as far as the leg reaches."""
    out = joints.copy()
    persons, frames = joints.shape[:2]
    lengths = bone_lengths(joints)  # (P, T, 21); BONES order: index j-1 is the bone into joint j
    pins = FootPins(persons, params.release_speed_mps, fps, dims=2, stepping=params.stepping)
    contact = fill_gaps(contact, params.contact_gap_frames)
    horizontal = [0, 2]
    movers = [p for p in range(persons) if movable[p] and contact[p].any()]
    shifts = np.zeros((persons, 2, frames, 3))
    for t in range(frames):  # both feet of a frame together: a step waits for the other foot's
        for p in movers:
            clip_toes = joints[p, t][list(TOES)][:, horizontal]
            for side, pin in enumerate(pins.frame(p, contact[p, t], clip_toes)):
                toe, shift = TOES[side], shifts[p, side]
                shift[t, horizontal] = (pin.where - clip_toes[side]) * pin.weight
                if pin.lift > 0:  # a swing: the toe at least this high over the floor
                    shift[t, 1] = max(pin.lift - joints[p, t, toe, 1], 0.0)
                elif pin.on_floor:  # it bears the person while the other foot steps
                    shift[t, 1] = min(-joints[p, t, toe, 1], 0.0)
                if contact[p, t, side] and (t == 0 or not contact[p, t - 1, side]):
                    for k in range(1, params.ease_in_frames + 1):  # ease in: slow the landing
                        if t - k < 0 or contact[p, t - k, side] or joints[p, t - k, toe, 1] > params.contact_height_m:
                            break  # (a toe in the air comes down; only one on the floor slides in)
                        w = 1 - k / (params.ease_in_frames + 1)
                        toward = pin.where - joints[p, t - k, toe, horizontal]
                        shift[t - k, horizontal] = (1 - w) * shift[t - k, horizontal] + w * toward
    feet = [(p, side) for p in movers for side in range(2)]
    for p, side in feet:
        ankle, knee, hip, shift = ANKLES[side], KNEES[side], HIPS[side], shifts[p, side]
        moved = np.abs(shift).sum(-1) > 0
        if not moved.any():
            continue
        thigh, shin = lengths[p, :, knee - 1], lengths[p, :, ankle - 1]
        shift *= _reachable_fraction(out[p, :, hip], out[p, :, ankle], shift, (thigh + shin) * 0.9999)[:, None]
        new_ankle = out[p, :, ankle] + shift
        new_knee = _two_bone_knee(out[p, :, hip], new_ankle, out[p, :, knee], thigh, shin)
        out[p, moved, knee] = new_knee[moved]
        out[p, moved, ankle] = new_ankle[moved]
        out[p, moved, TOES[side]] = (out[p, :, TOES[side]] + shift)[moved]
    return out


# ------------------------------------------------------------------ entry point

def project(joints: np.ndarray, fps: float = FPS, params: ProjectionParams = ProjectionParams(),
            contacts: np.ndarray | None = None, movable: tuple[bool, ...] | None = None,
            rest_lengths: np.ndarray | None = None, speed_reference: np.ndarray | None = None,
            pelvis_weight: np.ndarray | None = None) -> ProjectionResult:
    """Project ``joints`` (P, T, 22, 3) (m, Y-up) toward plausibility; see the module docstring.

    ``contacts`` (P, T, 2) optionally gives the toe contacts (e.g. the clip's own labels).
    ``movable`` (one flag per person, default all) keeps the others exactly as they are: a
    held partner in reaction generation; penetration is then resolved by the movable person.
    ``rest_lengths`` (P, 21) bone lengths (m, ``BONES`` order) size the rigid projection's
    bodies instead of the clip's median lengths (the rigid strength only).
    ``speed_reference`` (P, T, 22, 3): the clip whose fastest feet bound the rigid strength's
    feet (default ``joints``; a rigid solve that finishes another strength's projection passes
    the clip that one began from: see :func:`.rigid.solve`; the rigid strength only).
    ``pelvis_weight`` (P, T): per person and frame, how many times harder the pelvis is held to
    the clip's over the floor (a control that places persons; :func:`.rigid.solve`; the rigid
    strength only).
    """
    joints = check_joints(joints)
    movable = tuple(True for _ in range(joints.shape[0])) if movable is None else tuple(bool(m) for m in movable)
    if len(movable) != joints.shape[0]:
        raise IntergenPhysError(f"movable has {len(movable)} flags for {joints.shape[0]} persons")
    if not any(movable):
        raise IntergenPhysError("movable: at least one person must be movable")
    if params.strength not in STRENGTHS:
        raise IntergenPhysError(f"unknown projection strength {params.strength!r}; use {' or '.join(STRENGTHS)}")
    if rest_lengths is not None:
        if params.strength != "rigid":
            raise IntergenPhysError("rest_lengths: only the rigid strength keeps a given skeleton")
        rest_lengths = np.asarray(rest_lengths, dtype=np.float64)
        if rest_lengths.shape != (joints.shape[0], 21) or not np.isfinite(rest_lengths).all() \
                or (rest_lengths <= 0).any():
            raise IntergenPhysError(f"rest_lengths: expected positive finite (persons, 21) = ({joints.shape[0]}, 21) "
                                    f"bone lengths, got shape {rest_lengths.shape}")
    if speed_reference is not None:
        if params.strength != "rigid":
            raise IntergenPhysError("speed_reference: only the rigid strength bounds its feet' speed")
        speed_reference = check_joints(speed_reference)
        if speed_reference.shape != joints.shape:
            raise IntergenPhysError(f"speed_reference: expected shape {joints.shape}, got {speed_reference.shape}")
    if pelvis_weight is not None:
        if params.strength != "rigid":
            raise IntergenPhysError("pelvis_weight: only the rigid strength weighs the pelvis")
        pelvis_weight = np.asarray(pelvis_weight, dtype=np.float64)
        if pelvis_weight.shape != joints.shape[:2] or not np.isfinite(pelvis_weight).all() or (pelvis_weight < 0).any():
            raise IntergenPhysError(f"pelvis_weight: expected finite weights >= 0 of shape (persons, frames) = "
                                    f"{joints.shape[:2]}, got shape {pelvis_weight.shape}")
    began = time.perf_counter()
    scene = scene_for(joints) if rest_lengths is None else build_scene(rest_lengths, persons=joints.shape[0])
    before = _diagnose(joints, scene)
    method, unstable, relaxed_frames = params.strength, False, 0
    if params.strength == "rigid":
        # Planted: low and slow (a sliding foot that keeps pace with a swing is swinging: pinning
        # it would hold the body back; the constraint solve keeps the planted ones from sliding).
        contact = toe_contacts(joints, fps, params)
        if contacts is not None:
            contact |= np.asarray(contacts, dtype=bool)
        solved = rigid_solve(scene, joints, fps, contact, movable, params.rigid, speed_reference=speed_reference,
                             pelvis_weight=pelvis_weight)
        ankles = None
        if params.rigid.audit_feet:
            solved, ankles = _audit_feet(scene, joints, fps, contact, movable, params, solved, speed_reference,
                                         pelvis_weight)
        if params.rigid.settle_sliding_stances:
            # The audit judges a foot by where the solved body stands on it: a stance it sees
            # sliding under a standing person in frames the contacts missed (a toe the clip holds
            # a few cm up, or moves by its noise, so no pin held it) is solved again, those frames
            # held where the person's planted toes are held. The solve is causal: the second one
            # takes the first's frames up to the first change.
            missed = sliding_stances(solved.joints, fps) & ~contact & np.asarray(movable, dtype=bool)[:, None, None]
            if missed.any():
                settled = rigid_solve(scene, joints, fps, contact | missed, movable, params.rigid,
                                      speed_reference=speed_reference, resume=solved, pelvis_weight=pelvis_weight,
                                      ankle_quat=ankles,
                                      hold_height=np.where(missed, _planted_height(joints, contact)[:, None, None],
                                                           np.nan))
                # A held foot changes the path after it, and the collision rows look only
                # ``collision_detection_m`` ahead: where the new path walks a leg into the partner
                # (one of 64 sampled predictions, 8 cm), the first solve stands.
                if _settled_apart(settled.joints, solved.joints, scene, params.rigid.penetration_tolerance_m):
                    solved = settled
        out, relaxed_frames = solved.joints, int(solved.relaxed.sum())
    elif params.strength == "simulation":
        out = _kinematic(joints, fps, params, scene, contacts, movable, separate=False, iterations=1)
        tracked = track(out, fps, params.tracking, movable=movable)
        if tracked.unstable:
            method, unstable = "kinematic", True
            out = _kinematic(joints, fps, params, scene, contacts, movable)
        else:
            out = tracked.joints
    else:
        out = _kinematic(joints, fps, params, scene, contacts, movable)
    for p, free in enumerate(movable):
        if not free:
            out[p] = joints[p]  # exactly as given
    after = _diagnose(out, scene)
    diagnostics = {
        "method": method,
        **({"simulation_unstable": True} if unstable else {}),
        **({"rigid_relaxed_frames": relaxed_frames} if relaxed_frames else {}),
        "penetration_before_m": before["penetration_m"], "penetration_after_m": after["penetration_m"],
        "ground_before_mm": before["ground_mm"], "ground_after_mm": after["ground_mm"],
        "skate_before_mm": before["skate_mm"], "skate_after_mm": after["skate_mm"],
        "mean_displacement_m": float(np.linalg.norm(out - joints, axis=-1).mean()),
        "max_bone_change_m": float(np.abs(bone_lengths(out) - bone_lengths(joints)).max()),
        "bone_length_std_max_mm": float(bone_lengths(out).std(axis=1).max() * 1000),
        "seconds": round(time.perf_counter() - began, 4),
    }
    return ProjectionResult(out, diagnostics)


def _kinematic(joints: np.ndarray, fps: float, params: ProjectionParams, scene: Scene, contacts,
               movable: tuple[bool, ...], separate: bool = True, iterations: int | None = None) -> np.ndarray:
    """The kinematic passes: ground, pin feet, then (``separate``) push the persons apart."""
    out = joints.copy()
    # Heights first, then feet (pinning moves feet and knees horizontally; contacts are found on
    # the grounded motion), then the horizontal separation, which changes neither.
    for _ in range(params.iterations if iterations is None else iterations):
        if params.fix_ground:
            out = _ground(out, fps, params, scene, movable)
        if params.fix_skate:
            contact = toe_contacts(out, fps, params) | _on_the_ground(out, fps, params)
            if contacts is not None:
                contact |= contacts
            out = _pin_feet(out, contact, fps, params, movable)
        if separate and params.fix_penetration and joints.shape[0] == 2:
            out = _separate(out, params, scene, movable)
    return out


def _audit_feet(scene: Scene, joints: np.ndarray, fps: float, contact: np.ndarray, movable: tuple[bool, ...],
                params: ProjectionParams, solved, speed_reference: np.ndarray | None,
                pelvis_weight: np.ndarray | None) -> tuple:
    """``RigidParams.audit_feet``: the rigid ``solved`` result of ``joints`` solved again from the
    first frame where the audit (retargeting the solved joints) sees a movable person deeper under
    the floor than the floor tolerance, the ankles held as the audit derives them from the solved
    joints; kept where the persons penetrate each other no deeper than before. Returns the result
    and the ankle orientations it held (``None``: the first solve stands)."""
    audited = retarget(scene, solved.joints)  # the audit's angles of the solved joints
    seen = lowest_points(scene, run_poses(scene, audited))  # (P, T), m
    below = (seen < -params.rigid.floor_tolerance_m) & np.asarray(movable, dtype=bool)[:, None]
    if not below.any():
        return solved, None
    ankles = ankle_orientations(scene, audited, fps, params.rigid)
    again = rigid_solve(scene, joints, fps, contact, movable, params.rigid, speed_reference=speed_reference,
                        pelvis_weight=pelvis_weight, ankle_quat=ankles, resume=solved,
                        resume_from=int(below.any(axis=0).argmax()))
    if not _settled_apart(again.joints, solved.joints, scene, params.rigid.penetration_tolerance_m):
        return solved, None
    return again, ankles


def _planted_height(joints: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Each person's planted toe height ``(P,)`` (m, over y = 0): the median height of its toe
    joints in ``contact`` ``(P, T, 2)``, 0 where it has none (the InterHuman floor rule)."""
    heights = joints[:, :, list(TOES), 1]
    return np.array([max(float(np.median(h[c])), 0.0) if c.any() else 0.0 for h, c in zip(heights, contact)])


def _settled_apart(settled: np.ndarray, first: np.ndarray, scene: Scene, tolerance_m: float) -> bool:
    """Whether the persons of ``settled`` ``(P, T, 22, 3)`` (m, Y-up) penetrate each other no
    deeper than those of ``first`` or ``tolerance_m`` (m), their deepest contact on ``scene``."""
    if settled.shape[0] < 2:
        return True
    frames = settled.shape[1]
    deepest = [_deepest_between(scene, _evaluate(j, scene), frames)[0].max() for j in (settled, first)]
    return bool(deepest[0] <= max(deepest[1], tolerance_m))


def _diagnose(joints: np.ndarray, scene: Scene) -> dict:
    """The deepest person-person contact (m) and, as the audit defines them (:mod:`.metrics`), its
    ``ground_penetrate_mm`` and PhysDiff's ``skate_mm``, on ``scene``."""
    poses = _evaluate(joints, scene)
    frames = joints.shape[1]
    depth = _deepest_between(scene, poses, frames)[0] if joints.shape[0] == 2 else np.zeros(frames)
    ground = ground_penetration(lowest_points(scene, poses))
    skate = foot_skate(scene, poses, MetricParams())[0]
    return {"penetration_m": float(depth.max()), "ground_mm": float(ground.mean() * 1000),
            "skate_mm": float(skate.mean() * 1000)}
