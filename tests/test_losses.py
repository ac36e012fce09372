"""Loss parity with the official reference (losses.npz) and the fixed mode's corrections."""

import numpy as np
import pytest
import torch
from numeric import DENOISER_REL, LOSS_REL, RO_REL, TRAINING_LOSS_REL, TRAINING_SMALL_TERM_REL, assert_close

from intergen_phys.errors import ParameterError
from intergen_phys.model.checkpoint import load_official_denoiser
from intergen_phys.model.denoiser import DenoiserConfig, InterDenoiser
from intergen_phys.model.losses import official_losses

TERMS = ["VEL_A", "BL_A", "FC_A", "A", "VEL_B", "BL_B", "FC_B", "B", "simple", "DM", "JA", "RO", "total"]


@pytest.fixture
def case(reference):
    ref = reference("losses")
    norm = reference("normalizer")
    return ref, norm["mean"], norm["std"]


@pytest.mark.parity
@pytest.mark.parametrize("cfg", ["cfgA", "cfgB"])
def test_official_mode_matches_reference(case, cfg):
    ref, mean, std = case
    got = official_losses(torch.from_numpy(ref["prediction"]), torch.from_numpy(ref["target"]),
                          torch.from_numpy(ref["mask"]), torch.from_numpy(ref[f"{cfg}/t"]), mean, std,
                          t_bar=int(ref["t_bar"]), mode="official")
    for name in TERMS + ["inter_total"]:
        # tests/numeric.py derives both: a mean over 42k float32 terms (LOSS_REL), RO a near-cancellation
        assert_close(f"losses/{cfg}/{name}", float(got[name]), float(ref[f"{cfg}/loss/{name}"]),
                     RO_REL if name == "RO" else LOSS_REL)


@pytest.mark.parity
def test_full_training_path_matches_reference(case, reference):
    """Network on x_t = q_sample(target, noise, t), losses on its output (the official training step)."""
    ref, mean, std = case
    den = reference("denoiser")
    model = InterDenoiser(DenoiserConfig(latent_dim=64, ff_size=128, num_layers=2, num_heads=4, dropout=0.0,
                                         text_dim=768)).eval()
    load_official_denoiser(model, {k[6:]: torch.from_numpy(den[k]) for k in den.files if k.startswith("param/")})
    from intergen_phys.model.diffusion import q_sample
    target = torch.from_numpy(ref["target"])
    b, t = target.shape[:2]
    x_t = q_sample(target.reshape(b, t, -1), torch.from_numpy(ref["full/t"]), torch.from_numpy(ref["full/noise"]))
    # bit for bit: q_sample is element-wise (a * x0 + b * noise), the same rounding on any kernel path
    np.testing.assert_array_equal(x_t.numpy(), ref["full/x_t"])
    with torch.no_grad():
        out = model(x_t, torch.from_numpy(ref["full/t"]), torch.from_numpy(ref["full/cond"]),
                    torch.from_numpy(ref["mask"]))
    assert_close("losses/full/model_output", out.numpy(), ref["full/model_output"], DENOISER_REL)
    got = official_losses(out.reshape(b, t, 2, 262), target, torch.from_numpy(ref["mask"]),
                          torch.from_numpy(ref["full/t"]), mean, std, mode="official")
    for name in TERMS:  # the network's error carried into the losses (tests/numeric.py)
        small = name == "RO" or name.startswith("FC")
        assert_close(f"losses/full/{name}", float(got[name]), float(ref[f"full/loss/{name}"]),
                     TRAINING_SMALL_TERM_REL if small else TRAINING_LOSS_REL)


def test_fixed_mode_corrects_the_quirks(case):
    ref, mean, std = case
    args = [torch.from_numpy(ref[k]) for k in ("prediction", "target", "mask")]
    late = torch.tensor([900, 900])  # both samples beyond t_bar
    fixed = official_losses(*args, late, mean, std, mode="fixed")
    official = official_losses(*args, late, mean, std, mode="official")
    for name in ["RO", "DM", "JA", "A", "B"]:
        assert float(fixed[name]) == 0.0, name
    assert float(fixed["simple"]) == pytest.approx(float(official["simple"]))
    # With one sample inside t_bar, the official RO still averages over both samples.
    mixed = official_losses(*args, torch.tensor([100, 900]), mean, std, mode="official")
    both = official_losses(*args, torch.tensor([100, 100]), mean, std, mode="official")
    assert float(mixed["RO"]) == pytest.approx(float(both["RO"]), rel=1e-5)
    fixed_first = official_losses(*args, torch.tensor([100, 900]), mean, std, mode="fixed")
    only_first = official_losses(args[0][:1], args[1][:1], args[2][:1], torch.tensor([100]), mean, std, mode="fixed")
    assert float(fixed_first["RO"]) == pytest.approx(float(only_first["RO"]), rel=1e-5)
    # Padding leak: a prediction exact on the valid frames but wrong in the padding. The official
    # velocity and foot terms count the step into the first padded frame; the fixed ones do not.
    pred, tgt, mask = (a.clone() for a in args)
    pred[0, :30] = tgt[0, :30]
    pred[1] = tgt[1]
    t = torch.tensor([100, 100])
    assert float(official_losses(pred, tgt, mask, t, mean, std, mode="official")["VEL_A"]) > 0
    assert float(official_losses(pred, tgt, mask, t, mean, std, mode="fixed")["VEL_A"]) == 0
    # Person B's own mask: padding B beyond frame 20 hides its errors there in fixed mode only.
    pred, mask = tgt.clone(), mask.clone()
    pred[1, 20:, 1] += 0.5
    mask[1, 20:, 1] = 0
    assert float(official_losses(pred, tgt, mask, t, mean, std, mode="official")["BL_B"]) > 0
    assert float(official_losses(pred, tgt, mask, t, mean, std, mode="fixed")["BL_B"]) == 0


def test_perfect_prediction_has_zero_geometric_loss(case):
    ref, mean, std = case
    target = torch.from_numpy(ref["target"])
    got = official_losses(target, target, torch.from_numpy(ref["mask"]), torch.tensor([0, 0]), mean, std)
    for name in ["simple", "DM", "RO", "VEL_A", "BL_A", "VEL_B", "BL_B"]:
        assert float(got[name]) == pytest.approx(0.0, abs=1e-10), name


def test_loss_shapes_are_checked(case):
    _, mean, std = case
    with pytest.raises(ParameterError, match=r"\(B, T, 2, 262\)"):
        official_losses(torch.zeros(1, 4, 262), torch.zeros(1, 4, 262), torch.ones(1, 4, 2), torch.zeros(1), mean, std)
    with pytest.raises(ParameterError, match="mode"):
        official_losses(torch.zeros(1, 4, 2, 262), torch.zeros(1, 4, 2, 262), torch.ones(1, 4, 2), torch.zeros(1),
                        mean, std, mode="paper")


def test_fixed_mode_survives_persons_facing_exactly_opposite(case):
    """Two persons facing exactly opposite ways: the official RO is NaN, the fixed one is finite."""
    ref, mean, std = case
    target = torch.from_numpy(ref["target"]).clone()
    metres = target * torch.from_numpy(std) + torch.from_numpy(mean)
    joints = metres[..., :66].reshape(2, 40, 2, 22, 3)
    joints[:, :, 1] = joints[:, :, 0] * torch.tensor([-1.0, 1.0, -1.0])  # person 2 = person 1 turned 180 deg
    metres[..., :66] = joints.reshape(2, 40, 2, 66)
    target = (metres - torch.from_numpy(mean)) / torch.from_numpy(std)
    args = (target + 0.01, target, torch.from_numpy(ref["mask"]), torch.tensor([100, 100]), mean, std)
    assert torch.isnan(official_losses(*args, mode="official")["RO"])
    assert torch.isfinite(official_losses(*args, mode="fixed")["total"])
