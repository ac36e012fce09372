"""The physically judged audit: ballistic flight, load-bearing slip, bone drift, penetration on real
contact, and the calibration of every flag on real capture."""

import json

import numpy as np
import pytest

from intergen_phys.data.synthetic import example_pair
from intergen_phys.motion.skeleton import ANKLES, HIPS, KNEES, TOES, bone_lengths, rest_pose, with_bone_lengths
from intergen_phys.physics.capsules import geom_capsules
from intergen_phys.physics.frame import to_yup
from intergen_phys.physics.ground import GRAVITY_MPS2, ballistic_residual
from intergen_phys.physics.metrics import ARTIFACTS, LOWER_IS_WORSE, MetricParams, flags, measure, shipped_baseline
from intergen_phys.physics.project import _two_bone_knee
from intergen_phys.physics.retarget import retarget, scene_for
from intergen_phys.physics.scene import run_poses

FPS = 30.0


def standing(frames=20, knee_bend=0.0):
    """The reference skeleton standing still, lowest joint on the floor ``(T, 22, 3)``; with
    ``knee_bend`` (m) everything above the knees is lowered by that much and the knees bend."""
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    joints = np.repeat(pose[None], frames, axis=0)
    if knee_bend:
        legs = {*KNEES, *ANKLES, *TOES}
        upper = [j for j in range(22) if j not in legs]
        joints[:, upper, 1] -= knee_bend
        _place_knees(joints, pose)
    return joints


def _place_knees(joints, pose):
    """Knees by two-bone IK from each hip to its ankle, with the rest pose's thigh and shin lengths."""
    for side in range(2):
        hip, knee, ankle = HIPS[side], KNEES[side], ANKLES[side]
        thigh = np.full(len(joints), np.linalg.norm(pose[knee] - pose[hip]))
        shin = np.full(len(joints), np.linalg.norm(pose[ankle] - pose[knee]))
        hint = joints[:, knee] + [0.0, 0.0, 0.2]  # knees bend forward
        joints[:, knee] = _two_bone_knee(joints[:, hip], joints[:, ankle], hint, thigh, shin)


def jump(hold_frames=0):
    """Standing, then a rigid ballistic jump (0.5 s flight, g = 9.81), optionally held at its apex."""
    flight = 0.5
    t = np.arange(int(round(flight * FPS)) + 1) / FPS
    height = np.clip(GRAVITY_MPS2 * flight / 2 * t - GRAVITY_MPS2 * t**2 / 2, 0, None)
    apex = int(height.argmax())
    height = np.concatenate([height[:apex + 1], np.full(hold_frames, height[apex]), height[apex + 1:]])
    offsets = np.concatenate([np.zeros(15), height, np.zeros(15)])
    joints = standing(len(offsets))
    joints[..., 1] += offsets[:, None]
    return joints[None]


def test_ballistic_residual_is_zero_on_a_parabola_and_not_on_a_hover():
    t = np.arange(15) / FPS
    assert ballistic_residual(1.0 + 2.0 * t - GRAVITY_MPS2 * t**2 / 2, FPS) < 1e-9
    assert ballistic_residual(np.full(15, 1.0), FPS) > 0.01  # held in the air for 0.5 s


def test_a_ballistic_jump_is_not_unsupported_and_the_same_jump_held_longer_is():
    plain = measure(jump(), FPS)
    assert plain.metrics["float_mm"] > 30  # PhysDiff counts the flight as floating
    assert plain.metrics["float_unsupported_mm"] == 0 and "float" not in plain.flags
    assert plain.metrics["flights"] == 1 and plain.metrics["unexplained_flights"] == 0
    held = measure(jump(hold_frames=9), FPS)  # 0.3 s at the apex
    assert held.metrics["unexplained_flights"] == 1 and "float" in held.flags
    assert held.metrics["float_unsupported_mm"] == pytest.approx(held.metrics["float_mm"], rel=0.05)


def test_a_long_hover_is_unsupported_even_when_low():
    hover = standing(60)
    hover[10:50, :, 1] += 0.08  # 8 cm up for 1.3 s, no arc
    m = measure(hover[None], FPS)
    assert "float" in m.flags and m.metrics["float_unsupported_mm"] > 30


def _lifted(offsets):
    """The standing skeleton lifted by ``offsets`` (m) per frame, as one person ``(1, T, 22, 3)``."""
    joints = standing(len(offsets))
    joints[..., 1] += np.asarray(offsets)[:, None]
    return joints[None]


def test_a_slow_fall_and_one_frame_teleports_are_unsupported():
    t = np.arange(0, 0.5, 1 / FPS)
    slow_fall = np.clip(np.concatenate([np.zeros(10), 0.4 - 1.5 * t**2, np.zeros(10)]), 0, None)  # a = -3 m/s^2
    m = measure(_lifted(slow_fall), FPS)
    assert "float" in m.flags and m.metrics["unexplained_flights"] == 1
    for up in (0.1, 0.2):  # one frame in the air: judged with its supported neighbours
        spike = np.zeros(30)
        spike[15] = up
        assert "float" in measure(_lifted(spike), FPS).flags
    # a genuine 1-frame hop of 6 cm is not possible either (it needs 0.22 s in the air)


@pytest.mark.parametrize("fps", [30.0, 120.0])
def test_take_off_and_landing_frames_need_not_be_ballistic(fps):
    """The COM of a real jump: the take-off frames still accelerating up and the landing frames
    compressed, 8 cm under the parabola. At 30 fps the fit with those frames misses by more than
    the tolerance; without them the flight is ballistic. A hover is not rescued by leaving frames
    out, and neither is a flight whose second half jumps 15 cm (a teleport mid-air)."""
    from intergen_phys.physics.ground import GroundParams, flight_residual

    tolerance = GroundParams().ballistic_residual_m
    trim = int(round(fps / 30))
    t = np.arange(-3 * trim, int(0.4 * fps) + 1 + 3 * trim) / fps
    com = 0.3 + 1.96 * t - GRAVITY_MPS2 * t**2 / 2
    com[:3 * trim] -= 0.08
    com[-3 * trim:] -= 0.08
    flight = com[3 * trim:-3 * trim]
    start, stop = 3 * trim, 3 * trim + len(flight)
    if fps == 30:
        assert ballistic_residual(com[start - 1:stop + 1], fps) > tolerance
    assert flight_residual(com, start, stop, fps) < 1e-6
    hover = com.copy()
    hover[start:stop] = flight.max()
    assert flight_residual(hover, start, stop, fps) > tolerance
    broken = com.copy()
    broken[start + len(flight) // 2:stop] += 0.15
    assert flight_residual(broken, start, stop, fps) > tolerance


def _dragged_foot(speed=0.3, frames=30):
    """A still body whose left foot is dragged sideways along the floor at ``speed`` (m/s)."""
    joints = standing(frames, knee_bend=0.05)
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    drag = np.arange(frames)[:, None] * np.array([speed / FPS, 0.0, 0.0])
    joints[:, [ANKLES[0], TOES[0]]] += drag[:, None]
    _place_knees(joints, pose)
    return joints[None]


def test_a_dragged_planted_foot_skates_under_load():
    m = measure(_dragged_foot(0.3), FPS)
    assert m.metrics["skate_load_mps"] == pytest.approx(0.3, abs=0.02)
    assert "skate" in m.flags
    glide = standing(30)
    glide += np.arange(30)[:, None, None] * np.array([0.3 / FPS, 0.0, 0.0])  # gliding on planted feet
    assert "skate" in measure(glide[None], FPS).flags
    assert "skate" not in measure(_dragged_foot(0.0), FPS).flags


def _creeping(speed, frames=60):
    """A still body that creeps over the floor on its planted feet at ``speed`` (m/s), whole body."""
    joints = standing(frames)
    joints += (np.arange(frames) * speed / FPS)[:, None, None] * np.array([0.6, 0.0, 0.8])
    return joints[None]


def test_a_body_creeping_on_planted_feet_slides():
    """10 cm/s of creep: the per-frame slip relative to the body's speed stays under the skate
    threshold, the summed drift of the quiet feet reads the speed itself."""
    limit = MetricParams().thresholds["stance_drift_mps"]
    creep = measure(_creeping(0.10), FPS)
    assert creep.metrics["stance_drift_mps"] == pytest.approx(0.10, abs=0.005)
    assert "slide" in creep.flags and "skate" not in creep.flags
    slow = measure(_creeping(0.05), FPS).metrics["stance_drift_mps"]
    assert slow == pytest.approx(0.05, abs=0.005) and slow < limit
    assert measure(_creeping(0.0), FPS).metrics["stance_drift_mps"] == pytest.approx(0.0, abs=1e-6)
    # Capture noise: the whole body 1 cm to the side every other frame (0.3 m/s of per-frame slip).
    noisy = standing(60)[None]
    noisy[:, 1::2] += np.array([0.01, 0.0, 0.0])
    shaken = measure(noisy, FPS).metrics["stance_drift_mps"]
    assert shaken < 0.01 and shaken < limit


def test_quiet_drift_sums_the_drifts_of_quiet_stances_only():
    from intergen_phys.physics.ground import quiet_drift

    def stance(foot, frames, drift, passing=0.1):
        return {"person": 0, "foot": foot, "frames": frames, "drift_m": drift, "passing_mps": passing}

    # Noise that goes back and forth cancels; a drift that keeps its direction adds up.
    assert quiet_drift([stance(0, 31, [0.02, 0.0]), stance(0, 31, [-0.02, 0.0])], FPS) == {(0, 0): 0.0}
    drift = quiet_drift([stance(0, 31, [0.02, 0.0]), stance(0, 31, [0.02, 0.0])], FPS)
    assert drift[(0, 0)] == pytest.approx(0.04 * FPS / 60)
    # Stances the body passes over at walking speed are left out; too little quiet stance is no figure.
    assert quiet_drift([stance(0, 60, [0.3, 0.0], passing=1.2)], FPS) == {}
    assert quiet_drift([stance(1, 30, [0.02, 0.0])], FPS) == {}  # 29 frame steps: 0.97 s < 1 s
    assert quiet_drift([stance(1, 31, [0.02, 0.0])], FPS) == {(0, 1): pytest.approx(0.02)}


def _rolling_step(frames=36):
    """A stance: the body moves 10 cm forward over the left foot, which rolls over the floor:
    toes up 15 degrees on the heel, flat, then heel up 30 degrees on the ball (the toe joint,
    where the sole meets the floor), each time turning about the point of the sole that
    touches; the right foot stays planted; knees by IK."""
    joints = standing(frames, knee_bend=0.06)
    legs = {*KNEES, *ANKLES, *TOES}
    joints[:, [j for j in range(22) if j not in legs], 2] += np.linspace(0.0, 0.1, frames)[:, None]
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    scene = scene_for(joints[None])
    poses = run_poses(scene, retarget(scene, joints[None, :2]))
    _, heel_end, radius = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat,
                                              scene.geom_ids(0, ("L_foot",)))
    heel = to_yup(heel_end[0, 0] - [0, 0, radius[0]])
    ball = joints[0, TOES[0]].copy()
    pitch = np.concatenate([np.linspace(np.radians(15), 0, frames // 3), np.zeros(frames // 3),
                            np.linspace(0, np.radians(-30), frames - 2 * (frames // 3))])
    foot = [ANKLES[0], TOES[0]]
    flat = joints[0, foot].copy()
    for t, angle in enumerate(pitch):
        pivot = heel if angle >= 0 else ball
        c, s = np.cos(angle), np.sin(angle)
        rot = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])  # positive: toes up (about +X, the person's left)
        joints[t, foot] = (flat - pivot) @ rot.T + pivot
    _place_knees(joints, pose)
    return joints[None]


def test_a_rolling_heel_to_toe_step_does_not_skate():
    joints = _rolling_step()
    m = measure(joints, FPS)
    assert m.metrics["skate_load_mps"] < 0.05 and "skate" not in m.flags
    # The body passes over the foot slowly (8 cm/s): a quiet stance, whose roll is no slide.
    assert m.metrics["stance_drift_mps"] < 0.02 and "slide" not in m.flags
    ankle = joints[0, :, ANKLES[0]]
    assert np.linalg.norm(ankle[-1] - ankle[0]) > 0.05  # the foot really rolls: the ankle travels


def test_stretched_bones_are_bone_drift():
    clip = example_pair(60)
    joints = clip.joints.astype(float)
    lengths = bone_lengths(joints)
    lengths[:, 30:] += 0.03  # every bone 3 cm longer in the second half
    stretched = with_bone_lengths(joints, lengths)
    m = measure(stretched, FPS)
    assert m.metrics["bone_length_std_max_mm"] == pytest.approx(15.0, abs=0.5) and "bone_drift" in m.flags
    assert "bone_drift" not in measure(joints, FPS).flags


@pytest.mark.parametrize("artifact", list(ARTIFACTS))
def test_every_threshold_from_both_sides(artifact):
    metric = ARTIFACTS[artifact]
    params = MetricParams()
    limit = params.thresholds[metric]
    inside, outside = (limit * 1.001 + 1e-9, limit * 0.999) if metric in LOWER_IS_WORSE else \
        (limit * 0.999, limit * 1.001 + 1e-9)
    assert flags({metric: inside}, params) == [] and flags({metric: limit}, params) == []
    assert flags({metric: outside}, params) == [artifact]


def _handshake(cmu_dir):
    from intergen_phys.formats.convert import bvh_to_clip

    return bvh_to_clip([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh"]).joints.astype(float)


def test_penetration_on_the_real_handshake_moved_closer(cmu_dir):
    """The captured handshake is contact, not penetration. Moved closer along the line between the
    pelvises, the hands bend past each other (no penetration while only they overlap); once the
    bodies overlap (forearms, from the first shift at which they touch), the separation depth grows
    with the imposed overlap within 2 mm."""
    joints = _handshake(cmu_dir)
    original = measure(joints, FPS)
    assert original.metrics["penetration_max_m"] == 0 and original.metrics["penetration_frame_ratio"] == 0
    assert any("R_hand" in pair for event in original.metrics["contact_events"] for pair in event["pairs"])
    line = (joints[0, :, 0] - joints[1, :, 0]) * [1, 0, 1]
    line /= np.linalg.norm(line, axis=-1, keepdims=True)

    def moved(closer):
        out = joints.copy()
        out[1] += closer * line[:, None]
        return measure(out, FPS).metrics

    body_gap = original.per_frame["body_distance_m"].min()
    hands_overlap = moved(body_gap * 0.8)  # wrists 8 cm apart: the hands lie side by side
    assert hands_overlap["penetration_frame_ratio"] == 0 and hands_overlap["contact_frame_ratio"] > 0.2
    first = moved(body_gap + 0.05)
    touch = body_gap + 0.05 - first["separation_depth_max_m"]  # the shift at which the bodies meet on the line
    assert body_gap - 1e-9 <= touch < body_gap + 0.03  # at least the gap: the line is not the gap's direction
    previous = first["separation_depth_max_m"]
    for overlap in (0.10, 0.15, 0.20):
        m = moved(touch + overlap)
        assert m["separation_depth_max_m"] == pytest.approx(overlap, abs=0.002)
        assert m["separation_depth_max_m"] > previous
        previous = m["separation_depth_max_m"]
        assert m["penetration_max_m"] > 0.03 and m["collision_rate"] > 0 and m["penetration_sum_m"] > 0


def test_real_capture_baseline_reproduces_the_shipped_thresholds(cmu_dir):
    from intergen_phys.audit.calibrate import build_baseline

    rebuilt, shipped = build_baseline(cmu_dir), shipped_baseline()
    assert rebuilt["clips"] == shipped["clips"] == 56
    for metric, value in shipped["thresholds"].items():
        assert rebuilt["thresholds"][metric] == pytest.approx(value, rel=1e-6), metric
    # Every real clip a flag fires on really has the artifact (see the README's calibration table).
    # 03_01/03_02 walk over obstacles (no single floor), 09_10 has dropout frames, 14_07/14_08 hang from
    # a bar they jump up to grab, 16_01's time base makes its jump last 1.4 s.
    genuine = {"float": {"03_01", "03_02", "09_10", "14_07", "14_08", "16_01"}, "bone_drift": {"03_02", "09_10"},
               "hover": {"03_01", "03_02", "09_10"}, "jitter": {"09_10"}, "teleport": {"03_02", "09_10"}}
    for artifact, clips in rebuilt["real_clips_flagged"].items():
        assert set(clips) == genuine.get(artifact, set()), artifact
    json.dumps(rebuilt)  # the baseline is plain data


@pytest.mark.parametrize("trial", ["10_04", "13_13", "13_40"])
def test_real_standing_clips_do_not_slide_until_a_slide_is_planted(cmu_dir, trial):
    """Real capture of a person standing on its feet (a walk's pauses, before and after a jump):
    not flagged; the same clip creeping over the floor at 10 cm/s is, at 5 cm/s (inside real
    capture's own drift) it is not."""
    from intergen_phys.audit.plant import slide
    from intergen_phys.formats.convert import bvh_to_clip

    clip = bvh_to_clip([cmu_dir / "single" / f"{trial}.bvh"])
    joints = clip.joints.astype(float)
    real = measure(joints, clip.fps)
    assert real.metrics["stance_drift_mps"] < 0.03 and "slide" not in real.flags
    for speed, flagged in ((0.10, True), (0.05, False)):
        planted = measure(slide(joints, speed, np.random.default_rng(0)), clip.fps)
        assert planted.metrics["stance_drift_mps"] == pytest.approx(speed, abs=0.03)
        assert ("slide" in planted.flags) is flagged, speed
