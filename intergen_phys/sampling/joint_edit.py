"""Edits of the predicted clean motion in joint space, for the sampling loop.

The network works on normalised 262-d features; controls and the physics projection reason in
joints (metres, Y-up). :class:`JointSpaceEdit` is the one bridge: at each step it de-normalises
x0, hands every sample's features ``(2, T, 262)`` and joints ``(2, T, 22, 3)`` to ``change``,
and re-encodes what comes back (:func:`reencode`): positions from the new joints; velocities the
model's own plus the change of the edit's displacement between frames (:func:`carried_velocities`);
rotations the model's own, turned by the change inverse kinematics sees
(:func:`carried_rotations`); foot contacts the model's own labels. Whatever the edit did not
move keeps the model's values exactly. Recomputing velocities and contacts from the joints by the
official rules instead replaces the network's own (not self-consistent) predictions in every frame
(on a clean sample by up to 3.3 standard deviations, 0.7 on average for the contacts) and, applied at
every step, drives the sampler off the data: the persons' pelvises then jump by metres per frame.
"""

from __future__ import annotations

import numpy as np
import torch

from intergen_phys.motion.layout import CONTACT, FEATURE_DIM, ROT, VEL
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.representation import features_to_joints, joints_to_features, local_rotations_6d
from intergen_phys.motion.rotations import sixd_to_matrix


def carried_rotations(model_rotations: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The model's 6D rotations ``(T, 126)`` turned by what an edit changed.

    Per joint and frame, ``D = R_ik(after) R_ik(before)^T`` is the change of the local rotation
    that inverse kinematics sees between the joints ``before`` and ``after`` the edit
    ``(T, 22, 3)``; both stored 6D columns of the model's rotation are turned by ``D``. Joints
    the edit did not bend (whole-person moves and turns, untouched limbs) keep the model's own
    values exactly. Replacing them by the IK rotations instead moves near-constant rotation
    dimensions (normaliser std 0.003) by up to 250 standard deviations, and the network's next
    prediction collapses the two persons into each other.
    """
    turn = sixd_to_matrix(local_rotations_6d(after)) @ np.swapaxes(sixd_to_matrix(local_rotations_6d(before)), -1, -2)
    same = np.abs(turn - np.eye(3)).max(axis=(-1, -2)) < 1e-6
    model = np.asarray(model_rotations, dtype=np.float64).reshape(before.shape[0], -1, 6)
    turned = model.copy()
    for column in (0, 1):  # the 6D layout interleaves the two columns: [R00, R01, R10, R11, R20, R21]
        turned[..., column::2] = np.einsum("tjab,tjb->tja", turn, model[..., column::2])
    return np.where(same[..., None], model, turned).reshape(before.shape[0], -1).astype(np.float32)


def carried_velocities(model_velocities: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The model's velocities ``(T, 66)`` (m/frame) plus the change of the edit's displacement
    ``after - before`` ``(T, 22, 3)`` from each frame to the next (the last frame repeats the
    change before it, as the representation repeats the last velocity)."""
    frames = before.shape[0]
    displacement = np.asarray(after, dtype=np.float64) - before
    change = np.zeros_like(displacement)
    if frames > 1:
        change[:-1] = displacement[1:] - displacement[:-1]
        change[-1] = change[-2]
    return (np.asarray(model_velocities, dtype=np.float64) + change.reshape(frames, -1)).astype(np.float32)


def reencode(features: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Features ``(2, T, 262)`` for new ``joints`` ``(2, T, 22, 3)`` (T frames kept): positions from
    the joints, velocities and rotations carried, the model's contact labels kept."""
    before = features_to_joints(features)
    out = np.empty_like(features)
    for p in range(features.shape[0]):
        if np.array_equal(before[p], joints[p]):
            out[p] = features[p]
            continue
        rotations = carried_rotations(features[p, :, ROT], before[p], joints[p])
        out[p] = joints_to_features(joints[p], rotations=rotations, keep_length=True)
        out[p, :, VEL] = carried_velocities(features[p, :, VEL], before[p], joints[p])
        out[p, :, CONTACT] = features[p, :, CONTACT]
    return out


def decode(x0: torch.Tensor, normalizer: Normalizer) -> np.ndarray:
    """Normalised x0 ``(B, T, 524)`` -> features in metres ``(B, 2, T, 262)``."""
    batch, frames = x0.shape[:2]
    metres = normalizer.denormalize(x0.float().cpu().numpy().reshape(batch, frames, 2, FEATURE_DIM))
    return metres.transpose(0, 2, 1, 3)


def encode(features: np.ndarray, normalizer: Normalizer, like: torch.Tensor) -> torch.Tensor:
    """Features in metres ``(B, 2, T, 262)`` -> normalised x0 ``(B, T, 524)`` on ``like``'s device and dtype."""
    batch, _, frames, _ = features.shape
    normalised = normalizer.normalize(features.transpose(0, 2, 1, 3)).reshape(batch, frames, 2 * FEATURE_DIM)
    return torch.from_numpy(np.ascontiguousarray(normalised, dtype=np.float32)).to(like.device, like.dtype)


class JointSpaceEdit:
    """``edit(x0, k, t)`` for :func:`intergen_phys.sampling.loop.ddim_loop` that changes joints.

    Subclasses implement ``active(k)`` (whether step ``k`` is edited) and
    ``change(b, features, joints, k, t) -> joints or None`` (``None``: unchanged).
    """

    def __init__(self, normalizer: Normalizer) -> None:
        self.normalizer = normalizer

    def active(self, k: int) -> bool:
        return True

    def change(self, b: int, features: np.ndarray, joints: np.ndarray, k: int, t: int) -> np.ndarray | None:
        raise NotImplementedError

    @staticmethod
    def joints_of(sample: np.ndarray) -> np.ndarray:
        """The joints ``(2, T, 22, 3)`` (float64) that ``change`` is given for one sample's features."""
        return features_to_joints(sample).astype(np.float64)

    def changes(self, features: np.ndarray, k: int, t: int) -> list[np.ndarray | None]:
        """``change`` of every sample of the batch ``(B, 2, T, 262)``, in order (a subclass may
        run them side by side)."""
        return [self.change(b, features[b], self.joints_of(features[b]), k, t) for b in range(features.shape[0])]

    def __call__(self, x0: torch.Tensor, k: int, t: int) -> torch.Tensor:
        if not self.active(k):
            return x0
        features = decode(x0, self.normalizer)
        changed = False
        for b, joints in enumerate(self.changes(features, k, t)):
            if joints is not None:
                features[b] = reencode(features[b], joints)
                changed = True
        return encode(features, self.normalizer, x0) if changed else x0
