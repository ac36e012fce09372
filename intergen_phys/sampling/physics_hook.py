"""The physics projection inside the sampling loop: where the model meets the physics.

At the scheduled DDIM steps (:class:`~intergen_phys.sampling.projection.Projection`) the hook
takes the predicted x0 into joint space
(:class:`~intergen_phys.sampling.joint_edit.JointSpaceEdit`), runs
:func:`intergen_phys.physics.project.project` with the model's own predicted toe contacts, and
hands the consistently re-encoded result back to the DDIM update. The model never imports
MuJoCo and the physics never imports the model: this module joins them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from intergen_phys.motion.layout import CONTACT
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.skeleton import FPS
from intergen_phys.physics.project import project
from intergen_phys.sampling.joint_edit import JointSpaceEdit
from intergen_phys.sampling.projection import Projection


class ProjectionHook(JointSpaceEdit):
    """``projection(x0, k, t)`` for :func:`intergen_phys.sampling.loop.ddim_loop`.

    ``held`` persons (indices) are not moved (a given partner in reaction generation).
    ``fixed`` ``(T,)`` marks frames the projection must leave where they are (keyframes, the
    frames a long sequence's window takes over from the previous one): the projection's
    displacement is 0 there and grows back linearly over ``FIXED_RAMP_FRAMES`` frames, so the
    frames next to them join without a jump. With the projection's rigid finish the last
    scheduled step runs the rigid solve after the step's strength (on its result, with the same
    contacts). ``diagnostics[b]`` collects, per sample of the batch, one entry per projection
    run (the finish is an entry of its own, ``"finish": true``; before the taper).
    """

    #: Frames over which the projection's displacement returns to full strength beside a fixed frame.
    FIXED_RAMP_FRAMES = 8

    def __init__(self, normalizer: Normalizer, projection: Projection, steps: int, fps: float = FPS,
                 held: tuple[int, ...] = (), fixed: np.ndarray | None = None) -> None:
        super().__init__(normalizer)
        self.fps, self.params, self.held = fps, projection.params, tuple(held)
        self.schedule = projection.step_indices(steps)
        self.finish_at = min(self.schedule) if projection.finishes_rigid and self.schedule else None
        self.finish_params = replace(projection.params, strength="rigid")
        self.diagnostics: dict[int, list[dict]] = {}
        self.strength = None if fixed is None or not np.any(fixed) else fixed_taper(fixed, self.FIXED_RAMP_FRAMES)

    @property
    def finish(self) -> str:
        """What ``meta.projection.finish`` says: ``rigid`` where the last step adds the rigid solve."""
        return "rigid" if self.finish_at is not None else "none"

    def active(self, k: int) -> bool:
        return k in self.schedule

    def change(self, b: int, features: np.ndarray, joints: np.ndarray, k: int, t: int) -> np.ndarray:
        toe_labels = features[..., CONTACT][..., [1, 3]] > 0.5  # L_foot, R_foot channels
        movable = tuple(p not in self.held for p in range(joints.shape[0]))
        result = project(joints, self.fps, self.params, contacts=toe_labels, movable=movable)
        entries = self.diagnostics.setdefault(b, [])
        entries.append({"step_index": int(k), "timestep": int(t), **result.diagnostics})
        if k == self.finish_at:
            result = project(result.joints, self.fps, self.finish_params, contacts=toe_labels, movable=movable)
            entries.append({"step_index": int(k), "timestep": int(t), "finish": True, **result.diagnostics})
        if self.strength is None:
            return result.joints
        return joints + self.strength[None, :, None, None] * (result.joints - joints)


def fixed_taper(fixed: np.ndarray, ramp: int) -> np.ndarray:
    """Per frame ``(T,)``, how much of the projection's displacement a frame takes: 0 at the
    ``fixed`` frames, rising linearly to 1 at ``ramp`` frames from the nearest of them."""
    fixed = np.asarray(fixed, dtype=bool)
    frames = np.arange(len(fixed))
    distance = np.abs(frames[:, None] - np.flatnonzero(fixed)[None]).min(axis=1)
    return np.clip(distance / max(ramp, 1), 0.0, 1.0)
