"""One window's controls: what is inpainted, what the edit does, which frames stay fixed, and
how well each control was met (the clip's ``meta["controls"]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from intergen_phys.motion.heading import FloorFrame, facing, yaw_of
from intergen_phys.motion.layout import FEATURE_DIM
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.representation import features_to_joints, joints_to_features
from intergen_phys.motion.skeleton import PELVIS
from intergen_phys.sampling.controls.edit import ControlEdit, wrap_angle
from intergen_phys.sampling.controls.specs import Controls


@dataclass
class WindowPlan:
    """How one sampling call realises its controls: the model frame, the inpainting and the edit."""

    frame: FloorFrame
    held: tuple[int, ...]
    inpaint: tuple[torch.Tensor, torch.Tensor] | None
    edit: ControlEdit | None
    controls: Controls = field(repr=False)

    def fixed_frames(self, frames: int) -> np.ndarray:
        """``(frames,)``: the frames the projection must not move (the keyframes, and the frames a
        long sequence's window takes over from the previous one)."""
        fixed = np.zeros(frames, dtype=bool)
        fixed[:self.controls.continue_after] = True
        if self.controls.keyframes is not None:
            fixed[list(self.controls.keyframes.frames)] = True
        return fixed

    @property
    def placement(self) -> np.ndarray | None:
        """``(2, T)`` in [0, 1]: where the controls place persons by their pelvises (an approach),
        for the projection's finish to keep (:meth:`.ControlEdit.placement`); ``None``: nowhere."""
        return None if self.edit is None else self.edit.placement()

    def finish(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model-frame features ``(N, 2, T, 262)`` -> world ``(joints (N, 2, T, 22, 3), features)``."""
        world = self.frame.features_to_world(features)
        return features_to_joints(world), world

    def report(self, joints: np.ndarray) -> dict:
        """How closely one output ``(2, T, 22, 3)`` (world) meets each control (m, rad)."""
        c, out = self.controls, self.controls.describe()
        if c.held is not None:
            given = c.held.joints[: joints.shape[1]]
            out["given"]["max_error_m"] = float(np.abs(joints[c.held.slot] - given).max())
        if c.targets:
            err = [np.linalg.norm(joints[tg.person, tg.frame, PELVIS][[0, 2]] - [tg.x, tg.z]) for tg in c.targets]
            out["targets_error_m"] = {"max": float(max(err)), "mean": float(np.mean(err))}
            yaws = [abs(float(wrap_angle(yaw_of(facing(joints[tg.person, tg.frame])) - tg.yaw))) for tg in c.targets
                    if tg.yaw is not None]
            if yaws:
                out["targets_yaw_error_rad"] = {"max": max(yaws), "mean": float(np.mean(yaws))}
        if c.approach is not None:
            a = c.approach
            dist = np.linalg.norm((joints[0, a.start:a.end, PELVIS] - joints[1, a.start:a.end, PELVIS])[:, [0, 2]],
                                  axis=-1)
            err = np.abs(dist - a.distance)
            out["approach"].update({"distance_error_m": {"max": float(err.max()), "mean": float(err.mean())},
                                    "distance_m": {"min": float(dist.min()), "max": float(dist.max())}})
        if c.keyframes is not None:
            k = c.keyframes
            err = np.linalg.norm(joints[:, list(k.frames)] - k.joints, axis=-1)
            out["keyframes"]["max_error_m"] = float(err.max())
        return out


def plan_window(controls: Controls, frames: int, normalizer: Normalizer, batch: int,
                overlap: np.ndarray | None = None) -> WindowPlan:
    """The plan of one sampling call of ``frames`` frames and ``batch`` samples.

    ``overlap`` (2, O, 262): world-frame features of both persons held at the first O frames (the
    end of the previous window of a long sequence; one sample).
    """
    controls.check(frames)
    frame, held = FloorFrame(), ()
    known = np.zeros((frames, 2, FEATURE_DIM), dtype=np.float32)
    where = np.zeros_like(known)
    if controls.held is not None:
        h = controls.held
        person = h.joints[:frames]
        frame = FloorFrame.of(person, 0)
        rotations = None if h.rotations is None else h.rotations[:frames]
        known[:, h.slot] = normalizer.normalize(
            joints_to_features(frame.to_model(person), rotations=rotations, keep_length=True))
        where[:, h.slot] = 1.0
        held = (h.slot,)
    elif overlap is not None:
        frame = FloorFrame.of(features_to_joints(overlap[0]).astype(np.float64), 0)
    elif controls.keyframes is not None:
        first = int(np.argmin(controls.keyframes.frames))
        frame = FloorFrame.of(controls.keyframes.joints[0], first)
    if overlap is not None:
        count = overlap.shape[1]
        known[:count] = normalizer.normalize(frame.features_to_model(overlap)).transpose(1, 0, 2)
        where[:count] = 1.0
    inpaint = None
    if where.any():
        shape = (batch, frames, 2 * FEATURE_DIM)
        inpaint = (torch.from_numpy(known.reshape(1, frames, -1)).expand(shape).contiguous(),
                   torch.from_numpy(where.reshape(1, frames, -1)).expand(shape).contiguous())
    if overlap is not None:
        controls = Controls(controls.held, controls.targets, controls.approach, controls.keyframes,
                            controls.ramp_frames, controls.keyframe_blend, continue_after=overlap.shape[1])
    needs_edit = (controls.targets or controls.approach is not None or controls.keyframes is not None
                  or controls.continue_after)
    edit = ControlEdit(normalizer, controls, frame, frames) if needs_edit else None
    return WindowPlan(frame, held, inpaint, edit, controls)
