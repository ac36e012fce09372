"""What a user leans on, as they run it: threads, interrupted batches that keep what finished,
nothing overwritten by surprise, folders audited whole, and one behaviour in the CLI and the API.
(Bad-input cases, one line and exit 2 each, are in tests/test_bad_input.py.)"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from intergen_phys.cli import build_parser, leaf_parsers, main
from intergen_phys.data.synthetic import example_pair, walk
from intergen_phys.formats.clip import Clip, load_clip
from intergen_phys.model.checkpoint import save_checkpoint
from intergen_phys.model.denoiser import InterDenoiser, preset
from intergen_phys.motion.normalizer import Normalizer

ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}


def _as_in_a_terminal() -> None:
    """The child starts with Ctrl-C's default action, as from a shell, whatever this test process
    inherited (a process started with SIGINT ignored would ignore Ctrl-C for good)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    torch.manual_seed(0)
    model = InterDenoiser(preset("tiny", text_dim=32))
    path = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    save_checkpoint(path, model, "tiny", Normalizer(np.zeros(262), np.full(262, 0.1)), info={"max_length": 40})
    return path


# ------------------------------------------------------------------ 1. threads

def test_every_command_takes_threads_and_says_its_default():
    leaves = list(leaf_parsers(build_parser()))
    assert len(leaves) >= 11
    for leaf in leaves:
        text = leaf.format_help()
        assert "--threads N" in text and "never more" in text, leaf.prog


def test_threads_default_cap_and_environment(monkeypatch, capsys):
    from intergen_phys.cli import apply_threads
    from intergen_phys.threads import usable_cores, worker_environment

    cores = usable_cores()
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert apply_threads(None) == cores and torch.get_num_threads() == cores
    assert apply_threads(1) == 1 and torch.get_num_threads() == 1 and os.environ["OMP_NUM_THREADS"] == "1"
    assert apply_threads(cores + 7) == cores  # never more than the usable cores ...
    assert f"--threads {cores + 7} is more than the {cores} core(s)" in capsys.readouterr().err  # ... said once
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert apply_threads(None) == 1  # torchrun's and the user's environment are respected
    assert worker_environment(1) == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def test_workers_beyond_the_cores_are_capped_with_a_notice(tmp_path, capsys):
    from intergen_phys.threads import usable_cores

    example_pair(30).save(tmp_path / "c.npz")
    assert main(["audit", str(tmp_path / "c.npz"), "--out", str(tmp_path / "r"), "--workers", "64"]) == 0
    assert f"--workers 64 is more than the {usable_cores()} core(s)" in capsys.readouterr().err


# ------------------------------------------------------------------ 2. interrupted batches

def _wait_for(predicate, proc, seconds=120.0):
    deadline = time.time() + seconds
    while time.time() < deadline and proc.poll() is None:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_ctrl_c_during_a_sample_batch_keeps_the_finished_clips(tiny, tmp_path):
    out = tmp_path / "batch"
    prompts = tmp_path / "prompts.txt"
    prompts.write_text("\n".join(f"two people walk {k}" for k in range(40)) + "\n")
    proc = subprocess.Popen([sys.executable, "-m", "intergen_phys", "sample", "--batch-file", str(prompts), "--out",
                             str(out), "--checkpoint", str(tiny), "--batch-size", "1", "--steps", "200",
                             "--project", "none", "--frames", "40"], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_as_in_a_terminal)
    assert _wait_for(lambda: len(list(out.glob("*.npz"))) >= 2, proc), "no clip was written in time"
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr[-2000:]
    kept = sorted(out.glob("*.npz"))
    assert 2 <= len(kept) < 40 and f"interrupted: kept {len(kept)} finished file(s)" in stderr
    for path in kept:  # each one whole
        assert load_clip(path).num_frames == 40
    assert not list(out.glob(".*.tmp"))


def _clip_folder(folder: Path, count: int) -> Path:
    folder.mkdir()
    for k in range(count):
        example_pair(30 + k).save(folder / f"c{k:02d}.npz")
    return folder


def test_ctrl_c_during_a_pooled_audit_writes_a_partial_report_and_resume_finishes_it(tmp_path):
    from intergen_phys.audit.runner import DELAY

    clips = _clip_folder(tmp_path / "clips", 12)
    out = tmp_path / "report"
    env = {**ENV, DELAY: "1.0"}  # each clip takes a second: the interrupt lands with clips in flight
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err_file:
        proc = subprocess.Popen([sys.executable, "-m", "intergen_phys", "audit", str(clips), "--out", str(out),
                                 "--workers", "2"], env=env, stdout=subprocess.DEVNULL, stderr=err_file, text=True,
                                preexec_fn=_as_in_a_terminal)

        def some_finished() -> bool:  # the bar counts clips as they finish (not 0/12 until the end)
            text = err_path.read_text()
            return any(f" {k}/12 " in text for k in range(2, 11))

        assert _wait_for(some_finished, proc), "the audit ended (or never counted) before it could be interrupted"
        stopped_at = time.time()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        took = time.time() - stopped_at
    stderr = err_path.read_text()
    # workers stop at once, quietly: measured 0.3 s; 4 s leaves room for a loaded CI machine
    assert proc.returncode == 130 and took < 4.0, (took, stderr[-2000:])
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr[-2000:]
    partial = json.loads((out / "report.json").read_text())
    done, left = set(partial["clips"]), set(partial["partial"]["remaining"])
    assert done and left and not done & left and len(done | left) == 12
    assert "Partial report" in (out / "report.md").read_text()
    assert f"audit --resume {out}" in stderr
    assert main(["audit", "--resume", str(out)]) == 0
    final = json.loads((out / "report.json").read_text())
    assert "partial" not in final and len(final["clips"]) == 12
    for name in done:  # what was finished is kept as it was
        assert final["clips"][name] == partial["clips"][name]


def test_the_pool_streams_results_as_they_finish():
    from intergen_phys.audit import backends

    began = time.perf_counter()
    results = backends.pool_results(_sleep_job, [("slow", 60.0), ("fast", 0.0)], 2, lambda job: job[0])
    first = next(results)
    # the fast job's result comes first, long before the slow one ends (spawning the workers and
    # importing this module in them takes seconds, not a minute); closing the stream ends the workers
    assert first[0] == "fast" and time.perf_counter() - began < 45
    results.close()
    assert time.perf_counter() - began < 50


def test_a_worker_pool_starts_its_workers_ahead_and_again_after_a_stop():
    """``warm`` starts every worker at once (two processes spawned before any job ran, each with
    one compute thread); ``stop`` ends them and the next job starts the pool afresh; ``close``
    lets them exit."""
    import os

    from intergen_phys.workers import WorkerPool

    pool = WorkerPool(2)
    warming = pool.warm("json")
    assert len(pool._pool._processes) == 2  # spawned by the warm-up, not when the first job comes
    first = {future.result(timeout=60) for future in warming}
    assert os.getpid() not in first
    assert pool.submit(_thread_setting).result(timeout=60) == "1"
    pool.stop()
    assert pool.submit(os.getpid).result(timeout=60) not in first  # a fresh process
    pool.close()
    assert pool._pool is None


def _thread_setting():
    import os

    return os.environ.get("OMP_NUM_THREADS")


def _sleep_job(job):
    time.sleep(job[1])
    return job[0], {}, None


# ------------------------------------------------------------------ 6. nothing overwritten, nothing skipped

def test_force_overwrites_what_is_refused_without_it(tmp_path, capsys):
    clip = example_pair(30).save(tmp_path / "c.npz")
    assert main(["convert", str(clip), "--out", str(tmp_path / "x.npz")]) == 0
    assert main(["convert", str(clip), "--out", str(tmp_path / "x.npz")]) == 2
    assert "x.npz already exists; pass --force" in capsys.readouterr().err
    assert main(["convert", str(clip), "--out", str(tmp_path / "x.npz"), "--force"]) == 0
    assert main(["convert", str(clip), "--out", str(tmp_path / "b.bvh")]) == 0  # b_p1.bvh, b_p2.bvh
    assert main(["convert", str(clip), "--out", str(tmp_path / "b.bvh")]) == 2
    assert "b_p1.bvh, b_p2.bvh already exist" in capsys.readouterr().err
    assert main(["audit", str(clip), "--out", str(tmp_path / "r")]) == 0
    assert main(["audit", str(clip), "--out", str(tmp_path / "r")]) == 2
    assert main(["audit", str(clip), "--out", str(tmp_path / "r"), "--force"]) == 0


def test_a_folder_audits_its_bvh_pairs_and_singles_and_names_every_source(tmp_path, capsys):
    folder = tmp_path / "mixed"
    example_pair(30).save(folder / "a" / "same.npz")
    example_pair(40).save(folder / "b" / "same.npz")
    assert main(["convert", str(folder / "a" / "same.npz"), "--out", str(folder / "pair.bvh")]) == 0  # pair_p1/_p2
    assert main(["convert", str(_one_person(tmp_path)), "--out", str(folder / "alone.bvh")]) == 0
    assert main(["audit", str(folder), "--out", str(tmp_path / "r")]) == 0
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert set(report["clips"]) == {"a/same", "b/same", "pair", "alone"}
    assert report["clips"]["pair"]["source"] == [str(folder / "pair_p1.bvh"), str(folder / "pair_p2.bvh")]
    assert report["clips"]["a/same"]["source"] == [str(folder / "a" / "same.npz")]
    assert report["clips"]["alone"]["persons"] == 1
    # the same name twice: told apart by their sources
    assert main(["audit", str(folder / "a" / "same.npz"), str(folder / "b" / "same.npz"), "--out",
                 str(tmp_path / "r2")]) == 0
    twice = json.loads((tmp_path / "r2" / "report.json").read_text())["clips"]
    assert {tuple(m["source"]) for m in twice.values()} == {(str(folder / "a" / "same.npz"),),
                                                           (str(folder / "b" / "same.npz"),)}


def _one_person(tmp_path: Path) -> Path:
    return Clip(joints=walk(45)[None]).save(tmp_path / "one.npz")


# ------------------------------------------------------------------ 7. one behaviour in the CLI and the API

def test_gate_takes_real_and_a_report_folder_in_the_cli_as_in_python(tmp_path, capsys):
    from intergen_phys.testing import check_artifact_rates

    clip = example_pair(60).save(tmp_path / "c.npz")
    assert main(["audit", str(clip), "--out", str(tmp_path / "base")]) == 0
    assert main(["audit", str(clip), "--out", str(tmp_path / "r1"), "--gate", str(tmp_path / "base")]) == 0
    assert main(["audit", str(clip), "--out", str(tmp_path / "r2"), "--gate", "real"]) in (0, 3)
    assert "gate" in json.loads((tmp_path / "r2" / "report.json").read_text())
    check_artifact_rates(tmp_path / "r1", tmp_path / "base")  # the same folder form in Python
    assert main(["audit", str(clip), "--out", str(tmp_path / "r3"), "--gate", str(tmp_path / "nothing")]) == 2


def test_the_python_api_takes_what_the_cli_takes(tmp_path):
    import intergen_phys as ip
    from intergen_phys.errors import ParameterError

    clip = example_pair(30)
    assert main(["convert", str(clip.save(tmp_path / "c.npz")), "--out", str(tmp_path / "c.bvh")]) == 0
    one = ip.load_input(str(tmp_path / "c_p1.bvh"))  # a string is one path
    assert one.num_persons == 1
    with pytest.raises(ParameterError, match="run_audit returns the report"):
        ip.run_audit([tmp_path / "c.npz"], str(tmp_path / "outdir"))
    shown = repr(clip)
    assert len(shown) < 300 and "2 person(s) x 30 frames at 30 fps" in shown and "(2, 30, 22, 3)" in shown


def test_sampler_defaults_to_the_models_window_like_the_cli(tiny):
    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint(tiny)
    (clip,) = sampler.sample(["walk"], steps=2)
    assert clip.num_frames == sampler.window == 40
    assert build_parser().parse_args(["sample", "walk", "--out", "x.npz"]).frames is None  # the CLI: the window too


# ------------------------------------------------------------------ 8. what the README promises

def test_a_given_clip_at_60_fps_is_resampled_with_a_notice(tiny, tmp_path, capsys):
    given = Clip(joints=walk(80)[None], fps=60.0).save(tmp_path / "g60.npz")
    assert main(["sample", "walk", "--given", str(given), "--checkpoint", str(tiny), "--steps", "2", "--project",
                 "none", "--out", str(tmp_path / "o.npz")]) == 0
    assert "is at 60 fps: the held person is resampled to 30 fps (80 -> 40 frames)" in capsys.readouterr().err


def test_targets_csv_with_or_without_a_header(tmp_path):
    from intergen_phys.sampling.controls import read_targets

    (tmp_path / "h.csv").write_text("frame,person,x,z\n10,1,0.5,1.0\n")
    (tmp_path / "n.csv").write_text("10,1,0.5,1.0\n20,2,-0.5,1.0,1.57\n")
    with_header, without = read_targets(tmp_path / "h.csv"), read_targets(tmp_path / "n.csv")
    assert with_header[0] == without[0] and without[1].person == 1 and without[1].yaw == pytest.approx(1.57)


def test_audit_plots_are_listed_among_its_outputs(tmp_path, capsys):
    clip = example_pair(30).save(tmp_path / "c.npz")
    assert main(["audit", str(clip), "--out", str(tmp_path / "r"), "--plots"]) == 0
    assert str(tmp_path / "r" / "plots" / "c.png") in capsys.readouterr().out
