"""Parity of the denoiser, schedule and DDIM with the official reference vectors."""

import numpy as np
import pytest
import torch
from numeric import DDIM_REL, DENOISER_REL, SCHEDULE_REL, assert_close, exceeds

from intergen_phys.errors import IntergenPhysError
from intergen_phys.model.checkpoint import load_official_denoiser
from intergen_phys.model.denoiser import PRESETS, DenoiserConfig, InterDenoiser, preset
from intergen_phys.model.diffusion import Schedule, cosine_betas, q_sample
from intergen_phys.sampling.loop import ddim_loop

# Tolerances (derived in tests/numeric.py) are relative to max|want|; the LayerNorm test below shows
# they still fail an eps of 1e-5 (torch's default) instead of the official 1e-6.

TINY_OFFICIAL = DenoiserConfig(latent_dim=64, ff_size=128, num_layers=2, num_heads=4, dropout=0.0, text_dim=768)


@pytest.fixture
def official_tiny(reference):
    ref = reference("denoiser")
    state = {k[len("param/"):]: torch.from_numpy(ref[k]) for k in ref.files if k.startswith("param/")}
    model = InterDenoiser(TINY_OFFICIAL).eval()
    load_official_denoiser(model, state)
    return model, ref


@pytest.mark.parity
def test_denoiser_matches_official(official_tiny):
    model, ref = official_tiny
    with torch.no_grad():
        args = [torch.from_numpy(ref[k]) for k in ("x", "timesteps", "cond")]
        out = model(*args, torch.from_numpy(ref["mask"]))
        out_none = model(*args)
    assert_close("denoiser/out", out.numpy(), ref["out"], DENOISER_REL)
    assert_close("denoiser/out_mask_none", out_none.numpy(), ref["out_mask_none"], DENOISER_REL)


def test_official_prefixes_and_mismatches(official_tiny):
    model, ref = official_tiny
    state = {"model.decoder.net." + k[len("param/"):]: torch.from_numpy(ref[k])
             for k in ref.files if k.startswith("param/")}
    state["model.token_embedding.weight"] = torch.zeros(3, 768)  # CLIP keys are not the denoiser's
    load_official_denoiser(InterDenoiser(TINY_OFFICIAL), state)
    with pytest.raises(IntergenPhysError, match="missing"):
        load_official_denoiser(InterDenoiser(TINY_OFFICIAL), {"motion_embed.weight": torch.zeros(64, 262)})
    with pytest.raises(IntergenPhysError, match="shape"):
        load_official_denoiser(InterDenoiser(preset("tiny", text_dim=384, num_heads=4)), state)


@pytest.mark.parity
def test_schedule_matches_official(reference):
    ref = reference("schedule")
    assert_close("schedule/betas", cosine_betas(), ref["betas"], SCHEDULE_REL)
    full, ddim = Schedule.build(), Schedule.build(50)
    assert_close("schedule/alphas_cumprod", full.alphas_cumprod, ref["alphas_cumprod"], SCHEDULE_REL)
    assert_close("schedule/posterior_variance", full.posterior_variance, ref["posterior_variance"], SCHEDULE_REL)
    np.testing.assert_array_equal(ddim.timesteps, ref["respaced_timesteps"])  # integers
    assert_close("schedule/respaced_betas", ddim.betas, ref["respaced_betas"], SCHEDULE_REL)
    assert_close("schedule/respaced_alphas_cumprod_prev", ddim.alphas_cumprod_prev,
                 ref["respaced_alphas_cumprod_prev"], SCHEDULE_REL)
    assert_close("schedule/respaced_posterior_variance", ddim.posterior_variance,
                 ref["respaced_posterior_variance"], SCHEDULE_REL)


@pytest.mark.parity
def test_ddim_cfg_matches_official(official_tiny, reference):
    model, _ = official_tiny
    ref = reference("ddim")
    seen = []
    hook = lambda x0, step, t: (seen.append(t), x0)[1]  # noqa: E731
    out = ddim_loop(model, torch.from_numpy(ref["cond"]), torch.from_numpy(ref["noise"]), steps=50,
                    guidance=float(ref["cfg_scale"]), projection=hook)
    assert_close("ddim/final", out.numpy(), ref["final"], DDIM_REL)
    assert seen == ref["model_timesteps"].tolist()


def _wrong_layernorm_eps(model):
    for module in model.modules():
        if isinstance(module, torch.nn.LayerNorm):
            module.eps = 1e-5  # the official AdaLN uses 1e-6; 1e-5 is torch's default


@pytest.mark.parity
def test_tolerances_catch_a_wrong_layernorm_eps(official_tiny, reference):
    model, ref = official_tiny
    _wrong_layernorm_eps(model)
    with torch.no_grad():
        out = model(*[torch.from_numpy(ref[k]) for k in ("x", "timesteps", "cond", "mask")])
    assert exceeds(out.numpy(), ref["out"], DENOISER_REL)
    ddim = reference("ddim")
    final = ddim_loop(model, torch.from_numpy(ddim["cond"]), torch.from_numpy(ddim["noise"]), steps=50,
                      guidance=float(ddim["cfg_scale"]))
    assert exceeds(final.numpy(), ddim["final"], DDIM_REL)


def test_inpaint_holds_known_values(official_tiny):
    model, _ = official_tiny
    noise = torch.randn(1, 10, 524, generator=torch.Generator().manual_seed(0))
    known = torch.zeros_like(noise)
    where = torch.zeros_like(noise)
    where[..., :262] = 1.0  # hold person 1: person-to-person generation
    out = ddim_loop(model, torch.zeros(1, 768), noise, steps=5, inpaint=(known, where))
    assert torch.equal(out[..., :262], known[..., :262])


def test_q_sample_and_presets():
    x0 = torch.ones(2, 3, 4)
    noise = torch.zeros_like(x0)
    out = q_sample(x0, torch.tensor([0, 999]), noise)
    assert out[0].mean() > 0.99 and out[1].abs().max() < 0.01
    counts = {name: InterDenoiser(cfg).num_parameters() for name, cfg in PRESETS.items()}
    assert counts["paper"] == 171_352_326  # the official denoiser's numel (CHECKPOINT_README)
    assert counts["tiny"] < counts["small"] < counts["paper"]


def test_bad_model_inputs():
    model = InterDenoiser(preset("tiny"))
    with pytest.raises(IntergenPhysError, match="text_dim"):
        model(torch.zeros(1, 4, 524), torch.zeros(1, dtype=torch.long), torch.zeros(1, 768))
    with pytest.raises(IntergenPhysError, match="524"):
        model(torch.zeros(1, 4, 262), torch.zeros(1, dtype=torch.long), torch.zeros(1, 384))
    with pytest.raises(IntergenPhysError, match="presets"):
        preset("huge")


def test_ablation_variants_run():
    for overrides in ({"mutual": "concat"}, {"share_weights": False}):
        model = InterDenoiser(preset("tiny", **overrides))
        out = model(torch.randn(2, 6, 524), torch.tensor([1, 500]), torch.randn(2, 384), torch.ones(2, 6, 2))
        assert out.shape == (2, 6, 524)
