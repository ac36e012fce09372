"""The parity tolerances (tests/numeric.py) still fail the bugs the parity tests exist for.

Each test plants one bug into a real computation on the official reference inputs and checks that
the comparison the parity test makes would fail. The LayerNorm eps plant lives beside the denoiser
parity test (tests/test_model_parity.py::test_tolerances_catch_a_wrong_layernorm_eps).
"""

import numpy as np
import pytest
import torch
from numeric import LOSS_REL, REPRESENTATION_REL, RO_REL, assert_close, exceeds, max_difference

from intergen_phys.model.losses import official_losses
from intergen_phys.motion import processing

pytestmark = pytest.mark.parity


def _losses(ref, mean, std, mask):
    return official_losses(torch.from_numpy(ref["prediction"]), torch.from_numpy(ref["target"]), mask,
                           torch.from_numpy(ref["cfgA/t"]), mean, std, t_bar=int(ref["t_bar"]), mode="official")


def test_a_loss_mask_from_the_wrong_item_is_caught(reference):
    """The reference batch's two persons share one frame mask, so a person-for-person swap cannot
    show on it (tests/test_losses.py's fixed-mode test plants that one on its own mask); a mask taken
    from the other item of the batch (40 valid frames instead of 30) must fail every per-person term."""
    ref, norm = reference("losses"), reference("normalizer")
    mask = torch.from_numpy(ref["mask"])
    wrong = _losses(ref, norm["mean"], norm["std"], mask.roll(1, dims=0))
    for name in ("VEL_A", "BL_A", "VEL_B", "BL_B", "simple"):
        want = float(ref[f"cfgA/loss/{name}"])
        assert exceeds(float(wrong[name]), want, LOSS_REL), name
    right = _losses(ref, norm["mean"], norm["std"], mask)
    for name in ("VEL_A", "BL_A", "VEL_B", "BL_B", "simple", "RO"):  # and the unplanted one passes
        assert not exceeds(float(right[name]), float(ref[f"cfgA/loss/{name}"]), RO_REL if name == "RO" else LOSS_REL)


def test_a_velocity_sign_flip_is_caught(reference, monkeypatch):
    """Velocities computed as pos[t] - pos[t+1] instead of pos[t+1] - pos[t]."""
    ref = reference("representation")
    honest = processing.assemble_features

    def flipped(*args, **kwargs):
        features = honest(*args, **kwargs).copy()
        features[:, 66:132] *= -1
        return features

    monkeypatch.setattr(processing, "assemble_features", flipped)
    data, _, _ = processing.process_motion(ref["person1_motion"])
    want = ref["person1_data"]
    scale = float(np.abs(want[:, :66]).max())
    assert exceeds(data[:, 66:132], want[:, 66:132], REPRESENTATION_REL, scale)
    assert not exceeds(data[:, :66], want[:, :66], REPRESENTATION_REL)  # the positions were not planted


def test_the_comparison_counts_relative_to_the_scale(monkeypatch):
    """``assert_close`` compares max|diff| with ``rel * max|want|`` (both sides of the bound)."""
    monkeypatch.delenv("INTERGEN_PHYS_SPREAD_LOG", raising=False)  # not a kernel-path figure
    want = np.array([10.0, -2.0, 0.0])
    assert max_difference(want + [0, 0, 1e-3], want) == pytest.approx((1e-3, 1e-4))
    assert_close("unit/inside", want + [0, 0, 0.9e-3], want, 1e-4)
    with pytest.raises(AssertionError, match="unit/outside"):
        assert_close("unit/outside", want + [0, 0, 1.1e-3], want, 1e-4)
    with pytest.raises(AssertionError, match="shape"):
        assert_close("unit/shape", want[:2], want, 1.0)
    assert exceeds(want + [0, 0, 2e-3], want, 1e-4, scale=10.0) and not exceeds(want, want, 0.0)
