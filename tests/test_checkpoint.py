"""Checkpoints: the official Lightning layout (tiny shapes) and the project's own format."""

import os

import numpy as np
import pytest
import torch
from official_layout import SHRUNK_CONFIG, TINY, random_denoiser, write_layout_checkpoint

from intergen_phys.model.checkpoint import CheckpointError, load_model, save_checkpoint
from intergen_phys.model.denoiser import preset
from intergen_phys.motion.normalizer import Normalizer


def _inputs(text_dim, b=2, t=12):
    g = torch.Generator().manual_seed(0)
    return (torch.randn(b, t, 524, generator=g), torch.tensor([5, 700]), torch.randn(b, text_dim, generator=g))


def test_every_key_of_the_official_layout_loads(tmp_path, official_layout):
    path = tmp_path / "intergen.ckpt"
    state = write_layout_checkpoint(path, official_layout)
    assert len(state) == 346  # the layout's entries, in its order
    loaded = load_model(path)
    assert loaded.text_encoder == "clip"
    for field in ("latent_dim", "ff_size", "num_layers", "text_dim"):
        assert getattr(loaded.config, field) == getattr(SHRUNK_CONFIG, field), field
    denoiser = loaded.model.state_dict()
    used = 0
    for entry in official_layout["state_dict"]:
        key = entry["checkpoint_key"]
        if entry["group"] in ("denoiser", "buffers"):
            ours = key.removeprefix("model.decoder.")
            assert torch.equal(denoiser[ours], state[key]), key  # each tensor landed where the layout says
            used += 1
    clip_keys = [e["model_key"] for e in official_layout["state_dict"]
                 if e["group"] in ("clip_text_frozen", "text_adapter")]
    assert used + len(clip_keys) == 346 and len(loaded.clip_state) == len(clip_keys)
    assert sorted(map(torch.Tensor.numel, loaded.clip_state.values())) == \
        sorted(state["model." + k].numel() for k in clip_keys)


def test_official_layout_with_stray_or_missing_keys_is_refused(tmp_path, official_layout):
    path = tmp_path / "intergen.ckpt"
    write_layout_checkpoint(path, official_layout)
    data = torch.load(path, weights_only=False)
    data["state_dict"]["model.decoder.extra.weight"] = torch.zeros(1)
    torch.save(data, path)
    with pytest.raises(CheckpointError, match="neither the denoiser"):
        load_model(path)
    del data["state_dict"]["model.decoder.extra.weight"]
    del data["state_dict"]["model.decoder.net.blocks.7.ffn.linear2.bias"]
    torch.save(data, path)
    with pytest.raises(CheckpointError, match="blocks.7.ffn.linear2.bias"):
        load_model(path)


def test_project_checkpoint_round_trip(tmp_path):
    model = random_denoiser()
    norm = Normalizer(np.zeros(262), np.ones(262))
    path = tmp_path / "m.pt"
    save_checkpoint(path, model, "tiny", norm, info={"steps": 3})
    loaded = load_model(path)
    x, t, cond = _inputs(TINY.text_dim)
    with torch.no_grad():
        assert torch.equal(loaded.model(x, t, cond), model(x, t, cond))
    assert loaded.text_encoder == "tiny" and loaded.info == {"steps": 3}
    half = tmp_path / "h.pt"
    save_checkpoint(half, model, "tiny", norm, weights_dtype=torch.float16)
    assert half.stat().st_size < 0.6 * path.stat().st_size
    with torch.no_grad():
        # fp16 weights: each rounded by <= 2**-11 = 4.9e-4 relative; a tiny network's outputs of order 1
        # move by ~sqrt(fan-in) times that per layer: 1e-2 (an unconverted or garbled load differs by ~1)
        assert torch.allclose(load_model(half).model(x, t, cond), model(x, t, cond), atol=1e-2)


def test_bad_checkpoints_give_one_line_errors(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        load_model(tmp_path / "absent.ckpt")
    corrupt = tmp_path / "corrupt.ckpt"
    corrupt.write_bytes(b"\x00not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt.ckpt"):
        load_model(corrupt)
    evil = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "x": os.system}, evil)  # a reference to code, not data
    with pytest.raises(CheckpointError, match="refused"):
        load_model(evil)
    other = tmp_path / "other.ckpt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CheckpointError, match="not an intergen-phys checkpoint"):
        load_model(other)
    mismatched = tmp_path / "mismatched.pt"
    model = random_denoiser()
    save_checkpoint(mismatched, model, "tiny", Normalizer(np.zeros(262), np.ones(262)))
    data = torch.load(mismatched, weights_only=True)
    data["config"] = preset("tiny").to_dict()
    torch.save(data, mismatched)
    with pytest.raises(CheckpointError, match="do not match the config"):
        load_model(mismatched)
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(CheckpointError, match="empty"):
        load_model(empty)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(mismatched.read_bytes()[: mismatched.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="truncated.pt.*not a PyTorch checkpoint"):
        load_model(truncated)
