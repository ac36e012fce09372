"""Physics-projected sampling: the DDIM ``x0`` hook that projects the predicted clean motion.

At the scheduled DDIM steps the hook de-normalises the predicted x0, takes the joint
positions (feature dims 0:66), runs :func:`intergen_phys.physics.project.project` with the
model's own predicted toe contacts, re-encodes the features consistently (positions,
velocities, foot contacts by the official rule, rotations by IK) and hands the normalised
result back to the DDIM update. This module is where the model meets the physics (the
model never imports MuJoCo; the physics never imports the model).

Schedules (``--project``), with ``steps`` DDIM steps counted 1 (first) .. steps (last):

* ``none`` - no projection;
* ``endK`` - the last K steps (PhysDiff's best schedule projected its last 4: ``end4``);
* ``everyN`` - every N-th step (N, 2N, ...; the last step when N divides ``steps``);
* ``steps:A,B,C`` - the listed steps.
"""

from __future__ import annotations

import re

import numpy as np
import torch

from .errors import IntergenPhysError
from .normalizer import Normalizer
from .physics.project import ProjectionParams, project
from .representation import CONTACT, FEATURE_DIM, features_to_joints, joints_to_features

DEFAULT_SCHEDULE = "end4"


def parse_schedule(text: str, steps: int) -> set[int]:
    """DDIM loop indices ``k`` (``steps-1`` first .. 0 last) at which to project."""
    text = (text or "none").strip().lower()
    if text == "none":
        return set()
    if m := re.fullmatch(r"end(\d+)", text):
        count = int(m.group(1))
        if not 1 <= count <= steps:
            raise IntergenPhysError(f"--project {text}: K must be in 1..{steps}")
        return set(range(count))
    if m := re.fullmatch(r"every(\d+)", text):
        n = int(m.group(1))
        if not 1 <= n <= steps:
            raise IntergenPhysError(f"--project {text}: N must be in 1..{steps}")
        return {steps - i for i in range(n, steps + 1, n)}
    if m := re.fullmatch(r"steps:([\d,\s]+)", text):
        chosen = {int(v) for v in m.group(1).split(",") if v.strip()}
        if not chosen or min(chosen) < 1 or max(chosen) > steps:
            raise IntergenPhysError(f"--project {text}: steps must be in 1..{steps}")
        return {steps - i for i in chosen}
    raise IntergenPhysError(f"--project {text!r}: use none, endK, everyN or steps:A,B,...")


class ProjectionHook:
    """``x0_hook(x0, k, t)`` for :func:`intergen_phys.model.diffusion.ddim_sample`.

    ``diagnostics[b]`` collects, per sample of the batch, one entry per projected step.
    """

    def __init__(self, normalizer: Normalizer, schedule: set[int], fps: float = 30.0,
                 params: ProjectionParams = ProjectionParams()) -> None:
        self.normalizer, self.schedule, self.fps, self.params = normalizer, schedule, fps, params
        self.diagnostics: list[list[dict]] = []

    def __call__(self, x0: torch.Tensor, k: int, t: int) -> torch.Tensor:
        if k not in self.schedule:
            return x0
        batch, frames = x0.shape[:2]
        if not self.diagnostics:
            self.diagnostics = [[] for _ in range(batch)]
        metres = self.normalizer.denormalize(x0.float().cpu().numpy().reshape(batch, frames, 2, FEATURE_DIM))
        out = np.empty_like(metres)
        for b in range(batch):
            features = metres[b].transpose(1, 0, 2)  # (2, T, 262)
            joints = features_to_joints(features)
            toe_labels = features[..., CONTACT][..., [1, 3]] > 0.5  # L_foot, R_foot channels
            result = project(joints, self.fps, self.params, contacts=toe_labels)
            for p in range(2):
                out[b, :, p] = joints_to_features(result.joints[p], keep_length=True)
            self.diagnostics[b].append({"step_index": int(k), "timestep": int(t), **result.diagnostics})
        normalised = self.normalizer.normalize(out).reshape(batch, frames, 2 * FEATURE_DIM)
        return torch.from_numpy(normalised.astype(np.float32)).to(x0.device, x0.dtype)
