"""Per-person feature normaliser: ``(x - mean) / std`` over the 262 dims.

Statistics are computed from a dataset and saved with it (``normalizer.npz``), or
loaded from the official ``global_mean.npy`` / ``global_std.npy`` a user points to.
Applied to each person separately (arrays ending in ``(..., 262)``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from intergen_phys.errors import DatasetError
from intergen_phys.fileio import atomic_savez
from intergen_phys.motion.layout import FEATURE_DIM

#: A std below this (a constant dim, e.g. a contact never set in a small dataset) is
#: replaced by 1 so that normalising never divides by ~0.
MIN_STD = 1e-4


def _load_vector(path: Path, what: str) -> np.ndarray:
    from intergen_phys.fileio import load_numpy

    if not Path(path).exists():
        raise DatasetError(f"{what} file not found", path)
    arr = load_numpy(path, f"{what} (.npy array of {FEATURE_DIM} values)", DatasetError)
    if isinstance(arr, np.lib.npyio.NpzFile):
        raise DatasetError(f"{what} must be a .npy array, got an .npz archive", path)
    arr = np.asarray(arr, dtype=np.float32).reshape(-1)
    if arr.shape != (FEATURE_DIM,):
        raise DatasetError(f"{what} must hold {FEATURE_DIM} values, got {arr.size}", path)
    if not np.isfinite(arr).all():
        raise DatasetError(f"{what} contains NaN or Inf", path)
    return arr


@dataclass(frozen=True)
class Normalizer:
    """Feature statistics, both ``(262,)`` float32."""

    mean: np.ndarray
    std: np.ndarray

    def __post_init__(self) -> None:
        for name in ("mean", "std"):
            value = np.asarray(getattr(self, name), dtype=np.float32).reshape(-1)
            if value.shape != (FEATURE_DIM,):
                raise DatasetError(f"normaliser {name} must have {FEATURE_DIM} values, got {value.shape}")
            object.__setattr__(self, name, value)
        if (self.std <= 0).any():
            raise DatasetError("normaliser std must be positive")

    def normalize(self, features):
        """``(x - mean) / std`` for numpy arrays or torch tensors ending in 262."""
        return (features - self._like(self.mean, features)) / self._like(self.std, features)

    def denormalize(self, features):
        """``x * std + mean``, the inverse of :meth:`normalize`."""
        return features * self._like(self.std, features) + self._like(self.mean, features)

    @staticmethod
    def _like(value: np.ndarray, ref):
        if isinstance(ref, np.ndarray):
            return value
        import torch

        return torch.as_tensor(value, dtype=ref.dtype, device=ref.device)

    @classmethod
    def fit(cls, features: list[np.ndarray]) -> Normalizer:
        """Statistics over every frame of every array ``(T, 262)`` or ``(T, 2, 262)`` given."""
        if not features:
            raise DatasetError("cannot fit a normaliser on no data")
        stacked = np.concatenate([np.asarray(f, dtype=np.float64).reshape(-1, FEATURE_DIM) for f in features])
        std = stacked.std(axis=0)
        std[std < MIN_STD] = 1.0
        return cls(stacked.mean(axis=0), std)

    @classmethod
    def load(cls, path: str | Path) -> Normalizer:
        """Read a ``normalizer.npz`` written by :meth:`save`."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(data["mean"], data["std"])
        except FileNotFoundError:
            raise DatasetError("normaliser file not found", path) from None
        except (KeyError, ValueError, OSError) as err:
            raise DatasetError(f"not a normaliser file: {err}", path) from None

    @classmethod
    def load_official(cls, mean_path: str | Path, std_path: str | Path) -> Normalizer:
        """Read the official ``global_mean.npy`` and ``global_std.npy``."""
        return cls(_load_vector(Path(mean_path), "mean"), _load_vector(Path(std_path), "std"))

    def save(self, path: str | Path) -> None:
        """Write ``mean``/``std`` to an ``.npz`` atomically."""
        atomic_savez(Path(path), mean=self.mean, std=self.std)

