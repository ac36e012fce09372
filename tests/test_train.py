"""Training: a few tiny steps, exact resume after a real kill, two-process DDP with torchrun."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from intergen_phys.errors import ParameterError
from intergen_phys.model.checkpoint import read_checkpoint
from intergen_phys.train import Trainer, TrainError, TrainOptions, lr_factor, weights_digest

ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}


def _options(data, out, **kw):
    base = dict(data=str(data), out=str(out), config="tiny", text_encoder="tiny", batch_size=4, max_length=32,
                steps=6, save_every=2, warmup_steps=2)
    return TrainOptions(**{**base, **kw})


def _cli(*args):
    return [sys.executable, "-m", "intergen_phys", "train", *map(str, args)]


def _tiny_args(data, out, steps):
    return ["--data", data, "--out", out, "--config", "tiny", "--text-encoder", "tiny", "--batch-size", 4,
            "--max-length", 32, "--steps", steps, "--warmup", 2]


def test_tiny_training_writes_checkpoints_and_losses(interhuman_root, tmp_path):
    result = Trainer(_options(interhuman_root, tmp_path / "run"), progress=False).run()
    assert result["steps"] == 6
    log = [json.loads(ln) for ln in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert [e["step"] for e in log] == list(range(1, 7))
    assert {"simple", "DM", "JA", "RO", "VEL_A", "BL_B", "FC_B", "total"} <= set(log[-1])
    last = read_checkpoint(tmp_path / "run" / "last.pt")
    assert last["training"]["step"] == 6 and "optimizer" in last["training"]
    assert "training" not in read_checkpoint(tmp_path / "run" / "model.pt")
    with pytest.raises(TrainError, match="a run already exists here; resume it"):
        Trainer(_options(interhuman_root, tmp_path / "run"), progress=False).run()


def test_options_are_checked(interhuman_root, tmp_path):
    with pytest.raises(ParameterError, match="steps must be >= 1, got 0"):
        Trainer(_options(interhuman_root, tmp_path / "r", steps=0))
    with pytest.raises(TrainError, match="nothing to resume"):
        Trainer(_options(interhuman_root, tmp_path / "r"), progress=False).run(resume=True)
    assert lr_factor(0, 10, 100) == pytest.approx(0.1) and lr_factor(100, 10, 100) == pytest.approx(0.0)


def test_stop_and_resume_matches_uninterrupted(interhuman_root, tmp_path):
    full = Trainer(_options(interhuman_root, tmp_path / "full"), progress=False)
    full.run()
    part = Trainer(_options(interhuman_root, tmp_path / "part"), progress=False)
    part.run(stop_after=3)
    resumed = Trainer(_options(interhuman_root, tmp_path / "part"), progress=False)
    resumed.run(resume=True)
    assert weights_digest(resumed.model) == weights_digest(full.model)
    with pytest.raises(ParameterError, match="seed 1 differs"):
        Trainer(_options(interhuman_root, tmp_path / "part", seed=1), progress=False).run(resume=True)


def test_killed_run_resumes_to_the_same_weights(interhuman_root, tmp_path):
    steps = 40
    reference = Trainer(_options(interhuman_root, tmp_path / "ref", steps=steps, save_every=1), progress=False)
    reference.run()
    out = tmp_path / "killed"
    proc = subprocess.Popen(_cli(*_tiny_args(interhuman_root, out, steps), "--save-every", 1), env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = out / "log.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if log.exists() and len(log.read_text().splitlines()) >= 3:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "training finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    step_at_kill = read_checkpoint(out / "last.pt")["training"]["step"]
    assert step_at_kill < steps
    done = subprocess.run(_cli(*_tiny_args(interhuman_root, out, steps), "--save-every", 1, "--resume"), env=ENV,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    resumed = read_checkpoint(out / "model.pt")
    expected = read_checkpoint(tmp_path / "ref" / "model.pt")
    for key, value in expected["model"].items():
        assert resumed["model"][key].equal(value), key


def test_ctrl_c_keeps_the_last_whole_step(interhuman_root, tmp_path):
    out = tmp_path / "stopped"
    # --save-every beyond --steps: only the stop itself can have written last.pt
    proc = subprocess.Popen(_cli(*_tiny_args(interhuman_root, out, 200), "--save-every", 500), env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "log.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if log.exists() and len(log.read_text().splitlines()) >= 2:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "training finished before it could be stopped"
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "interrupted: kept 1 finished file(s)" in stderr
    step = read_checkpoint(out / "last.pt")["training"]["step"]
    logged = [json.loads(ln)["step"] for ln in log.read_text().splitlines()]
    assert 2 <= step < 200 and logged[-1] == step  # the checkpoint holds the last logged step
    assert f"step {step}; continue with --resume" in stdout
    assert not list(out.glob("*.tmp*")) and not (out / "model.pt").exists()


def test_torchrun_two_processes_keep_identical_weights(interhuman_root, tmp_path):
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29531",
           "-m", "intergen_phys", "train", *map(str, _tiny_args(interhuman_root, out, 3))]
    done = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    digests = [(out / f"weights_rank{r}.sha256").read_text().strip() for r in (0, 1)]
    assert digests[0] == digests[1]
    assert read_checkpoint(out / "model.pt")["info"]["steps"] == 3
    assert done.stdout.count("3 steps in") == 1  # only rank 0 prints the summary


def test_resume_takes_the_runs_options_and_refuses_a_differing_one(interhuman_root, tmp_path, capsys):
    """``train --resume RUN`` alone continues with the options the run started with; one given again
    must match (named when it does not), --steps may extend the run."""
    from intergen_phys.cli import main

    run = tmp_path / "run"
    args = [str(a) for a in _tiny_args(interhuman_root, run, 6)]
    assert main(["train", *args, "--save-every", "2", "--stop-after", "2", "--seed", "3"]) == 0
    assert read_checkpoint(run / "last.pt")["training"]["step"] == 2
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "--seed", "4"]) == 2
    err = capsys.readouterr().err
    assert "--seed 4 differs from the run being resumed (3)" in err and err.count("\n") == 1
    assert main(["train", "--resume", str(run), "--warmup", "5"]) == 2
    assert "--warmup 5 differs" in capsys.readouterr().err
    assert read_checkpoint(run / "last.pt")["training"]["step"] == 2  # the refusals touched nothing
    assert main(["train", "--resume", str(run), "--seed", "3", "--config", "tiny"]) == 0  # matching: fine
    saved = read_checkpoint(run / "last.pt")
    assert saved["training"]["step"] == 6 and saved["training"]["options"]["seed"] == 3
    assert saved["training"]["options"]["batch_size"] == 4  # from the run, not the default 16
    assert main(["train", "--resume", str(run), "--steps", "8"]) == 0  # more steps extend it
    assert read_checkpoint(run / "last.pt")["training"]["step"] == 8


def test_resume_and_new_run_errors(interhuman_root, tmp_path, capsys):
    from intergen_phys.cli import main

    assert main(["train", "--resume", str(tmp_path / "nothing")]) == 2
    assert "nothing to resume: no last.pt" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "new")]) == 2
    assert "a new run needs --data" in capsys.readouterr().err
    assert main(["train", "--resume"]) == 2
    assert "--resume needs the run folder" in capsys.readouterr().err
