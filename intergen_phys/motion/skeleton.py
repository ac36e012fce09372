"""SMPL-22 skeleton: joint names, parents, named joints, kinematic chains, feet, bones, rest pose, fps.

The joint order is the InterHuman processed order (the official InterGen one):
0 pelvis ... 21 R_wrist. Frame: Y-up, a person in the rest pose faces +Z and
+X is the person's *left*, metres.
"""

from __future__ import annotations

import numpy as np

from intergen_phys.errors import ClipError, SkeletonError

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "L_hip", "R_hip", "spine1", "L_knee", "R_knee", "spine2",
    "L_ankle", "R_ankle", "spine3", "L_foot", "R_foot", "neck", "L_collar",
    "R_collar", "head", "L_shoulder", "R_shoulder", "L_elbow", "R_elbow",
    "L_wrist", "R_wrist",
)
NUM_JOINTS = 22
PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)

#: The dataset frame rate (InterHuman, and every clip the model produces), frames per second.
FPS = 30.0

#: Named joints and (left, right) pairs, by index.
PELVIS, HEAD = 0, 15
HIPS: tuple[int, int] = (1, 2)
KNEES: tuple[int, int] = (4, 5)
ANKLES: tuple[int, int] = (7, 8)
TOES: tuple[int, int] = (10, 11)  # SMPL's L_foot / R_foot: the toe joints
ELBOWS: tuple[int, int] = (18, 19)
WRISTS: tuple[int, int] = (20, 21)

#: Kinematic chains as the official losses and plots use them (right leg, left leg,
#: spine to head, right arm, left arm), each starting at its attachment joint.
KINEMATIC_CHAINS: tuple[tuple[int, ...], ...] = (
    (0, 2, 5, 8, 11),
    (0, 1, 4, 7, 10),
    (0, 3, 6, 9, 12, 15),
    (9, 14, 17, 19, 21),
    (9, 13, 16, 18, 20),
)

#: Foot joints in the order of the four contact channels [258:262] of the 262-d features.
FOOT_JOINTS: tuple[int, int, int, int] = (7, 10, 8, 11)
#: Height thresholds (m) of the official contact rule, per entry of ``FOOT_JOINTS``.
FOOT_HEIGHT_THRESHOLDS: tuple[float, float, float, float] = (0.12, 0.05, 0.12, 0.05)

#: Left/right pairs (the official ``swap_left_right`` lists).
LEFT_JOINTS: tuple[int, ...] = (1, 4, 7, 10, 13, 16, 18, 20)
RIGHT_JOINTS: tuple[int, ...] = (2, 5, 8, 11, 14, 17, 19, 21)


#: Bones as (parent, child) pairs, one per non-root joint, in joint order.
BONES: tuple[tuple[int, int], ...] = tuple((PARENTS[j], j) for j in range(1, NUM_JOINTS))

#: Children of each joint, in joint order.
CHILDREN: tuple[tuple[int, ...], ...] = tuple(
    tuple(c for c in range(NUM_JOINTS) if PARENTS[c] == j) for j in range(NUM_JOINTS)
)

#: Approximate SMPL neutral rest-pose offsets of each joint from its parent (m, Y-up,
#: facing +Z, +X left). Used as the rest directions of inverse kinematics and as the
#: default skeleton of BVH export and synthetic motion; lengths are rescaled per clip.
REST_OFFSETS = np.array(
    [
        [0.0000, 0.0000, 0.0000],
        [0.0695, -0.0914, -0.0068],
        [-0.0677, -0.0905, -0.0043],
        [-0.0025, 0.1089, -0.0267],
        [0.0343, -0.3752, -0.0045],
        [-0.0383, -0.3826, -0.0089],
        [0.0055, 0.1352, 0.0011],
        [-0.0136, -0.3980, -0.0437],
        [0.0158, -0.3984, -0.0423],
        [0.0015, 0.0529, 0.0254],
        [0.0264, -0.0558, 0.1193],
        [-0.0254, -0.0481, 0.1233],
        [-0.0028, 0.2139, -0.0429],
        [0.0788, 0.1217, -0.0341],
        [-0.0818, 0.1188, -0.0386],
        [0.0052, 0.0650, 0.0513],
        [0.0910, 0.0305, -0.0089],
        [-0.0960, 0.0326, -0.0091],
        [0.2596, -0.0128, -0.0275],
        [-0.2537, -0.0134, -0.0215],
        [0.2492, 0.0090, -0.0012],
        [-0.2553, 0.0078, -0.0056],
    ],
    dtype=np.float64,
)


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Bone lengths (m) of joints ``(..., 22, 3)``, returned as ``(..., 21)`` in ``BONES`` order."""
    joints = np.asarray(joints)
    parents = np.array([p for p, _ in BONES])
    children = np.array([c for _, c in BONES])
    return np.linalg.norm(joints[..., children, :] - joints[..., parents, :], axis=-1)


def fastest_foot_mps(joints: np.ndarray, fps: float = FPS) -> float:
    """The fastest frame-to-frame move (m/s) of any foot joint (ankles, toes: ``FOOT_JOINTS``) of
    joints ``(P, T, 22, 3)``, any person, any frame: where a foot pops."""
    feet = np.asarray(joints)[:, :, list(FOOT_JOINTS)]
    return float(np.linalg.norm(np.diff(feet, axis=1), axis=-1).max() * fps)


def with_bone_lengths(joints: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Joints ``(..., 22, 3)`` rebuilt from the root along their own bone directions with bone
    lengths ``lengths`` ``(..., 21)`` (m, ``BONES`` order): the root stays, every bone keeps
    its direction and takes the given length."""
    joints = np.asarray(joints, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.float64)
    if lengths.shape != joints.shape[:-2] + (NUM_JOINTS - 1,):
        expected = joints.shape[:-2] + (NUM_JOINTS - 1,)
        raise SkeletonError(f"bone lengths must have shape {expected}, got {lengths.shape}")
    out = joints.copy()
    for bone, (parent, child) in enumerate(BONES):  # parents come before their children
        direction = joints[..., child, :] - joints[..., parent, :]
        norm = np.linalg.norm(direction, axis=-1, keepdims=True)
        direction = np.where(norm > 1e-12, direction / np.maximum(norm, 1e-12), 0.0)
        out[..., child, :] = out[..., parent, :] + lengths[..., bone, None] * direction
    return out


def scaled_offsets(lengths: np.ndarray | None = None) -> np.ndarray:
    """Rest offsets ``(22, 3)`` (m, Y-up) with each bone rescaled to ``lengths`` (21,) (``BONES`` order);
    ``None`` gives :data:`REST_OFFSETS`."""
    offsets = REST_OFFSETS.copy()
    if lengths is not None:
        lengths = np.asarray(lengths, dtype=np.float64)
        if lengths.shape != (NUM_JOINTS - 1,):
            raise SkeletonError(f"bone lengths must have shape (21,), got {lengths.shape}")
        offsets[1:] *= (lengths / np.linalg.norm(offsets[1:], axis=-1))[:, None]
    return offsets


def rest_positions(offsets: np.ndarray) -> np.ndarray:
    """Joint positions ``(22, 3)`` (m, pelvis at the origin) of the rest pose with ``offsets`` (22, 3)."""
    positions = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        positions[j] = positions[PARENTS[j]] + offsets[j]
    return positions


def rest_pose(lengths: np.ndarray | None = None) -> np.ndarray:
    """Rest-pose joint positions ``(22, 3)`` (m, pelvis at the origin); ``lengths`` (21,) in
    ``BONES`` order rescales each rest offset to that length."""
    return rest_positions(scaled_offsets(lengths))


def check_joints(joints, source: str | None = None, single_person: bool = False) -> np.ndarray:
    """Validated joint positions as float64: ``(P, T, 22, 3)`` with P in (1, 2), or ``(T, 22, 3)``
    with ``single_person``; at least 2 frames, all finite. Raises :class:`ClipError` naming ``source``."""
    joints = np.asarray(joints, dtype=np.float64)
    if single_person:
        if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3):
            raise ClipError(f"joints must have shape (T, 22, 3), got {joints.shape}", source)
    elif joints.ndim != 4 or joints.shape[0] not in (1, 2) or joints.shape[2:] != (NUM_JOINTS, 3):
        raise ClipError(f"joints must have shape (2, T, 22, 3) (or (1, T, 22, 3)), got {joints.shape}", source)
    frames = joints.shape[-3]
    if frames < 2:
        raise ClipError(f"a clip needs at least 2 frames, got {frames}", source)
    if not np.isfinite(joints).all():
        raise ClipError("joints contain NaN or Inf", source)
    return joints
