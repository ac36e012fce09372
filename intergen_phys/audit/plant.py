"""Artifacts of known size planted into real clips, to measure what the audit detects.

Each planter takes joints ``(P, T, 22, 3)`` (metres, Y-up, 30 fps), a size and a random generator,
and returns new joints with one artifact added; :data:`PLANTERS` names them with the metric flag
that should catch each and the sizes the detection table uses (the middle one is the target size).
``scripts/detection_power.py`` plants every size into every real clip and reports the fraction
flagged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from intergen_phys.motion.skeleton import FPS, PARENTS


def hover(joints: np.ndarray, height_m: float, rng: np.random.Generator) -> np.ndarray:
    """The whole clip lifted off the floor by ``height_m``: every frame floats."""
    out = joints.copy()
    out[..., 1] += height_m
    return out


def slide(joints: np.ndarray, speed_mps: float, rng: np.random.Generator) -> np.ndarray:
    """Person 1 drifts over the floor at ``speed_mps`` in a random horizontal direction, whole
    body: each planted foot slides by that speed while it bears weight. Where the person stands
    still on its feet the ``slide`` flag should see it; where it walks or runs, the ``skate``
    flag would have to (real capture's own walking feet roll and slip at 0.2-0.7 m/s)."""
    out = joints.copy()
    angle = rng.uniform(0, 2 * np.pi)
    direction = np.array([np.cos(angle), 0.0, np.sin(angle)])
    t = np.arange(joints.shape[1]) / FPS
    out[0] += (speed_mps * t)[:, None, None] * direction
    return out


def _descendants(joint: int) -> list[int]:
    found = [joint]
    for child, parent in enumerate(PARENTS):
        if parent in found and child not in found:
            found.append(child)
    return found


def stretch(joints: np.ndarray, amplitude_m: float, rng: np.random.Generator) -> np.ndarray:
    """One random limb bone of person 1 grows and shrinks by ``amplitude_m`` (a sine over the clip,
    two periods): the joint and everything below it move along the bone."""
    out = joints.copy()
    bone = int(rng.choice([4, 5, 7, 8, 18, 19, 20, 21]))  # knee, ankle, elbow, wrist (the bone to the parent)
    parent = PARENTS[bone]
    frames = joints.shape[1]
    axis = joints[0, :, bone] - joints[0, :, parent]
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-9)
    change = amplitude_m * np.sin(2 * np.pi * 2 * np.arange(frames) / frames)
    for j in _descendants(bone):
        out[0, :, j] += change[:, None] * axis
    return out


def shift_into(joints: np.ndarray, overlap_m: float, rng: np.random.Generator) -> np.ndarray:
    """Two-person clips: person 2 moved toward person 1 along the line between the pelvises until
    their bodies (hands left out) overlap by ``overlap_m`` beyond their closest approach (the
    separation the clip has is closed first, measured in the MuJoCo scene)."""
    from intergen_phys.physics.metrics import measure

    if joints.shape[0] != 2:
        raise ValueError("shift_into needs two persons")
    # The bodies from the wrists up (hands that overlap bend out of the way: physics.hands). The
    # closest approach is not along the line, so the shift at which the bodies first meet on it
    # is found from the separation depth of a shift that surely overlaps.
    gap = max(float(measure(joints, FPS).per_frame["body_distance_m"].min()), 0.0)
    line = (joints[0, :, 0] - joints[1, :, 0]) * np.array([1.0, 0.0, 1.0])
    line /= np.maximum(np.linalg.norm(line, axis=-1, keepdims=True), 1e-9)
    probe = joints.copy()
    probe[1] += (gap + 0.05) * line[:, None]
    touch = gap + 0.05 - measure(probe, FPS).metrics["separation_depth_max_m"]
    out = joints.copy()
    out[1] += (touch + overlap_m) * line[:, None]
    return out


def jitter(joints: np.ndarray, sigma_m: float, rng: np.random.Generator) -> np.ndarray:
    """Independent Gaussian noise of ``sigma_m`` on every joint of every frame of person 1."""
    out = joints.copy()
    out[0] += rng.normal(0.0, sigma_m, size=out[0].shape)
    return out


def teleport(joints: np.ndarray, distance_m: float, rng: np.random.Generator) -> np.ndarray:
    """One random inner frame of person 1 displaced horizontally by ``distance_m``, whole body."""
    out = joints.copy()
    frame = int(rng.integers(1, joints.shape[1] - 1))
    angle = rng.uniform(0, 2 * np.pi)
    out[0, frame] += distance_m * np.array([np.cos(angle), 0.0, np.sin(angle)])
    return out


def shuffle(joints: np.ndarray, lift_m: float, rng: np.random.Generator) -> np.ndarray:
    """Person 1's feet (ankle and toe joints) never rise more than ``lift_m`` above their stance
    level (each joint's lowest height in the clip): the body travels as before on feet that barely
    leave the floor (0: a glide)."""
    out = joints.copy()
    for joint in (7, 8, 10, 11):  # ankles, toes
        height = out[0, :, joint, 1]
        base = height.min()
        out[0, :, joint, 1] = base + np.minimum(height - base, lift_m)
    return out


@dataclass(frozen=True)
class Planter:
    plant: Callable[[np.ndarray, float, np.random.Generator], np.ndarray]
    artifact: str            # the audit flag that should catch it
    sizes: tuple[float, ...]  # the middle one is the target size
    unit: str
    pairs_only: bool = False
    needs: str | None = None  # a metric that must apply to the clip (not None), e.g. it travels


PLANTERS: dict[str, Planter] = {
    "hover": Planter(hover, "hover", (0.02, 0.05, 0.10), "m"),
    "slide": Planter(slide, "slide", (0.05, 0.10, 0.20), "m/s", needs="stance_drift_mps"),
    "slide while travelling": Planter(slide, "skate", (0.05, 0.10, 0.20), "m/s", needs="swing_clearance_m"),
    "stretch": Planter(stretch, "bone_drift", (0.01, 0.02, 0.03), "m"),
    "shift_into": Planter(shift_into, "penetration", (0.01, 0.02, 0.05), "m", pairs_only=True),
    "jitter": Planter(jitter, "jitter", (0.005, 0.01, 0.02), "m"),
    "teleport": Planter(teleport, "teleport", (0.1, 0.3, 1.0), "m"),
    "shuffle": Planter(shuffle, "glide", (0.04, 0.02, 0.0), "m", needs="swing_clearance_m"),
}
