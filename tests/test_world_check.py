"""Wrong units, axes, floor and normalisation are caught and named; real capture passes."""

import glob
import json

import numpy as np
import pytest

from intergen_phys.cli import main
from intergen_phys.data.synthetic import example_pair
from intergen_phys.errors import ClipError, FormatError
from intergen_phys.formats.clip import Clip, summarize
from intergen_phys.formats.convert import load_input, sampler_to_clip
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.representation import joints_to_features
from intergen_phys.motion.world_check import (
    ADULT_SKELETON_SIZE_M,
    SKELETON_SIZE_RANGE_M,
    check_world,
    skeleton_size,
    world_problems,
)

Y_TO_Z = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=np.float32)  # p' = M p puts +Y along +Z


def _kinds(joints):
    return [p.kind for p in world_problems(joints)]


def test_every_real_cmu_clip_passes(cmu_dir):
    files = sorted(glob.glob(str(cmu_dir / "single" / "*.bvh"))) + sorted(glob.glob(str(cmu_dir / "pairs" / "*.bvh")))
    assert len(files) >= 50
    for path in files:
        assert world_problems(load_input([path]).joints) == [], path


@pytest.mark.parametrize(("scale", "unit"), [(100, "centimetres"), (1000, "millimetres"), (39.37, "inches"),
                                             (3.281, "feet"), (0.01, "far too small")])
def test_wrong_units_are_named(scale, unit):
    problems = world_problems(example_pair().joints * scale)
    assert [p.kind for p in problems] == ["units", "units"] and unit in problems[0].message


def test_size_bounds_from_both_sides():
    joints = example_pair().joints
    size = skeleton_size(joints[0])
    assert abs(size - ADULT_SKELETON_SIZE_M) < 0.1
    low, high = SKELETON_SIZE_RANGE_M
    assert _kinds(joints * (high / size) * 0.99) == [] and "units" in _kinds(joints * (high / size) * 1.01)
    assert _kinds(joints * (low / size) * 1.01) == [] and "units" in _kinds(joints * (low / size) * 0.99)


def test_axes_and_floor_are_named():
    joints = example_pair().joints
    assert "Z-up data" in world_problems(joints @ Y_TO_Z.T)[0].message
    assert "upside down" in world_problems(joints * np.float32([1, -1, 1]))[0].message
    centred = joints - joints[:, :, :1]
    problem = world_problems(centred)[0]
    assert problem.kind == "floor" and "root-centred" in problem.message
    assert _kinds(joints + np.float32([0, 0.9, 0])) == []  # floating 0.9 m is an artifact to audit, not a frame error
    assert _kinds(joints + np.float32([0, 1.2, 0])) == ["floor"]
    # one person lying along Z is motion, not an axis convention
    mixed = np.stack([joints[0], (joints[1] @ Y_TO_Z.T)])
    assert "up_axis" not in _kinds(mixed)


def test_check_world_raises_for_frames_and_warns_for_floors():
    joints = example_pair().joints
    with pytest.raises(ClipError, match="clip.npz: .*centimetres"):
        check_world(joints * 100, "clip.npz")
    assert check_world(joints - np.float32([0, 0.25, 0])) == []  # sunk 25 cm: the audit measures it
    assert len(check_world(joints - np.float32([0, 0.35, 0]))) == 1
    warnings = check_world(joints - joints[:, :, :1])
    assert len(warnings) == 1 and "floor is not at y = 0" in warnings[0]


def test_normalised_sampler_output_is_caught(tmp_path, reference):
    stats = reference("normalizer")
    normalizer = Normalizer(stats["mean"], stats["std"])
    joints = example_pair().joints
    features = np.stack([joints_to_features(p) for p in joints]).astype(np.float32)  # (2, T-1, 262)
    raw = tmp_path / "raw.npy"
    np.save(raw, normalizer.normalize(features).transpose(1, 0, 2))
    with pytest.raises(FormatError, match="raw.npy: looks like normalised network output.*--mean and --std"):
        sampler_to_clip(raw)
    # float32 normalise/denormalise of positions up to ~3 m (1e-6 at most) then joints rebuilt from
    # features: 1e-3 is loose on purpose, what it checks is the de-normalisation itself (a missing
    # one is off by metres)
    assert np.abs(sampler_to_clip(raw, normalizer).joints - joints[:, :-1]).max() < 1e-3
    plain = tmp_path / "plain.npy"
    np.save(plain, features.transpose(1, 0, 2))
    assert np.abs(sampler_to_clip(plain).joints - joints[:, :-1]).max() < 1e-3
    with pytest.raises(FormatError, match="plain.npy: already de-normalised.*drop --mean/--std"):
        sampler_to_clip(plain, normalizer)


def test_audit_rejects_centimetres_and_warns_about_floors(tmp_path, capsys):
    good = example_pair()
    good.save(tmp_path / "good.npz")
    Clip(joints=good.joints * 100).save(tmp_path / "centimetres.npz")
    Clip(joints=good.joints - good.joints[:, :, :1]).save(tmp_path / "centred.npz")
    assert main(["audit", str(tmp_path / "good.npz"), str(tmp_path / "centimetres.npz"), str(tmp_path / "centred.npz"),
                 "--out", str(tmp_path / "audit")]) == 1  # one bad item, the others audited
    err = capsys.readouterr().err
    assert "bad item centimetres: " in err and "centimetres? divide by 100" in err
    assert "warning centred: " in err and "root-centred" in err
    report = (tmp_path / "audit" / "report.md").read_text()
    assert "## Warnings" in report and "`centred`" in report


def test_inspect_warns_but_shows(tmp_path, capsys):
    path = Clip(joints=example_pair().joints @ Y_TO_Z.T).save(tmp_path / "zup.npz")
    assert main(["inspect", str(path)]) == 0
    assert "warning: the spine points along +Z" in capsys.readouterr().out
    assert summarize(Clip(joints=example_pair().joints))["warnings"] == []


def test_stretching_bones_are_audited_and_flagged_not_refused(tmp_path, capsys):
    from intergen_phys.motion.skeleton import bone_lengths, with_bone_lengths

    joints = example_pair(60).joints.astype(float)
    lengths = bone_lengths(joints)
    lengths *= 1 + 0.3 * np.sin(np.arange(60) / 3)[None, :, None]  # bones stretch by up to 30 %
    drifting = with_bone_lengths(joints, lengths)
    assert [p.kind for p in world_problems(drifting)] == ["skeleton"]
    warnings = check_world(drifting)
    assert len(warnings) == 1 and "hardly a skeleton" in warnings[0]
    Clip(joints=drifting).save(tmp_path / "drift.npz")
    assert main(["audit", str(tmp_path / "drift.npz"), "--out", str(tmp_path / "a")]) == 0
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    assert "bone_drift" in report["clips"]["drift"]["flags"]
    assert "warning drift: bone lengths vary" in capsys.readouterr().err
