import json
import subprocess
import sys

import numpy as np

from intergen_phys.cli import main
from intergen_phys.data.synthetic import example_pair
from intergen_phys.formats.clip import load_clip


def test_python_m_runs_the_same_cli(tmp_path):
    out = subprocess.run([sys.executable, "-m", "intergen_phys", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "convert" in out.stdout


def test_demo_samples_audits_and_renders(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--frames", "24", "--project", "end2"]) == 0
    plain, projected = load_clip(out / "plain.npz"), load_clip(out / "projected.npz")
    assert plain.num_frames == projected.num_frames == 24 and "projection" in projected.meta
    report = json.loads((out / "report.json").read_text())
    assert set(report["clips"]) == {"plain", "projected"} and (out / "projected.gif").stat().st_size > 1000
    printed = capsys.readouterr().out
    assert "phys_err_mm" in printed and str(out / "report.md") in printed and "reaction sample skipped" in printed
    assert str(out / "plots" / "plain.png") in printed and "does not make hand contact" in printed


def test_demo_holds_the_captured_partner(cmu_dir, tmp_path, capsys):
    out = tmp_path / "demo"
    pair = [str(cmu_dir / "pairs" / "18_01.bvh"), str(cmu_dir / "pairs" / "19_01.bvh")]
    assert main(["demo", "--out", str(out), "--frames", "24", "--project", "end1", "--no-render",
                 "--partner", *pair]) == 0
    reaction = load_clip(out / "reaction.npz")
    given = reaction.meta["controls"]["given"]
    assert reaction.num_frames == 74 and given["max_error_m"] < 1e-5 and given["source"].endswith("19_01.bvh")
    assert "19_01.bvh held as person 2" in capsys.readouterr().out


def test_demo_partner_is_read_before_the_model(tmp_path, capsys):
    (tmp_path / "junk.bvh").write_text("HIERARCHY\nnot a skeleton\n")
    assert main(["demo", "--out", str(tmp_path / "demo"), "--partner", str(tmp_path / "junk.bvh")]) == 2
    err = capsys.readouterr().err
    assert "junk.bvh" in err and err.count("\n") == 1 and not (tmp_path / "demo" / "plain.npz").exists()


def test_demo_checks_its_output_folder_first(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["demo", "--out", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err
    assert "must be a folder" in err and err.count("\n") == 1


def test_convert_inspect(tmp_path, capsys):
    clip_path = example_pair().save(tmp_path / "example.npz")
    assert load_clip(clip_path).num_persons == 2
    assert main(["convert", str(clip_path), "--out", str(tmp_path / "x.bvh")]) == 0
    bvh_pair = [str(tmp_path / "x_p1.bvh"), str(tmp_path / "x_p2.bvh")]
    assert main(["convert", *bvh_pair, "--out", str(tmp_path / "y.npz")]) == 0
    a, b = load_clip(clip_path).joints, load_clip(tmp_path / "y.npz").joints
    assert np.abs(a - b).max() < 1e-3
    capsys.readouterr()
    assert main(["inspect", "--json", str(tmp_path / "y.npz")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["persons"] == 2 and summary["frames"] == 90


def test_bad_input_exit_codes(tmp_path, capsys):
    (tmp_path / "bad.npz").write_bytes(b"nope")
    assert main(["convert", str(tmp_path / "bad.npz"), "--out", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.npz" in err
    assert not (tmp_path / "o.npz").exists()
    example_pair().save(tmp_path / "d" / "example.npz")
    assert main(["inspect", str(tmp_path / "d" / "example.npz"), str(tmp_path / "bad.npz")]) == 1
    assert main(["convert", str(tmp_path / "d" / "example.npz"), "--out", str(tmp_path / "o.txt")]) == 2


def test_build_cmu(cmu_dir, tmp_path, capsys):
    from intergen_phys.data.interhuman import InterHumanDataset

    assert main(["data", "build-cmu", str(cmu_dir), "--out", str(tmp_path / "cmu"), "--partners", "1",
                 "--families", "none"]) == 0
    root = tmp_path / "cmu"
    assert (root / "split" / "test.txt").read_text().split() == ["real_18_01_19_01"]
    sources = json.loads((root / "sources.json").read_text())
    assert sources["real_18_01_19_01"]["kind"] == "real"
    # 52 trials, 10 chained runs and 8 quiet-standing segments, one partner each
    assert sum(v["kind"] == "composed" for v in sources.values()) == 70
    assert "composed" in (root / "README.md").read_text()
    ds = InterHumanDataset(root, "test")
    item = ds[0]
    assert item["length"] == 73  # 74 frames at 30 fps, one dropped by processing
    assert "shake hands" in item["text"]
    raw = np.load(root / "motions_processed" / "person1" / "real_18_01_19_01.npy")
    assert raw.shape == (74, 312)
    # the placement limits of composed pairs, on every one of them (raw Z-up positions, one world frame)
    closest_pelvis, closest_joint = np.inf, np.inf
    for name, source in sources.items():
        if source["kind"] != "composed":
            continue
        a, b = (np.load(root / "motions_processed" / f"person{k}" / f"{name}.npy")[:, :66].reshape(-1, 22, 3)
                for k in (1, 2))
        pelvis = np.linalg.norm(a[:, 0, :2] - b[:, 0, :2], axis=-1)
        closest_pelvis = min(closest_pelvis, pelvis.min())
        closest_joint = min(closest_joint, np.linalg.norm(a[:, :, None] - b[:, None], axis=-1).min())
    assert closest_pelvis >= 0.8 - 1e-6 and closest_joint >= 0.3 - 1e-6
