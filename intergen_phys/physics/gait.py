"""Stepping where the body travels: gliding and shuffling gaits.

A person who travels must step: real walking, running and dashing lift each swinging foot well
clear of the floor (the toe joint's rise over a swing, median per clip: 6.3-33 cm over the CMU
walks and runs and the Bandai Namco walks, runs and dashes at 30 fps). A generated body that
slides over the floor on feet that barely leave it (a glide), or moves them forward without
lifting them (a shuffle), is neither penetrating nor floating nor, when the feet keep pace
with the body, skating, yet it is not how people move.

In the clip's frame (Y-up, m, the floor at y = 0):

* The person **travels** in a frame when its pelvis moves at least ``travel_m`` (0.5 m)
  horizontally within a ``travel_window_s`` (1 s) window around that frame: swaying, lunging
  and turning on the spot do not travel, walking at 0.5 m/s does.
* A **swing** is a run of at least ``min_swing_s`` (0.1 s) in which a toe joint moves
  horizontally faster than ``swing_speed_ratio`` (1.3) times the pelvis plus
  ``swing_speed_offset_mps`` (0.2 m/s): the swinging foot overtakes the body, a planted one
  stays behind it, a foot carried along by a gliding body keeps its pace. Its **lift** is the
  toe joint's highest point in the swing above its lowest within ``stance_window_s`` (0.2 s)
  of it (the stance level it left or lands on, so a floor known to a few centimetres does not
  matter).
* ``swing_clearance_m``: the median lift of the swings that overlap travelling frames, per
  person; 0 when the person travels without a single swing (a glide), ``None`` when it never
  travels. The clip's value is the smallest over persons. ``steps_per_m`` is the number of
  those swings per metre of travel, reported beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from intergen_phys.motion.skeleton import TOES
from intergen_phys.physics.ground import runs


@dataclass(frozen=True)
class GaitParams:
    """Tolerances of travel and swing (metres, seconds, m/s)."""

    travel_m: float = 0.5
    travel_window_s: float = 2.0
    min_swing_s: float = 0.1
    swing_speed_ratio: float = 1.3
    swing_speed_offset_mps: float = 0.2
    stance_window_s: float = 0.2


@dataclass
class Gait:
    """Per person: travelling frames ``(T,)``, swings (start, stop, lift m) and the summaries."""

    travelling: list[np.ndarray]
    swings: list[list[dict]]
    clearance_m: list[float | None]
    steps_per_m: list[float | None]


def travelling_frames(pelvis_xz: np.ndarray, fps: float, params: GaitParams = GaitParams()) -> np.ndarray:
    """Frames ``(T,)`` inside a window of ``travel_window_s`` over which the pelvis ``(T, 2)`` moves
    at least ``travel_m`` horizontally (start to end of the window)."""
    frames = len(pelvis_xz)
    span = max(1, int(round(params.travel_window_s * fps)))
    out = np.zeros(frames, dtype=bool)
    if frames <= span:
        if np.linalg.norm(pelvis_xz[-1] - pelvis_xz[0]) >= params.travel_m:
            out[:] = True
        return out
    net = np.linalg.norm(pelvis_xz[span:] - pelvis_xz[:-span], axis=-1)  # window [t, t + span]
    for t in np.flatnonzero(net >= params.travel_m):
        out[t:t + span + 1] = True
    return out


def gait(joints: np.ndarray, fps: float, params: GaitParams = GaitParams()) -> Gait:
    """Swings and clearance of every person of joints ``(P, T, 22, 3)`` (m, Y-up) at ``fps``."""
    travelling, swings, clearance, steps = [], [], [], []
    window = max(1, int(round(params.stance_window_s * fps)))
    for person in joints:
        pelvis = person[:, 0][:, [0, 2]]
        moving = travelling_frames(pelvis, fps, params)
        pelvis_speed = np.linalg.norm(np.gradient(pelvis, axis=0), axis=-1) * fps if len(person) > 1 \
            else np.zeros(len(person))
        found = []
        for side, toe in enumerate(TOES):
            ground = person[:, toe][:, [0, 2]]
            speed = np.linalg.norm(np.gradient(ground, axis=0), axis=-1) * fps if len(person) > 1 \
                else np.zeros(len(person))
            fast = speed > params.swing_speed_ratio * pelvis_speed + params.swing_speed_offset_mps
            height = person[:, toe, 1]
            for start, stop in runs(fast):
                if (stop - start) / fps < params.min_swing_s or not moving[start:stop].any():
                    continue
                base = height[max(start - window, 0):stop + window].min()
                found.append({"foot": side, "start": int(start), "frames": int(stop - start),
                              "lift_m": round(float(height[start:stop].max() - base), 4)})
        travel = float(np.linalg.norm(np.diff(pelvis, axis=0), axis=-1)[moving[1:] & moving[:-1]].sum())
        travelling.append(moving)
        swings.append(sorted(found, key=lambda s: s["start"]))
        if not moving.any():
            clearance.append(None)
            steps.append(None)
        else:
            clearance.append(float(np.median([s["lift_m"] for s in found])) if found else 0.0)
            steps.append(len(found) / travel if travel > 0 else None)
    return Gait(travelling, swings, clearance, steps)


def clip_clearance(result: Gait) -> float | None:
    """The clip's ``swing_clearance_m``: the smallest over the persons that travel."""
    values = [c for c in result.clearance_m if c is not None]
    return min(values) if values else None
