"""Every wrong input a user is likely to make, through the command line as they run it:
exit 2, one line on stderr naming the file or option, no traceback, nothing left behind."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from intergen_phys.cli import main
from intergen_phys.data.synthetic import example_pair
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.representation import joints_to_features

ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}


def _read_only_folder(tmp_path: Path) -> Path:
    """A folder nothing can be written in: permission bits where they bind, else a kernel folder."""
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        (folder / "probe").write_text("x")
    except OSError:
        return folder
    (folder / "probe").unlink()  # running as root: permission bits do not bind
    return Path("/proc")


@pytest.fixture
def work(tmp_path):
    """Inputs of every kind, good and bad, in one folder."""
    clip = example_pair(40)
    clip.save(tmp_path / "clip.npz")
    (tmp_path / "text.txt").write_text("not a checkpoint\n")
    (tmp_path / "corrupt.npz").write_bytes(b"PK\x03\x04 not really a zip")
    Clip(joints=clip.joints * 100).save(tmp_path / "centimetres.npz")
    features = np.stack([joints_to_features(p) for p in clip.joints]).astype(np.float32)
    np.save(tmp_path / "normalised.npy", ((features - features.mean((0, 1))) / (features.std((0, 1)) + 1e-3))
            .transpose(1, 0, 2))
    (tmp_path / "folder").mkdir()
    (tmp_path / "notes.npz").write_text("a text file named like a clip\n")
    bvh = _small_bvh()
    (tmp_path / "motion.npz").write_text(bvh)
    head, _, last = bvh.rstrip("\n").rpartition("\n")
    (tmp_path / "cut.bvh").write_text(head + "\n" + " ".join(last.split()[:5]) + "\n")  # the last line cut short
    (tmp_path / "extra.bvh").write_text(bvh + last + "\n")  # one row more than the header says
    (tmp_path / "far.csv").write_text("frame,person,x,z\n10,1,1e9,0\n")
    (tmp_path / "overlap.txt").write_text("0:60 walk\n40:120 stop\n")
    (tmp_path / "past.txt").write_text("0:60 walk\n60:500 stop\n")
    (tmp_path / "old_report").mkdir()
    (tmp_path / "old_report" / "report.json").write_text("{}")
    return tmp_path


def _small_bvh() -> str:
    """A two-joint BVH of four frames."""
    return ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
            "Yrotation\n JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
            "  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 4\nFrame Time: 0.0333333\n"
            + "".join(f"0 90 {k} 0 0 0 0 0 0\n" for k in range(4)))


# (argv, what the line must name, the output that must not exist); "{w}" is the work folder
CASES = {
    "sample into a file's folder": (["sample", "hug", "--out", "{w}/text.txt/s.npz"], "cannot write inside", "s.npz"),
    "sample --out .npy": (["sample", "hug", "--out", "{w}/s.npy"], "--out must end in .npz", "s.npy"),
    "sample --out a folder named .npz": (["sample", "hug", "--out", "{w}/folder"], None, None),
    "sample --batch-size 0": (["sample", "hug", "--out", "{w}/o.npz", "--batch-size", "0"], "--batch-size", "o.npz"),
    "sample --steps 37": (["sample", "hug", "--out", "{w}/o.npz", "--steps", "37"], "36 or 38", "o.npz"),
    "sample --frames 1": (["sample", "hug", "--out", "{w}/o.npz", "--frames", "1"], "--frames", "o.npz"),
    "sample empty prompt": (["sample", " ", "--out", "{w}/o.npz"], "prompt 0 is empty", "o.npz"),
    "sample --guidance nan": (["sample", "hug", "--out", "{w}/o.npz", "--guidance", "nan"], "--guidance", "o.npz"),
    "sample text file as --checkpoint": (["sample", "hug", "--out", "{w}/o.npz", "--checkpoint", "{w}/text.txt"],
                                         "text.txt: not a PyTorch checkpoint", "o.npz"),
    "sample missing --checkpoint": (["sample", "hug", "--out", "{w}/o.npz", "--checkpoint", "{w}/none.pt"],
                                    "none.pt: checkpoint file not found", "o.npz"),
    "sample --strength without projection": (["sample", "hug", "--out", "{w}/o.npz", "--project", "none",
                                              "--strength", "simulation"], "--strength needs a projection", "o.npz"),
    "sample --project nonsense": (["sample", "hug", "--out", "{w}/o.npz", "--project", "sometimes"],
                                  "sometimes", "o.npz"),
    "sample --given in centimetres": (["sample", "hug", "--out", "{w}/o.npz", "--given", "{w}/centimetres.npz"],
                                      "centimetres.npz: person 1's leg and spine bones", "o.npz"),
    "sample --given corrupt": (["sample", "hug", "--out", "{w}/o.npz", "--given", "{w}/corrupt.npz"],
                               "corrupt.npz", "o.npz"),
    "train --batch-size 0": (["train", "--data", "{w}", "--out", "{w}/run", "--batch-size", "0"], "--batch-size",
                             "run"),
    "train --lr -1": (["train", "--data", "{w}", "--out", "{w}/run", "--lr", "-1"], "--lr must be > 0", "run"),
    "train --loss-weight XX=3": (["train", "--data", "{w}", "--out", "{w}/run", "--loss-weight", "XX=3"],
                                 "--loss-weight has no term 'XX'", "run"),
    "train --loss-weight BL": (["train", "--data", "{w}", "--out", "{w}/run", "--loss-weight", "BL"],
                               "--loss-weight takes TERM=WEIGHT", "run"),
    "train not a dataset": (["train", "--data", "{w}/folder", "--out", "{w}/run"], "not an InterHuman folder", "run"),
    "render --width 0": (["render", "{w}/clip.npz", "--out", "{w}/r.gif", "--width", "0"], "--width", "r.gif"),
    "render --fps -3": (["render", "{w}/clip.npz", "--out", "{w}/r.gif", "--fps", "-3"], "--fps must be > 0",
                        "r.gif"),
    "render --out .txt": (["render", "{w}/clip.npz", "--out", "{w}/r.txt"], "--out must end in .mp4 or .gif",
                          "r.txt"),
    "render a corrupt clip": (["render", "{w}/corrupt.npz", "--out", "{w}/r.gif"], "corrupt.npz", "r.gif"),
    "inspect a corrupt clip": (["inspect", "{w}/corrupt.npz"], "corrupt.npz: corrupt or unreadable", None),
    "inspect an unknown kind": (["inspect", "{w}/text.txt"], "--from is needed", None),
    "inspect a missing file": (["inspect", "{w}/none.npz"], "none.npz: no such clip file", None),
    "convert forgotten --mean/--std": (["convert", "{w}/normalised.npy", "--out", "{w}/c.npz"],
                                       "normalised.npy: looks like normalised network output", "c.npz"),
    "convert --out .txt": (["convert", "{w}/clip.npz", "--out", "{w}/c.txt"], "--out must end in .npz or .bvh",
                           "c.txt"),
    "export-scene into a file": (["export-scene", "{w}/clip.npz", "--out", "{w}/text.txt/scene"],
                                 "cannot write inside", None),
    "audit --out a file": (["audit", "{w}/clip.npz", "--out", "{w}/text.txt"], "--out must be a folder", None),
    "audit --gate missing": (["audit", "{w}/clip.npz", "--out", "{w}/a", "--gate", "{w}/none.json"],
                             "none.json: baseline report not found", "a"),
    "audit --workers 0": (["audit", "{w}/clip.npz", "--out", "{w}/a", "--workers", "0"], "--workers", "a"),
    "audit nothing readable": (["audit", "{w}/corrupt.npz", "--out", "{w}/a"], "nothing could be audited", "a"),
    "demo --out a file": (["demo", "--out", "{w}/text.txt"], "--out must be a folder", None),
    "demo --frames 0": (["demo", "--out", "{w}/d", "--frames", "0"], "--frames", "d"),
    "build-cmu missing folder": (["data", "build-cmu", "{w}/none", "--out", "{w}/b"], "no such CMU folder", "b"),
    # every error names its file or option
    "audit a missing path": (["audit", "{w}/none", "--out", "{w}/a"], "none: nothing could be audited", "a"),
    "audit an empty folder": (["audit", "{w}/folder", "--out", "{w}/a"], "folder: nothing could be audited", "a"),
    "train --data missing": (["train", "--data", "{w}/nope", "--out", "{w}/run"], "nope: no such folder", "run"),
    # messages that point the right way
    "render a text file named .npz": (["render", "{w}/notes.npz", "--out", "{w}/r.gif"],
                                      "notes.npz: this is a text file, not NumPy data: expected a clip", "r.gif"),
    "audit a BVH file named .npz": (["audit", "{w}/motion.npz", "--out", "{w}/a"],
                                    "motion.npz: this is a BVH motion file, not NumPy data", "a"),
    "convert a cut BVH": (["convert", "{w}/cut.bvh", "--out", "{w}/c.npz"], "row 4 of 4 has 5 values", "c.npz"),
    "sample --approach reversed": (["sample", "hug", "--out", "{w}/o.npz", "--approach", "0.4@100:60"],
                                   "--approach frames 100:60 are reversed", "o.npz"),
    # values checked at the door
    "convert a BVH longer than its header": (["convert", "{w}/extra.bvh", "--out", "{w}/c.npz"],
                                             "header says 4 frames, but the file has 5", "c.npz"),
    "sample --targets out of reach": (["sample", "hug", "--out", "{w}/o.npz", "--targets", "{w}/far.csv"],
                                      "out of reach", "o.npz"),
    "sample --guidance -1": (["sample", "hug", "--out", "{w}/o.npz", "--guidance", "-1"], "--guidance must be",
                             "o.npz"),
    "sample --timeline overlapping": (["sample", "--timeline", "{w}/overlap.txt", "--out", "{w}/o.npz"],
                                      "overlaps the entry before it", "o.npz"),
    "sample --timeline past the clip": (["sample", "--timeline", "{w}/past.txt", "--out", "{w}/o.npz",
                                         "--frames", "120"], "reaches past the clip's 120 frames", "o.npz"),
    "sample a 5000-character prompt": (["sample", "x" * 5000, "--out", "{w}/o.npz"], "has 5000 characters",
                                       "o.npz"),
    "sample --frames 1000000": (["sample", "hug", "--out", "{w}/o.npz", "--frames", "1000000"], "pass --force",
                                "o.npz"),
    "sample --threads 0": (["sample", "hug", "--out", "{w}/o.npz", "--threads", "0"], "--threads must be >= 1",
                           "o.npz"),
    # nothing overwritten by surprise
    "sample onto an existing clip": (["sample", "hug", "--out", "{w}/clip.npz"], "clip.npz already exists; pass "
                                     "--force", None),
    "convert onto an existing clip": (["convert", "{w}/clip.npz", "--out", "{w}/clip.npz"], "already exists", None),
    "audit onto an existing report": (["audit", "{w}/clip.npz", "--out", "{w}/old_report"], "report.json already "
                                      "exists", None),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_line_and_leaves_nothing(case, work, capsys):
    argv, named, output = CASES[case]
    if named is None:  # an existing folder given where a .npz file is meant
        argv, named, output = ["sample", "hug", "--out", "{w}/folder.npz"], "is a folder", None
        (work / "folder.npz").mkdir()
    argv = [a.replace("{w}", str(work)) for a in argv]
    before = sorted(p.name for p in work.rglob("*"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip() and "%|" not in ln]  # progress bars aside
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], err
    assert "Traceback" not in err
    if output:
        assert not (work / output).exists()
    assert sorted(p.name for p in work.rglob("*")) == before  # nothing written anywhere


def test_read_only_output_folder_is_refused_first(work, capsys):
    folder = _read_only_folder(work)
    for argv in (["sample", "hug", "--out", f"{folder}/o.npz"], ["audit", f"{work}/clip.npz", "--out", f"{folder}/a"],
                 ["demo", "--out", f"{folder}/d"], ["render", f"{work}/clip.npz", "--out", f"{folder}/r.gif"],
                 ["convert", f"{work}/clip.npz", "--out", f"{folder}/c.npz"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"cannot write inside {folder}" in err, err


def test_window_longer_than_the_model_is_refused(work, capsys):
    assert main(["sample", "hug", "--out", f"{work}/o.npz", "--frames", "200", "--window", "5000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--window 5000 is longer than the" in err
    assert not (work / "o.npz").exists()


def test_ctrl_c_while_sampling_keeps_nothing_half_written(work, capsys, monkeypatch):
    from intergen_phys.sampling import sampler

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sampler.Sampler, "iter_sample", interrupted)
    assert main(["sample", "hug", "--out", f"{work}/o.npz", "--steps", "2", "--frames", "10"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "interrupted: nothing was written" and not (work / "o.npz").exists()


def test_broken_pipe_stops_quietly(work):
    clips = [str(example_pair(30 + k).save(work / f"c{k}.npz")) for k in range(40)]
    done = subprocess.run(f"{sys.executable} -m intergen_phys inspect {' '.join(clips)} | head -1", shell=True,
                          env=ENV, capture_output=True, text=True, timeout=120)
    assert done.stdout.count("\n") == 1 and done.stderr == "", done.stderr


def test_subprocess_error_has_no_traceback(work):
    done = subprocess.run([sys.executable, "-m", "intergen_phys", "render", str(work / "clip.npz"), "--out",
                           str(work / "r.gif"), "--fps", "-3"], env=ENV, capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr == "error: --fps must be > 0, got -3.0\n"
