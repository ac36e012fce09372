"""The report page's data and files (no browser: tests/test_page_browser.py drives one)."""

import json
import re

import numpy as np
import pytest

from intergen_phys.cli import EXIT_BAD_INPUT, EXIT_OK, EXIT_PARTIAL, main
from intergen_phys.data.synthetic import example_pair
from intergen_phys.formats.clip import Clip
from intergen_phys.page.html import page_data, read_views, report_page, view_path
from intergen_phys.page.payload import clip_payload, flagged_frames, pack, unpack
from intergen_phys.physics.capsules import geom_capsules
from intergen_phys.physics.metrics import MetricParams, measure


def _overlapping(clip: Clip, frames: slice) -> Clip:
    """Person B put onto person A (15 cm to the side) in ``frames`` only."""
    joints = clip.joints.copy()
    joints[1, frames] = joints[0, frames] + np.array([0.0, 0.0, 0.15])
    return Clip(joints=joints, fps=clip.fps, text="overlap </script><script>alert(1)</script>")


def _page_json(page: str) -> dict:
    match = re.search(r'<script id="report-data" type="application/json">(.*?)</script>', page, re.S)
    return json.loads(match.group(1))


@pytest.mark.parametrize("shape", [(7,), (5, 3), (4, 2, 3), (1, 6)])
def test_pack_round_trips_integers_of_any_shape(shape):
    rng = np.random.default_rng(0)
    values = rng.integers(-(2**31) + 1, 2**31 - 1, size=shape) // rng.integers(1, 2**20, size=shape)
    assert np.array_equal(unpack(pack(values)), values)
    with pytest.raises(ValueError, match="int32"):
        pack(np.array([2.0**31]))


def test_pack_is_small_for_smooth_motion():
    t = np.arange(300)[:, None]
    smooth = np.rint(1000 * np.sin(t / 30.0 + np.arange(132)[None] / 10.0))  # mm, a slow sway of 132 values
    size = len(pack(smooth)["data"])
    assert size < 0.5 * smooth.size  # base64 of under 0.4 byte per value: the differences compress


def test_payload_draws_the_audited_capsules_and_marks_the_penetrating_frames():
    clip = _overlapping(example_pair(60), slice(20, 35))
    params = MetricParams()
    result = measure(clip.joints, clip.fps, clip.features, params)
    assert "penetration" in result.flags
    payload = clip_payload("overlap", clip, result, params)
    ends = unpack(payload["ends"])  # (T, G, 2, 3) mm
    geoms = np.flatnonzero(result.scene.geom_person >= 0)
    p, q, _ = geom_capsules(result.scene.model, result.poses.geom_xpos, result.poses.geom_xmat, geoms)
    assert ends.shape == (60, len(geoms), 2, 3)
    assert np.abs(ends - np.stack([p, q], axis=2) * 1000).max() <= 0.5
    deep = result.per_frame["penetration_depth_m"] > params.penetration_tolerance_m
    marked = np.zeros(60, dtype=bool)
    for first, last in payload["marks"]["penetration"]:
        marked[first:last + 1] = True
    assert np.array_equal(marked, deep) and marked[20:35].all() and not marked[:18].any()
    contacts = np.array(payload["contacts"])
    inside = contacts[contacts[:, 4] > params.penetration_tolerance_m * 1000]
    assert set(inside[:, 0]) == set(np.flatnonzero(deep))
    # every contact point lies between the two persons' capsules: within reach of both geoms
    for frame, x, y, z, _depth, a, b in inside[:20]:
        for g in (a, b):
            axis_point = np.clip(np.dot([x, y, z] - ends[frame, g, 0], ends[frame, g, 1] - ends[frame, g, 0])
                                 / max(np.sum((ends[frame, g, 1] - ends[frame, g, 0]) ** 2), 1e-9), 0, 1)
            closest = ends[frame, g, 0] + axis_point * (ends[frame, g, 1] - ends[frame, g, 0])
            assert np.linalg.norm([x, y, z] - closest) <= payload["geoms"]["radius_mm"][g] + 20
    assert {payload["geoms"]["person"][g] for g in inside[0, 5:7]} == {0, 1}
    bearing = unpack(payload["bearing"]).astype(bool)
    assert np.array_equal(bearing, result.per_frame["bearing"].transpose(1, 0, 2))
    assert np.array_equal(unpack(payload["traces"]["penetration_mm"]),
                          np.rint(result.per_frame["penetration_depth_m"] * 1000))


def test_marks_only_for_the_clips_flags_a_whole_clip_flag_spans_it_skate_marks_its_stances():
    clip = example_pair(60)
    result = measure(clip.joints, clip.fps)
    result.flags = []
    assert flagged_frames(result, MetricParams()) == {}
    result.flags = ["bone_drift"]
    assert flagged_frames(result, MetricParams()) == {"bone_drift": [[0, 59]]}
    stances = result.per_frame["stances"] = [
        {"person": 0, "foot": 0, "start": 5, "frames": 10, "relative": 0.5},
        {"person": 1, "foot": 1, "start": 30, "frames": 6, "relative": 0.9}]
    result.flags = ["skate"]
    low = MetricParams(thresholds={"skate_load_relative": 0.6})
    assert flagged_frames(result, low) == {"skate": [[30, 35]]}  # the stance beyond the threshold
    high = MetricParams(thresholds={"skate_load_relative": 2.0})
    stances[0]["relative"] = 0.95  # none beyond: the worst foot's stances
    assert flagged_frames(result, high) == {"skate": [[5, 14]]}


def test_slide_marks_the_quiet_stances_of_the_foot_that_drifts():
    clip = example_pair(60)
    result = measure(clip.joints, clip.fps)
    result.per_frame["stances"] = [
        {"person": 0, "foot": 0, "start": 0, "frames": 40, "passing_mps": 0.05, "drift_m": [0.1, 0.0]},
        {"person": 0, "foot": 0, "start": 45, "frames": 10, "passing_mps": 1.2, "drift_m": [0.3, 0.0]},  # walking
        {"person": 1, "foot": 1, "start": 10, "frames": 40, "passing_mps": 0.05, "drift_m": [0.0, 0.01]}]
    result.flags = ["slide"]
    params = MetricParams(thresholds={"stance_drift_mps": 0.05})  # drifts: 0.077 and 0.008 m/s
    assert flagged_frames(result, params) == {"slide": [[0, 39]]}


def test_audit_writes_the_page_its_data_and_no_html_skips_it(tmp_path, capsys):
    folder = tmp_path / "clips"
    example_pair(40).save(folder / "clean.npz")
    _overlapping(example_pair(40), slice(10, 30)).save(folder / "sub" / "overlap.npz")
    (folder / "corrupt.npz").write_bytes(b"not a zip")
    out = tmp_path / "report"
    assert main(["audit", str(folder), "--out", str(out), "--gate", "real"]) == 3
    page = (out / "report.html").read_text()
    assert "/*" + "DATA*/" not in page and "/*" + "APP*/" not in page
    assert "<script>alert(1)" not in page and "</script><" not in page  # a clip's text cannot leave the data
    data = _page_json(page)
    assert set(data["views"]) == {"clean", "sub/overlap"} and view_path(out / "view", "sub/overlap").is_file()
    assert data["views"]["sub/overlap"]["text"].startswith("overlap </script>")
    assert "corrupt" in data["bad"]
    failure = next(f for f in data["gate"]["failures"] if f["artifact"] == "penetration")
    assert failure["clips"] == ["sub/overlap"] and "flagged:" not in failure["text"]
    assert data["reference"]["penetration_frame_ratio"]["p99"] >= 0
    assert {"frames", "fps", "flights", "stances"} <= set(data["columns"])  # every number of a clip's entry
    capsys.readouterr()
    plain = tmp_path / "plain"
    assert main(["audit", str(folder), "--out", str(plain), "--no-html"]) == EXIT_PARTIAL
    assert not (plain / "report.html").exists() and not (plain / "view").exists()
    assert main(["audit", str(folder), "--out", str(out)]) == EXIT_BAD_INPUT  # the page is not overwritten either
    assert "report.html already exist" in capsys.readouterr().err


def test_merged_shards_make_the_page_of_the_whole(tmp_path):
    folder = tmp_path / "clips"
    for i in range(4):
        example_pair(30 + i).save(folder / f"c{i}.npz")
    assert main(["audit", str(folder), "--out", str(tmp_path / "whole")]) == EXIT_OK
    for k in (1, 2):
        assert main(["audit", str(folder), "--out", str(tmp_path / f"s{k}"), "--shard", f"{k}/2"]) == EXIT_OK
    assert main(["audit", "merge", str(tmp_path / "s1"), str(tmp_path / "s2" / "report.json"), "--out",
                 str(tmp_path / "merged")]) == EXIT_OK
    merged = (tmp_path / "merged" / "report.html").read_text()
    assert merged == (tmp_path / "whole" / "report.html").read_text()
    assert len(_page_json(merged)["views"]) == 4


def test_a_clip_without_data_is_listed_without_a_player(tmp_path):
    folder = tmp_path / "clips"
    example_pair(30).save(folder / "a.npz")
    assert main(["audit", str(folder), "--out", str(tmp_path / "r")]) == EXIT_OK
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    stale = json.loads(view_path(tmp_path / "r" / "view", "a").read_text())
    stale["version"] = -1
    view_path(tmp_path / "old", "a").parent.mkdir()
    view_path(tmp_path / "old", "a").write_text(json.dumps(stale))
    assert read_views(report["clips"], [tmp_path / "old"]) == {}  # another version is not drawn
    report["clips"]["a"]["jitter"] = float("nan")  # a report may hold non-finite values: shown as missing
    report["clips"]["a"]["min_distance_m"] = float("inf")
    data = page_data(report, {}, "t")
    assert "a" in data["clips"] and data["views"] == {}
    assert data["clips"]["a"]["values"]["jitter"] is None and data["clips"]["a"]["values"]["min_distance_m"] is None
    assert "<title>a &lt;b&gt;</title>" in report_page(report, {}, "a <b>")


def test_view_writes_a_page_and_refuses_bad_input(tmp_path, capsys):
    clip = tmp_path / "c.npz"
    example_pair(30).save(clip)
    out = tmp_path / "look.html"
    assert main(["view", str(clip), "--out", str(out)]) == EXIT_OK
    data = _page_json(out.read_text())
    assert list(data["views"]) == ["c"] and data["title"] == "Quick look"
    assert "file://" in capsys.readouterr().out
    assert main(["view", str(clip), "--out", str(out)]) == EXIT_BAD_INPUT  # exists, no --force
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"junk")
    for args in (["view", str(bad), "--out", str(tmp_path / "x.html")],
                 ["view", str(clip), "--out", str(tmp_path / "x.png")]):
        capsys.readouterr()
        assert main(args) == EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert err.strip().splitlines()[-1].startswith("error:") and "Traceback" not in err
        assert not (tmp_path / "x.html").exists()
    assert main(["view", str(bad), str(clip), "--out", str(tmp_path / "y.html"), "--force"]) == EXIT_PARTIAL
    assert "bad item bad" in capsys.readouterr().err
