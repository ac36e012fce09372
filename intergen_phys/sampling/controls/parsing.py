"""Controls from the command line's text and files: ``D@A:B``, frame lists, target tables.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from intergen_phys.errors import ParameterError
from intergen_phys.fileio import read_option_text
from intergen_phys.sampling.controls.specs import Approach, PelvisTarget


def parse_approach(text: str) -> Approach:
    """``"D@A:B"`` (e.g. ``0.4@60:120``): pelvises D m apart from frame A to B."""
    try:
        distance, frames = text.split("@")
        start, end = frames.split(":")
        return Approach(float(distance), int(start), int(end))
    except ValueError:
        raise ParameterError("approach", f"must look like D@A:B (e.g. 0.4@60:120), got {text!r}") from None


def parse_frames(text: str) -> tuple[int, ...]:
    """``"0,45,90"`` -> ``(0, 45, 90)``."""
    try:
        frames = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ParameterError("at", f"must be frame numbers like 0,45,90, got {text!r}") from None
    if not frames:
        raise ParameterError("at", "names no frames")
    return frames


_TARGET_KEYS = ("frame", "person", "x", "z")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_targets(path: str | Path) -> tuple[PelvisTarget, ...]:
    """Pelvis targets from a JSON list of objects or a CSV, keys ``frame, person, x, z`` and
    optionally ``yaw`` (person 1 or 2; metres; radians). A CSV whose first row is numbers has no
    header: its columns are taken in that order."""
    path = Path(path)
    text = read_option_text(path, "targets")
    try:
        if path.suffix.lower() == ".json":
            rows = json.loads(text)
            if not isinstance(rows, list):
                raise ValueError("expected a JSON list of objects")
        else:
            lines = [ln for ln in text.splitlines() if ln.strip()]
            first = next(csv.reader(lines[:1]), [])
            headerless = bool(first) and all(_is_number(cell) for cell in first)
            rows = list(csv.DictReader(lines, fieldnames=[*_TARGET_KEYS, "yaw"] if headerless else None))
        targets = []
        for i, row in enumerate(rows):
            missing = [k for k in _TARGET_KEYS if k not in row or row[k] in ("", None)]
            if missing:
                raise ValueError(f"entry {i + 1} lacks {missing}")
            yaw = row.get("yaw")
            person = int(row["person"])
            if person not in (1, 2):  # files count persons 1 and 2, the Python API 0 and 1
                raise ValueError(f"entry {i + 1}: person must be 1 or 2, got {person}")
            targets.append(PelvisTarget(int(row["frame"]), person - 1, float(row["x"]), float(row["z"]),
                                        None if yaw in ("", None) else float(yaw)))
    except (ValueError, TypeError, AttributeError, json.JSONDecodeError) as err:
        raise ParameterError("targets", f"not a target list ({err})", path) from None
    if not targets:
        raise ParameterError("targets", "holds no targets", path)
    return tuple(targets)


# ---------------------------------------------------------------- one window's plan
