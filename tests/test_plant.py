"""Planted artifacts (audit/plant.py) are what they say, and the audit catches the sizes the
detection table (scripts/detection_power.py) says it catches, on a real clip."""

from __future__ import annotations

import numpy as np
import pytest

from intergen_phys.audit.plant import PLANTERS, hover, jitter, shift_into, shuffle, slide, stretch, teleport
from intergen_phys.audit.runner import audit_clip
from intergen_phys.data.synthetic import example_pair, walk
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.skeleton import bone_lengths


def _rng():
    return np.random.default_rng(0)


def test_each_planter_plants_its_size():
    one = walk(90)[None].astype(np.float64)
    assert np.allclose(hover(one, 0.05, _rng()) - one, [0, 0.05, 0])
    moved = slide(one, 0.2, _rng()) - one
    assert np.linalg.norm(moved[0, -1, 0] - moved[0, 0, 0]) == pytest.approx(0.2 * 89 / 30)
    stretched = bone_lengths(stretch(one, 0.02, _rng())[0])
    change = np.ptp(stretched, axis=0)
    assert change.max() == pytest.approx(0.04, abs=2e-3) and np.sort(change)[-2] < 1e-6  # one bone, +-2 cm
    noisy = jitter(one, 0.01, _rng()) - one
    assert noisy.std() == pytest.approx(0.01, rel=0.05)
    jumped = np.linalg.norm((teleport(one, 0.3, _rng()) - one)[0, :, 0], axis=-1)
    assert (jumped > 0.29).sum() == 1
    assert set(PLANTERS) == {"hover", "slide", "slide while travelling", "stretch", "shift_into", "jitter", "teleport",
                             "shuffle"}
    lifted = shuffle(one, 0.01, _rng())
    for toe in (10, 11):
        assert np.ptp(one[0, :, toe, 1]) > 0.02 and np.ptp(lifted[0, :, toe, 1]) == pytest.approx(0.01)


def test_two_persons_shifted_into_each_other_overlap_by_the_size():
    from intergen_phys.physics.metrics import measure

    pair = example_pair(60).joints.astype(np.float64)
    gap = measure(pair, 30.0).metrics["min_distance_m"]
    assert gap > 0.05
    inside = measure(shift_into(pair, 0.05, _rng()), 30.0).metrics
    assert inside["min_distance_m"] < -0.02  # the bodies now overlap
    with pytest.raises(ValueError):
        shift_into(pair[:1], 0.05, _rng())


def test_the_audit_catches_a_stretching_bone_and_a_10cm_hover_on_a_real_clip(cmu_dir):
    from intergen_phys.formats.convert import bvh_to_clip

    clip = bvh_to_clip([cmu_dir / "single" / "02_01.bvh"])
    joints = clip.joints.astype(np.float64)
    assert not {"bone_drift", "float"} & set(audit_clip(clip).flags)
    assert "bone_drift" in audit_clip(Clip(joints=stretch(joints, 0.01, _rng()))).flags
    assert {"float", "hover"} <= set(audit_clip(Clip(joints=hover(joints, 0.10, _rng()))).flags)
    assert "hover" in audit_clip(Clip(joints=hover(joints, 0.05, _rng()))).flags
    assert "float" not in audit_clip(Clip(joints=hover(joints, 0.02, _rng()))).flags  # under the 5 cm air band
