"""Physical-plausibility metrics of a two-person clip, measured in the MuJoCo scene.

One pass: size the scene to the clip, retarget, ``mj_kinematics`` + ``mj_collision`` per frame
(:func:`.scene.run_poses`), then every metric below from MuJoCo's contacts and geom poses.
Heights are above the floor plane z = 0 (the clip's y = 0). Names carry their units.

Person-person (MuJoCo contacts between a geom of A and one of B). A frame's penetration depth
is MuJoCo's deepest contact: for two capsules, the sum of the radii minus the distance of their
axes, the minimum translation that parts that pair.

* ``penetration_max_m`` - deepest penetration (``-dist`` of contacts with ``dist < 0``) over the clip.
* ``penetration_mean_m`` - mean over frames with penetration of that frame's deepest one.
* ``penetration_frame_ratio`` - fraction of frames whose deepest penetration exceeds
  ``penetration_tolerance_m`` (1 cm).
* ``separation_depth_max_m`` - how far person B must move away from A along the horizontal line
  between their pelvises for no pair to overlap, at the worst frame
  (:func:`.capsules.separation_along`). The contact depth of two capsules can never exceed the
  sum of their radii and falls again once thin limbs (hands, forearms) pass through each other;
  the separation grows with the overlap however deep it is (the captured handshake moved
  5-20 cm closer: 4.3, 9.3, 14.3, 19.3 cm, the imposed overlap within a millimetre, while the
  deepest contact saturates at 3.7-6.6 cm). It overstates contact that wraps around the other
  body (an arm behind a back), which moving apart drags through.
* ``penetration_pairs`` - body pairs that penetrate deeper than the tolerance, with their depth.
* ``contact_frame_ratio`` / ``contact_events`` - frames where the persons are within
  ``contact_distance_m`` (2 cm, the geom margin) and the runs of such frames with the body pairs.
* ``min_distance_m`` - smallest capsule-capsule distance between the persons over the clip
  (per frame in ``per_frame``), from the same geometry (:mod:`.capsules`); ``per_frame`` also
  has ``body_distance_m``, the same without the hands.

Hands: a clip's joints end at the wrist, so where a hand points is unknown; :mod:`.hands` tries
it in its range of motion. A hand's contact is judged on its natural poses (within 30 degrees of
the forearm line), its penetration on the least deep pose in a 60-degree cone, fingers straight
or curled: a hand resting on a shoulder is contact, a wrist inside the other body penetrates.

Ground, after PhysDiff (Yuan et al., ICCV 2023), per person and frame, averaged:

* ``ground_penetrate_mm`` - depth of the lowest body point below the floor (0 if above).
* ``float_mm`` - height of the lowest body point above the floor, counted when above
  ``float_tolerance_m`` (5 mm).
* ``skate_mm`` - mean horizontal displacement between adjacent frames of the foot contact
  points (the undersides of heel and toe) that are within ``skate_contact_height_m`` (2 cm)
  of the floor in both frames (0 for frame pairs without such points).
* ``phys_err_mm`` - the sum of the three.

* ``skate_ratio`` - GMD / InterControl: fraction of adjacent-frame pairs in which a toe joint
  (L_foot/R_foot) is below ``skate_height_m`` (5 cm) in both frames while its horizontal speed,
  and that speed averaged over ``skate_window`` (5) frames, exceed ``skate_speed_mps``
  (0.5 m/s), at the clip's fps.
* ``foot_contact_agreement`` - fraction of (frame, person, foot) where MuJoCo's foot-floor
  contact (a foot geom within ``contact_distance_m`` of the floor) equals the clip's contact
  channels (ankle or toe channel set); ``None`` without features.
* ``jitter`` - mean joint acceleration magnitude (m/s^2).
* ``jitter_relative`` - what the jitter flag judges (1/s): the median joint acceleration over
  the median joint speed plus :data:`JITTER_SPEED_OFFSET_MPS` (0.5 m/s). Motion changes
  direction a few times a second (real capture: 2-6 /s, runs and standing alike), white noise
  on the positions at ``fps`` would give sqrt(3) fps; the absolute acceleration instead grows
  with the activity (real runs have 3x a walk's) and the pure ratio with stillness (a standing
  clip's capture noise). A few fast moves or one broken frame do not move a median.
* ``pelvis_accel_max`` - the largest pelvis acceleration (m/s^2, second difference at the clip's
  fps) over persons and frames: a teleport, a frame that jumps and comes back (real capture at
  30 fps stays within about 3.5 g, landings included).
* ``lowest_point_median_mm`` - per person the median over frames of the lowest body point's
  height (mm), the largest over persons: a body that stands above the floor for most of the clip
  (a hover), which short flights and a floor known to a few millimetres do not move.

Two-person measures after PhysiGen (Lei et al. 2026), on the same capsules:

* ``collision_rate`` - fraction of frames with any person-person penetration (depth > 0).
* ``penetration_sum_m`` - per frame, the summed depth of every penetrating body pair (each
  pair counted once, at its deepest contact), averaged over all frames.

Judged by physics (:mod:`.ground`), the measures the flags use:

* ``float_unsupported_mm`` - as ``float_mm``, counted only in flights gravity cannot explain
  (``float_mm`` counts a running stride or a jump as floating).
* ``skate_load_mps`` / ``skate_load_relative`` - stance slip of load-bearing feet (m/s) and the
  same relative to the speed the body passes over the foot plus 0.2 m/s (:mod:`.ground`), per
  foot weighted by stance length, for the foot that slips most (a foot rolling from heel to
  toe does not slip; the published skate measures count it).
* ``stance_drift_mps`` - the drift of the quiet foot that drifts most (:mod:`.ground`): how far
  a foot the body stands on moves over its quiet stances, per second of them (a body that
  creeps over the floor on planted feet; ``None`` where no foot stands quietly for 0.5 s).
* ``bone_length_std_max_mm`` / ``bone_length_std_mean_mm`` - the largest and the mean over
  bones and persons of each bone's standard deviation over the clip (position-based
  generators stretch bones; converted capture keeps them within about a millimetre).
* ``flights`` / ``stances`` - counts, with ``unexplained_flights`` and per-flight details in
  ``per_frame``.

Gait (:mod:`.gait`): ``swing_clearance_m`` - the median toe-joint lift of the swings while the
person travels (0 for a glide without a swing, ``None`` for a person who never travels; the
smallest over persons), ``steps_per_m`` beside it. Less is worse (:data:`LOWER_IS_WORSE`).

Flags: each artifact of :data:`ARTIFACTS` is judged on one metric against a threshold derived
from real capture (``scripts/real_baseline.py``; shipped in ``intergen_phys/assets/real_baseline.json``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from functools import cache
from importlib import resources

import mujoco
import numpy as np
from scipy.ndimage import uniform_filter1d

from intergen_phys.motion.layout import CONTACT
from intergen_phys.motion.skeleton import TOES, bone_lengths, check_joints
from intergen_phys.physics import gait, ground
from intergen_phys.physics.capsules import geom_capsules, min_pair_distance, separation_along
from intergen_phys.physics.frame import to_zup
from intergen_phys.physics.hands import HandContact, hand_contacts
from intergen_phys.physics.retarget import retarget, scene_for
from intergen_phys.physics.scene import FOOT_SEGMENTS, PoseResult, Scene, run_poses

#: Artifact -> the metric its flag is judged on (a clip is flagged when the metric exceeds the
#: threshold of that metric in ``MetricParams.thresholds``).
ARTIFACTS: dict[str, str] = {
    "penetration": "penetration_frame_ratio",
    "ground_penetration": "ground_penetrate_mm",
    "float": "float_unsupported_mm",
    "skate": "skate_load_relative",
    "slide": "stance_drift_mps",
    "bone_drift": "bone_length_std_max_mm",
    "hover": "lowest_point_median_mm",
    "jitter": "jitter_relative",
    "teleport": "pelvis_accel_max",
    "glide": "swing_clearance_m",
}

#: Flagged metrics where less is worse: the clip is flagged when the metric is *below* its
#: threshold (a person that travels lifting its feet less than real capture ever does).
LOWER_IS_WORSE = frozenset({"swing_clearance_m"})


def beyond(metric: str, value: float | None, threshold: float) -> bool:
    """Whether ``value`` of ``metric`` is on the artifact's side of ``threshold`` (``None``: the
    metric does not apply, never flagged)."""
    if value is None:
        return False
    return value < threshold if metric in LOWER_IS_WORSE else value > threshold

BASELINE_FILE = "real_baseline.json"


@cache
def shipped_baseline() -> dict:
    """The real-capture baseline that ships with the package (``intergen_phys/assets/real_baseline.json``,
    written by ``scripts/real_baseline.py``): per-metric statistics of real CMU capture and the
    flag thresholds derived from them."""
    text = (resources.files("intergen_phys") / "assets" / BASELINE_FILE).read_text(encoding="utf-8")
    return json.loads(text)


def shipped_thresholds() -> dict[str, float]:
    return {k: float(v) for k, v in shipped_baseline()["thresholds"].items()}


@dataclass(frozen=True)
class MetricParams:
    """Thresholds and tolerances (metres, seconds, m/s) with their documented defaults.

    ``thresholds`` maps each flagged metric (:data:`ARTIFACTS`) to the value it must not exceed;
    the default is the shipped real-capture calibration (:func:`shipped_thresholds`).
    """

    penetration_tolerance_m: float = 0.01
    contact_distance_m: float = 0.02
    float_tolerance_m: float = 0.005
    skate_contact_height_m: float = 0.02
    skate_height_m: float = 0.05
    skate_speed_mps: float = 0.5
    skate_window: int = 5
    ground: ground.GroundParams = field(default_factory=ground.GroundParams)
    gait: gait.GaitParams = field(default_factory=gait.GaitParams)
    thresholds: dict[str, float] = field(default_factory=shipped_thresholds)


@dataclass
class ClipMetrics:
    """One clip's metrics, its per-frame traces, its flags, and the MuJoCo scene and poses they
    were measured on (the report page draws those bodies)."""

    metrics: dict
    per_frame: dict = field(repr=False)
    flags: list[str] = field(default_factory=list)
    scene: Scene | None = field(default=None, repr=False)
    poses: PoseResult | None = field(default=None, repr=False)
    contacts: PersonContacts | None = field(default=None, repr=False)


JITTER_SPEED_OFFSET_MPS = 0.5


def jitter_relative(accel_norm: np.ndarray, joints: np.ndarray, fps: float) -> float:
    """``jitter_relative`` (1/s) from joint acceleration magnitudes ``(P, T-2, 22)`` (m/s^2) and
    joints ``(P, T, 22, 3)`` (m) at ``fps``."""
    if joints.shape[1] < 3:
        return 0.0
    speed = np.linalg.norm(np.diff(joints, axis=1), axis=-1) * fps
    return float(np.median(accel_norm) / (np.median(speed) + JITTER_SPEED_OFFSET_MPS))


def skate_ratio(joints: np.ndarray, fps: float, params: MetricParams = MetricParams()) -> float:
    """GMD skate ratio of joints ``(P, T, 22, 3)`` (Y-up, m) at ``fps``; mean over persons.

    As GMD's ``calculate_skating_ratio``: a toe joint skates between frames t and t+1 when it
    is below the height threshold in both, and both its speed and its speed averaged over the
    window (``uniform_filter1d``, zero padding) exceed the speed threshold; the ratio counts
    frame pairs in which either toe skates. GMD hard-codes 20 fps; the clip's fps is used here.
    """
    ratios = []
    for person in joints:
        toes = person[:, TOES]
        low = (toes[1:, :, 1] < params.skate_height_m) & (toes[:-1, :, 1] < params.skate_height_m)
        speed = np.linalg.norm(toes[1:, :, [0, 2]] - toes[:-1, :, [0, 2]], axis=-1) * fps
        averaged = uniform_filter1d(speed, size=params.skate_window, axis=0, mode="constant")
        skating = low & (speed > params.skate_speed_mps) & (averaged > params.skate_speed_mps)
        ratios.append(float(skating.any(axis=1).mean()))
    return float(np.mean(ratios))


def _contact_events(frames: np.ndarray, pairs_per_frame: list[set[str]]) -> list[dict]:
    events, start = [], None
    for t in range(len(frames) + 1):
        on = t < len(frames) and frames[t]
        if on and start is None:
            start = t
        if not on and start is not None:
            pairs = sorted(set().union(*pairs_per_frame[start:t]))
            events.append({"start": start, "end": t - 1, "pairs": pairs})
            start = None
    return events


@dataclass
class PersonContacts:
    """Person-person contacts per frame: deepest penetration (m), whether the persons are within
    the contact distance, the body pairs deeper than the tolerance (with their depth), the
    near pairs per frame, and every contact judged: its frame, geom pair ``(C, 2)`` and distance
    (m, negative inside; a hand's as :mod:`.hands` judges it)."""

    depth: np.ndarray
    near: np.ndarray
    pair_depth: dict[str, float]
    near_pairs: list[set[str]]
    frame: np.ndarray
    geoms: np.ndarray
    distance: np.ndarray


def person_contacts(scene: Scene, poses: PoseResult, hands: list[HandContact], params: MetricParams
                    ) -> PersonContacts:
    """MuJoCo's contacts between a geom of one person and one of the other, per frame, with the
    hands judged by :mod:`.hands` (their distance as drawn, their depth in the least deep pose)."""
    frames, names = poses.body_xpos.shape[0], scene.geom_names
    between = scene.between_bodies(poses.contact_geom)
    t, a, b = poses.contact_frame[between], poses.contact_geom[between, 0], poses.contact_geom[between, 1]
    dist = poses.contact_dist[between]
    for hand in hands:
        touching = np.flatnonzero(hand.distance < params.contact_distance_m)
        t = np.concatenate([t, touching])
        a = np.concatenate([a, np.full(len(touching), hand.hand)])
        b = np.concatenate([b, hand.nearest[touching]])
        # Within the contact distance, a hand that could rest on the body touches at depth 0.
        dist = np.concatenate([dist, np.where(hand.depth[touching] > 0, -hand.depth[touching],
                                              np.maximum(hand.distance[touching], 0.0))])
    depth = np.zeros(frames)
    np.maximum.at(depth, t, -dist)
    depth += 0.0  # a hand resting at distance 0 gives -0.0
    close = dist < params.contact_distance_m
    near = np.zeros(frames, dtype=bool)
    near[t[close]] = True
    # Pairs by number (geom i * ngeom + geom j, either order: one pair), named once per pair: a
    # clip has thousands of contacts but a few dozen pairs (a Python step per contact was a third
    # of the metrics' time on a 300-frame pair walking side by side).
    ngeom = len(names)
    code = np.minimum(a, b) * ngeom + np.maximum(a, b)
    codes, pair_of = np.unique(code, return_inverse=True)
    pair_names = np.array(["|".join(sorted((names[c // ngeom], names[c % ngeom]))) for c in codes], dtype=object)
    near_pairs: list[set[str]] = [set() for _ in range(frames)]
    seen = np.unique(t[close] * len(codes) + pair_of[close])  # each (frame, pair) once, by frame
    for f, pairs in zip(*_grouped(*np.divmod(seen, max(len(codes), 1)))):
        near_pairs[f] = set(pair_names[pairs])
    deep = -dist > params.penetration_tolerance_m
    deepest = np.zeros(len(codes))
    np.maximum.at(deepest, pair_of[deep], -dist[deep])
    pair_depth = {str(pair_names[k]): float(deepest[k]) for k in np.unique(pair_of[deep])}
    return PersonContacts(depth, near, pair_depth, near_pairs, t, np.stack([a, b], axis=1), dist)


def _grouped(keys: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The distinct ``keys`` (sorted already) and, for each, its ``values``."""
    if not len(keys):
        return keys, []
    starts = np.flatnonzero(np.diff(keys, prepend=keys[0] - 1))
    return keys[starts], np.split(values, starts[1:])


def summed_penetration(scene: Scene, poses: PoseResult, hands: list[HandContact]) -> np.ndarray:
    """Per frame, the summed depth (m) of every penetrating person-person geom pair, each pair
    at its deepest contact (MuJoCo can report two contacts for near-parallel capsules), a hand
    against a body or a hand counted as one pair at its :mod:`.hands` depth ``(T,)``."""
    frames = poses.body_xpos.shape[0]
    between = scene.between_bodies(poses.contact_geom) & (poses.contact_dist < 0)
    t = poses.contact_frame[between]
    pair = np.sort(poses.contact_geom[between], axis=1)
    key = (t * scene.model.ngeom + pair[:, 0]) * scene.model.ngeom + pair[:, 1]
    keys, which = np.unique(key, return_inverse=True)  # each (frame, pair) once
    deepest = np.zeros(len(keys))
    np.maximum.at(deepest, which, -poses.contact_dist[between])
    out = np.zeros(frames)
    np.add.at(out, keys // scene.model.ngeom**2, deepest)
    for hand in hands:
        out += hand.depth
    return out


def separation_depths(scene: Scene, poses: PoseResult, pelvis: np.ndarray) -> np.ndarray:
    """Per frame, how far person B must move away from A along the horizontal line between
    their pelvises (``pelvis`` ``(2, T, 3)``, Z-up) for every penetrating pair to come apart
    (m, ``(T,)``; :func:`.capsules.separation_along`). Hands are left out: they bend out of the
    way (:mod:`.hands`), so an arm's overlap counts from the wrist up."""
    frames = poses.body_xpos.shape[0]
    out = np.zeros(frames)
    between = scene.between_bodies(poses.contact_geom) & (poses.contact_dist < 0)
    if not between.any():
        return out
    t = poses.contact_frame[between]
    ga, gb = poses.contact_geom[between, 0], poses.contact_geom[between, 1]
    swap = scene.geom_person[ga] == 1
    ga, gb = np.where(swap, gb, ga), np.where(swap, ga, gb)  # ga of person A, gb of person B
    line = (pelvis[1] - pelvis[0])[t] * [1.0, 1.0, 0.0]
    length = np.linalg.norm(line, axis=-1, keepdims=True)
    # Pelvises (nearly) on one vertical line: the contact normal (MuJoCo's, from geom 1 to geom 2) instead.
    normal = poses.contact_normal[between] * np.where(swap, -1.0, 1.0)[:, None]
    line = np.where(length > 0.05, line / np.maximum(length, 1e-9), normal)
    caps = []
    for geoms in (ga, gb):
        half = np.where(scene.model.geom_type[geoms] == mujoco.mjtGeom.mjGEOM_CAPSULE, scene.model.geom_size[geoms, 1],
                        0.0)
        axis = poses.geom_xmat[t, geoms][:, :, 2] * half[:, None]
        centre = poses.geom_xpos[t, geoms]
        caps.append((centre - axis, centre + axis, scene.model.geom_size[geoms, 0]))
    depth = separation_along(caps[0], caps[1], line)
    np.maximum.at(out, t, depth)
    return out


def min_distances(scene: Scene, poses: PoseResult, hands: list[HandContact]) -> tuple[np.ndarray, np.ndarray]:
    """Smallest distance (m) between the two persons per frame ``(T,)``, negative inside, and the
    same with the hands left out (the bodies from the wrists up).

    Within the margin MuJoCo's contacts already give the exact closest distance; the other
    frames are measured on the same capsules (:func:`.capsules.min_pair_distance`). A hand's is
    its :mod:`.hands` distance where that is clear, else minus its depth.
    """
    frames = poses.body_xpos.shape[0]
    min_dist = np.full(frames, np.inf)
    between = scene.between_bodies(poses.contact_geom)
    np.minimum.at(min_dist, poses.contact_frame[between], poses.contact_dist[between])
    far = np.flatnonzero(~np.isfinite(min_dist))
    if far.size:
        caps = [geom_capsules(scene.model, poses.geom_xpos[far], poses.geom_xmat[far],
                              np.setdiff1d(np.flatnonzero(scene.geom_person == p), scene.hand_geoms))
                for p in range(2)]
        min_dist[far] = min_pair_distance(caps[0], caps[1])
    with_hands = min_dist
    for hand in hands:
        with_hands = np.minimum(with_hands, np.where(hand.depth > 0, -hand.depth, np.maximum(hand.distance, 0.0)))
    return with_hands, min_dist


def floor_foot_contact(scene: Scene, poses: PoseResult, params: MetricParams) -> np.ndarray:
    """Whether MuJoCo has each foot geom within the contact distance of the floor ``(P, T, 2)``."""
    frames, persons = poses.body_xpos.shape[0], scene.persons
    floor = scene.geom_names.index("floor")
    g1, g2 = poses.contact_geom[:, 0], poses.contact_geom[:, 1]
    on_floor = ((g1 == floor) | (g2 == floor)) & (poses.contact_dist < params.contact_distance_m)
    other = np.where(g1[on_floor] == floor, g2[on_floor], g1[on_floor])
    out = np.zeros((persons, frames, 2), dtype=bool)
    for p in range(persons):
        for side, geom in enumerate(scene.geom_ids(p, FOOT_SEGMENTS)):
            out[p, poses.contact_frame[on_floor][other == geom], side] = True
    return out


def foot_contact_labels(features: np.ndarray) -> np.ndarray:
    """Per person, frame and foot ``(P, T, 2)``: the clip's contact channels say the foot is down
    (its ankle or its toe channel set)."""
    channels = np.asarray(features)[..., CONTACT] > 0.5  # L_ankle, L_foot, R_ankle, R_foot
    return np.stack([channels[..., 0] | channels[..., 1], channels[..., 2] | channels[..., 3]], -1)


def foot_contact_agreement(features: np.ndarray, physics_contact: np.ndarray) -> float:
    """Fraction of (person, frame, foot) where the clip's contact channels (:func:`foot_contact_labels`)
    equal MuJoCo's foot-floor contact; the representation's last frame carries none."""
    clip_contact = foot_contact_labels(features)
    return float((clip_contact[:, :-1] == physics_contact[:, :-1]).mean())


def ground_penetration(lowest: np.ndarray) -> np.ndarray:
    """How far each person's lowest point (``lowest``, :func:`.ground.lowest_points`, m) lies under the
    floor, per frame ``(P, T)`` (m, 0 above it): PhysDiff's ground penetration before its mean
    (``ground_penetrate_mm``)."""
    return np.clip(-lowest, 0, None)


def foot_skate(scene: Scene, poses: PoseResult, params: MetricParams) -> tuple[np.ndarray, np.ndarray]:
    """PhysDiff's skating per person and frame pair ``(P, T-1)`` (m) and the foot points ``(P, T, 4, 3)``."""
    feet = np.stack([ground.foot_points(scene, poses, p) for p in range(scene.persons)])
    touching = feet[..., 2] < params.skate_contact_height_m
    both = touching[:, 1:] & touching[:, :-1]
    step = np.linalg.norm(feet[:, 1:, :, :2] - feet[:, :-1, :, :2], axis=-1)
    return np.where(both.any(-1), (step * both).sum(-1) / np.maximum(both.sum(-1), 1), 0.0), feet


def stance_weighted(stances: list[dict], name: str) -> dict[tuple[int, int], float]:
    """Per (person, foot), the stance-length-weighted mean of the stances' ``name``."""
    sums: dict[tuple[int, int], list[float]] = {}
    for st in stances:
        total = sums.setdefault((st["person"], st["foot"]), [0.0, 0.0])
        total[0] += st["frames"] * st[name]
        total[1] += st["frames"]
    return {key: weighted / frames for key, (weighted, frames) in sums.items()}


def _worst_foot(stances: list[dict]) -> tuple[float, float]:
    """The foot that slips most: per (person, foot) the stance-length-weighted mean slip (m/s)
    and relative slip, then the largest of each over the feet (one skating foot is an artifact
    even when the other stands still)."""
    return tuple(max(stance_weighted(stances, name).values(), default=0.0)  # type: ignore[return-value]
                 for name in ("slip_mps", "relative"))


def sliding_stances(joints: np.ndarray, fps: float, params: MetricParams | None = None) -> np.ndarray:
    """Where the audit sees a foot slide under a standing person ``(P, T, 2)`` (bool): the quiet
    stances (:func:`.ground.stances` the body passes over slower than ``quiet_passing_mps``) of
    each foot whose quiet drift (:func:`.ground.quiet_drift`, the ``slide`` flag's
    ``stance_drift_mps``) is beyond ``params.thresholds`` (the shipped real-capture calibration by
    default), found and judged as :func:`measure` and :func:`flags` do, on ``joints``
    ``(P, T, 22, 3)`` (m, Y-up) at ``fps``."""
    params = MetricParams() if params is None else params
    joints = check_joints(joints)
    scene = scene_for(joints, margin=params.contact_distance_m)
    poses = run_poses(scene, retarget(scene, joints))
    lowest = ground.lowest_points(scene, poses)
    found = ground.stances(scene, poses, to_zup(joints[:, :, 0])[..., :2], lowest, fps, params.ground)
    metric = ARTIFACTS["slide"]
    threshold = params.thresholds.get(metric)
    sliding = {key for key, drift in ground.quiet_drift(found.stances, fps, params.ground).items()
               if threshold is not None and beyond(metric, drift, threshold)}
    out = np.zeros((*joints.shape[:2], 2), dtype=bool)
    for st in found.stances:
        if st["passing_mps"] < params.ground.quiet_passing_mps and (st["person"], st["foot"]) in sliding:
            out[st["person"], st["start"]:st["start"] + st["frames"], st["foot"]] = True
    return out


def measure(joints: np.ndarray, fps: float, features: np.ndarray | None = None,
            params: MetricParams | None = None, source: str | None = None) -> ClipMetrics:
    """All metrics of a clip given as joints ``(P, T, 22, 3)`` (m, Y-up) at ``fps``."""
    params = MetricParams() if params is None else params
    joints = check_joints(joints, source)
    persons, frames = joints.shape[:2]
    scene = scene_for(joints, margin=params.contact_distance_m)
    poses = run_poses(scene, retarget(scene, joints))

    hands = hand_contacts(scene, poses) if persons == 2 else []
    contacts = person_contacts(scene, poses, hands, params)
    depth, penetrating = contacts.depth, contacts.depth > 0
    summed = summed_penetration(scene, poses, hands)
    separation = separation_depths(scene, poses, to_zup(joints[:, :, 0])) if persons == 2 else np.zeros(frames)
    min_dist, body_dist = min_distances(scene, poses, hands) if persons == 2 else (np.full(frames, np.inf),) * 2
    lowest = ground.lowest_points(scene, poses)  # (P, T)
    penetrate = ground_penetration(lowest)
    floating = np.where(lowest > params.float_tolerance_m, lowest, 0.0)
    skate_frame, feet = foot_skate(scene, poses, params)
    physics_contact = floor_foot_contact(scene, poses, params)
    agreement = None if features is None else foot_contact_agreement(features, physics_contact)
    com = ground.centre_of_mass(scene, poses)
    flights = ground.flights(lowest, com, fps, params.ground)
    stances = ground.stances(scene, poses, to_zup(joints[:, :, 0])[..., :2], lowest, fps, params.ground)
    slip_mps, slip_relative = _worst_foot(stances.stances)
    drift = ground.quiet_drift(stances.stances, fps, params.ground)
    bone_std = bone_lengths(joints).std(axis=1)  # (P, 21)
    steps = gait.gait(joints, fps, params.gait)
    steps_per_m = [v for v in steps.steps_per_m if v is not None]

    accel = (joints[:, 2:] - 2 * joints[:, 1:-1] + joints[:, :-2]) * fps**2 if frames > 2 else np.zeros((1, 1, 22, 3))
    accel_norm = np.linalg.norm(accel, axis=-1)  # (P, T-2, 22)
    m = {
        "frames": frames, "fps": fps, "persons": persons,
        "penetration_max_m": float(depth.max()),
        "penetration_mean_m": float(depth[penetrating].mean()) if penetrating.any() else 0.0,
        "penetration_frame_ratio": float((depth > params.penetration_tolerance_m).mean()),
        "separation_depth_max_m": float(separation.max()),
        "penetration_pairs": dict(sorted(contacts.pair_depth.items(), key=lambda kv: -kv[1])),
        "collision_rate": float(penetrating.mean()),
        "penetration_sum_m": float(summed.mean()),
        "contact_frame_ratio": float(contacts.near.mean()),
        "contact_events": _contact_events(contacts.near, contacts.near_pairs),
        "min_distance_m": float(min_dist.min()) if persons == 2 else None,
        "ground_penetrate_mm": float(penetrate.mean() * 1000),
        "float_mm": float(floating.mean() * 1000),
        "float_unsupported_mm": float(np.where(flights.unsupported, lowest, 0.0).mean() * 1000),
        "flights": sum(len(f) for f in flights.flights),
        "unexplained_flights": sum(not f["explained"] for person in flights.flights for f in person),
        "skate_mm": float(skate_frame.mean() * 1000),
        "skate_ratio": skate_ratio(joints, fps, params),
        "skate_load_mps": slip_mps,
        "skate_load_relative": slip_relative,
        "stance_drift_mps": max(drift.values()) if drift else None,
        "stances": len(stances.stances),
        "foot_contact_agreement": agreement,
        "bone_length_std_max_mm": float(bone_std.max() * 1000),
        "bone_length_std_mean_mm": float(bone_std.mean() * 1000),
        "jitter": float(accel_norm.mean()),
        "jitter_relative": jitter_relative(accel_norm, joints, fps),
        "pelvis_accel_max": float(accel_norm[..., 0].max()),
        "lowest_point_median_mm": float(np.median(lowest, axis=1).max() * 1000),
        "swing_clearance_m": gait.clip_clearance(steps),
        "steps_per_m": min(steps_per_m) if steps_per_m else None,
    }
    m["phys_err_mm"] = m["ground_penetrate_mm"] + m["float_mm"] + m["skate_mm"]
    per_frame = {"penetration_depth_m": depth, "separation_depth_m": separation, "penetration_sum_m": summed,
                 "contact": contacts.near,
                 "min_distance_m": min_dist, "body_distance_m": body_dist, "lowest_point_m": lowest,
                 "foot_heights_m": feet[..., 2],
                 "skate_m": skate_frame, "physics_foot_contact": physics_contact, "sole_slip_m": stances.slip,
                 "airborne": flights.airborne, "unsupported": flights.unsupported, "bearing": stances.bearing,
                 "flights": flights.flights, "stances": stances.stances, "travelling": np.stack(steps.travelling),
                 "swings": steps.swings, "com_height_m": com[..., 2], "pelvis_accel_mps2": accel_norm[..., 0]}
    return ClipMetrics(m, per_frame, flags(m, params), scene, poses, contacts)


def flags(metrics: dict, params: MetricParams | None = None) -> list[str]:
    """Artifact flags of one clip's metrics (the audit's artifact rates count them)."""
    thresholds = (MetricParams() if params is None else params).thresholds
    return [name for name, metric in ARTIFACTS.items()
            if metric in thresholds and beyond(metric, metrics.get(metric), thresholds[metric])]


def params_dict(params: MetricParams) -> dict:
    return asdict(params)
