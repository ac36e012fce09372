"""Batch sampling on Ray (``sample --ray``): the same files as a local run, from workers that each load
the model once; against a local Ray instance the test starts (skipped without the ray extra)."""

import numpy as np
import pytest

from intergen_phys.cli import EXIT_BAD_INPUT, EXIT_OK, main
from intergen_phys.formats.clip import load_clip
from intergen_phys.sampling.ray_batch import SampleJob, SamplerSpec, plan_jobs


def test_jobs_are_the_local_batches_and_give_the_local_clips(tiny_checkpoint):
    prompts = ["a", "b", "c", "d", "e"]
    jobs = plan_jobs(prompts, 12, 120, 2, seed=3, steps=3)
    assert [(j.start, j.prompts, j.long) for j in jobs] == [(0, ("a", "b"), False), (2, ("c", "d"), False),
                                                            (4, ("e",), False)]
    assert [j.start for j in plan_jobs(prompts, 150, 120, 2, seed=3)] == [0, 1, 2, 3, 4]  # long: one each
    sampler = SamplerSpec(str(tiny_checkpoint)).build()
    local = sampler.sample(prompts, frames=12, seed=3, steps=3, batch_size=2)
    for job in jobs:  # each job alone, as a worker runs it, gives what the whole local run gave
        for index, clip in job.run(sampler):
            np.testing.assert_allclose(clip.joints, local[index].joints, atol=1e-6)
            assert clip.meta["seed"] == local[index].meta["seed"] == 3 + index


def test_sample_on_ray_writes_the_local_files(tiny_checkpoint, tmp_path, capsys):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'intergen-phys[ray]')")
    base = ["sample", "a", "b", "c", "--checkpoint", str(tiny_checkpoint), "--frames", "12", "--steps", "3",
            "--project", "none", "--batch-size", "2"]
    assert main(base + ["--out", str(tmp_path / "local")]) == EXIT_OK
    assert main(base + ["--ray", "--workers", "2", "--out", str(tmp_path / "ray")]) == EXIT_OK
    local = sorted((tmp_path / "local").glob("*.npz"))
    on_ray = sorted((tmp_path / "ray").glob("*.npz"))
    assert [p.name for p in on_ray] == [p.name for p in local] and len(local) == 3
    for a, b in zip(local, on_ray):
        ca, cb = load_clip(a), load_clip(b)
        np.testing.assert_allclose(cb.joints, ca.joints, atol=1e-5)  # another thread count: rounding only
        assert (cb.text, cb.meta["seed"], cb.meta["steps"]) == (ca.text, ca.meta["seed"], ca.meta["steps"])
    assert "sampled 3 clip(s)" in capsys.readouterr().out


def test_ray_arguments_are_checked_before_anything_loads(tiny_checkpoint, tmp_path, capsys):
    base = ["sample", "a", "--checkpoint", str(tiny_checkpoint), "--frames", "12", "--out", str(tmp_path / "x")]
    assert main(base + ["--workers", "2"]) == EXIT_BAD_INPUT  # --workers without --ray
    assert main(base + ["--ray", "--workers", "0"]) == EXIT_BAD_INPUT
    timeline = tmp_path / "t.txt"
    timeline.write_text("0:12 two people walk\n")
    assert main(["sample", "--timeline", str(timeline), "--checkpoint", str(tiny_checkpoint), "--ray",
                 "--out", str(tmp_path / "y.npz")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "--workers goes with --ray" in err and "--workers must be >= 1" in err and "timeline" in err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y.npz").exists()


def test_a_job_whose_model_diverges_reports_its_prompts(tiny_checkpoint, monkeypatch):
    from intergen_phys.errors import DivergedError
    from intergen_phys.sampling import ray_batch

    sampler = SamplerSpec(str(tiny_checkpoint)).build()

    def diverge(*args, **kwargs):
        raise DivergedError("window 2 of 3 (frames 90-209): pelvis speed 1845 m/s")

    monkeypatch.setattr(sampler, "sample_long", diverge)
    job = SampleJob(4, ("a", "b"), 150, seed=0, long=True)
    assert [(i, "window 2 of 3" in r) for i, r in job.run(sampler)] == [(4, True), (5, True)]
    worker = ray_batch._Worker.__new__(ray_batch._Worker)
    worker.sampler = sampler
    monkeypatch.setattr(sampler, "sample", lambda *a, **k: (_ for _ in ()).throw(DivergedError("far")))
    assert worker.run(SampleJob(0, ("c",), 12, seed=0)) == [(0, "far")]
