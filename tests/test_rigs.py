"""BVH from any rig (formats/rigs.py): the built-in rigs recognised on every real file of both
studios, a user's JSON map, units given or recognised, and one clear line for what cannot be mapped."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import BANDAI as BANDAI_DIR
from conftest import CMU, need

from intergen_phys.cli import main
from intergen_phys.errors import FormatError
from intergen_phys.formats.bvh import read_bvh
from intergen_phys.formats.convert import bvh_to_clip
from intergen_phys.formats.rigs import BANDAI, UNITS, detect_rig, joints_in_file_units, read_rig, recognise_units
from intergen_phys.motion.skeleton import JOINT_NAMES
from intergen_phys.motion.world_check import check_world


def _left_is_left(joints: np.ndarray, fps: float = 30.0) -> float:
    """Median, over the frames where a foot stands (its toe joint slower than 0.3 m/s), of that
    foot's direction against the body's forward as the hips say it (+X the body's left, Y up:
    forward = (L_hip - R_hip) x up): 1 for a body whose left joints are on its left, -1 for one
    mirrored. (Swinging feet point anywhere in a run; standing ones point forward.)"""
    across = joints[:, 1] - joints[:, 2]
    forward = np.cross(across, [0.0, 1.0, 0.0])
    forward[:, 1] = 0
    cosines = []
    for ankle, toe in ((7, 10), (8, 11)):
        foot = joints[:, toe] - joints[:, ankle]
        foot[:, 1] = 0
        speed = np.r_[np.linalg.norm(np.diff(joints[:, toe], axis=0), axis=-1) * fps, np.inf]
        cos = (forward * foot).sum(-1) / (np.linalg.norm(forward, axis=-1) * np.linalg.norm(foot, axis=-1) + 1e-9)
        cosines.append(cos[speed < 0.3])
    standing = np.concatenate(cosines)
    if standing.size:
        return float(np.median(standing))
    # no foot ever stands (a short sprint): the body travels the way it faces
    travel = joints[-1, 0] - joints[0, 0]
    travel[1] = 0
    mean = forward.mean(0)
    return float(mean @ travel / (np.linalg.norm(mean) * np.linalg.norm(travel) + 1e-9))


def _check_body(joints: np.ndarray, name: str) -> None:
    legs = np.linalg.norm(joints[:, [1, 2]] - joints[:, [4, 5]], axis=-1) + np.linalg.norm(
        joints[:, [4, 5]] - joints[:, [7, 8]], axis=-1)
    assert 0.6 < np.median(legs) < 1.1, (name, np.median(legs))  # metres: an adult's hip to ankle
    assert joints[..., 1].min() == pytest.approx(0.0, abs=1e-6), name  # the floor rule
    assert _left_is_left(joints) > 0.5, name


def test_every_bandai_clip_is_recognised_and_stands_on_the_floor():
    files = sorted(need(BANDAI_DIR).glob("*.bvh"))
    assert len(files) >= 100
    for path in files:
        clip = bvh_to_clip([path])
        assert clip.meta["skeleton"] == "bandai" and clip.meta["metres_per_unit"] == UNITS["cm"], path.name
        check_world(clip.joints, str(path))  # metres, Y-up, a skeleton: raises otherwise
        _check_body(clip.joints[0], path.name)
        # Head height of a standing adult: the Bandai actors' Head joint peaks at 1.40-1.43 m above
        # their feet (the README of the data); our floor is the toe joint, 4 cm higher than the sole,
        # and a sad or bowing style hangs the head (a sad walk: 1.20 m)
        assert 1.1 < np.percentile(clip.joints[0, :, 15, 1], 95) < 1.6, path.name


def test_every_cmu_file_and_the_reexported_pair_convert():
    cmu = need(CMU)
    files = sorted(cmu.glob("single/*.bvh")) + sorted(cmu.glob("pairs/*.bvh")) + sorted(cmu.glob("pairs30/*.bvh"))
    assert len(files) >= 58
    seen = set()
    for path in files:
        clip = bvh_to_clip([path])
        seen.add(clip.meta["skeleton"])
        check_world(clip.joints, str(path))
        _check_body(clip.joints[0], path.name)
    assert {"cmu31", "asf31", "daz", "cmu_reexport"} <= seen
    jacks = bvh_to_clip([cmu / "pairs30" / "22_16.bvh", cmu / "pairs30" / "23_16.bvh"])  # refused before
    assert jacks.num_persons == 2 and jacks.meta["skeleton"] == "cmu_reexport"


def _renamed_bandai(tmp_path: Path) -> tuple[Path, dict]:
    """A Bandai file with every joint renamed ("mixamorig:" + name): no built-in rig knows it."""
    source = need(BANDAI_DIR) / "dataset-1_walk_normal_001.bvh"
    text = source.read_text()
    bvh = read_bvh(source)
    for name in sorted(bvh.names, key=len, reverse=True):
        text = text.replace(f"JOINT {name}\n", f"JOINT mixamorig:{name}\n").replace(f"ROOT {name}\n",
                                                                                    f"ROOT mixamorig:{name}\n")
    path = tmp_path / "renamed.bvh"
    path.write_text(text)
    joints = {}
    for index, point in BANDAI.points.items():
        if isinstance(point, str):
            joints[JOINT_NAMES[index]] = f"mixamorig:{point}"
        else:
            a, b, f = point
            a = "mixamorig:Hips" if a == "thighs_mid" else f"mixamorig:{a}"  # a map names file joints only
            joints[JOINT_NAMES[index]] = [a, f"mixamorig:{b}", f]
    return path, joints


def test_a_users_json_map_reads_a_rig_no_built_in_knows(tmp_path, capsys):
    path, joints = _renamed_bandai(tmp_path)
    assert main(["convert", str(path), "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown BVH skeleton (joints mixamorig:joint_Root" in err and "--rig" in err
    (tmp_path / "map.json").write_text(json.dumps({"name": "mixamo-like", "units": "cm", "joints": joints}))
    assert main(["convert", str(path), "--out", str(tmp_path / "x.npz"), "--rig", str(tmp_path / "map.json")]) == 0
    mapped = bvh_to_clip([path], rig=tmp_path / "map.json")
    built_in = bvh_to_clip([need(BANDAI_DIR) / "dataset-1_walk_normal_001.bvh"])
    same = [k for k in range(22) if k != 0]  # the pelvis point differs (Hips vs the thighs' midpoint)
    assert np.abs(mapped.joints[:, :, same] - built_in.joints[:, :, same]).max() < 0.02
    assert mapped.meta["skeleton"] == "mixamo-like"


def test_units_given_or_recognised(tmp_path):
    path, joints = _renamed_bandai(tmp_path)
    (tmp_path / "nounits.json").write_text(json.dumps({"joints": joints}))
    rig = read_rig(tmp_path / "nounits.json")
    assert rig.unit_to_m is None and recognise_units(joints_in_file_units(read_bvh(path), rig)) == UNITS["cm"]
    recognised = bvh_to_clip([path], rig=rig)
    assert recognised.meta["metres_per_unit"] == UNITS["cm"]
    as_inches = bvh_to_clip([path], rig=rig, units="inch")  # --units overrides

    def shin(clip):  # a bone length: unchanged by the floor levelling (a rotation)
        return np.median(np.linalg.norm(clip.joints[0, :, 4] - clip.joints[0, :, 7], axis=-1))

    # float32 joints: a few roundings of 6e-8 each; 1e-5 is far from any other unit's ratio
    assert shin(as_inches) / shin(recognised) == pytest.approx(2.54, rel=1e-5)
    with pytest.raises(FormatError, match="units 'furlong'"):
        bvh_to_clip([path], rig=rig, units="furlong")


def test_a_map_that_misses_or_invents_joints_is_one_clear_error(tmp_path):
    path, joints = _renamed_bandai(tmp_path)
    partial = {k: v for k, v in joints.items() if k != "L_wrist"}
    (tmp_path / "partial.json").write_text(json.dumps({"joints": partial}))
    with pytest.raises(FormatError, match=r"does not place SMPL joint\(s\) \['L_wrist'\]"):
        read_rig(tmp_path / "partial.json")
    (tmp_path / "invented.json").write_text(json.dumps({"joints": {**joints, "tail": "x"}}))
    with pytest.raises(FormatError, match=r"unknown SMPL joint\(s\) \['tail'\]"):
        read_rig(tmp_path / "invented.json")
    wrong = {**joints, "L_wrist": "mixamorig:Hand_Left"}
    (tmp_path / "wrong.json").write_text(json.dumps({"units": "cm", "joints": wrong}))
    with pytest.raises(FormatError, match=r"needs joint\(s\) \['mixamorig:Hand_Left'\], which this BVH does not"):
        bvh_to_clip([path], rig=tmp_path / "wrong.json")


def test_built_in_rigs_are_told_apart_by_their_names():
    cmu = need(CMU)
    assert detect_rig(read_bvh(cmu / "pairs30" / "22_16.bvh")).name == "cmu_reexport"
    assert detect_rig(read_bvh(cmu / "pairs" / "18_01.bvh")).name == "cmu31"
    assert detect_rig(read_bvh(need(BANDAI_DIR) / "dataset-1_bow_normal_001.bvh")).name == "bandai"
