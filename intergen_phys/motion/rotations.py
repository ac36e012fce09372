"""Rotation helpers in numpy: the 6D layout, minimal rotations, Kabsch fits, rotation matrices to
quaternions, forward and inverse kinematics on the SMPL-22 tree.

The official float32 quaternion arithmetic (for bit parity with the InterGen processing) lives
apart, in :mod:`intergen_phys.motion.quaternions`.
"""

from __future__ import annotations

import numpy as np

from intergen_phys.motion.skeleton import CHILDREN, NUM_JOINTS, PARENTS


def matrix_to_6d(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` to the InterHuman 6D layout ``(..., 6)``.

    The layout is the first two *columns* flattened row-major:
    ``[R00, R01, R10, R11, R20, R21]`` (what the official ``rotation_6d_to_matrix`` decodes).
    """
    matrix = np.asarray(matrix)
    return matrix[..., :, :2].reshape(matrix.shape[:-2] + (6,))


def sixd_to_matrix(sixd: np.ndarray) -> np.ndarray:
    """InterHuman 6D ``(..., 6)`` to rotation matrices ``(..., 3, 3)`` by Gram-Schmidt."""
    sixd = np.asarray(sixd, dtype=np.float64)
    a1, a2 = sixd[..., 0::2], sixd[..., 1::2]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - (b1 * a2).sum(-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def minimal_rotation(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Smallest rotation matrices ``(..., 3, 3)`` turning direction ``source`` onto ``target``.

    Rodrigues' formula, vectorised; antiparallel inputs get a half turn about an axis
    perpendicular to ``source``.
    """
    a = source / np.linalg.norm(source, axis=-1, keepdims=True)
    b = target / np.linalg.norm(target, axis=-1, keepdims=True)
    a, b = np.broadcast_arrays(a, b)
    v = np.cross(a, b)
    c = (a * b).sum(-1)
    # I + [v]x + [v]x^2 / (1 + c) = c I + [v]x + v v^T / (1 + c) (|v|^2 = 1 - c^2), element by
    # element: no batched 3x3 matrix products (the audit's retargeting calls this 22 times a clip)
    factor = 1.0 / np.maximum(1.0 + c, 1e-12)
    rot = v[..., :, None] * (v * factor[..., None])[..., None, :]
    rot[..., 0, 0] += c
    rot[..., 1, 1] += c
    rot[..., 2, 2] += c
    rot[..., 0, 1] -= v[..., 2]
    rot[..., 0, 2] += v[..., 1]
    rot[..., 1, 0] += v[..., 2]
    rot[..., 1, 2] -= v[..., 0]
    rot[..., 2, 0] -= v[..., 1]
    rot[..., 2, 1] += v[..., 0]
    flip = c < -1 + 1e-9
    if np.any(flip):
        helper = np.where(np.abs(a[flip][:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        axis = np.cross(a[flip], helper)
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        rot[flip] = 2 * axis[:, :, None] * axis[:, None, :] - np.eye(3)
    return rot


def matrix_to_quaternion(matrices: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` ``(w, x, y, z)`` of rotation matrices ``(..., 3, 3)``.

    Shepperd's method, vectorised: each matrix uses the largest of the four candidate
    denominators, so no case divides by a small number. ``w >= 0``.
    """
    m = np.asarray(matrices, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = np.stack([m00 + m11 + m22, m00 - m11 - m22, -m00 + m11 - m22, -m00 - m11 + m22], -1)
    case = trace.argmax(-1)
    q = np.empty(m.shape[:-2] + (4,))
    r = np.sqrt(np.maximum(1.0 + np.take_along_axis(trace, case[..., None], -1)[..., 0], 1e-300))
    inv = 0.5 / r
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s21, s02, s10 = m[..., 2, 1] + m[..., 1, 2], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 0] + m[..., 0, 1]
    candidates = [
        (0.5 * r, d21 * inv, d02 * inv, d10 * inv),
        (d21 * inv, 0.5 * r, s10 * inv, s02 * inv),
        (d02 * inv, s10 * inv, 0.5 * r, s21 * inv),
        (d10 * inv, s02 * inv, s21 * inv, 0.5 * r),
    ]
    for k, values in enumerate(candidates):
        pick = case == k
        for i, v in enumerate(values):
            q[..., i] = np.where(pick, v, q[..., i]) if k else v
    q *= np.where(q[..., :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _det3(m: np.ndarray) -> np.ndarray:
    """Determinants of ``(..., 3, 3)`` matrices by the rule of Sarrus (vectorised, no LAPACK calls)."""
    return (m[..., 0, 0] * (m[..., 1, 1] * m[..., 2, 2] - m[..., 1, 2] * m[..., 2, 1])
            - m[..., 0, 1] * (m[..., 1, 0] * m[..., 2, 2] - m[..., 1, 2] * m[..., 2, 0])
            + m[..., 0, 2] * (m[..., 1, 0] * m[..., 2, 1] - m[..., 1, 1] * m[..., 2, 0]))


def kabsch(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Least-squares rotations ``(..., 3, 3)`` with ``R @ source_k ≈ target_k`` for K vectors.

    ``source`` and ``target`` are ``(..., K, 3)``; K >= 2 non-parallel vectors fix the
    rotation. Batched SVD with the reflection fix (Kabsch 1976).
    """
    cov = np.swapaxes(target, -1, -2) @ source
    u, _, vt = np.linalg.svd(cov)
    d = np.sign(_det3(u) * _det3(vt))
    fix = np.ones(d.shape + (3,))
    fix[..., 2] = d
    return (u * fix[..., None, :]) @ vt


def forward_kinematics(root: np.ndarray, local: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Joint positions from a root position and local rotations on the SMPL-22 tree.

    ``root`` (T, 3) m; ``local`` (T, 22, 3, 3) rotation of each joint relative to its
    parent (joint 0: global); ``offsets`` (22, 3) or (T, 22, 3) rest offsets from each
    parent in the parent's rest frame. Returns (T, 22, 3).
    """
    frames = root.shape[0]
    offsets = np.broadcast_to(offsets, (frames, NUM_JOINTS, 3))
    glob = np.zeros((frames, NUM_JOINTS, 3, 3))
    pos = np.zeros((frames, NUM_JOINTS, 3))
    glob[:, 0], pos[:, 0] = local[:, 0], root
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        glob[:, j] = glob[:, p] @ local[:, j]
        pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", glob[:, p], offsets[:, j])
    return pos


def inverse_kinematics(
    joints: np.ndarray, rest_offsets: np.ndarray, exact_children: bool = False,
    track_offsets: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Local joint rotations ``(T, 22, 3, 3)`` that point each bone along the observed one.

    Method: walk the tree from the root; a joint's global rotation maps the rest
    directions of its child bones onto the observed directions (for one child, the
    minimal rotation expressed in the parent's frame; for several, at pelvis and spine3,
    a Kabsch least-squares fit), and its local rotation is ``G_parent^T G_joint``. Leaves
    (feet, head, wrists) get the identity. Twist about a single-child bone is not
    observable from positions and is set to the minimal one.

    ``rest_offsets`` is ``(22, 3)`` or per frame ``(T, 22, 3)`` (several skeletons in one call).

    Returns ``(local, attach)``. ``attach[:, c]`` is an extra rotation between joint c's
    parent and c: the identity unless ``exact_children`` is set, in which case it turns the
    least-squares fit of a multi-child parent into an exact direction for each child (the
    BVH writer stores it on a zero-length helper joint), and the walk continues from it.

    ``track_offsets`` (22, 3): the offsets forward kinematics will use (e.g. a fixed rest
    skeleton with other proportions than the joints'). Each bone then points from where
    forward kinematics *puts* its joint to the observed child, not from the observed joint,
    so a misfit at a multi-child joint is not carried down the limb (CMU 18_01 on the SMPL
    rest directions: mean joint error 6.8 -> 2.4 cm, wrists and feet within 2.6 cm).
    """
    joints = np.asarray(joints, dtype=np.float64)
    frames = joints.shape[0]
    rest_offsets = np.broadcast_to(np.asarray(rest_offsets, dtype=np.float64), (frames, NUM_JOINTS, 3))
    eye = np.broadcast_to(np.eye(3), (frames, 3, 3))
    glob = np.zeros((frames, NUM_JOINTS, 3, 3))
    local = np.zeros((frames, NUM_JOINTS, 3, 3))
    attach = np.tile(np.eye(3), (frames, NUM_JOINTS, 1, 1))
    frame_of = np.zeros((frames, NUM_JOINTS, 3, 3))  # frame the joint hangs from
    origin = joints.copy()  # where each bone starts: the observed joint, or where FK puts it
    for j in range(NUM_JOINTS):
        parent_frame = eye if PARENTS[j] < 0 else frame_of[:, j]
        kids = CHILDREN[j]
        # The local rotation is parent_frame^T @ glob; the two cases that know it without the
        # product take it directly (a third of this walk's 3x3 products; equal to rounding).
        if not kids:
            glob[:, j] = parent_frame
            local[:, j] = np.eye(3)
        elif len(kids) == 1:
            # Minimal rotation in the parent's frame, so twist follows the parent.
            observed = np.einsum("tji,tj->ti", parent_frame, joints[:, kids[0]] - origin[:, j])
            local[:, j] = minimal_rotation(rest_offsets[:, kids[0]], observed)
            glob[:, j] = parent_frame @ local[:, j]
        else:
            src = rest_offsets[:, list(kids)]
            dst = joints[:, list(kids)] - origin[:, j : j + 1]
            src = src / np.linalg.norm(src, axis=-1, keepdims=True)
            dst = dst / np.maximum(np.linalg.norm(dst, axis=-1, keepdims=True), 1e-12)
            glob[:, j] = kabsch(src, dst)
            local[:, j] = np.swapaxes(parent_frame, -1, -2) @ glob[:, j]
        for c in kids:
            if exact_children and len(kids) > 1:
                observed = np.einsum("tji,tj->ti", glob[:, j], joints[:, c] - joints[:, j])
                attach[:, c] = minimal_rotation(rest_offsets[:, c], observed)
                frame_of[:, c] = glob[:, j] @ attach[:, c]
            else:  # attach is the identity
                frame_of[:, c] = glob[:, j]
            if track_offsets is not None:
                origin[:, c] = origin[:, j] + glob[:, j] @ track_offsets[c]
    return local, attach
