"""Hands that touch like hands: person-person contact of a hand whose pose the clip does not hold.

A clip's 22 joints end at the wrist: nothing in it says where the palm points or whether the
fingers are curled. The scene's hand capsule (:data:`.scene.SEGMENTS`) continues the forearm
straight, which is one guess among many; a real hand resting on a shoulder bends at the wrist
(the CMU captures, whose finger marker lies 7 cm past the wrist, have the hand 29-38 degrees off
the forearm line) and its fingers drape over what they touch. Judging the straight guess would
call every resting hand a penetration (the captured hand on a shoulder: 4.4 cm, 100 % of frames).

So a hand gets the benefit of the doubt within its range of motion. Each hand is tried in
:data:`HAND_POSES` poses: directions in a cone of :data:`WRIST_CONE_DEG` around the forearm line
(wrist flexion/extension reaches 60-80 degrees, and forearm pronation/supination turns that
plane through +-80 degrees, so the whole cone is reachable; Norkin & White, *Measurement of
Joint Motion*, 5th ed.), each with the fingers straight and curled (the hand shortened to its
palm, :data:`CURLED_FRACTION`). Per frame:

* the hand's **distance** to the other person is the least over its natural poses (fingers
  straight, within :data:`NATURAL_CONE_DEG` of the forearm line: the CMU captures' finger marker
  lies 29-38 degrees off it, 10th-90th percentile, over all frames of the three real pairs), so
  contact is seen where a hand held as people hold them touches or enters the other body, and a
  hand that would have to bend far to reach is not called touching;
* its **penetration depth** is the least depth of any pose (0 when some pose is clear): a hand
  whose straight guess enters a body but which could rest on it instead is touching, and a hand
  whose wrist is inside the other person penetrates whatever its pose.

Hand against hand (a handshake, a low-five): both hands' poses are free, so the depth is the
least over pairs of poses. Each hand's pose is chosen per opponent (its body, its hands)
separately, which can only understate the depth of a hand wedged between two bodies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from intergen_phys.physics.capsules import capsule_distance, geom_capsules, point_capsule_distance
from intergen_phys.physics.scene import HAND_SEGMENTS, PoseResult, Scene

WRIST_CONE_DEG = 60.0
NATURAL_CONE_DEG = 30.0
CURLED_FRACTION = 0.55  # wrist to knuckles over wrist to fingertip (palm length / hand length)
_RINGS_DEG = (0.0, NATURAL_CONE_DEG, WRIST_CONE_DEG)
_AZIMUTHS = 8


def _pose_directions() -> np.ndarray:
    """Unit directions ``(K, 3)`` in a frame whose z is the forearm line: the axis, then rings."""
    out = [(0.0, 0.0, 1.0)]
    for ring in _RINGS_DEG[1:]:
        polar = np.radians(ring)
        for k in range(_AZIMUTHS):
            az = 2 * np.pi * k / _AZIMUTHS
            out.append((np.sin(polar) * np.cos(az), np.sin(polar) * np.sin(az), np.cos(polar)))
    return np.array(out)


#: (direction in the forearm frame, length fraction) of every pose tried; pose 0 is the scene's,
#: poses ``[:NATURAL]`` the natural ones (straight fingers, the axis and the inner ring).
HAND_POSES: tuple[np.ndarray, np.ndarray] = (
    np.concatenate([_pose_directions()] * 2),
    np.repeat([1.0, CURLED_FRACTION], len(_pose_directions())),
)
NATURAL = 1 + _AZIMUTHS


@dataclass
class HandCapsules:
    """Every pose of one hand per frame: segment ``wrist -> tips[:, k]`` (Z-up, m) of radius ``radius``."""

    wrist: np.ndarray  # (T, 3)
    tips: np.ndarray  # (T, K, 3)
    radius: float


def hand_poses(scene: Scene, poses: PoseResult, geom: int) -> HandCapsules:
    """The poses of the hand geom ``geom`` in every frame, around the scene's straight one."""
    p, q, r = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, np.array([geom]))
    p, q = p[:, 0], q[:, 0]
    body = scene.model.geom_bodyid[geom]  # the wrist joint's body: one end of the capsule is on it
    at_p = (np.linalg.norm(p - poses.body_xpos[:, body], axis=-1)
            < np.linalg.norm(q - poses.body_xpos[:, body], axis=-1))[:, None]
    wrist, tip = np.where(at_p, p, q), np.where(at_p, q, p)
    reach = tip - wrist
    length = np.linalg.norm(reach, axis=-1, keepdims=True)
    axis = reach / np.maximum(length, 1e-9)
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    side = np.cross(axis, helper)
    side /= np.linalg.norm(side, axis=-1, keepdims=True)
    up = np.cross(axis, side)
    directions, fractions = HAND_POSES
    world = (directions[None, :, 0, None] * side[:, None] + directions[None, :, 1, None] * up[:, None]
             + directions[None, :, 2, None] * axis[:, None])
    return HandCapsules(wrist, wrist[:, None] + world * (length[:, None] * fractions[None, :, None]), float(r[0]))


@dataclass
class HandContact:
    """One hand (geom id) against one opponent (the other body, or one of its hands), per frame
    ``(T,)``: the least distance of its natural poses (m, negative inside), the least depth of
    any pose (m, >= 0), and the opponent geom nearest that natural pose."""

    hand: int
    distance: np.ndarray
    depth: np.ndarray
    nearest: np.ndarray


def _poses_against(hand: HandCapsules, frames: np.ndarray, poses: slice, caps: tuple) -> np.ndarray:
    """Distances ``(F, K', M)`` (m) of ``hand``'s poses ``poses`` in ``frames`` ``(F,)`` to M
    capsules per frame ``caps`` (``p``, ``q`` ``(F, 1, M, 3)``, ``r`` ``(F, 1, M)``)."""
    return capsule_distance(hand.wrist[frames, None, None], hand.tips[frames, poses, None], hand.radius, *caps)


def _pose_pairs(mine: HandCapsules, theirs: HandCapsules, frames: np.ndarray, poses: slice) -> np.ndarray:
    """Distances ``(F, K', K')`` (m) between two hands' poses ``poses`` in ``frames`` ``(F,)``."""
    return capsule_distance(mine.wrist[frames, None, None], mine.tips[frames, poses, None], mine.radius,
                            theirs.wrist[frames, None, None], theirs.tips[frames, None, poses], theirs.radius)


def hand_contacts(scene: Scene, poses: PoseResult, reach_margin: float = 0.02) -> list[HandContact]:
    """Every hand of each person against the other person's body and against each of its hands.

    Only frames where the opponent lies within the hand's length plus ``reach_margin`` (m) of
    the wrist are searched: elsewhere no pose reaches it (depth 0) and the distance is the
    straight pose's.
    """
    frames = poses.geom_xpos.shape[0]
    out: list[HandContact] = []
    hands = [scene.geom_ids(p, HAND_SEGMENTS) for p in range(scene.persons)]
    posed = {int(g): hand_poses(scene, poses, g) for person_hands in hands for g in person_hands}
    for person in range(scene.persons):
        other = 1 - person
        body = np.array([g for g in np.flatnonzero(scene.geom_person == other) if g not in hands[other]])
        body_caps = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, body)
        for geom in hands[person]:
            mine = posed[int(geom)]
            length = np.linalg.norm(mine.tips[:, 0] - mine.wrist, axis=-1).max()
            reach = length + mine.radius + reach_margin
            p, q, r = body_caps
            to_wrist = point_capsule_distance(mine.wrist[:, None], p, q, r)  # (T, G)
            is_near = to_wrist.min(axis=1) < reach
            near, far = np.flatnonzero(is_near), np.flatnonzero(~is_near)
            distance, nearest, depth = np.empty(frames), np.empty(frames, dtype=body.dtype), np.zeros(frames)
            # Out of reach, the distance is the straight pose's (near frames measure every pose).
            straight = capsule_distance(mine.wrist[far, None], mine.tips[far, 0, None], mine.radius,
                                        p[far], q[far], r)  # (F, G)
            distance[far], nearest[far] = straight.min(axis=1), body[straight.argmin(axis=1)]
            if near.size:
                # Every pose is a segment from the wrist within ``length`` of it, so a capsule whose
                # wrist distance exceeds the nearest one's by more than ``length`` is never any pose's
                # nearest (it is at least that far minus ``length``; the nearest at most that far):
                # only the capsules within that band are measured, and the result is exact.
                wd = to_wrist[near]
                band = int((wd <= wd.min(axis=1, keepdims=True) + length).sum(axis=1).max())
                order = np.argsort(wd, axis=1, kind="stable")[:, :band]  # (N, M): the M nearest per frame
                at = near[:, None]
                caps = p[at, order][:, None], q[at, order][:, None], r[order][:, None]  # (N, 1, M, ...)
                d = _poses_against(mine, near, slice(0, NATURAL), caps)  # (N, NATURAL, M)
                natural = d.reshape(len(near), -1)
                distance[near] = natural.min(axis=1)
                nearest[near] = body[order[np.arange(len(near)), natural.argmin(axis=1) % band]]
                # The least depth of any pose is 0 wherever a natural pose is clear; only the other
                # frames try the wide and curled poses (the same result, in a fraction of the work).
                clearest = d.min(axis=2).max(axis=1)
                unclear = np.flatnonzero(clearest < 0)
                if unclear.size:
                    rest = _poses_against(mine, near[unclear], slice(NATURAL, None), tuple(c[unclear] for c in caps))
                    clearest[unclear] = np.maximum(clearest[unclear], rest.min(axis=2).max(axis=1))
                depth[near] = np.clip(-clearest, 0, None)
            out.append(HandContact(int(geom), distance, depth, nearest))
            if person == 1:
                continue  # hand-hand pairs once, from person 0's side
            for other_geom in hands[other]:
                theirs = posed[int(other_geom)]
                distance = capsule_distance(mine.wrist, mine.tips[:, 0], mine.radius, theirs.wrist,
                                            theirs.tips[:, 0], theirs.radius)
                depth = np.zeros(frames)
                near = np.flatnonzero(np.linalg.norm(mine.wrist - theirs.wrist, axis=-1) < 2 * reach)
                if near.size:
                    natural = _pose_pairs(mine, theirs, near, slice(0, NATURAL)).reshape(len(near), -1)
                    distance[near] = natural.min(axis=1)
                    # As against a body: every pair of poses only where no natural pair is clear.
                    clearest = natural.max(axis=1)
                    unclear = np.flatnonzero(clearest < 0)
                    if unclear.size:
                        every = _pose_pairs(mine, theirs, near[unclear], slice(None))
                        clearest[unclear] = every.reshape(len(unclear), -1).max(axis=1)
                    depth[near] = np.clip(-clearest, 0, None)
                out.append(HandContact(int(geom), distance, depth, np.full(frames, int(other_geom))))
    return out
