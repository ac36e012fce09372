"""The clip: the project's one unit of motion, and its ``.npz`` file format.

A clip file is an ``.npz`` (no pickles) with

=============  =====================  =============================================
key            dtype / shape          meaning
=============  =====================  =============================================
``joints``     float32 (P, T, 22, 3)  SMPL-22 joint positions, metres, Y-up; P = 2
                                      for a two-person clip (1 for a one-person one)
``fps``        float64 ()             frames per second (> 0), 30 for InterHuman
``text``       str ()                 optional description
``features``   float32 (P, T, 262)    optional InterGen features, frame-aligned
``meta``       str ()                 optional JSON object (provenance, diagnostics)
=============  =====================  =============================================
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from intergen_phys.errors import ClipError
from intergen_phys.fileio import atomic_savez
from intergen_phys.motion.layout import FEATURE_DIM
from intergen_phys.motion.skeleton import FOOT_JOINTS, FPS, HEAD, bone_lengths, check_joints
from intergen_phys.motion.world_check import world_problems


@dataclass(repr=False)
class Clip:
    """A validated clip. Construction checks every field and raises :class:`ClipError`."""

    joints: np.ndarray
    fps: float = FPS
    text: str | None = None
    features: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    source: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        src = self.source
        joints = check_joints(self.joints, src)
        self.joints = joints.astype(np.float32, copy=False)
        try:
            fps = float(self.fps)
        except (TypeError, ValueError):
            raise ClipError(f"fps must be a number, got {self.fps!r}", src) from None
        if not np.isfinite(fps) or fps <= 0:
            raise ClipError(f"fps must be positive, got {fps}", src)
        self.fps = fps
        if self.features is not None:
            feats = np.asarray(self.features)
            expected = joints.shape[:2] + (FEATURE_DIM,)
            if feats.shape != expected:
                raise ClipError(f"features must have shape {expected}, got {feats.shape}", src)
            if not np.isfinite(feats).all():
                raise ClipError("features contain NaN or Inf", src)
            self.features = feats.astype(np.float32, copy=False)
        if self.text is not None and not isinstance(self.text, str):
            raise ClipError(f"text must be a string, got {type(self.text).__name__}", src)
        if not isinstance(self.meta, dict):
            raise ClipError("meta must be a JSON object", src)

    def __repr__(self) -> str:
        """Shapes, rate and text, not whole arrays (a clip holds thousands of numbers)."""
        text = self.text if self.text is None or len(self.text) <= 60 else self.text[:57] + "..."
        features = "" if self.features is None else f", features {self.features.shape}"
        meta = f", meta keys {sorted(self.meta)}" if self.meta else ""
        source = f", source {self.source!r}" if self.source else ""
        return (f"Clip({self.num_persons} person(s) x {self.num_frames} frames at {self.fps:g} fps "
                f"({self.duration_s:.1f} s), joints {self.joints.shape}{features}, text {text!r}{meta}{source})")

    @property
    def kind(self) -> str:
        """``"projected"`` (its meta holds a physics projection: in the loop or by
        ``intergen-phys project``), ``"plain"`` (the sampler's own output), else ``""``."""
        if "projection" in self.meta:
            return "projected"
        return "plain" if self.meta.get("source") == "intergen-phys sample" else ""

    @property
    def num_persons(self) -> int:
        return int(self.joints.shape[0])

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[1])

    @property
    def duration_s(self) -> float:
        return self.num_frames / self.fps

    def save(self, path: str | Path) -> Path:
        """Write the clip atomically; returns the path."""
        return save_clip(self, path)


def save_clip(clip: Clip, path: str | Path) -> Path:
    """Write ``clip`` to ``path`` (``.npz``) atomically."""
    path = Path(path)
    if path.suffix != ".npz":
        raise ClipError("clip files end in .npz", path)
    arrays: dict[str, np.ndarray] = {"joints": clip.joints, "fps": np.float64(clip.fps)}
    if clip.text is not None:
        arrays["text"] = np.str_(clip.text)
    if clip.features is not None:
        arrays["features"] = clip.features
    if clip.meta:
        arrays["meta"] = np.str_(json.dumps(clip.meta, sort_keys=True))
    atomic_savez(path, **arrays)
    return path


def load_clip(path: str | Path) -> Clip:
    """Read and validate a clip file; every problem is one :class:`ClipError` naming it."""
    from intergen_phys.fileio import load_numpy

    path = Path(path)
    if not path.is_file():
        raise ClipError("no such clip file", path)
    data = load_numpy(path, "a clip (.npz archive with joints and fps)", ClipError)
    try:
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ClipError("not a clip: expected an .npz archive, got a .npy array", path)
        with data:
            if "joints" not in data or "fps" not in data:
                raise ClipError(f"not a clip: needs 'joints' and 'fps', has {sorted(data.files)}", path)
            joints = data["joints"]
            fps = data["fps"]
            text = str(data["text"]) if "text" in data else None
            features = data.get("features")
            meta_text = str(data["meta"]) if "meta" in data else None
    except ClipError:
        raise
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as err:
        raise ClipError(f"corrupt or unreadable clip file ({err.__class__.__name__}: {err})", path) from None
    meta: dict[str, Any] = {}
    if meta_text:
        try:
            meta = json.loads(meta_text)
        except json.JSONDecodeError as err:
            raise ClipError(f"meta is not valid JSON: {err}", path) from None
    if np.ndim(fps) != 0:
        raise ClipError(f"fps must be a scalar, got shape {np.shape(fps)}", path)
    return Clip(joints=joints, fps=float(fps), text=text, features=features, meta=meta, source=str(path))


# ------------------------------------------------------------------ summary (``intergen-phys inspect``)

def summarize(clip: Clip) -> dict:
    """Key facts of a clip (units in the names)."""
    joints = clip.joints
    out: dict = {
        "persons": clip.num_persons,
        "frames": clip.num_frames,
        "fps": clip.fps,
        "duration_s": round(clip.duration_s, 3),
        "text": clip.text,
        "has_features": clip.features is not None,
        "meta_keys": sorted(clip.meta),
        "warnings": [str(problem) for problem in world_problems(joints)],
        "persons_detail": [],
    }
    for person in joints:
        lengths = bone_lengths(person)
        feet = person[:, list(FOOT_JOINTS), 1]
        out["persons_detail"].append({
            "height_m": round(float(np.median(person[:, HEAD, 1] - person[:, list(FOOT_JOINTS), 1].min(axis=1))), 3),
            "pelvis_height_median_m": round(float(np.median(person[:, 0, 1])), 3),
            "min_foot_height_left_m": round(float(feet[:, :2].min()), 4),
            "min_foot_height_right_m": round(float(feet[:, 2:].min()), 4),
            "bone_length_std_max_mm": round(float(lengths.std(axis=0).max() * 1000), 3),
            "path_length_m": round(float(np.linalg.norm(np.diff(person[:, 0, [0, 2]], axis=0), axis=-1).sum()), 3),
        })
    if clip.num_persons == 2:
        dist = np.linalg.norm(joints[0, :, 0] - joints[1, :, 0], axis=-1)
        out["pelvis_distance_m"] = {
            "first": round(float(dist[0]), 3), "min": round(float(dist.min()), 3),
            "argmin_frame": int(dist.argmin()), "last": round(float(dist[-1]), 3),
        }
    return out


def format_summary(summary: dict, name: str) -> str:
    """The summary as the lines `intergen-phys inspect` prints."""
    lines = [f"{name}: {summary['persons']} person(s), {summary['frames']} frames at {summary['fps']:g} fps "
             f"({summary['duration_s']} s), features: {'yes' if summary['has_features'] else 'no'}"]
    if summary["text"]:
        lines.append(f"  text: {summary['text']}")
    for k, person in enumerate(summary["persons_detail"], 1):
        lines.append(
            f"  person {k}: height {person['height_m']} m, pelvis {person['pelvis_height_median_m']} m, "
            f"min foot height L {person['min_foot_height_left_m']} / R {person['min_foot_height_right_m']} m, "
            f"bone-length std max {person['bone_length_std_max_mm']} mm, path {person['path_length_m']} m"
        )
    if "pelvis_distance_m" in summary:
        d = summary["pelvis_distance_m"]
        lines.append(f"  pelvis distance: {d['first']} m -> min {d['min']} m (frame {d['argmin_frame']}) "
                     f"-> {d['last']} m")
    lines += [f"  warning: {warning}" for warning in summary.get("warnings", [])]
    return "\n".join(lines)
