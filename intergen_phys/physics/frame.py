"""The one conversion between the project's frame (Y-up) and MuJoCo's (Z-up).

Project: metres, Y up, +Z forward, +X left (the InterHuman processed frame).
MuJoCo: metres, Z up. The map is the cyclic permutation ``(x, y, z) -> (z, x, y)``, a proper
rotation (determinant +1), so handedness and rotation matrices carry over:
``R_mujoco = P R P^T``. MuJoCo's +X is the project's forward (+Z), its +Y the project's left (+X).
"""

from __future__ import annotations

import numpy as np

#: ``p_mujoco = YUP_TO_ZUP @ p_project``.
YUP_TO_ZUP = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def to_zup(points: np.ndarray) -> np.ndarray:
    """Points or vectors ``(..., 3)`` from the project frame (Y-up) to MuJoCo (Z-up)."""
    return np.asarray(points)[..., [2, 0, 1]]


def to_yup(points: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_zup`."""
    return np.asarray(points)[..., [1, 2, 0]]


_PERM = [2, 0, 1]  # row i of YUP_TO_ZUP has its 1 in column _PERM[i]


def rotations_to_zup(matrices: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` expressed in MuJoCo's frame: ``P R P^T``.

    ``P`` is a permutation, so ``(P R P^T)[i, j] = R[perm[i], perm[j]]``: an index shuffle.
    """
    return np.asarray(matrices)[..., _PERM, :][..., :, _PERM]
