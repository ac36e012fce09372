"""Real-data checks on ../shared/data/cmu (skipped when it is absent)."""

import numpy as np
import pytest

from intergen_phys.data.cmu_build import read_index
from intergen_phys.formats.bvh import read_bvh
from intergen_phys.formats.cmu import leading_rest_frames
from intergen_phys.formats.convert import bvh_to_clip, clip_to_bvh
from intergen_phys.formats.rigs import detect_rig


def test_handshake_pair(cmu_dir):
    clip = bvh_to_clip([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh"])
    assert clip.num_persons == 2 and clip.fps == 30.0
    assert clip.num_frames == 74  # 298 frames at 120 fps, less the T-pose and its 8 blend frames
    joints = clip.joints
    pelvis = np.linalg.norm(joints[0, :, 0] - joints[1, :, 0], axis=-1)
    assert abs(pelvis[0] - 1.82) < 0.05  # the data README says 1.98 m: that is inside the T-pose blend
    assert abs(pelvis.min() - 0.74) < 0.05
    assert 20 < pelvis.argmin() < 50
    assert abs(pelvis[-1] - 1.8) < 0.1
    wrists = np.linalg.norm(joints[0, 16:49, 21] - joints[1, 16:49, 21], axis=-1)  # the handshake
    assert wrists.max() < 0.45
    assert abs(joints[..., 1].min()) < 1e-6  # the floor at y = 0


def test_handshake_round_trips_through_bvh(cmu_dir, tmp_path):
    clip = bvh_to_clip([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh"])
    back = bvh_to_clip(clip_to_bvh(clip, tmp_path / "hs.bvh"))
    assert np.linalg.norm(back.joints - clip.joints, axis=-1).max() < 1e-3


def test_every_single_trial_has_both_feet_on_the_floor(cmu_dir):
    index = read_index(cmu_dir / "cmu-mocap-index.csv")
    checked = 0
    for path in sorted((cmu_dir / "single").glob("*.bvh")):
        clip = bvh_to_clip([path])
        feet = clip.joints[0][:, [7, 10, 8, 11], 1]
        left, right = feet[:, :2].min(), feet[:, 2:].min()
        if "uneven terrain" in index.get(path.stem, ""):
            # Walking over obstacles: there is no single floor plane (see the data README).
            assert min(left, right) < 0.03
            continue
        assert left < 0.03 and right < 0.03, f"{path.name}: min foot heights {left:.3f} / {right:.3f} m"
        assert 0.8 < np.median(clip.joints[0][:, 0, 1]) < 1.15, path.name
        checked += 1
    assert checked >= 48


def test_three_skeleton_profiles_and_rest_frames(cmu_dir):
    assert detect_rig(read_bvh(cmu_dir / "pairs" / "18_01.bvh")).name == "cmu31"
    assert detect_rig(read_bvh(cmu_dir / "single" / "16_01.bvh")).name == "asf31"
    assert detect_rig(read_bvh(cmu_dir / "single" / "02_01.bvh")).name == "daz"
    assert leading_rest_frames(read_bvh(cmu_dir / "single" / "02_01.bvh")) == 1
    assert leading_rest_frames(read_bvh(cmu_dir / "single" / "16_01.bvh")) == 0
    assert leading_rest_frames(read_bvh(cmu_dir / "single" / "09_10.bvh")) == 5


def test_tpose_blend_dropped_and_floor_levelled(cmu_dir):
    """07_01: the capture floor rises 2 cm per metre walked; the converter rotates it level."""
    from intergen_phys.formats.cmu import floor_slope

    clip = bvh_to_clip([cmu_dir / "single" / "07_01.bvh"])
    assert clip.meta["floor_tilt_removed_deg"] == pytest.approx(1.1, abs=0.2)
    direction, rise = floor_slope(clip.joints, clip.fps)
    assert abs(rise) < 1e-3
    # The blend from the T-pose dipped the toes 3 cm under the floor; without it, the first frame is a stance.
    per_frame_lowest = clip.joints[0, :, :, 1].min(-1)
    assert per_frame_lowest[0] < 0.03 and per_frame_lowest.min() == 0.0
