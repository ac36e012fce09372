"""Gliding and shuffling gaits (physics/gait.py): real walking is clean, a body that travels on
feet that barely lift is flagged, a body that does not travel is not judged."""

import numpy as np
import pytest
from conftest import BANDAI, CMU, need

from intergen_phys.audit.plant import shuffle
from intergen_phys.motion.skeleton import rest_pose
from intergen_phys.physics.gait import GaitParams, gait, travelling_frames
from intergen_phys.physics.metrics import MetricParams, measure

FPS = 30.0


def _standing(frames: int) -> np.ndarray:
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    return np.repeat(pose[None], frames, axis=0)


def test_travel_needs_half_a_metre_in_two_seconds_from_both_sides():
    params = GaitParams()
    t = np.arange(90) / FPS
    for speed, travels in ((0.26, True), (0.24, False)):
        pelvis = np.stack([speed * t, np.zeros_like(t)], axis=1)
        assert bool(travelling_frames(pelvis, FPS, params).any()) is travels


def test_a_body_gliding_on_still_feet_is_a_glide_and_standing_is_not_judged():
    glide = _standing(90)[None].copy()
    glide[..., 0] += (0.6 * np.arange(90) / FPS)[None, :, None]  # the whole body slides at 0.6 m/s
    m = measure(glide, FPS)
    assert m.metrics["swing_clearance_m"] == 0.0 and "glide" in m.flags
    still = measure(_standing(90)[None], FPS)
    assert still.metrics["swing_clearance_m"] is None and "glide" not in still.flags


def _walk():
    from intergen_phys.formats.convert import bvh_to_clip

    return bvh_to_clip([need(CMU / "single" / "07_01.bvh")])


def test_a_real_walk_steps_and_its_shuffled_copy_glides():
    clip = _walk()
    real = measure(clip.joints, clip.fps)
    limit = real.metrics["swing_clearance_m"]
    assert limit > 0.06 and "glide" not in real.flags  # real walks lift the toe 6-33 cm per swing
    assert 1.0 < real.metrics["steps_per_m"] < 2.5
    rng = np.random.default_rng(0)
    cap = MetricParams().thresholds["swing_clearance_m"]  # feet kept 1 cm above / below it
    assert "glide" not in measure(shuffle(clip.joints, cap + 0.01, rng), clip.fps).flags
    shuffled = measure(shuffle(clip.joints, cap - 0.01, rng), clip.fps)
    assert "glide" in shuffled.flags
    assert 0 < shuffled.metrics["swing_clearance_m"] <= cap - 0.01 + 1e-9  # lifts measured from the local stance


@pytest.mark.parametrize("name", ["dataset-1_walk_normal_001", "dataset-1_run_normal_001",
                                  "dataset-1_dash_normal_001"])
def test_another_studios_walks_runs_and_dashes_are_not_glides(name):
    from intergen_phys.formats.convert import bvh_to_clip

    clip = bvh_to_clip([need(BANDAI / f"{name}.bvh")])
    m = measure(clip.joints, clip.fps)
    assert m.metrics["swing_clearance_m"] is not None and "glide" not in m.flags


def test_swings_alternate_feet_on_a_real_walk():
    clip = _walk()
    swings = gait(clip.joints, clip.fps).swings[0]
    feet = [s["foot"] for s in swings]
    assert len(feet) >= 4 and all(a != b for a, b in zip(feet, feet[1:]))
