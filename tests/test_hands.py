"""Hands that touch like hands (physics/hands.py): real touching pairs read as contact without
penetration, a wrist inside the other body still penetrates, and the pose set itself."""

import numpy as np
import pytest
from conftest import CMU, need
from scipy.spatial.transform import Rotation

from intergen_phys.motion.skeleton import rest_pose
from intergen_phys.physics.hands import HAND_POSES, NATURAL, NATURAL_CONE_DEG, WRIST_CONE_DEG
from intergen_phys.physics.metrics import measure
from intergen_phys.physics.scene import hand_length, scaled_offsets

FPS = 30.0


def _pair(*files):
    from intergen_phys.formats.convert import bvh_to_clip

    clip = bvh_to_clip([need(CMU / f) for f in files])
    return measure(clip.joints, clip.fps)


def test_a_hand_resting_on_a_shoulder_is_contact_not_penetration():
    """22_07+23_07: A's hand on B's shoulder for the whole clip (4.4 cm deep, 100 % of frames, before)."""
    result = _pair("pairs30/22_07.bvh", "pairs30/23_07.bvh")
    m = result.metrics
    assert m["contact_frame_ratio"] > 0.95
    assert m["penetration_frame_ratio"] == 0 and m["penetration_max_m"] <= 0.01  # at most a touch's compression
    assert all(any("a_R_hand" in p for p in e["pairs"]) for e in m["contact_events"])
    assert result.flags == []


def test_the_low_five_and_the_handshake_touch_hand_to_hand():
    low_five = _pair("pairs30/20_12.bvh", "pairs30/21_12.bvh")
    touching = np.flatnonzero(low_five.per_frame["contact"])
    assert 1 <= len(touching) <= 5  # the slap, in the frames the 30 fps capture holds
    assert any("hand|" in p and p.count("hand") == 2 for e in low_five.metrics["contact_events"] for p in e["pairs"])
    assert low_five.metrics["penetration_max_m"] == 0

    shake = _pair("pairs/18_01.bvh", "pairs/19_01.bvh")
    contact = shake.per_frame["contact"]
    assert contact[16:48].sum() >= 8 and not contact[:10].any() and not contact[-10:].any()
    assert shake.metrics["penetration_max_m"] == 0


def test_synchronized_jumping_jacks_do_not_penetrate():
    assert _pair("pairs30/22_16.bvh", "pairs30/23_16.bvh").metrics["penetration_frame_ratio"] == 0


def _facing(gap_shift: float) -> np.ndarray:
    """A in T-pose, B turned to face A's left hand, B moved ``gap_shift`` (m) along x."""
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    turn = Rotation.from_rotvec([0.0, np.pi / 2, 0.0]).as_matrix()
    b = (pose - pose[0]) @ turn.T + pose[0]
    b[:, 0] += gap_shift
    return np.stack([np.repeat(pose[None], 3, 0), np.repeat(b[None], 3, 0)])


def _body_gap(dx: float) -> float:
    return measure(_facing(dx), FPS).per_frame["body_distance_m"].min()


def _shift_for_body_gap(gap: float) -> float:
    """The B shift at which A's forearm (the body without the hands) is ``gap`` (m) from B."""
    lo, hi = 0.3, 2.0
    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _body_gap(mid) < gap else (lo, mid)
    return (lo + hi) / 2


@pytest.mark.parametrize("gap, contact, penetration", [(0.25, False, False), (0.06, True, False),
                                                        (-0.03, True, True)])
def test_a_hand_pointing_into_a_body(gap, contact, penetration):
    """A's straight hand points into B's chest. The wrist 6 cm off B: the hand as drawn enters B
    12 cm, but it can rest on it (contact, no penetration); the wrist 3 cm inside: penetration
    whatever the hand's pose; 25 cm off: no pose reaches."""
    joints = _facing(_shift_for_body_gap(gap))
    m = measure(joints, FPS).metrics
    assert (m["contact_frame_ratio"] == 1.0) is contact
    assert (m["penetration_frame_ratio"] == 1.0) is penetration
    if penetration:
        assert m["penetration_max_m"] > 0.02
    else:
        assert m["penetration_max_m"] == 0


def test_the_pose_set():
    directions, fractions = HAND_POSES
    angle = np.degrees(np.arccos(np.clip(directions[:, 2], -1, 1)))
    assert np.allclose(np.linalg.norm(directions, axis=1), 1)
    assert angle[0] == 0 and fractions[0] == 1  # pose 0 is the scene's straight hand
    assert angle.max() == pytest.approx(WRIST_CONE_DEG) and angle[:NATURAL].max() == pytest.approx(NATURAL_CONE_DEG)
    assert (fractions[:NATURAL] == 1).all() and (fractions < 1).any()  # natural: fingers straight


def test_hand_length_is_a_fraction_of_stature_from_the_leg():
    # the reference skeleton: hip-to-ankle 0.786 m -> stature 1.60 m -> hand 0.173 m (0.108 of it)
    reference = hand_length(scaled_offsets(None))
    assert 0.16 < reference < 0.19
    longer = scaled_offsets(None) * 1.1
    assert hand_length(longer) == pytest.approx(1.1 * reference)


def _brute_force_body(scene, poses, geom, body, reach):
    """What hand_contacts gives one hand against the other body, every body capsule measured."""
    from intergen_phys.physics.capsules import capsule_distance, geom_capsules
    from intergen_phys.physics.hands import hand_poses

    mine = hand_poses(scene, poses, geom)
    p, q, r = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, body)
    to_wrist = capsule_distance(mine.wrist[:, None], mine.wrist[:, None], 0.0, p, q, r)
    near = np.flatnonzero(to_wrist.min(axis=1) < reach(mine))
    if not near.size:
        return near, np.zeros(0), np.zeros(0)
    d = capsule_distance(mine.wrist[near, None, None], mine.tips[near, :, None], mine.radius, p[near, None],
                         q[near, None], r)  # (N, K, G)
    natural = d[:, :NATURAL].reshape(len(near), -1)
    return near, natural.min(axis=1), np.clip(-d.min(axis=2).max(axis=1), 0, None)


def _walkers_meeting(frames: int = 150) -> np.ndarray:
    from intergen_phys.data.synthetic import walk

    a = walk(frames, start=(0.0, -1.2), heading=0.0, stop_after=frames // 3)
    b = walk(frames, start=(0.1, 1.2), heading=np.pi, stop_after=frames // 3, phase=np.pi)
    return np.stack([a, b])


@pytest.mark.parametrize("files", [("pairs30/22_07.bvh", "pairs30/23_07.bvh"), "walkers"])
def test_measuring_only_the_capsules_a_pose_can_reach_first_is_exact(files):
    """hand_contacts measures, per frame, only the body capsules within the hand's length of the one
    nearest the wrist; measuring every capsule gives the same distances and depths."""
    from intergen_phys.formats.convert import bvh_to_clip
    from intergen_phys.physics.hands import HAND_SEGMENTS, hand_contacts
    from intergen_phys.physics.retarget import retarget, scene_for
    from intergen_phys.physics.scene import run_poses

    joints = _walkers_meeting() if files == "walkers" else bvh_to_clip([need(CMU / f) for f in files]).joints
    scene = scene_for(joints)
    poses = run_poses(scene, retarget(scene, joints))
    hands = [set(int(g) for g in scene.geom_ids(p, HAND_SEGMENTS)) for p in range(2)]
    contacts = hand_contacts(scene, poses)
    checked = 0
    for person in range(2):
        body = np.array([g for g in np.flatnonzero(scene.geom_person == 1 - person) if g not in hands[1 - person]])
        for geom in hands[person]:
            # the hand's entry against the body (its hand-hand entries name a hand as nearest)
            got = next(h for h in contacts if h.hand == geom and np.isin(h.nearest, body).all())

            def reach(mine):
                return np.linalg.norm(mine.tips[:, 0] - mine.wrist, axis=-1).max() + mine.radius + 0.02

            near, distance, depth = _brute_force_body(scene, poses, geom, body, reach)
            np.testing.assert_array_equal(got.distance[near], distance)
            np.testing.assert_array_equal(got.depth[near], depth)
            checked += len(near)
    assert checked > 30  # the hands were near the other body in many frames


def _hands_reaching_for_each_other(frames: int = 40) -> np.ndarray:
    """A in the rest pose (arms out along x) and B the same, moved along x so that B's right
    wrist faces A's left wrist along one line, from 0.45 m apart down to 0: two hands
    pointing into each other."""
    a = rest_pose()
    a[:, 1] -= a[:, 1].min()
    span = a[20, 0] - a[21, 0]  # left wrist minus right wrist, along x
    gap = np.linspace(0.45, 0.0, frames)
    b = a[None] + (span + gap)[:, None, None] * np.array([1.0, 0, 0])
    return np.stack([np.repeat(a[None], frames, axis=0), b])


def test_hand_against_hand_tries_every_pose_pair_where_no_natural_pair_is_clear():
    """Hand against hand: the distance over the natural pose pairs, the depth over every pair,
    measured with all pairs only where no natural pair is clear; against every pair measured in
    every near frame: the same. Two hands pointing into each other from 0.45 m to 0 apart:
    frames where a natural pair is clear, frames where only a wide pair is (depth 0 all the same),
    and frames where none is (depth > 0)."""
    from intergen_phys.physics.capsules import capsule_distance
    from intergen_phys.physics.hands import hand_contacts, hand_poses
    from intergen_phys.physics.retarget import retarget, scene_for
    from intergen_phys.physics.scene import run_poses

    joints = _hands_reaching_for_each_other()
    scene = scene_for(joints)
    poses = run_poses(scene, retarget(scene, joints))
    contacts = hand_contacts(scene, poses)
    mine_id, theirs_id = int(scene.geom_ids(0, ("L_hand",))[0]), int(scene.geom_ids(1, ("R_hand",))[0])
    got = next(h for h in contacts if h.hand == mine_id and (h.nearest == theirs_id).all())
    mine, theirs = hand_poses(scene, poses, mine_id), hand_poses(scene, poses, theirs_id)
    d = capsule_distance(mine.wrist[:, None, None], mine.tips[:, :, None], mine.radius,
                         theirs.wrist[:, None, None], theirs.tips[:, None, :], theirs.radius)  # (T, K, K)
    natural, every = d[:, :NATURAL, :NATURAL].reshape(len(d), -1), d.reshape(len(d), -1)
    np.testing.assert_array_equal(got.distance, natural.min(1))
    np.testing.assert_array_equal(got.depth, np.clip(-every.max(1), 0, None))
    only_wide = (natural.max(1) < 0) & (every.max(1) >= 0)
    assert (natural.max(1) >= 0).sum() > 3 and only_wide.sum() > 3 and (got.depth > 0).sum() > 3
