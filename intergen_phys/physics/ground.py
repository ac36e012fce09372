"""A person and the floor, measured in the MuJoCo scene: support, flight, slip.

Heights are above the floor plane z = 0 (the clip's y = 0), in metres, in MuJoCo's Z-up world.
Published measures are kept as they are defined (names in :mod:`.metrics`); the physical
ones below judge what the published ones only threshold:

* **Support and flight.** A person is *airborne* in a frame when its lowest body point is
  more than ``air_height_m`` (5 cm) above the floor: nothing touches it, even allowing for
  the floor of converted capture, which is known to a few centimetres (CMU 10_04 stands
  3-5 cm up for 0.5 s at a time). A run of airborne frames is a *flight*, and a flight is
  *explained by gravity* when it is no longer than ``max_flight_s`` and the centre of mass
  follows a parabola with acceleration ``-g``: the root-mean-square residual of the
  least-squares fit ``z = z0 + v0 t - g t^2 / 2`` stays within ``ballistic_residual_m`` (the COM
  estimated from 22 joints and the capsule masses is good to about that). The fit is tried on
  the flight with the last supported frame before it and the first after it, on the airborne
  frames alone, and on those less one frame (at 30 fps; 33 ms at any rate) at either end: the
  feet still push off or already land in the frames around the flight (a real 30 fps jump's
  take-off frame is still accelerating upwards, and a fast walk's COM curves over the stance
  foot), so gravity alone need not hold there. Each variant needs 3 frames, so a flight of 1-2
  frames (a one-frame teleport) is judged with its supported neighbours. Floating that gravity
  cannot explain (a hover, a pose held in the air, a slow fall, a teleport, a flight too long)
  is *unsupported*.
* **Load-bearing slip.** A foot bears weight in a frame when the person is not airborne and
  the foot's lowest point is within ``support_band_m`` of the person's lowest body point
  (both feet when both are planted; a swing foot is higher). A *stance* is a run of at least
  ``min_stance_frames`` such frames. The foot's *slip* between two frames is the smallest
  horizontal displacement of any point of its sole (:func:`sole_slip`): a foot rolling over
  heel, sole, ball and tip always has a point that stays put, a dragged foot has none. A
  stance's slip is the median over its frames (heel strike and toe-off at 30 fps blur over a
  frame or two), and its *relative slip* divides that by the speed at which the body passes
  over the foot plus ``slip_speed_offset_mps``. That speed is the smaller of the pelvis' speed
  over the floor and over the foot: for a planted foot the two agree, while a foot dragged
  under a standing body, or a body gliding on planted feet, makes one of them small. Why
  relative: on real capture the apparent slip grows with that speed (CMU at 30 fps, stance
  medians: 0.01-0.06 m/s standing, 0.2-0.4 walking, 0.3-1.1 running; the 30 fps conversion
  blurs heel strike and toe-off and skeleton fits drift), and relative to it the real
  distribution is one.
* **Drift of a quiet foot.** A slow slide (a body that creeps over the floor on planted feet at
  a few cm/s) hides in the per-frame slip, whose noise on real capture is 1-2 cm per frame. It
  does not hide over a whole stance: noise comes and goes, a slide adds up. A stance's drift is
  the horizontal displacement, from its first frame to its last, of the sole point that moved
  least (a foot that pivots on its ball or heel has one that stays; summing the per-frame
  pivot's steps instead, as a first version did, read a 10 cm/s slide as 5-9.6 cm/s: the foot's
  small turns let another point move less in each frame). A stance is
  *quiet* when the pelvis passes over the foot slower than ``quiet_passing_mps`` (0.3 m/s: the
  body stands on it). In a walk it passes at the walking speed, the foot rolls from heel to toe
  and no point of the capsule sole stays for the whole stance: real walking and running stances
  read a median 0.38 m/s (quartiles 0.17-0.59) this way, the order of any slide worth flagging,
  so those are left to the relative slip. A foot's *drift* is the length of the
  sum of its quiet stances' drifts divided by their duration (m/s), measured where
  the quiet stances last at least ``min_quiet_s`` (1 s: over half a second real quiet feet read
  up to 0.10 m/s, over a second at most 0.09). Real capture: 0-0.035 m/s on most standing,
  gesturing and jumping clips, 0.06-0.065 on a tiptoe reach and a hand on a shoulder, 0.09 on
  one slow Bandai walk; a slide reads its own speed, plus or minus the clip's own drift.

The centre of mass is the mass-weighted mean of the person's bodies (MuJoCo's body masses
from the capsules at 1000 kg/m^3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from intergen_phys.motion.rotations import minimal_rotation
from intergen_phys.physics.capsules import geom_capsules
from intergen_phys.physics.scene import FOOT_SEGMENTS, PoseResult, Scene

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class GroundParams:
    """Tolerances of support, flight and slip (metres, seconds, m/s)."""

    air_height_m: float = 0.05           # lowest point above this: nothing touches the floor
    max_flight_s: float = 1.0            # longer flights are not human jumps
    ballistic_residual_m: float = 0.02   # RMS deviation of the COM from a -g parabola
    support_band_m: float = 0.03         # a foot this close to the lowest body point bears weight
    min_stance_frames: int = 4           # shorter runs of support are transitions
    slip_speed_offset_mps: float = 0.2   # relative slip = slip / (passing speed + this)
    quiet_passing_mps: float = 0.3       # a stance the pelvis passes slower than this is quiet
    min_quiet_s: float = 1.0             # a foot's drift needs this much quiet stance


def lowest_points(scene: Scene, poses: PoseResult) -> np.ndarray:
    """Height (m) of each person's lowest body point per frame ``(P, T)``."""
    out = []
    for person in range(scene.persons):
        geoms = np.flatnonzero(scene.geom_person == person)
        p, q, r = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, geoms)
        out.append((np.minimum(p[..., 2], q[..., 2]) - r).min(axis=1))
    return np.stack(out)


def foot_points(scene: Scene, poses: PoseResult, person: int) -> np.ndarray:
    """Undersides of heel and toe of both feet ``(T, 4, 3)`` (L heel, L toe, R heel, R toe).

    (A capsule made from ``fromto = heel, toe`` has its local z axis pointing from the toe to
    the heel, so :func:`geom_capsules` gives the toe as its first end.)
    """
    geoms = scene.geom_ids(person, FOOT_SEGMENTS)
    toe, heel, r = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, geoms)
    pts = np.stack([heel[:, 0], toe[:, 0], heel[:, 1], toe[:, 1]], axis=1)
    pts[..., 2] -= np.repeat(r, 2)[None]
    return pts


def centre_of_mass(scene: Scene, poses: PoseResult) -> np.ndarray:
    """Each person's centre of mass ``(P, T, 3)`` (m, Z-up)."""
    out = []
    for bodies in scene.person_bodies:
        mass = scene.model.body_mass[bodies]
        out.append((poses.body_xipos[:, bodies] * mass[None, :, None]).sum(1) / mass.sum())
    return np.stack(out)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of every run of True in a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2], edges[1::2]))


def ballistic_fit(height: np.ndarray, fps: float) -> tuple[np.ndarray, float]:
    """The best fit ``z0 + v0 t - g t^2 / 2`` to heights ``(n,)`` (m) at ``fps``: the fitted
    heights ``(n,)`` (m) and the RMS residual (m)."""
    t = np.arange(len(height)) / fps
    target = height + 0.5 * GRAVITY_MPS2 * t**2  # what is left must be linear in t
    design = np.stack([np.ones_like(t), t], axis=1)
    coef, *_ = np.linalg.lstsq(design, target, rcond=None)
    fitted = design @ coef - 0.5 * GRAVITY_MPS2 * t**2
    return fitted, float(np.sqrt(np.mean((fitted - height) ** 2)))


def ballistic_residual(height: np.ndarray, fps: float) -> float:
    """RMS residual (m) of the best fit ``z0 + v0 t - g t^2 / 2`` to heights ``(n,)`` at ``fps``."""
    return ballistic_fit(height, fps)[1]


@dataclass
class Flights:
    """Airborne frames and the flights gravity cannot explain, per person ``(P, T)``."""

    airborne: np.ndarray
    unsupported: np.ndarray
    flights: list[list[dict]]  # per person: start, frames, max height, residual, explained


def flight_fit(com_z: np.ndarray, start: int, stop: int, fps: float) -> tuple[int, np.ndarray, float]:
    """The variant of the module docstring (with its supported neighbours, airborne frames alone,
    less one frame at an end) that fits the flight ``start:stop`` of COM heights ``(T,)`` best:
    its first frame, its fitted heights (m) and its RMS residual (m); ``(start, [], 0.0)`` when
    no variant has 3 frames."""
    trim = max(1, int(round(fps / 30.0)))
    spans = [(max(start - 1, 0), min(stop + 1, len(com_z))), (start, stop), (start + trim, stop),
             (start, stop - trim), (start + trim, stop - trim)]
    best = (start, np.zeros(0), 0.0)
    for a, b in spans:
        if b - a >= 3:
            fitted, residual = ballistic_fit(com_z[a:b], fps)
            if not best[1].size or residual < best[2]:
                best = (a, fitted, residual)
    return best


def flight_residual(com_z: np.ndarray, start: int, stop: int, fps: float) -> float:
    """The smallest ballistic residual (m) of the flight ``start:stop`` (:func:`flight_fit`)."""
    return flight_fit(com_z, start, stop, fps)[2]


def flights(lowest: np.ndarray, com: np.ndarray, fps: float, params: GroundParams = GroundParams()) -> Flights:
    """Judge every flight of every person (see the module docstring)."""
    airborne = lowest > params.air_height_m
    unsupported = np.zeros_like(airborne)
    found: list[list[dict]] = []
    for p in range(lowest.shape[0]):
        found.append([])
        for start, stop in runs(airborne[p]):
            frames = stop - start
            residual = flight_residual(com[p, :, 2], start, stop, fps)
            explained = (frames + 1) / fps <= params.max_flight_s and residual <= params.ballistic_residual_m
            if not explained:
                unsupported[p, start:stop] = True
            found[p].append({"start": int(start), "frames": int(frames),
                             "max_height_m": round(float(lowest[p, start:stop].max()), 4),
                             "com_residual_m": round(residual, 4), "explained": bool(explained)})
    return Flights(airborne, unsupported, found)


#: Points along the sole (fractions from the toe end to the heel end) whose slip is measured.
SOLE_SAMPLES = np.linspace(0.0, 1.0, 9)


def sole_slip(scene: Scene, poses: PoseResult, person: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per foot: height of the sole's lowest point ``(T, 2)``, the sole's slip to the next
    frame ``(T-1, 2)`` (m, horizontal): the smallest horizontal displacement of any point of
    the sole (:data:`SOLE_SAMPLES` along the foot capsule's underside, each carried rigidly
    with the foot), and where those points are ``(T, 2, S, 2)`` (m, x and y).

    Why the smallest: static friction holds a foot wherever some part of its sole stays put. A
    foot rolling over heel, flat sole, ball and tip always has such a pivot; a foot dragged
    over the floor has none. A sole point is the capsule axis point plus the radius straight
    down; it is carried along the axis, with the downward offset turned by the axis' own
    rotation, so a twist about the foot's long axis (which positions cannot observe) moves nothing.
    """
    geoms = scene.geom_ids(person, FOOT_SEGMENTS)
    p, q, r = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, geoms)  # (T, 2, 3)
    down = np.array([0.0, 0.0, -1.0])
    s = SOLE_SAMPLES[None, None, :, None]
    sole = p[:, :, None] + s * (q - p)[:, :, None] + r[None, :, None, None] * down  # (T, 2, S, 3)
    axis = (q - p) / np.maximum(np.linalg.norm(q - p, axis=-1, keepdims=True), 1e-12)
    turned_down = minimal_rotation(axis[:-1], axis[1:]) @ down  # (T-1, 2, 3)
    carried = p[1:, :, None] + s * (q - p)[1:, :, None] + r[None, :, None, None] * turned_down[:, :, None]
    slip = np.linalg.norm((carried - sole[:-1])[..., :2], axis=-1).min(axis=-1)
    return np.minimum(p[..., 2], q[..., 2]) - r[None], slip, sole[..., :2]


@dataclass
class Stances:
    """Load-bearing stances of every foot: ``bearing`` ``(P, T, 2)``, one entry per stance (its
    ``passing_mps``: how fast the pelvis passes over the foot; ``drift_m``: ``[x, y]`` from its
    first frame to its last of the sole point that moved least, m), and every foot's sole slip to
    the next frame ``slip`` ``(P, T-1, 2)`` (m, :func:`sole_slip`)."""

    bearing: np.ndarray
    stances: list[dict]  # person, foot, start, frames, slip_mps, relative, passing_mps, drift_m
    slip: np.ndarray


def stances(scene: Scene, poses: PoseResult, pelvis_xy: np.ndarray, lowest: np.ndarray, fps: float,
            params: GroundParams = GroundParams()) -> Stances:
    """Every stance of every foot with its slip (see the module docstring); ``pelvis_xy``
    ``(P, T, 2)`` are the pelvis' horizontal positions (m)."""
    persons, frames = lowest.shape
    bearing = np.zeros((persons, frames, 2), dtype=bool)
    slips = np.zeros((persons, max(frames - 1, 0), 2))
    found: list[dict] = []
    for person in range(persons):
        height, slip, sole_xy = sole_slip(scene, poses, person)
        slips[person] = slip
        on = (height <= lowest[person, :, None] + params.support_band_m) & (
            lowest[person, :, None] <= params.air_height_m)
        bearing[person] = on
        over_floor = np.linalg.norm(np.diff(pelvis_xy[person], axis=0), axis=-1) * fps  # (T-1,)
        feet_xy = poses.geom_xpos[:, scene.geom_ids(person, FOOT_SEGMENTS), :2]  # (T, 2, 2)
        over_foot = np.linalg.norm(np.diff(pelvis_xy[person][:, None] - feet_xy, axis=0), axis=-1) * fps
        pairs = on[1:] & on[:-1]
        for side in range(2):
            for start, stop in runs(pairs[:, side]):
                if stop - start + 1 < params.min_stance_frames:
                    continue
                median = float(np.median(slip[start:stop, side]) * fps)
                passing_foot = float(over_foot[start:stop, side].mean())
                passing = min(float(over_floor[start:stop].mean()), passing_foot)
                relative = median / (passing + params.slip_speed_offset_mps)
                moved = sole_xy[stop, side] - sole_xy[start, side]  # (S, 2) over the stance
                drift = moved[np.linalg.norm(moved, axis=-1).argmin()]
                found.append({"person": person, "foot": side, "start": int(start), "frames": int(stop - start + 1),
                              "slip_mps": round(median, 4), "relative": round(relative, 4),
                              "passing_mps": round(passing_foot, 4), "drift_m": [round(float(d), 5) for d in drift]})
    return Stances(bearing, found, slips)


def quiet_drift(stances: list[dict], fps: float, params: GroundParams = GroundParams()) -> dict[tuple[int, int], float]:
    """Per (person, foot) with at least ``min_quiet_s`` of quiet stances: the foot's drift (m/s),
    the length of its quiet stances' summed drifts over their duration (module docstring)."""
    summed: dict[tuple[int, int], list] = {}
    for st in stances:
        if st["passing_mps"] < params.quiet_passing_mps:
            entry = summed.setdefault((st["person"], st["foot"]), [np.zeros(2), 0])
            entry[0] = entry[0] + np.asarray(st["drift_m"])
            entry[1] += st["frames"] - 1  # frame steps: the stance lasts (frames - 1) / fps
    return {key: float(np.linalg.norm(vector)) * fps / steps for key, (vector, steps) in summed.items()
            if steps / fps >= params.min_quiet_s}
