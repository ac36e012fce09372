"""Sampling: determinism, batching, bf16, projection, the CLI and its errors (tiny random checkpoints)."""

import json

import numpy as np
import pytest
import torch

from intergen_phys.cli import EXIT_BAD_INPUT, EXIT_OK, main
from intergen_phys.errors import IntergenPhysError
from intergen_phys.formats.clip import load_clip
from intergen_phys.model.checkpoint import load_model, save_checkpoint
from intergen_phys.model.denoiser import InterDenoiser, preset
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.physics.project import ProjectionParams
from intergen_phys.sampling.projection import Projection
from intergen_phys.sampling.sampler import Sampler, demo_checkpoint_path, read_prompts_file


def _sampler(path, **kw):
    return Sampler.from_checkpoint(path, **kw)


def test_deterministic_and_batch_independent(tiny_checkpoint):
    sampler = _sampler(tiny_checkpoint)
    a = sampler.sample(["two people hug", "one pushes the other"], frames=16, steps=5, seed=3)
    again = sampler.sample(["two people hug", "one pushes the other"], frames=16, steps=5, seed=3)
    assert all(np.array_equal(x.joints, y.joints) for x, y in zip(a, again))  # bitwise for the same call
    b = sampler.sample(["two people hug", "one pushes the other"], frames=16, steps=5, seed=3, batch_size=1)
    # Another batch split changes only float rounding (BLAS kernels differ by batch size).
    assert all(np.allclose(x.joints, y.joints, atol=1e-5) for x, y in zip(a, b))
    c = sampler.sample(["two people hug"], frames=16, steps=5, seed=4)
    assert not np.array_equal(a[0].joints, c[0].joints)
    assert a[0].joints.shape == (2, 16, 22, 3) and a[0].features.shape == (2, 16, 262) and a[0].fps == 30.0
    assert a[0].meta["seed"] == 3 and a[1].meta["seed"] == 4


def test_bf16_close_to_fp32(tiny_checkpoint):
    fp32 = _sampler(tiny_checkpoint).sample(["wave"], frames=16, steps=5)[0]
    bf16 = _sampler(tiny_checkpoint, dtype=torch.bfloat16).sample(["wave"], frames=16, steps=5)[0]
    assert bf16.meta["dtype"] == "bfloat16"
    assert np.abs(bf16.joints - fp32.joints).mean() < 0.05


def test_int8_and_auto_precision_are_close_to_fp32_and_recorded(tiny_checkpoint, monkeypatch):
    fp32 = _sampler(tiny_checkpoint).sample(["wave"], frames=16, steps=5)[0]
    assert fp32.meta["precision"] == {"precision": "fp32", "reason": "asked for"}
    int8 = _sampler(tiny_checkpoint, precision="int8").sample(["wave"], frames=16, steps=5)[0]
    assert int8.meta["precision"]["precision"] == "int8" and int8.meta["dtype"] == "float32"
    assert 0 < np.abs(int8.joints - fp32.joints).mean() < 0.05  # quantised: close, not equal
    monkeypatch.setenv("INTERGEN_PHYS_CPU_FLAGS", "sse4_2 avx2 fma")  # an AVX2 laptop: no native bf16
    auto = _sampler(tiny_checkpoint, precision="auto").sample(["wave"], frames=16, steps=5)[0]
    assert auto.meta["precision"]["precision"] == "fp32" and "int8 is never chosen" in auto.meta["precision"]["reason"]
    assert np.array_equal(auto.joints, fp32.joints)
    monkeypatch.setenv("INTERGEN_PHYS_CPU_FLAGS", "avx2 avx512_bf16")  # native bf16: both timed, the faster kept
    auto = _sampler(tiny_checkpoint, precision="auto").sample(["wave"], frames=16, steps=5)[0]
    picked = auto.meta["precision"]["precision"]
    assert picked in ("fp32", "bf16") and "fp32" in auto.meta["precision"]["reason"]
    assert "bf16" in auto.meta["precision"]["reason"]


@pytest.mark.parametrize("strength", ["kinematic", "simulation"])
def test_projected_sampling_is_deterministic(tiny_checkpoint, strength):
    sampler = _sampler(tiny_checkpoint)
    projection = Projection("end2", ProjectionParams(strength=strength))
    a, b = (sampler.sample(["two people dance"], frames=16, steps=5, projection=projection)[0] for _ in range(2))
    assert np.array_equal(a.joints, b.joints)
    assert a.meta["projection"]["strength"] == strength
    steps = a.meta["projection"]["steps"]
    assert [s["step_index"] for s in steps] == [1, 0, 0]  # the last step, then its rigid finish
    assert [s.get("finish", False) for s in steps] == [False, False, True] and steps[2]["method"] == "rigid"
    assert {"penetration_before_m", "penetration_after_m", "mean_displacement_m"} <= set(steps[0])


def test_cli_sample_and_errors(tiny_checkpoint, tmp_path, capsys):
    out = tmp_path / "one.npz"
    assert main(["sample", "two people bow", "--checkpoint", str(tiny_checkpoint), "--frames", "12", "--steps", "3",
                 "--out", str(out)]) == EXIT_OK
    assert load_clip(out).text == "two people bow"
    simulated = tmp_path / "sim.npz"
    assert main(["sample", "two people bow", "--checkpoint", str(tiny_checkpoint), "--frames", "12", "--steps", "3",
                 "--project", "end1", "--strength", "simulation", "--out", str(simulated)]) == EXIT_OK
    assert load_clip(simulated).meta["projection"]["strength"] == "simulation"
    prompts = tmp_path / "prompts.txt"
    prompts.write_text("# a comment\nfirst prompt\n\nsecond prompt\n")
    assert read_prompts_file(prompts) == ["first prompt", "second prompt"]
    folder = tmp_path / "many"
    assert main(["sample", "--batch-file", str(prompts), "--checkpoint", str(tiny_checkpoint), "--frames", "12",
                 "--steps", "3", "--out", str(folder)]) == EXIT_OK
    assert len(list(folder.glob("*.npz"))) == 2
    (tmp_path / "empty.txt").write_text("\n# nothing\n")
    cases = [
        (["sample", "x", "--checkpoint", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "a.npz")], "not found"),
        (["sample", "--batch-file", str(tmp_path / "empty.txt"), "--checkpoint", str(tiny_checkpoint),
          "--out", str(tmp_path / "b")], "no prompts"),
        (["sample", "   ", "--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "c.npz")], "empty"),
        (["sample", "a", "b", "--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "d.npz")], "folder"),
        (["sample", "a", "--checkpoint", str(tiny_checkpoint), "--project", "soon", "--out", str(tmp_path / "e.npz")],
         "--project"),
    ]
    for argv, message in cases:
        assert main(argv) == EXIT_BAD_INPUT
        assert message in capsys.readouterr().err
    assert not (tmp_path / "a.npz").exists() and not (tmp_path / "c.npz").exists()


def test_wrong_text_width_is_refused(tmp_path):
    model = InterDenoiser(preset("tiny", text_dim=100))
    path = tmp_path / "w.pt"
    save_checkpoint(path, model, "minilm", Normalizer(np.zeros(262), np.ones(262)))
    with pytest.raises(IntergenPhysError, match="384-d"):
        Sampler(load_model(path))


def test_shipped_demo_checkpoint_samples(tmp_path):
    path = demo_checkpoint_path()
    assert path.is_file() and path.stat().st_size < 25e6
    clip = Sampler.from_checkpoint().sample(["two people walk toward each other"], frames=30, steps=10)[0]
    assert clip.joints.shape == (2, 30, 22, 3) and np.isfinite(clip.joints).all()
    info = json.loads(json.dumps(clip.meta))["model"]
    assert info["steps"] > 0


def test_cli_samples_from_an_official_layout_checkpoint(tmp_path, capsys, official_layout):
    from official_layout import write_layout_checkpoint

    from intergen_phys.text.base import TextError
    from intergen_phys.text.clip_text import find_bpe_vocab

    try:
        find_bpe_vocab()
    except TextError as err:
        pytest.skip(str(err))
    ckpt = tmp_path / "intergen.ckpt"
    write_layout_checkpoint(ckpt, official_layout)
    np.save(tmp_path / "global_mean.npy", np.zeros(262, dtype=np.float32))
    np.save(tmp_path / "global_std.npy", np.full(262, 0.1, dtype=np.float32))
    out = tmp_path / "official.npz"
    base = ["sample", "two people bow", "--checkpoint", str(ckpt), "--frames", "12", "--steps", "3"]
    assert main(base + ["--out", str(out)]) == EXIT_BAD_INPUT
    assert "global_mean" in capsys.readouterr().err  # the official file carries no normaliser
    assert main(base + ["--mean", str(tmp_path / "global_mean.npy"), "--std", str(tmp_path / "global_std.npy"),
                        "--out", str(out)]) == EXIT_OK
    clip = load_clip(out)
    assert clip.meta["text_encoder"] == "clip" and clip.joints.shape == (2, 12, 22, 3)


def test_cli_options_reach_the_network(tiny_checkpoint, tmp_path, monkeypatch):
    """--bf16, --steps, --guidance and --batch-size as the network sees them (not only labels)."""
    from intergen_phys.model.denoiser import InterDenoiser
    from intergen_phys.sampling import loop

    calls, guidances = [], []
    forward = InterDenoiser.forward

    def spy(self, x, t, cond, mask=None):
        calls.append((x.dtype, next(self.parameters()).dtype, x.shape[0]))
        return forward(self, x, t, cond, mask)

    real_loop = loop.ddim_loop

    def spy_loop(*args, **kwargs):
        guidances.append(kwargs.get("guidance"))
        return real_loop(*args, **kwargs)

    monkeypatch.setattr(InterDenoiser, "forward", spy)
    monkeypatch.setattr("intergen_phys.sampling.sampler.ddim_loop", spy_loop)
    base = ["sample", "a", "b", "c", "--checkpoint", str(tiny_checkpoint), "--frames", "12", "--project", "none"]
    assert main(base + ["--steps", "4", "--guidance", "2.5", "--batch-size", "2", "--out", str(tmp_path / "x")]) == 0
    # 3 prompts in batches of 2 -> 2 network batches per step, 4 steps; guidance runs both halves in one call
    assert len(calls) == 2 * 4 and guidances == [2.5, 2.5]
    assert [c[2] for c in calls] == [4] * 4 + [2] * 4  # prompts x 2: both guidance branches in one batch
    assert {c[:2] for c in calls} == {(torch.float32, torch.float32)}
    calls.clear()
    assert main(base + ["--steps", "3", "--bf16", "--out", str(tmp_path / "y")]) == 0
    assert len(calls) == 3 and {c[:2] for c in calls} == {(torch.bfloat16, torch.bfloat16)}


@pytest.mark.parametrize("guidance", [1.0, 2.0, 3.5])
def test_guidance_mixes_the_conditional_and_unconditional_predictions(guidance):
    """s * cond + (1 - s) * uncond, the unconditional call with a zero text; s = 1 is one plain call."""
    from intergen_phys.sampling.loop import guided_x0

    torch.manual_seed(0)
    model = InterDenoiser(preset("tiny", text_dim=8)).eval()
    with torch.no_grad():
        for p in model.parameters():
            p.normal_(0, 0.05)
        x = torch.randn(2, 6, 2 * model.config.input_dim)
        t = torch.tensor([10, 10])
        cond = torch.randn(2, 8)
        expected = guidance * model(x, t, cond) + (1 - guidance) * model(x, t, torch.zeros_like(cond))
        calls = []
        counted = lambda *args: calls.append(args[0].shape[0]) or model(*args)  # noqa: E731
        np.testing.assert_allclose(guided_x0(counted, x, t, cond, guidance).numpy(), expected.numpy(), atol=1e-5)
    assert calls == ([2] if guidance == 1.0 else [4])  # one call, batched with the unconditional half


def test_fast_means_dpm_solver_in_fewer_steps_and_each_flag_wins(tiny_checkpoint, tmp_path, monkeypatch):
    """--fast: DPM-Solver++(2M) at FAST_STEPS with precision auto; --steps/--solver/--precision override
    it; the solver and its step count reach the loop and the clip's meta; DDIM's counts stay the
    official respacing's."""
    from intergen_phys.model.schedule import FAST_STEPS
    from intergen_phys.sampling import loop

    seen = []
    real_loop = loop.ddim_loop

    def spy_loop(*args, **kwargs):
        seen.append((kwargs.get("solver"), kwargs.get("steps")))
        return real_loop(*args, **kwargs)

    monkeypatch.setattr("intergen_phys.sampling.sampler.ddim_loop", spy_loop)
    # an AVX2 CPU without native bf16, whatever this machine has (auto then takes fp32 untimed)
    monkeypatch.setattr("intergen_phys.sampling.precision.cpu_flags", lambda: frozenset({"avx2", "fma"}))
    base = ["sample", "a", "--checkpoint", str(tiny_checkpoint), "--frames", "12", "--project", "none"]
    assert main(base + ["--fast", "--out", str(tmp_path / "f.npz")]) == EXIT_OK
    meta = load_clip(tmp_path / "f.npz").meta
    assert seen[-1] == ("dpm++2m", FAST_STEPS) and meta["solver"] == "dpm++2m" and meta["steps"] == FAST_STEPS
    assert meta["precision"]["reason"].startswith("auto")  # no native bf16 (flags below): fp32 without timing
    assert main(base + ["--fast", "--steps", "6", "--precision", "fp32", "--out", str(tmp_path / "g.npz")]) == 0
    assert seen[-1] == ("dpm++2m", 6) and load_clip(tmp_path / "g.npz").meta["precision"]["reason"] == "asked for"
    assert main(base + ["--fast", "--solver", "ddim", "--out", str(tmp_path / "h.npz")]) == EXIT_OK
    assert seen[-1] == ("ddim", 50)
    assert main(base + ["--out", str(tmp_path / "i.npz")]) == EXIT_OK and seen[-1] == ("ddim", 50)
    assert main(base + ["--solver", "dpm++2m", "--out", str(tmp_path / "j.npz")]) == 0
    assert seen[-1] == ("dpm++2m", FAST_STEPS)
    # 37 steps: DPM-Solver's log-SNR schedule has them, the official DDIM respacing does not
    assert main(base + ["--solver", "dpm++2m", "--steps", "37", "--out", str(tmp_path / "k.npz")]) == 0
    calls = len(seen)
    assert main(base + ["--steps", "37", "--out", str(tmp_path / "l.npz")]) == EXIT_BAD_INPUT
    assert main(base + ["--solver", "dpm++2m", "--steps", "982", "--out", str(tmp_path / "m.npz")]) == EXIT_BAD_INPUT
    assert len(seen) == calls and not (tmp_path / "l.npz").exists() and not (tmp_path / "m.npz").exists()


def test_dpm_solver_samples_are_deterministic_and_move_with_the_solver(tiny_checkpoint):
    sampler = _sampler(tiny_checkpoint)
    a = sampler.sample(["wave"], frames=16, steps=6, solver="dpm++2m")[0]
    b = sampler.sample(["wave"], frames=16, steps=6, solver="dpm++2m")[0]
    ddim = sampler.sample(["wave"], frames=16, steps=6)[0]
    np.testing.assert_array_equal(a.joints, b.joints)
    assert np.abs(a.joints - ddim.joints).max() > 1e-4 and a.meta["solver"] == "dpm++2m"
    with pytest.raises(IntergenPhysError, match="solver"):
        sampler.sample(["wave"], frames=16, steps=6, solver="heun")


def test_the_time_estimate_counts_the_projection(tiny_checkpoint, monkeypatch):
    """Each strength is timed once on the probe pair and scaled by the frames; the estimate adds
    every scheduled step and the finish per sample, a batch's samples side by side on the
    projection workers."""
    from intergen_phys.physics import project as project_module
    from intergen_phys.sampling import sampler as sampler_module

    timed = []
    monkeypatch.setattr(project_module, "project", lambda joints, fps, params: timed.append(params.strength))
    clock = iter(np.arange(0.0, 1000.0, 1.0))  # every call to the clock 1 s later: each timing reads 1 s
    monkeypatch.setattr(sampler_module.time, "perf_counter", lambda: float(next(clock)))
    seconds = Sampler.projection_seconds
    probe = sampler_module.PROBE_FRAMES
    assert seconds(Projection("end4"), 2 * probe) == 4 * 2 + 2 and timed == ["kinematic", "rigid"]
    assert seconds(Projection("end4", finish="none"), probe) == 4
    assert seconds(Projection("steps:1,10", ProjectionParams(strength="rigid")), probe) == 2  # no finish added
    monkeypatch.undo()

    sampler = Sampler.from_checkpoint(tiny_checkpoint)
    sampler.net = lambda x, t, cond: None  # the network's own timing (about 0 s here) is not the point
    monkeypatch.setattr(Sampler, "projection_seconds", staticmethod(lambda projection, frames, steps=50: 3.0))
    for workers, rounds in ((1, 8), (3, 3), (8, 1)):  # 8 samples in one batch: ceil(8 / workers) rounds
        sampler.projection_workers = workers
        assert sampler.estimate_seconds(8, 20, steps=10) < 0.1
        assert abs(sampler.estimate_seconds(8, 20, steps=10, projection=Projection("end4")) - 3.0 * rounds) < 0.1
    sampler.projection_workers = 2  # a long clip: one sample per batch, 3 windows of 120 frames (30 overlap)
    assert abs(sampler.estimate_seconds(2, 300, steps=10, window=120, overlap=30,
                                        projection=Projection("end4")) - 3.0 * 2 * 3) < 0.1
    # The finish's unprojected chain: the network calls of the steps it runs beside the projected one
    monkeypatch.setattr(Sampler, "projection_seconds", staticmethod(lambda projection, frames, steps=50: 0.0))
    clock = iter(np.arange(0.0, 1000.0, 1.0))  # each network call timed: 1 s
    monkeypatch.setattr(sampler_module.time, "perf_counter", lambda: float(next(clock)))
    assert sampler.estimate_seconds(16, 20, steps=10, batch_size=8) == 2 * 10  # two batches of 10 calls
    assert sampler.estimate_seconds(16, 20, steps=10, batch_size=8, projection=Projection("end4")) == 2 * (10 + 4)
    assert sampler.estimate_seconds(16, 20, steps=10, batch_size=8,
                                    projection=Projection("end4", finish="none")) == 2 * 10
