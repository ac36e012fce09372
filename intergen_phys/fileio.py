"""Atomic writes: every output goes to a temp file in the target folder, then is renamed.

A crash or a bad item never leaves a half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np

from intergen_phys.errors import ParameterError

_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "wb") -> Iterator[IO]:
    """Open a temp file beside ``path``; on a clean exit rename it onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as handle:
            yield handle
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_savez(path: str | Path, **arrays: np.ndarray) -> None:
    """``np.savez`` written atomically."""
    with atomic_open(path, "wb") as handle:
        np.savez(handle, **arrays)


def atomic_save_npy(path: str | Path, array: np.ndarray) -> None:
    """``np.save`` written atomically."""
    with atomic_open(path, "wb") as handle:
        np.save(handle, array, allow_pickle=False)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write a text file atomically (UTF-8)."""
    with atomic_open(path, "w") as handle:
        handle.write(text)


def read_option_text(path: str | Path, option: str) -> str:
    """The UTF-8 text of a file named by a command-line ``option`` (``--targets``, ``--timeline``),
    or one :class:`ParameterError` naming the option, the file and the problem."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError(option, "file not found", Path(path)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ParameterError(option, f"unreadable ({err})", Path(path)) from None


#: The first bytes of the file kinds a user may hand over where NumPy data is expected.
_NPZ_MAGIC, _NPY_MAGIC = b"PK\x03\x04", b"\x93NUMPY"


def file_kind(path: str | Path) -> str:
    """What a file looks like from its first bytes: ``npz``, ``npy``, ``bvh``, ``empty``, ``text``
    or ``binary`` (for error messages that say what was given)."""
    with open(path, "rb") as handle:
        head = handle.read(512)
    if not head:
        return "empty"
    if head.startswith(_NPZ_MAGIC):
        return "npz"
    if head.startswith(_NPY_MAGIC):
        return "npy"
    if head.lstrip().upper().startswith(b"HIERARCHY"):
        return "bvh"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return "binary"
    return "text"


_DESCRIBED = {"npz": "an .npz archive", "npy": "a .npy array", "bvh": "a BVH motion file", "empty": "an empty file",
              "text": "a text file", "binary": "a binary file that is not NumPy data"}


def load_numpy(path: str | Path, expected: str, error: type[Exception]):
    """``np.load(path, allow_pickle=False)`` with every failure one ``error(message, path)`` that says
    what the file is and what was ``expected`` (e.g. ``"a clip (.npz archive)"``), never numpy's own
    advice to load pickled data unsafely."""
    path = Path(path)
    if not path.is_file():
        raise error(f"no such file (expected {expected})", path)
    kind = file_kind(path)
    if kind not in ("npz", "npy"):
        raise error(f"this is {_DESCRIBED[kind]}, not NumPy data: expected {expected}", path)
    try:
        return np.load(path, allow_pickle=False)
    except ValueError as err:
        if "allow_pickle" in str(err) or "pickle" in str(err).lower():
            raise error(f"holds pickled Python objects, which are never loaded (files are data, not code): "
                        f"expected {expected}", path) from None
        raise error(f"corrupt or unreadable NumPy file ({err}): expected {expected}", path) from None
    except (OSError, EOFError, zipfile.BadZipFile) as err:
        raise error(f"corrupt or unreadable NumPy file ({type(err).__name__}: {err}): expected {expected}",
                    path) from None
