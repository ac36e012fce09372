import numpy as np
import pytest
from numeric import REPRESENTATION_REL, assert_close

from intergen_phys.data.synthetic import example_pair
from intergen_phys.errors import ClipError, SkeletonError
from intergen_phys.motion import processing
from intergen_phys.motion import representation as rep
from intergen_phys.motion.rotations import forward_kinematics, inverse_kinematics
from intergen_phys.motion.skeleton import PARENTS, REST_OFFSETS, bone_lengths, with_bone_lengths

#: The official foot-contact thresholds (reference README): squared speed in m^2/frame^2, heights in m.
FEET_THRE, CONTACT_HEIGHTS = 0.001, {7: 0.12, 10: 0.05, 8: 0.12, 11: 0.05}


def assert_contacts_match(name: str, got: np.ndarray, want: np.ndarray, tol: float) -> None:
    """The four contact channels equal, except on frames where the official positions lie within
    ``tol`` (m) of a threshold: another CPU's last-bit difference may decide those either way."""
    positions = want[:, :66].reshape(-1, 22, 3)
    velocity = want[:, 66:132].reshape(-1, 22, 3)
    for channel, joint in enumerate((7, 10, 8, 11)):
        speed2 = np.sum(velocity[:, joint] ** 2, axis=-1)
        height = positions[:, joint, 1]
        # d(v^2) = 2 |v| dv with dv <= 2 tol (a difference of two positions)
        borderline = (np.abs(speed2 - FEET_THRE) <= 4 * np.sqrt(speed2) * tol) | (
            np.abs(height - CONTACT_HEIGHTS[joint]) <= tol)
        differ = got[:, 258 + channel] != want[:, 258 + channel]
        assert not np.any(differ & ~borderline), f"{name}: contact {joint} differs away from a threshold"


def assert_features_match(name: str, got: np.ndarray, want: np.ndarray) -> None:
    """Positions, velocities and rotations within the representation's tolerance, contacts exact."""
    scale = float(np.abs(want[:, :66]).max())  # velocities are differences of positions of this size
    assert_close(f"{name}/positions", got[:, :66], want[:, :66], REPRESENTATION_REL)
    assert_close(f"{name}/velocities", got[:, 66:132], want[:, 66:132], REPRESENTATION_REL, scale)
    np.testing.assert_array_equal(got[:, 132:258], want[:, 132:258])  # copied unchanged (officially too)
    assert_contacts_match(name, got, want, REPRESENTATION_REL * scale)


@pytest.mark.parity
def test_process_motion_matches_official(reference):
    ref = reference("representation")
    for k in (1, 2):
        data, quat, xz = processing.process_motion(ref[f"person{k}_motion"], float(ref["feet_thre"]),
                                                   int(ref["prev_frames"]))
        expected = ref[f"person{k}_data"]
        assert data.shape == expected.shape == (119, 262)
        assert data.dtype == np.float32 and quat.dtype == np.float32 and xz.dtype == np.float64
        # float32 einsum, norms and quaternion products: within REPRESENTATION_REL (tests/numeric.py)
        assert_features_match(f"representation/person{k}", data, expected)
        assert_close(f"representation/person{k}/root_quat_init", quat, ref[f"person{k}_root_quat_init"],
                     REPRESENTATION_REL)
        assert_close(f"representation/person{k}/root_pose_init_xz", xz, ref[f"person{k}_root_pose_init_xz"],
                     REPRESENTATION_REL)


@pytest.mark.parity
def test_align_pair_matches_official(reference):
    ref = reference("representation")
    f1, q1, x1 = processing.process_motion(ref["person1_motion"])
    f2, q2, x2 = processing.process_motion(ref["person2_motion"])
    before = f2.copy()
    relative, aligned = processing.align_pair(f1, f2, q1, q2, x1, x2)
    assert_close("alignment/relative", relative, ref["relative"], REPRESENTATION_REL)
    assert_features_match("alignment/motion2_aligned", aligned, ref["motion2_aligned"])
    np.testing.assert_array_equal(f2, before)  # unlike the official code, no in-place change
    pair, rel2 = processing.process_pair(ref["person1_motion"], ref["person2_motion"])
    # the same computation in the same process: bit for bit
    np.testing.assert_array_equal(pair[1], aligned)
    np.testing.assert_array_equal(rel2, relative)


@pytest.mark.parity
def test_mirror_matches_official(reference):
    ref = reference("mirror")
    mirrored = rep.mirror(ref["motion"])
    np.testing.assert_array_equal(mirrored, ref["mirrored"])  # bit for bit: sign flips and swaps only
    data, quat, xz = processing.process_motion(mirrored)
    assert_features_match("mirror/data", data, ref["mirrored_data"])
    assert_close("mirror/root_quat_init", quat, ref["mirrored_root_quat_init"], REPRESENTATION_REL)
    assert_close("mirror/root_pose_init_xz", xz, ref["mirrored_root_pose_init_xz"], REPRESENTATION_REL)
    np.testing.assert_array_equal(rep.mirror(mirrored), ref["motion"])  # an involution


@pytest.mark.parity
def test_joints_to_features_reproduces_official_parts(reference):
    ref = reference("representation")
    official = ref["person1_data"]
    # Re-encode the canonical joints with the official rotations: positions, velocities and
    # contacts of the first T-1 frames must agree with the official features.
    joints = rep.features_to_joints(official)
    feats = rep.joints_to_features(joints, rotations=official[:, 132:258])
    # bit for bit: positions pass through, velocities are one float32 subtraction (element-wise)
    np.testing.assert_array_equal(feats[:, :132], official[:-1, :132])
    np.testing.assert_array_equal(feats[:, 258:], official[:-1, 258:])
    same = rep.joints_to_features(joints, rotations=official[:, 132:258], keep_length=True)
    assert same.shape == official.shape
    np.testing.assert_allclose(same[:-1], feats)


def test_inverse_kinematics_recovers_positions():
    joints = example_pair().joints[0].astype(np.float64)
    local, _ = inverse_kinematics(joints, REST_OFFSETS)
    lengths = bone_lengths(joints)[0]
    offsets = np.zeros((22, 3))
    offsets[1:] = REST_OFFSETS[1:] / np.linalg.norm(REST_OFFSETS[1:], axis=-1, keepdims=True) * lengths[:, None]
    recon = forward_kinematics(joints[:, 0], local, offsets)
    # The synthetic motion is built from these rest directions: exact up to float error. It is stored
    # in float32 (coordinates up to ~3 m: 1.8e-7 per rounding), the IK and FK run in float64 down a
    # chain of up to 7 bones: 7 * 1.8e-7 = 1.3e-6 worst; 1e-6 has held on every path tried (bone
    # directions are unit vectors, so errors do not grow along the chain)
    assert np.abs(recon - joints).max() < 1e-6
    six = rep.local_rotations_6d(joints)
    assert six.shape == (joints.shape[0], 21, 6)


def test_joints_to_features_rejects_bad_input():
    with pytest.raises(ClipError, match="shape"):
        rep.joints_to_features(np.zeros((10, 21, 3)))
    bad = np.zeros((10, 22, 3))
    bad[3, 4, 1] = np.nan
    with pytest.raises(ClipError, match="NaN"):
        rep.joints_to_features(bad)
    with pytest.raises(ClipError, match="shape"):
        processing.process_motion(np.zeros((10, 191)))
    with pytest.raises(ClipError, match="2 frames"):
        processing.process_motion(np.zeros((1, 192)))


def test_foot_contact_rule_is_strict():
    pos = np.zeros((3, 22, 3), dtype=np.float32)
    pos[:, 7, 1] = 0.12  # exactly the ankle threshold: not a contact
    pos[:, 10, 1] = 0.049
    pos[1:, 8, 0] = 0.0317  # 0.0317^2 = 0.001005 > feet_thre in frame 0, still after
    contact = rep.foot_contacts(pos)
    assert contact[:, 0].tolist() == [0, 0]
    assert contact[:, 1].tolist() == [1, 1]
    assert contact[0, 2] == 0 and contact[1, 2] == 1


def test_with_bone_lengths_keeps_directions():
    joints = example_pair().joints[0]
    lengths = bone_lengths(joints) * np.linspace(0.8, 1.2, 21)
    out = with_bone_lengths(joints, lengths)
    assert np.allclose(bone_lengths(out), lengths)
    assert np.array_equal(out[:, 0], joints[:, 0])
    bones = lambda j: j[:, 1:] - j[:, list(PARENTS[1:])]  # noqa: E731
    norms = np.linalg.norm(bones(out), axis=-1) * np.linalg.norm(bones(joints), axis=-1)
    cos = (bones(out) * bones(joints)).sum(-1) / norms
    assert cos.min() > 1 - 1e-6  # the example is float32
    with pytest.raises(SkeletonError):
        with_bone_lengths(joints, lengths[0])


def test_joints_to_features_takes_a_pair_as_features_to_joints_gives_it():
    joints = example_pair(30).joints
    features = rep.joints_to_features(joints)
    assert features.shape == (2, 29, 262)
    assert np.array_equal(features[1], rep.joints_to_features(joints[1]))
    assert np.abs(rep.features_to_joints(features) - joints[:, :-1]).max() < 1e-6
