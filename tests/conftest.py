"""Shared fixtures: paths to ../shared (tests that need it skip with a reason when absent)."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering, before anything imports mujoco

import numpy as np
import pytest

from intergen_phys.data.synthetic import example_pair
from intergen_phys.formats.interhuman import save_raw_motion
from intergen_phys.motion.representation import joints_to_raw

# ../shared beside the clone; INTERGEN_PHYS_SHARED names it when the tests run from a copy (mutation testing)
SHARED = Path(os.environ.get("INTERGEN_PHYS_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))
REFERENCE = SHARED / "reference" / "intergen"
CMU = SHARED / "data" / "cmu"
BANDAI = SHARED / "data" / "bandai"


def need(path: Path) -> Path:
    """``path`` inside ../shared, or the test skips with the reason."""
    if not path.exists():
        pytest.skip(f"{path} is absent: ../shared (reference vectors and real capture) is not beside this clone")
    return path


@pytest.fixture
def reference():
    """``reference(name)`` opens ``../shared/reference/intergen/<name>.npz``."""

    def load(name: str):
        return np.load(need(REFERENCE / f"{name}.npz"), allow_pickle=False)

    return load


@pytest.fixture
def official_layout() -> dict:
    """The official checkpoint layout (``official_checkpoint_layout.json``) as a dict."""
    import json

    return json.loads(need(REFERENCE / "official_checkpoint_layout.json").read_text())


@pytest.fixture
def cmu_dir() -> Path:
    return need(CMU)


@pytest.fixture
def interhuman_root(tmp_path):
    """A small InterHuman folder made from the synthetic example."""
    root = tmp_path / "ih"
    ids = ["1", "2", "3"]
    for k, name in enumerate(ids):
        clip = example_pair(40 + 10 * k)
        save_raw_motion(root / "motions_processed" / "person1" / f"{name}.npy", joints_to_raw(clip.joints[0]))
        save_raw_motion(root / "motions_processed" / "person2" / f"{name}.npy", joints_to_raw(clip.joints[1]))
        (root / "annots").mkdir(exist_ok=True)
        (root / "annots" / f"{name}.txt").write_text("the left one waves\nthey meet\n")
    (root / "split").mkdir()
    (root / "split" / "train.txt").write_text("1\n2\n3\n4\n")
    (root / "ignore_list.txt").write_text("3\n")
    return root


def write_tiny_checkpoint(path: Path, info: dict | None = None) -> Path:
    """A tiny random denoiser checkpoint (32-d text) with a flat normaliser at ``path``: sampling
    without the model's cost (``info``: the checkpoint's info, e.g. ``max_length``)."""
    import torch

    from intergen_phys.model.checkpoint import save_checkpoint
    from intergen_phys.model.denoiser import InterDenoiser, preset
    from intergen_phys.motion.normalizer import Normalizer

    torch.manual_seed(0)
    model = InterDenoiser(preset("tiny", text_dim=32))
    with torch.no_grad():
        for p in model.parameters():
            p.normal_(0, 0.05)
    save_checkpoint(path, model, "tiny", Normalizer(np.zeros(262), np.full(262, 0.1)), info=info)
    return path


@pytest.fixture
def tiny_checkpoint(tmp_path):
    """:func:`write_tiny_checkpoint` in the test's folder."""
    return write_tiny_checkpoint(tmp_path / "tiny.pt")


@pytest.fixture
def recorded_pools(monkeypatch):
    """The worker count of every process pool started (:mod:`intergen_phys.workers`) during the
    test, in order: a pool that runs records itself, a serial path records nothing."""
    from concurrent.futures import ProcessPoolExecutor

    from intergen_phys import workers

    pools: list[int] = []

    class Recording(ProcessPoolExecutor):
        def __init__(self, *args, **kwargs):
            pools.append(kwargs["max_workers"])
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(workers, "ProcessPoolExecutor", Recording)
    return pools
