"""A readable summary of a clip: what ``intergen-phys inspect`` prints."""

from __future__ import annotations

import numpy as np

from intergen_phys.formats.clip import Clip
from intergen_phys.skeleton import FOOT_JOINTS, bone_lengths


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
        "persons_detail": [],
    }
    for person in joints:
        lengths = bone_lengths(person)
        feet = person[:, list(FOOT_JOINTS), 1]
        out["persons_detail"].append({
            "height_m": round(float(np.median(person[:, 15, 1] - person[:, list(FOOT_JOINTS), 1].min(axis=1))), 3),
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
        lines.append(f"  pelvis distance: {d['first']} m -> min {d['min']} m (frame {d['argmin_frame']}) -> {d['last']} m")
    return "\n".join(lines)
