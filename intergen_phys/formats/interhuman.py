"""InterHuman files: ``motions_processed/person{1,2}/N.npy`` and ``annots/N.txt``.

A processed file is ``(T, C)`` float, Z-up, 30 fps. The official loader takes columns
``[0:66]`` (22 joint positions) and ``[186:312]`` (21 x 6D rotations) when ``C >= 312``;
a file of exactly 192 columns is taken as already in that raw layout.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from intergen_phys.errors import FormatError
from intergen_phys.motion.layout import RAW_DIM

FULL_LAYOUT_MIN_COLUMNS = 312


def load_raw_motion(path: str | Path) -> np.ndarray:
    """Raw motion ``(T, 192)`` float32 (Z-up) from an InterHuman processed ``.npy``."""
    from intergen_phys.fileio import load_numpy

    path = Path(path)
    if not path.exists():
        raise FormatError("no such InterHuman motion file", path)
    arr = load_numpy(path, "an InterHuman motion (.npy array)", FormatError)
    if not isinstance(arr, np.ndarray) or arr.ndim != 2:
        raise FormatError(f"InterHuman motion must be a 2-D array, got shape {getattr(arr, 'shape', None)}", path)
    if arr.shape[1] == RAW_DIM:
        raw = arr
    elif arr.shape[1] >= FULL_LAYOUT_MIN_COLUMNS:
        raw = np.concatenate([arr[:, :66], arr[:, 186:312]], axis=1)
    else:
        raise FormatError(
            f"InterHuman motion needs {RAW_DIM} or >= {FULL_LAYOUT_MIN_COLUMNS} columns, got {arr.shape[1]}", path
        )
    raw = raw.astype(np.float32)
    if raw.shape[0] < 2:
        raise FormatError(f"InterHuman motion needs at least 2 frames, got {raw.shape[0]}", path)
    if not np.isfinite(raw).all():
        raise FormatError("InterHuman motion contains NaN or Inf", path)
    return raw


def load_annotation(path: str | Path) -> list[str]:
    """The non-empty lines of an ``annots/N.txt`` (one description per line)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise FormatError("no such annotation file", path) from None
    except (UnicodeDecodeError, OSError) as err:
        raise FormatError(f"cannot read annotation: {err}", path) from None
    texts = [ln.strip() for ln in lines if ln.strip()]
    if not texts:
        raise FormatError("annotation file is empty", path)
    return texts


def pair_paths(person1: str | Path) -> tuple[Path, Path, Path]:
    """``(person1.npy, person2.npy, annots/N.txt)`` from a ``motions_processed/person1/N.npy`` path."""
    person1 = Path(person1)
    if person1.parent.name != "person1" or person1.parent.parent.name != "motions_processed":
        raise FormatError("expected a path like .../motions_processed/person1/N.npy", person1)
    root = person1.parent.parent.parent
    return person1, person1.parent.parent / "person2" / person1.name, root / "annots" / f"{person1.stem}.txt"


def save_raw_motion(path: str | Path, raw: np.ndarray) -> None:
    """Write raw ``(T, 192)`` motion in the full InterHuman column layout ``(T, 312)``.

    Columns 66:186 (the 40 hand/extra joint positions of the real data) are zeros; the
    official loader ignores them.
    """
    from intergen_phys.fileio import atomic_save_npy

    frames = raw.shape[0]
    full = np.zeros((frames, FULL_LAYOUT_MIN_COLUMNS), dtype=np.float32)
    full[:, :66] = raw[:, :66]
    full[:, 186:312] = raw[:, 66:]
    atomic_save_npy(path, full)
