"""Shared fixtures: paths to ../shared (tests that need it skip with a reason when absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
REFERENCE = SHARED / "reference" / "intergen"
CMU = SHARED / "data" / "cmu"


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"{path} is absent: ../shared (reference vectors and CMU data) is not beside this clone")
    return path


@pytest.fixture
def reference():
    """``reference(name)`` opens ``../shared/reference/intergen/<name>.npz``."""

    def load(name: str):
        return np.load(_need(REFERENCE / f"{name}.npz"), allow_pickle=False)

    return load


@pytest.fixture
def cmu_dir() -> Path:
    return _need(CMU)
