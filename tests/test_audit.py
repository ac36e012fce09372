"""The audit command: good and bad inputs, reports, shards, workers, plots and the regression gate."""

import json

import mujoco
import numpy as np
import pytest

from intergen_phys.audit import collect_items, parse_shard, run_audit
from intergen_phys.cli import EXIT_BAD_INPUT, EXIT_GATE, EXIT_OK, EXIT_PARTIAL, main
from intergen_phys.data.synthetic import example_pair
from intergen_phys.errors import IntergenPhysError
from intergen_phys.formats.clip import Clip
from intergen_phys.viz import export_scene, render_clip


def _overlapping(clip: Clip) -> Clip:
    """The example with person B moved onto person A (a clear penetration artifact)."""
    joints = clip.joints.copy()
    joints[1] = joints[0] + np.array([0.0, 0.0, 0.15])
    return Clip(joints=joints, fps=clip.fps, text="overlap")


@pytest.fixture
def clip_folder(tmp_path):
    folder = tmp_path / "clips"
    good = example_pair()
    good.save(folder / "good.npz")
    good.save(folder / "nested" / "good2.npz")
    (folder / "corrupt.npz").write_bytes(b"not a zip")
    np.savez(folder / "nan.npz", joints=np.full((2, 10, 22, 3), np.nan, dtype=np.float32), fps=np.float64(30))
    np.savez(folder / "shape.npz", joints=np.zeros((2, 10, 21, 3), dtype=np.float32), fps=np.float64(30))
    return folder


def test_folder_with_bad_items(clip_folder, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["audit", str(clip_folder), "--out", str(out), "--plots"]) == EXIT_PARTIAL
    report = json.loads((out / "report.json").read_text())
    assert set(report["clips"]) == {"good", "nested/good2"}
    assert set(report["bad"]) == {"corrupt", "nan", "shape"}
    assert "NaN" in report["bad"]["nan"] and "(2, T, 22, 3)" in report["bad"]["shape"]
    assert set(report["summary"]["artifact_rates"]) == {"penetration", "ground_penetration", "float", "skate", "slide",
                                                        "bone_drift", "hover", "jitter", "teleport", "glide"}
    assert (out / "report.csv").read_text().startswith("clip,source,frames,fps,persons")
    assert "## Bad items" in (out / "report.md").read_text()
    assert (out / "plots" / "good.png").stat().st_size > 1000
    assert "bad item corrupt" in capsys.readouterr().err


def test_gate_fails_on_a_significant_rise_only(tmp_path):
    """10 clean clips as the baseline; one overlapping clip more is noise, six are a regression."""
    base_dir, noise_dir, worse_dir = tmp_path / "base", tmp_path / "noise", tmp_path / "worse"
    for i in range(10):
        clip = example_pair(40)
        clip.save(base_dir / f"c{i}.npz")
        (_overlapping(clip) if i < 1 else clip).save(noise_dir / f"c{i}.npz")
        (_overlapping(clip) if i < 6 else clip).save(worse_dir / f"c{i}.npz")
    assert main(["audit", str(base_dir), "--out", str(tmp_path / "r0")]) == EXIT_OK
    baseline = tmp_path / "r0" / "report.json"
    assert main(["audit", str(noise_dir), "--out", str(tmp_path / "r1"), "--gate", str(baseline)]) == EXIT_OK
    assert main(["audit", str(worse_dir), "--out", str(tmp_path / "r2"), "--gate", str(baseline)]) == EXIT_GATE
    report = json.loads((tmp_path / "r2" / "report.json").read_text())
    assert report["summary"]["artifact_rates"]["penetration"] == 0.6
    failure = report["gate"]["failures"][0]
    assert failure.startswith("penetration: 0.600 (6/10 clips) vs baseline 0.000 (0/10)") and "c0, c1" in failure
    assert "## Gate" in (tmp_path / "r2" / "report.md").read_text()
    assert main(["audit", str(worse_dir), "--out", str(tmp_path / "r3"), "--gate", str(tmp_path / "nope.json")]) \
        == EXIT_BAD_INPUT
    assert not (tmp_path / "r3").exists()  # the baseline is read before the audit runs
    (worse_dir / "corrupt.npz").write_bytes(b"not a zip")  # a bad item too: the gate's exit 3 still wins
    assert main(["audit", str(worse_dir), "--out", str(tmp_path / "r4"), "--gate", str(baseline)]) == EXIT_GATE
    assert "corrupt" in json.loads((tmp_path / "r4" / "report.json").read_text())["bad"]


def test_shards_and_workers_cover_the_set(tmp_path):
    folder = tmp_path / "clips"
    for i in range(5):
        example_pair(30 + i).save(folder / f"c{i}.npz")
    whole = run_audit([folder], progress=False)
    parts = [run_audit([folder], shard=(k, 2), progress=False) for k in (1, 2)]
    assert sorted(parts[0]["clips"]) + sorted(parts[1]["clips"]) != [] and \
        set(parts[0]["clips"]) | set(parts[1]["clips"]) == set(whole["clips"])
    assert not set(parts[0]["clips"]) & set(parts[1]["clips"])
    parallel = run_audit([folder], workers=2, progress=False)
    assert parallel["clips"] == whole["clips"]
    for bad in ("3", "0/2", "3/2", "a/b"):
        with pytest.raises(IntergenPhysError, match="shard"):
            parse_shard(bad)


def test_workers_run_in_a_process_pool(tmp_path, recorded_pools):
    pools = recorded_pools
    for i in range(3):
        example_pair(30 + i).save(tmp_path / "clips" / f"c{i}.npz")
    assert main(["audit", str(tmp_path / "clips"), "--out", str(tmp_path / "one")]) == EXIT_OK
    assert pools == []
    assert main(["audit", str(tmp_path / "clips"), "--out", str(tmp_path / "two"), "--workers", "2"]) == EXIT_OK
    assert pools == [2]
    one, two = (json.loads((tmp_path / d / "report.json").read_text())["clips"] for d in ("one", "two"))
    assert one == two


def test_inputs_of_every_kind(interhuman_root, tmp_path, cmu_dir):
    items, bad = collect_items([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh",
                                interhuman_root, tmp_path / "missing.npz", tmp_path / "missing_dir"])
    kinds = [it.kind for it in items]
    assert kinds.count("bvh") == 1 and items[0].name == "18_01+19_01" and "interhuman" in kinds
    report = run_audit([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh", interhuman_root],
                       progress=False)
    assert "18_01+19_01" in report["clips"] and report["clips"]["18_01+19_01"]["penetration_max_m"] < 0.02
    assert "no such file" in bad[str(tmp_path / "missing_dir")]


def test_nothing_auditable_is_bad_input(tmp_path):
    (tmp_path / "x.npz").write_bytes(b"junk")
    assert main(["audit", str(tmp_path / "x.npz"), "--out", str(tmp_path / "r")]) == EXIT_BAD_INPUT
    assert not (tmp_path / "r" / "report.json").exists()


def test_render_and_export_scene(tmp_path):
    clip = example_pair(12)
    path, backend = render_clip(clip, tmp_path / "clip.gif", width=96, height=72, backend="matplotlib")
    assert path.stat().st_size > 1000 and backend == "matplotlib"
    scene = export_scene(clip, tmp_path / "scene")
    model = mujoco.MjModel.from_xml_path(str(scene))
    assert model.nkey == 12 and model.nbody == 57
    with pytest.raises(IntergenPhysError, match="mp4 or .gif"):
        render_clip(clip, tmp_path / "clip.avi")


def test_merged_shards_equal_the_unsharded_report(tmp_path, capsys):
    folder = tmp_path / "clips"
    for i in range(5):
        example_pair(30 + i).save(folder / f"c{i}.npz")
    (folder / "corrupt.npz").write_bytes(b"not a zip")
    assert main(["audit", str(folder), "--out", str(tmp_path / "whole")]) == EXIT_PARTIAL
    for k in (1, 2, 3):
        assert main(["audit", str(folder), "--out", str(tmp_path / f"s{k}"), "--shard", f"{k}/3"]) in (0, 1)
    shards = [str(tmp_path / f"s{k}") for k in (1, 2, 3)]
    assert main(["audit", "merge", *shards, "--out", str(tmp_path / "merged")]) == EXIT_PARTIAL
    for name in ("report.json", "report.csv", "report.md"):
        assert (tmp_path / "merged" / name).read_text() == (tmp_path / "whole" / name).read_text(), name
    # a path that cannot be read at all is a bad item of every shard, and of the merge once
    for k in (1, 2):
        main(["audit", str(folder), str(tmp_path / "missing.npz"), "--out", str(tmp_path / f"m{k}"), "--shard",
              f"{k}/2"])
    assert main(["audit", str(folder), str(tmp_path / "missing.npz"), "--out", str(tmp_path / "mwhole")]) == 1
    assert main(["audit", "merge", str(tmp_path / "m1"), str(tmp_path / "m2"), "--out", str(tmp_path / "mm")]) == 1
    assert (tmp_path / "mm" / "report.json").read_text() == (tmp_path / "mwhole" / "report.json").read_text()
    capsys.readouterr()
    assert main(["audit", "merge", shards[0], shards[0], "--out", str(tmp_path / "twice")]) == EXIT_BAD_INPUT
    assert "also in" in capsys.readouterr().err
    other = json.loads((tmp_path / "s2" / "report.json").read_text())
    other["params"]["thresholds"]["skate_load_relative"] = 9.0
    (tmp_path / "s2" / "report.json").write_text(json.dumps(other))
    assert main(["audit", "merge", *shards, "--out", str(tmp_path / "mixed")]) == EXIT_BAD_INPUT
    assert "other parameters" in capsys.readouterr().err
    assert not (tmp_path / "mixed").exists() and not (tmp_path / "twice").exists()


def _folder_of_five(tmp_path):
    folder = tmp_path / "clips"
    for i in range(5):
        example_pair(30 + i).save(folder / f"c{i}.npz")
    return folder


def test_a_worker_crash_is_one_bad_item_and_the_rest_finish(tmp_path, monkeypatch):
    from intergen_phys.audit.runner import CRASH_ON

    folder = _folder_of_five(tmp_path)
    whole = run_audit([folder], progress=False)
    monkeypatch.setenv(CRASH_ON, "c2")  # the worker auditing c2 dies, as a segfault would kill it
    crashed = run_audit([folder], workers=2, progress=False)
    assert list(crashed["bad"]) == ["c2"] and "worker process died" in crashed["bad"]["c2"]
    assert crashed["clips"] == {k: v for k, v in whole["clips"].items() if k != "c2"}


def test_ray_backed_audit_equals_the_local_one(tmp_path, monkeypatch):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'intergen-phys[ray]')")
    from intergen_phys.audit.runner import CRASH_ON

    folder = _folder_of_five(tmp_path)
    whole = run_audit([folder], progress=False)
    monkeypatch.setenv(CRASH_ON, "c4")
    on_ray = run_audit([folder], workers=2, progress=False, ray_address="local")
    assert on_ray["clips"] == {k: v for k, v in whole["clips"].items() if k != "c4"}
    assert list(on_ray["bad"]) == ["c4"] and "Ray" in on_ray["bad"]["c4"]


def test_the_caption_names_plain_projected_and_finished_projected_clips():
    from intergen_phys.viz import caption_of

    joints = example_pair(10).joints
    plain = Clip(joints, 30.0, text="walk", meta={"source": "intergen-phys sample"})
    looped = Clip(joints, 30.0, text="walk", meta={"projection": {"schedule": "end4", "strength": "rigid"}})
    finished = Clip(joints, 30.0, text="walk", meta={"projection": {"strength": "rigid"}})  # intergen-phys project
    assert [c.kind for c in (plain, looped, finished, example_pair(10))] == ["plain", "projected", "projected", ""]
    assert caption_of(plain) == "walk | plain"
    assert caption_of(looped) == "walk | projected (end4, rigid)"
    assert caption_of(finished) == "walk | projected (finished clip, rigid)"
