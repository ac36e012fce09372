"""The physics projection inside the sampling loop: where the model meets the physics.

At the scheduled DDIM steps (:class:`~intergen_phys.sampling.projection.Projection`) the hook
takes the predicted x0 into joint space
(:class:`~intergen_phys.sampling.joint_edit.JointSpaceEdit`), runs
:func:`intergen_phys.physics.project.project` with the model's own predicted toe contacts, and
hands the consistently re-encoded result back to the DDIM update. The model never imports
MuJoCo and the physics never imports the model: this module joins them.
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool

import numpy as np
import torch

from intergen_phys.errors import IntergenPhysError
from intergen_phys.motion.layout import CONTACT
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.skeleton import FPS
from intergen_phys.sampling.joint_edit import JointSpaceEdit, decode
from intergen_phys.sampling.projection import Projection, project_step
from intergen_phys.workers import WorkerPool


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
    ``placement`` ``(P, T)`` in [0, 1]: where a control places persons by their pelvises (an
    approach), which the finish keeps (:func:`.projection.project_step`), its feet stepping by
    :data:`.projection.FINISH_PLACED_STEPPING`.
    """

    #: Frames over which the projection's displacement returns to full strength beside a fixed frame.
    FIXED_RAMP_FRAMES = 8

    def __init__(self, normalizer: Normalizer, projection: Projection, steps: int, fps: float = FPS,
                 held: tuple[int, ...] = (), fixed: np.ndarray | None = None,
                 pool: WorkerPool | None = None, placement: np.ndarray | None = None) -> None:
        """``pool``: worker processes that project a batch's samples side by side (each sample's
        projection is independent and deterministic: the same joints as in this process)."""
        super().__init__(normalizer)
        self.fps, self.params, self.held, self.pool = fps, projection.params, tuple(held), pool
        self.schedule = projection.step_indices(steps)
        self.finish_at = min(self.schedule) if projection.finishes_rigid and self.schedule else None
        self.placement = placement
        self.finish_params = projection.finish_params if placement is None else projection.placed_finish_params
        self.diagnostics: dict[int, list[dict]] = {}
        self.strength = None if fixed is None or not np.any(fixed) else fixed_taper(fixed, self.FIXED_RAMP_FRAMES)
        self._unprojected: list[np.ndarray] | None = None  # per sample, joints without projection

    @property
    def unprojected_from(self) -> int | None:
        """The step from which the loop runs the chain without projection beside this one (its
        first projected step), where the finish bounds feet by it; else ``None``."""
        return max(self.schedule) if self.finish_at is not None else None

    def take_unprojected(self, x0: torch.Tensor, k: int) -> None:
        """The unprojected chain's x0 at step ``k`` (``ddim_loop``'s ``unprojected``): kept, as
        joints, for the finish's step."""
        if k == self.finish_at:
            self._unprojected = [self.joints_of(f) for f in decode(x0, self.normalizer)]

    @property
    def finish(self) -> str:
        """What ``meta.projection.finish`` says: ``rigid`` where the last step adds the rigid solve."""
        return "rigid" if self.finish_at is not None else "none"

    def active(self, k: int) -> bool:
        return k in self.schedule

    def _job(self, b: int, features: np.ndarray, joints: np.ndarray, k: int) -> tuple:
        """The arguments of :func:`project_step` for sample ``b`` at step ``k``."""
        toe_labels = features[..., CONTACT][..., [1, 3]] > 0.5  # L_foot, R_foot channels
        movable = tuple(p not in self.held for p in range(joints.shape[0]))
        if k != self.finish_at:
            return (joints, self.fps, self.params, toe_labels, movable)
        unprojected = None if self._unprojected is None else self._unprojected[b]
        return (joints, self.fps, self.params, toe_labels, movable, self.finish_params, unprojected, self.placement)

    def _taken(self, b: int, k: int, t: int, joints: np.ndarray, projected: np.ndarray, runs: list[dict]) -> np.ndarray:
        """Record sample ``b``'s runs and return the joints the step takes (tapered beside fixed frames)."""
        self.diagnostics.setdefault(b, []).extend({"step_index": int(k), "timestep": int(t), **run} for run in runs)
        if self.strength is None:
            return projected
        return joints + self.strength[None, :, None, None] * (projected - joints)

    def change(self, b: int, features: np.ndarray, joints: np.ndarray, k: int, t: int) -> np.ndarray:
        return self._taken(b, k, t, joints, *project_step(*self._job(b, features, joints, k)))

    def changes(self, features: np.ndarray, k: int, t: int) -> list[np.ndarray | None]:
        if self.pool is None or features.shape[0] < 2:
            return super().changes(features, k, t)
        joints = [self.joints_of(f) for f in features]
        futures = [self.pool.submit(project_step, *self._job(b, f, j, k))
                   for b, (f, j) in enumerate(zip(features, joints))]
        try:
            outcomes = [future.result() for future in futures]
        except BrokenProcessPool as err:  # killed (out of memory) or crashed in native code
            self.pool.stop()
            raise IntergenPhysError(f"a projection worker process died at DDIM step {k} ({err}); "
                                    "with one thread (--threads 1) the projection runs in this process") from err
        except BaseException:  # Ctrl-C or a failed job: nothing of this step is kept, no worker left running
            self.pool.stop()
            raise
        return [self._taken(b, k, t, j, *outcome) for b, (j, outcome) in enumerate(zip(joints, outcomes))]


def fixed_taper(fixed: np.ndarray, ramp: int) -> np.ndarray:
    """Per frame ``(T,)``, how much of the projection's displacement a frame takes: 0 at the
    ``fixed`` frames, rising linearly to 1 at ``ramp`` frames from the nearest of them."""
    fixed = np.asarray(fixed, dtype=bool)
    frames = np.arange(len(fixed))
    distance = np.abs(frames[:, None] - np.flatnonzero(fixed)[None]).min(axis=1)
    return np.clip(distance / max(ramp, 1), 0.0, 1.0)
