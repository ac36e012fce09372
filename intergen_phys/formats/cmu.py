"""CMU motion-capture BVH files: their skeletons, the added T-pose, and the tilted capture floor.

The CMU BVH conversions come with three skeletons:

* ``cmu31`` (the pair 18_01/19_01): ``Hips, LHipJoint, LeftUpLeg, ..., Neck1, Head``,
  CMU ASF length units (metres = value x 0.0254 / 0.45), 120 fps.
* ``asf31`` (e.g. 16_01): the same skeleton under the ASF names ``hip, lfemur, ltibia,
  ..., upperneck, head``, same units.
* ``daz`` (most single trials): ``hip, abdomen, chest, neck, head, lCollar, lShldr, ...,
  lButtock, lThigh, lShin, lFoot`` in centimetres, no toe joint (the foot's End Site is
  the toe).

The joint maps of these skeletons (and of the other rigs) are in :mod:`intergen_phys.formats.rigs`.
Why the virtual joints: the CMU skeleton has no joint between the
upper spine and the neck base (its ``Neck`` sits on ``Spine1`` with zero offset) and its
clavicles start on the spine with zero offset, where SMPL's spine3 sits ~5 cm above
spine2 and its collars ~40% of the way out to the shoulders; the Daz skeleton's root sits
at hip-joint height, where SMPL's pelvis is ~8 cm above the hip joints. The fractions
follow SMPL's rest proportions. Frame: the file's Y-up world, kept.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from intergen_phys.formats.bvh import Bvh
from intergen_phys.motion.skeleton import TOES

#: After the added T-pose the CMU conversions blend into the capture over ~7 frames at
#: 120 fps: joints there move at 6-29 m/s with accelerations of 300-1700 m/s^2 (median in
#: the capture: 50-100) and dip up to 3 cm below the real floor, which would put the clip's
#: floor (its lowest joint) under the captured one. Measured the same on every file here.
TPOSE_BLEND_SECONDS = 8 / 120


def tpose_blend_frames(fps: float) -> int:
    """Frames to drop after a T-pose at ``fps`` (8 at 120 fps)."""
    return int(np.ceil(TPOSE_BLEND_SECONDS * fps))


#: Horizontal toe speed (m/s) under which a toe joint counts as planted for floor fitting.
PLANTED_SPEED_MPS = 0.3
#: Shortest extent (m) of planted toe positions along which a floor slope is fitted.
MIN_FLOOR_SPAN_M = 1.0


def floor_slope(joints: np.ndarray, fps: float) -> tuple[np.ndarray, float]:
    """The capture floor's rise (m per m) along the main direction of travel, ``(direction xz, rise)``.

    Planted toe joints (L_foot/R_foot slower than 0.3 m/s horizontally) of every person give
    floor samples; the rise is their least-squares height slope along the principal axis of
    their horizontal positions. Only that axis is fitted (the perpendicular spread of a walk's
    footprints is too small to tell a slope); with fewer than 10 samples or a span under 1 m
    the rise is 0. Measured on the CMU files here: +2.0 cm/m for subjects 02, 07, 08,
    +0.7 for 05/06 and -0.7 for 10/12 (residual 3-10 mm), i.e. capture floors tilted ~0.4-1.2 deg.
    """
    toes = np.asarray(joints)[:, :, list(TOES)]  # (P, T, 2, 3)
    speed = np.linalg.norm(np.diff(toes[..., [0, 2]], axis=1), axis=-1) * fps
    pts = toes[:, :-1][speed < PLANTED_SPEED_MPS]
    if len(pts) < 10:
        return np.array([1.0, 0.0]), 0.0
    xz = pts[:, [0, 2]] - pts[:, [0, 2]].mean(0)
    direction = np.linalg.svd(xz, full_matrices=False)[2][0]
    along = xz @ direction
    if np.ptp(along) < MIN_FLOOR_SPAN_M:
        return direction, 0.0
    rise = np.polyfit(along, pts[:, 1], 1)[0]
    return direction, float(rise)


def level_floor(joints: np.ndarray, fps: float) -> tuple[np.ndarray, float]:
    """Rotate ``joints`` (P, T, 22, 3) about a horizontal axis so the fitted floor is level.

    Returns the levelled joints and the tilt removed (degrees). One rigid rotation about the
    clip's centre, so bone lengths, contacts and the persons' relative placement are unchanged.
    """
    direction, rise = floor_slope(joints, fps)
    if rise == 0.0:
        return np.asarray(joints), 0.0
    angle = np.arctan(rise)
    d = np.array([direction[0], 0.0, direction[1]])
    axis = np.cross(d, [0.0, 1.0, 0.0])  # tilting d up by +angle about this axis
    axis /= np.linalg.norm(axis)
    rot = Rotation.from_rotvec(-angle * axis).as_matrix()
    centre = np.asarray(joints).reshape(-1, 3).mean(0)
    levelled = (np.asarray(joints) - centre) @ rot.T + centre
    return levelled, float(np.degrees(angle))


def leading_rest_frames(bvh: Bvh) -> int:
    """How many leading frames are not captured motion: the added T-pose (and dropouts).

    The CMU BVH conversions prepend a rest pose to most files (not all: 16_01 has none),
    written with the root rotation exactly (0, 0, 0); 09_10 also starts with four dropout
    frames written the same way (its root 1 m below the floor). Captured data never has all
    three root angles exactly zero, so every leading frame that does is dropped.
    """
    root = bvh.joints[0]
    cols = [root.channel_start + i for i, c in enumerate(root.channels) if c.endswith("rotation")]
    zero = np.all(bvh.motion[:, cols] == 0.0, axis=1)
    return int(np.argmin(zero)) if not zero.all() else int(zero.size)
