"""The projection operator and physics-projected sampling."""

import numpy as np
import pytest

from intergen_phys.errors import IntergenPhysError
from intergen_phys.physics.metrics import measure
from intergen_phys.physics.project import ProjectionParams, project
from intergen_phys.projection_hook import parse_schedule
from intergen_phys.skeleton import bone_lengths, rest_pose


def standing(frames=20, offset=(0.0, 0.0, 0.0)):
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    return np.repeat((pose + np.asarray(offset))[None], frames, axis=0)


def _smallest_separation(base: np.ndarray, direction: np.ndarray, tolerance: float) -> float:
    """Bisection (with MuJoCo) for the smallest extra shift of B along ``direction`` that leaves
    no penetration deeper than ``tolerance``."""
    lo, hi = 0.0, 0.5
    for _ in range(20):
        mid = (lo + hi) / 2
        joints = np.stack([base[0], base[1] + mid * direction])
        if measure(joints[:, :2], 30.0).metrics["penetration_max_m"] > tolerance:
            lo = mid
        else:
            hi = mid
    return hi


def test_known_overlap_is_removed_minimally():
    joints = np.stack([standing(), standing(offset=(0, 0, 0.15))])
    params = ProjectionParams()
    result = project(joints, 30.0, params)
    after = measure(result.joints, 30.0).metrics
    assert after["penetration_max_m"] <= 0.005
    assert np.abs(bone_lengths(result.joints) - bone_lengths(joints)).max() < 1e-3
    needed = _smallest_separation(joints, np.array([0, 0, 1.0]), params.penetration_tolerance_m)
    # Each person moves half the needed separation: the least total displacement that separates them.
    assert result.diagnostics["mean_displacement_m"] == pytest.approx(needed / 2, rel=0.25)
    assert result.diagnostics["penetration_before_m"] > 0.05 and result.diagnostics["penetration_after_m"] <= 0.005


def test_ground_and_skate_are_fixed():
    frames = 30
    body = standing(frames, offset=(0, -0.03, 0))  # 3 cm into the floor
    # The left foot slides forward at 0.15 m/s under a still body (knee following halfway).
    sliding = body.copy()
    drag = np.arange(frames)[:, None] * np.array([0.0, 0.0, 0.005])
    sliding[:, [7, 10]] += drag[:, None]
    sliding[:, 4] += drag / 2
    result = project(sliding[None], 30.0)
    m = measure(result.joints, 30.0).metrics
    assert m["ground_penetrate_mm"] < 1.0
    d = result.diagnostics
    assert d["skate_before_mm"] > 1.0 and d["skate_after_mm"] < 0.05 * d["skate_before_mm"]
    # Pinned: the left toe stays where its contact began (the shin and thigh keep their lengths).
    toe = result.joints[0, :, 10]
    assert np.abs(toe[:, [0, 2]] - toe[0, [0, 2]]).max() < 1e-6
    assert np.abs(bone_lengths(result.joints) - bone_lengths(sliding[None])).max() < 1e-3


def test_plausible_capture_barely_changes(cmu_dir):
    from intergen_phys.formats.convert import load_any

    clip = load_any([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh"])
    result = project(clip.joints, clip.fps)
    assert result.diagnostics["mean_displacement_m"] < 0.01
    assert np.abs(bone_lengths(result.joints) - bone_lengths(clip.joints)).max() < 1e-3
    again = project(clip.joints, clip.fps)
    assert np.array_equal(again.joints, result.joints)  # deterministic


def test_schedules():
    assert parse_schedule("none", 50) == set()
    assert parse_schedule("end4", 50) == {0, 1, 2, 3}
    assert parse_schedule("every10", 50) == {40, 30, 20, 10, 0}
    assert parse_schedule("steps:1,50", 50) == {49, 0}
    for bad in ("end0", "end51", "every0", "steps:0", "later"):
        with pytest.raises(IntergenPhysError):
            parse_schedule(bad, 50)
