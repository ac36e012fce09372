"""The projection operator and physics-projected sampling."""

from dataclasses import replace

import numpy as np
import pytest

from intergen_phys.errors import IntergenPhysError, ParameterError
from intergen_phys.motion.skeleton import bone_lengths, fastest_foot_mps, rest_pose
from intergen_phys.physics.metrics import measure
from intergen_phys.physics.pins import Stepping
from intergen_phys.physics.project import ProjectionParams, project
from intergen_phys.sampling.projection import parse_schedule

NO_STEPS = Stepping(lag_m=0.0)


def standing(frames=20, offset=(0.0, 0.0, 0.0)):
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    return np.repeat((pose + np.asarray(offset))[None], frames, axis=0)


def overlapping_pair():
    """Two standing persons 15 cm apart front to back: the chests overlap by about 6.5 cm."""
    return np.stack([standing(), standing(offset=(0, 0, 0.15))])


def sliding_foot(frames=30):
    """One person 3 cm into the floor whose left foot slides forward at 0.15 m/s under a still
    body (the knee following halfway), ``(1, T, 22, 3)``."""
    sliding = standing(frames, offset=(0, -0.03, 0))
    drag = np.arange(frames)[:, None] * np.array([0.0, 0.0, 0.005])
    sliding[:, [7, 10]] += drag[:, None]
    sliding[:, 4] += drag / 2
    return sliding[None]


def _smallest_separation(base: np.ndarray, direction: np.ndarray, tolerance: float) -> float:
    """Bisection (with MuJoCo) for the smallest extra shift of B along ``direction`` that leaves
    no penetration deeper than ``tolerance``."""
    lo, hi = 0.0, 0.5
    for _ in range(20):
        mid = (lo + hi) / 2
        joints = np.stack([base[0], base[1] + mid * direction])
        if measure(joints[:, :2], 30.0).metrics["penetration_max_m"] > tolerance:
            lo = mid
        else:
            hi = mid
    return hi


def test_known_overlap_is_removed_minimally():
    joints = overlapping_pair()
    params = ProjectionParams()
    result = project(joints, 30.0, params)
    after = measure(result.joints, 30.0).metrics
    assert after["penetration_max_m"] <= 0.005
    assert np.abs(bone_lengths(result.joints) - bone_lengths(joints)).max() < 1e-3
    needed = _smallest_separation(joints, np.array([0, 0, 1.0]), params.penetration_tolerance_m)
    # Each person moves half the needed separation: the least total displacement that separates them.
    assert result.diagnostics["mean_displacement_m"] == pytest.approx(needed / 2, rel=0.25)
    assert result.diagnostics["penetration_before_m"] > 0.05 and result.diagnostics["penetration_after_m"] <= 0.005


def test_ground_and_skate_are_fixed():
    sliding = sliding_foot()
    result = project(sliding, 30.0)
    m = measure(result.joints, 30.0).metrics
    assert m["ground_penetrate_mm"] < 1.0
    d = result.diagnostics
    assert d["skate_before_mm"] > 1.0 and d["skate_after_mm"] < 0.05 * d["skate_before_mm"]
    # Pinned: the left toe stays where its contact began (the shin and thigh keep their lengths).
    toe = result.joints[0, :, 10]
    assert np.abs(toe[:, [0, 2]] - toe[0, [0, 2]]).max() < 1e-6
    assert np.abs(bone_lengths(result.joints) - bone_lengths(sliding)).max() < 1e-3


def test_plausible_capture_barely_changes(cmu_dir):
    from intergen_phys.formats.convert import load_input

    clip = load_input([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh"])
    result = project(clip.joints, clip.fps)
    assert result.diagnostics["mean_displacement_m"] < 0.01
    assert np.abs(bone_lengths(result.joints) - bone_lengths(clip.joints)).max() < 1e-3
    again = project(clip.joints, clip.fps)
    assert np.array_equal(again.joints, result.joints)  # deterministic


def test_simulation_removes_a_known_overlap():
    joints = overlapping_pair()
    result = project(joints, 30.0, ProjectionParams(strength="simulation"))
    d = result.diagnostics
    assert d["method"] == "simulation" and "simulation_unstable" not in d
    assert d["penetration_before_m"] > 0.05 and d["penetration_after_m"] <= 0.005
    assert measure(result.joints, 30.0).metrics["penetration_max_m"] <= 0.005
    assert d["max_bone_change_m"] < 1e-3
    needed = _smallest_separation(joints, np.array([0, 0, 1.0]), 0.005)
    # Contact forces push only the overlapping parts apart (the chests lean back, the rest
    # follows less): on average less than the half-separation each person moves in the
    # kinematic projection, and far from an ejection.
    assert 0.2 * needed <= d["mean_displacement_m"] <= needed / 2


def test_simulation_grounds_and_holds_a_sliding_foot():
    result = project(sliding_foot(), 30.0, ProjectionParams(strength="simulation"))
    m = measure(result.joints, 30.0).metrics
    assert m["ground_penetrate_mm"] < 1.0
    assert result.diagnostics["skate_after_mm"] < 0.1 * result.diagnostics["skate_before_mm"]


def test_simulation_barely_changes_a_capture(cmu_dir):
    from intergen_phys.formats.convert import load_input

    clip = load_input([cmu_dir / "pairs" / "18_01.bvh", cmu_dir / "pairs" / "19_01.bvh"])
    params = ProjectionParams(strength="simulation")
    result = project(clip.joints, clip.fps, params)
    assert result.diagnostics["method"] == "simulation"
    # Tracking lags a little behind the capture; the kinematic strength stays under 1 cm.
    assert result.diagnostics["mean_displacement_m"] < 0.012
    assert result.diagnostics["max_bone_change_m"] < 1e-3
    assert measure(result.joints, clip.fps).metrics["penetration_max_m"] <= 0.005
    assert np.array_equal(project(clip.joints, clip.fps, params).joints, result.joints)  # deterministic


def test_unstable_simulation_falls_back_to_kinematic():
    from intergen_phys.physics.track import TrackingParams

    joints = overlapping_pair()
    # One physics step per frame with stiff gains diverges; the clip still gets projected.
    wild = ProjectionParams(strength="simulation", tracking=TrackingParams(substeps=1, joint_hz=60.0, root_hz=60.0))
    result = project(joints, 30.0, wild)
    assert result.diagnostics["method"] == "kinematic" and result.diagnostics["simulation_unstable"]
    assert result.diagnostics["penetration_after_m"] <= 0.005


def test_unknown_strength():
    with pytest.raises(IntergenPhysError, match="strength"):
        project(standing()[None], 30.0, ProjectionParams(strength="magic"))


def test_schedules():
    assert parse_schedule("none", 50) == set()
    assert parse_schedule("end4", 50) == {0, 1, 2, 3}
    assert parse_schedule("every10", 50) == {40, 30, 20, 10, 0}
    assert parse_schedule("steps:1,50", 50) == {49, 0}
    assert parse_schedule(None, 50) == parse_schedule("", 50) == parse_schedule(" None ", 50) == set()
    assert parse_schedule("every1", 10) == set(range(10)) and parse_schedule("every10", 10) == {0}
    assert parse_schedule("end1", 10) == {0} and parse_schedule("end10", 10) == set(range(10))
    for bad in ("end0", "end51", "every0", "every51", "steps:0", "steps:51", "later"):
        with pytest.raises(IntergenPhysError):
            parse_schedule(bad, 50)


def test_reencoding_keeps_the_models_rotations_where_nothing_bent():
    from intergen_phys.data.synthetic import example_pair
    from intergen_phys.motion.representation import local_rotations_6d
    from intergen_phys.sampling.joint_edit import carried_rotations

    joints = example_pair().joints[0].astype(np.float64)
    rng = np.random.default_rng(0)
    model = local_rotations_6d(joints).reshape(len(joints), -1) + rng.normal(0, 0.01, (len(joints), 126))
    moved = joints + np.array([0.3, -0.05, 0.2])  # a whole-person move bends nothing
    assert np.array_equal(carried_rotations(model, joints, moved), model.astype(np.float32))
    # Bend the left knee: only the rotations that IK sees change are turned, by that change.
    bent = joints.copy()
    bent[:, [7, 10]] += np.array([0.0, 0.0, 0.08])
    out = carried_rotations(model, joints, bent)
    changed = np.abs(out - model).reshape(len(joints), 21, 6).max(axis=(0, 2)) > 1e-5
    assert changed[[3, 6]].all()  # slots of L_knee (joint 4) and L_ankle (joint 7)
    assert not changed[[1, 2, 4, 5, 8]].any()  # right leg and spine untouched
    exact = local_rotations_6d(joints).reshape(len(joints), -1)  # a model that agrees with IK gets IK
    expected = local_rotations_6d(bent).reshape(len(joints), -1)
    np.testing.assert_allclose(carried_rotations(exact, joints, bent), expected, atol=1e-5)


def test_reencoding_carries_the_models_velocities_and_keeps_its_contact_labels():
    """An edit changes velocities by exactly its own displacement's change between frames and
    leaves the model's contact labels: recomputing both from the joints at every step drove the
    sampler off the data (pelvises jumping by metres per frame)."""
    from intergen_phys.data.synthetic import example_pair
    from intergen_phys.motion.layout import CONTACT, VEL
    from intergen_phys.motion.representation import features_to_joints, joints_to_features
    from intergen_phys.sampling.joint_edit import reencode

    joints = example_pair().joints.astype(np.float64)
    rng = np.random.default_rng(0)
    features = joints_to_features(joints, keep_length=True).astype(np.float64)
    features[..., VEL] += rng.normal(0, 0.01, features[..., VEL].shape)  # a model not self-consistent
    features[..., CONTACT] = rng.uniform(0, 1, features[..., CONTACT].shape)  # and with soft labels
    before = features_to_joints(features).astype(np.float64)
    frames = before.shape[1]
    shifted = before.copy()
    shifted[0] += np.array([0.3, 0.0, -0.2])  # person 1 moved as a whole: velocities unchanged
    ramp = np.linspace(0.0, 0.5, frames)[:, None, None] * np.array([1.0, 0.0, 0.0])
    shifted[1] += ramp  # person 2 dragged along x: each velocity gains the ramp's step
    out = reencode(features, shifted)
    np.testing.assert_allclose(features_to_joints(out), shifted, atol=1e-5)
    np.testing.assert_allclose(out[0, :, VEL], features[0, :, VEL], atol=1e-6)
    step = (ramp[1, 0, 0] - ramp[0, 0, 0])
    gained = (out[1, :, VEL] - features[1, :, VEL]).reshape(frames, 22, 3)
    np.testing.assert_allclose(gained[..., 0], step, atol=1e-6)
    np.testing.assert_allclose(gained[..., 1:], 0.0, atol=1e-6)
    np.testing.assert_array_equal(out[..., CONTACT], features[..., CONTACT].astype(out.dtype))


def test_an_edit_at_every_step_keeps_the_shipped_model_on_its_feet():
    """Approach control edits x0 at every DDIM step; the persons still move like people (no
    pelvis step above 15 cm per frame, 4.5 m/s) and meet the distance."""
    from intergen_phys.sampling.controls import Approach, Controls
    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint(None)
    clip = sampler.sample(["two people walk toward each other and stop face to face"], frames=120, seed=0,
                          steps=20, controls=Controls(approach=Approach(0.4, 90, 120)))[0]
    pelvis = clip.joints[:, :, 0][..., [0, 2]]
    assert np.linalg.norm(np.diff(pelvis, axis=1), axis=-1).max() < 0.15
    assert clip.meta["controls"]["approach"]["distance_error_m"]["max"] < 1e-4


def test_colliding_hands_are_bent_away_and_the_persons_stay_put():
    """T-posed persons side by side whose forearms overlap (each wrist inside the other's forearm): the
    arms bend, the pelvises keep their distance. Hands that merely overlap bend out of the way by
    themselves (the audit's compliant hands), so at 1.45 m apart nothing is pushed."""
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    apart = lambda dx: np.stack([np.repeat(pose[None], 10, 0), np.repeat(pose[None] + [dx, 0, 0], 10, 0)])  # noqa: E731
    hands_only = apart(1.45)
    assert measure(hands_only, 30.0).metrics["penetration_max_m"] == 0
    assert np.abs(project(hands_only, 30.0).joints - hands_only).max() < 1e-9
    joints = apart(1.35)
    before = measure(joints, 30.0).metrics
    assert before["penetration_max_m"] > 0.05
    assert all(name.split("|")[0][2:] in ("L_forearm", "L_hand") for name in before["penetration_pairs"])
    result = project(joints, 30.0)
    after = measure(result.joints, 30.0).metrics
    assert after["penetration_max_m"] <= 0.005
    assert np.abs(result.joints[:, :, 0] - joints[:, :, 0]).max() < 1e-9  # nobody moved as a whole
    moved = np.linalg.norm(result.joints - joints, axis=-1).max(axis=1)  # (P, 22)
    assert moved[:, [20, 21]].max() > 0.03 and moved[:, :16].max() < 1e-9  # wrists (and elbows) only
    assert result.diagnostics["max_bone_change_m"] < 1e-9
    # The two colliding wrists (A's left, B's right) move in opposite directions, by about the
    # overlap between them (6 cm deep, plus the 2 mm slack): not twice it, not one person alone.
    wrist_a, wrist_b = (result.joints - joints)[0, :, 20], (result.joints - joints)[1, :, 21]
    along = wrist_a - wrist_b
    direction = along.mean(0) / np.linalg.norm(along.mean(0))
    assert (wrist_a @ direction > 0.005).all() and (wrist_b @ direction < -0.005).all()
    assert 0.6 * before["penetration_max_m"] < np.linalg.norm(along, axis=-1).min()
    assert np.linalg.norm(along, axis=-1).max() < 1.5 * before["penetration_max_m"]


@pytest.mark.parametrize("strength", ["kinematic", "simulation"])
def test_a_held_person_is_never_moved(strength):
    joints = overlapping_pair()
    result = project(joints, 30.0, ProjectionParams(strength=strength), movable=(True, False))
    assert np.array_equal(result.joints[1], joints[1])
    if strength == "simulation":
        assert not np.array_equal(result.joints[0], joints[0])  # the other person was pushed
        return
    assert measure(result.joints, 30.0).metrics["penetration_max_m"] <= 0.005
    with pytest.raises(IntergenPhysError, match="movable"):
        project(joints, 30.0, movable=(False, False))


def test_a_short_flight_is_kept_and_a_long_one_is_grounded():
    """Floating is grounded only while a foot is planted or for longer than max_flight_s (0.4 s).
    Steps off for the short flight: its body glides at 0.6 m/s on straight legs, which cannot
    reach a step's landing ahead, so the landing is pulled back to where the leg ends and the foot
    stalls there, which the next pass reads as planted (a limit of the kinematic pass, which moves
    only the legs)."""
    fps, frames = 30.0, 60
    allowance = int(round(ProjectionParams().max_flight_s * fps))  # 12 frames

    def hop(airborne):
        joints = standing(frames)
        # the whole body moves forward at 0.6 m/s (no planted foot) and rises 10 cm for `airborne` frames
        joints += (np.arange(frames) * 0.02)[:, None, None] * np.array([1.0, 0, 0])
        joints[20:20 + airborne, :, 1] += 0.10
        return joints[None]

    flight = slice(20, 20 + allowance - 2)
    short = project(hop(allowance - 2), fps, ProjectionParams(stepping=NO_STEPS)).joints
    assert short[0, flight, :, 1].min() > 0.09  # kept in the air: a flight within the allowance
    # Heights kept (the legs aside: feet let go at take-off still catch up horizontally, their
    # knees following by IK, which moves them by a millimetre vertically).
    body = [j for j in range(22) if j not in (4, 5, 7, 8, 10, 11)]
    assert np.abs(short[0, flight][:, body, 1] - hop(allowance - 2)[0, flight][:, body, 1]).max() < 1e-3
    long = project(hop(allowance + 8), fps).joints
    assert long[0, 20:20 + allowance + 8, :, 1].min() < 0.01  # grounded: too long for a flight


def test_a_floating_planted_body_is_grounded():
    floating = standing(30, offset=(0, 0.08, 0))[None]  # still, 8 cm up: planted feet in the air
    result = project(floating, 30.0)
    assert measure(result.joints, 30.0).metrics["float_mm"] < 1.0
    assert result.joints[0, :, :, 1].min() == pytest.approx(floating[0, :, :, 1].min() - 0.08, abs=0.01)


def test_the_models_contact_labels_choose_what_is_pinned():
    """A toe skimming 2.5 cm over the floor at 0.9 m/s (neither planted, under 2 cm, nor a
    slow contact, under 0.5 m/s) is pinned only where the model's contact labels say it touches
    (steps off: a pinned foot would step once the clip's toe is 20 cm on)."""
    frames = 12
    skimming = standing(frames)
    skimming[:, [7, 10], 1] += 0.025 - skimming[:, [10], 1]
    drag = np.arange(frames)[:, None] * np.array([0.0, 0.0, 0.03])
    skimming[:, [7, 10]] += drag[:, None]
    skimming[:, 4] += drag / 2
    skimming = skimming[None]
    none = np.zeros((1, frames, 2), dtype=bool)
    left = none.copy()
    left[..., 0] = True  # the model says: the left toe is planted throughout
    params = ProjectionParams(stepping=NO_STEPS)
    free = project(skimming, 30.0, params, contacts=none).joints[0, :, 10]
    pinned = project(skimming, 30.0, params, contacts=left).joints[0, :, 10]
    assert np.abs(free[:, 2] - skimming[0, :, 10, 2]).max() < 1e-6  # not labelled: left as it is
    assert np.abs(pinned[:, 2] - pinned[0, 2]).max() < 0.6 * np.abs(skimming[0, :, 10, 2] - skimming[0, 0, 10, 2]).max()


def test_persons_that_only_touch_are_not_pushed_apart():
    # side by side, T-pose hands 1 cm apart: within the contact distance, no penetration
    from intergen_phys.physics.metrics import measure as measure_pair

    base = np.stack([standing(), standing(offset=(1.9, 0, 0))])
    gap = measure_pair(base, 30.0).metrics["min_distance_m"]
    touching = np.stack([standing(), standing(offset=(1.9 - gap + 0.004, 0, 0))])
    assert 0 < measure_pair(touching, 30.0).metrics["min_distance_m"] < 0.01
    result = project(touching, 30.0)
    assert np.array_equal(result.joints, touching) or np.abs(result.joints - touching).max() < 1e-9


def test_projected_sampling_changes_what_it_targets_and_the_next_step_uses_it(monkeypatch):
    """Plain vs projected on the same seed: the projection lowers the penetration it targets,
    and the x0 the hook returns is the one the DDIM update takes."""
    import torch

    from intergen_phys.model import diffusion
    from intergen_phys.sampling import loop
    from intergen_phys.sampling.projection import Projection
    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint()
    prompt = ["two people walk toward each other and hug"]
    plain = sampler.sample(prompt, frames=40, seed=3, steps=6, projection=None)[0]
    seen = []
    real_step = diffusion.ddim_step

    def spy(schedule, k, x, x0, *args):
        seen.append((k, x0.clone()))
        return real_step(schedule, k, x, x0, *args)

    monkeypatch.setattr(loop, "ddim_step", spy)
    projection = Projection("end2")
    hooked = []
    from intergen_phys.sampling.physics_hook import ProjectionHook

    call = ProjectionHook.__call__

    def recording(self, x0, k, t):
        out = call(self, x0, k, t)
        hooked.append((k, out.clone()))
        return out

    monkeypatch.setattr(ProjectionHook, "__call__", recording)
    projected = sampler.sample(prompt, frames=40, seed=3, steps=6, projection=projection)[0]
    assert not np.allclose(plain.joints, projected.joints)
    before = measure(plain.joints, 30.0).metrics
    after = measure(projected.joints, 30.0).metrics
    # what it targets: floating while planted, penetration between the persons, Phys-Err overall
    assert after["float_mm"] < 1.0 < before["float_mm"]
    assert after["penetration_frame_ratio"] <= before["penetration_frame_ratio"]
    assert after["phys_err_mm"] < before["phys_err_mm"]
    projected_steps = {k: x0 for k, x0 in hooked if k in (0, 1)}
    assert set(projected_steps) == {0, 1}
    # From the first projected step, each step updates the unprojected chain (for the finish's
    # foot bound) and then the projected one, which used the projected x0.
    assert [k for k, _ in seen] == [5, 4, 3, 2, 1, 1, 0, 0]
    updates = dict(seen)  # the last update of each step: the projected chain's
    for k, x0 in projected_steps.items():
        assert torch.equal(updates[k], x0)


def test_the_hook_projects_with_the_models_toe_labels_and_keeps_held_persons(monkeypatch):
    """ProjectionHook.change hands project() the toe channels (1 and 3) cut at 0.5, the held
    person as not movable, and records each projected step's diagnostics."""
    import intergen_phys.sampling.physics_hook as hook_module
    import intergen_phys.sampling.projection as projection_module
    from intergen_phys.motion.layout import CONTACT
    from intergen_phys.motion.normalizer import Normalizer
    from intergen_phys.physics.project import ProjectionResult
    from intergen_phys.sampling.projection import Projection

    seen = {}

    def fake_project(joints, fps, params, contacts=None, movable=None):
        seen.update(fps=fps, params=params, contacts=contacts, movable=movable)
        return ProjectionResult(joints + 1.0, {"mean_displacement_m": 0.25})

    monkeypatch.setattr(projection_module, "project", fake_project)
    projection = Projection("end2")
    identity = Normalizer(np.zeros(262), np.ones(262))
    hook = hook_module.ProjectionHook(identity, projection, steps=10, fps=20.0, held=(1,))
    features = np.zeros((2, 4, 262))
    features[..., CONTACT.start + 0] = 1.0      # ankles set: not what the hook reads
    features[..., CONTACT.start + 2] = 1.0
    features[0, :2, CONTACT.start + 1] = 0.51   # left toe of person 0, frames 0-1
    features[1, 3, CONTACT.start + 3] = 0.9     # right toe of person 1, frame 3
    features[1, 2, CONTACT.start + 3] = 0.5     # at the cut: not in contact
    joints = np.zeros((2, 4, 22, 3))
    out = hook.change(0, features, joints, k=1, t=99)
    expected = np.zeros((2, 4, 2), dtype=bool)
    expected[0, :2, 0] = True
    expected[1, 3, 1] = True
    np.testing.assert_array_equal(seen["contacts"], expected)
    assert seen["movable"] == (True, False) and seen["fps"] == 20.0 and seen["params"] is projection.params
    np.testing.assert_array_equal(out, joints + 1.0)
    assert hook.diagnostics == {0: [{"step_index": 1, "timestep": 99, "mean_displacement_m": 0.25}]}
    assert hook.active(0) and hook.active(1) and not hook.active(2)


def test_projection_diagnostics_are_the_audits_metrics():
    """``skate_*_mm`` and ``ground_*_mm`` of a projection are the audit's ``skate_mm`` (PhysDiff's) and
    ``ground_penetrate_mm`` of the clip before and after, not a second definition."""
    sliding = sliding_foot()
    sliding[..., 1] -= 0.03  # and 3 cm into the floor
    result = project(sliding, 30.0)
    before, after = measure(sliding, 30.0).metrics, measure(result.joints, 30.0).metrics
    d = result.diagnostics
    assert d["skate_before_mm"] > 1.0 and d["ground_before_mm"] > 10.0
    assert d["skate_before_mm"] == pytest.approx(before["skate_mm"], rel=1e-6, abs=1e-9)
    assert d["skate_after_mm"] == pytest.approx(after["skate_mm"], rel=1e-6, abs=1e-9)
    assert d["ground_before_mm"] == pytest.approx(before["ground_penetrate_mm"], rel=1e-6, abs=1e-9)
    assert d["ground_after_mm"] == pytest.approx(after["ground_penetrate_mm"], rel=1e-6, abs=1e-9)


def test_the_last_projected_step_ends_with_the_rigid_solve(monkeypatch):
    """The finish: at the last scheduled step (k = 0) the hook runs the rigid solve on the step's
    result, with the same contacts and held persons and the step's input as its feet's speed
    reference; earlier steps, ``finish="none"`` and a rigid
    strength run the step's strength alone."""
    import torch

    import intergen_phys.sampling.physics_hook as hook_module
    import intergen_phys.sampling.projection as projection_module
    from intergen_phys.motion.normalizer import Normalizer
    from intergen_phys.physics.project import ProjectionParams, ProjectionResult
    from intergen_phys.sampling.projection import Projection

    calls, smoothing = [], []

    def fake_project(joints, fps, params, contacts=None, movable=None, speed_reference=None, pelvis_weight=None):
        assert pelvis_weight is None  # no control places anyone here
        reference = None if speed_reference is None else speed_reference[0, 0, 0, 0]
        calls.append((params.strength, joints[0, 0, 0, 0], movable) + ((reference,) if reference is not None else ()))
        smoothing.append(params.rigid.smoothing_s)
        return ProjectionResult(joints + 1.0, {"method": params.strength})

    monkeypatch.setattr(projection_module, "project", fake_project)
    identity = Normalizer(np.zeros(262), np.ones(262))
    features, joints = np.zeros((2, 4, 262)), np.zeros((2, 4, 22, 3))

    def run(projection, k):
        calls.clear()
        smoothing.clear()
        hook = hook_module.ProjectionHook(identity, projection, steps=10, held=(1,))
        return hook.change(0, features, joints, k=k, t=0), hook.diagnostics[0]

    out, diagnostics = run(Projection("end2"), k=0)
    # rigid on the step's result, its feet bounded by the step's input (the network's prediction)
    # where the loop ran no unprojected chain
    assert calls == [("kinematic", 0.0, (True, False)), ("rigid", 1.0, (True, False), 0.0)]
    np.testing.assert_array_equal(out, joints + 2.0)
    assert [d.get("finish", False) for d in diagnostics] == [False, True]
    assert diagnostics[1]["foot_speed_reference"] == "prediction"
    # the finish alone tracks the step's joints smoothed over time (1.5 frames at 30 fps)
    assert smoothing == [0.0, projection_module.FINISH_SMOOTHING_S] and smoothing[1] == pytest.approx(0.05)
    # with the unprojected chain's x0 handed over at the finish's step, the finish is bounded by it
    hook = hook_module.ProjectionHook(identity, Projection("end2"), steps=10, held=(1,))
    assert hook.unprojected_from == 1  # the chain forks at the first projected step
    walking = np.zeros((1, 4, 2, 262), dtype=np.float32)
    walking[0, :, :, 0:66:3] = np.arange(4)[:, None, None] * 0.05  # every joint 5 cm a frame along x: 1.5 m/s
    x0 = torch.from_numpy(walking.reshape(1, 4, 524))
    hook.take_unprojected(x0, k=1)
    assert hook._unprojected is None  # kept at the finish's step only
    hook.take_unprojected(x0, k=0)
    calls.clear()
    hook.change(0, features, joints, k=0, t=0)
    unprojected = hook.joints_of(walking[0].transpose(1, 0, 2))
    assert calls[1][3] == unprojected[0, 0, 0, 0]
    assert fastest_foot_mps(unprojected[:1], 30.0) == pytest.approx(1.5, rel=1e-4)
    finish = hook.diagnostics[0][-1]
    assert finish["foot_speed_reference"] == "unprojected"
    assert finish["foot_speed_bound_mps"][0] == pytest.approx(fastest_foot_mps(unprojected[:1], 30.0), rel=1e-4)
    assert finish["foot_speed_bound_mps"][1] is None  # the held person is not moved
    unlimited = ProjectionParams(rigid=replace(ProjectionParams().rigid, limit_foot_speed=False))
    free = hook_module.ProjectionHook(identity, Projection("end2", unlimited), steps=10, held=(1,))
    free.take_unprojected(x0, k=0)
    free.change(0, features, joints, k=0, t=0)
    assert free.diagnostics[0][-1]["foot_speed_bound_mps"] == [None, None]  # no limit: no bound reported
    for no_finish in (Projection("end2", finish="none"), Projection("end2", ProjectionParams(strength="rigid"))):
        assert hook_module.ProjectionHook(identity, no_finish, steps=10).unprojected_from is None
    run(Projection("end2", finish_smoothing_s=0.0), k=0)
    assert smoothing == [0.0, 0.0]
    with pytest.raises(ParameterError, match="finish_smoothing_s must be 0 or more seconds"):
        Projection("end2", finish_smoothing_s=-0.1)
    # the finish damps its solve more than a capture's projection does (closer tracking of captures)
    assert Projection().finish_params.rigid.damping == projection_module.FINISH_DAMPING == 0.3
    assert ProjectionParams().rigid.damping == 0.1
    assert Projection("end2", finish_damping=0.2).finish_params.rigid.damping == 0.2
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ParameterError, match="finish_damping must be a finite number above 0"):
            Projection("end2", finish_damping=bad)
    # the finish settles the audit's quiet stances; a capture's rigid projection does not by default
    assert Projection().finish_params.rigid.settle_sliding_stances is projection_module.FINISH_SETTLES is True
    assert ProjectionParams().rigid.settle_sliding_stances is False
    assert Projection("end2", finish_settles=False).finish_params.rigid.settle_sliding_stances is False
    with pytest.raises(ParameterError, match="finish_settles must be True or False"):
        Projection("end2", finish_settles="yes")
    # the finish lets runners step in a run's rhythm; a capture's rigid projection does not by default
    from intergen_phys.physics.rigid import RUN_STEPPING

    assert Projection().finish_params.rigid.run_stepping == projection_module.FINISH_RUN_STEPPING == RUN_STEPPING
    assert ProjectionParams().rigid.run_stepping is None
    assert Projection("end2", finish_runs=False).finish_params.rigid.run_stepping is None
    with pytest.raises(ParameterError, match="finish_runs must be True or False"):
        Projection("end2", finish_runs=1)
    assert run(Projection("end2"), k=1)[0][0, 0, 0, 0] == 1.0 and calls == [("kinematic", 0.0, (True, False))]
    run(Projection("end2", finish="none"), k=0)
    assert [c[0] for c in calls] == ["kinematic"]
    run(Projection("end2", ProjectionParams(strength="rigid")), k=0)
    assert [c[0] for c in calls] == ["rigid"]  # every step is the rigid solve already
    with pytest.raises(ParameterError, match="finish"):
        Projection("end2", finish="simulation")


def test_default_projected_samples_keep_one_set_of_bone_lengths():
    """The shipped model, the default projection (kinematic steps, rigid finish): bone-length std
    at float32 error in the joints and in the clip's features; without the finish the kinematic
    strength keeps each frame's own lengths."""
    from intergen_phys.motion.layout import POS
    from intergen_phys.sampling.projection import Projection
    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint()
    prompt = ["two people walk toward each other and stop face to face"]
    finished = sampler.sample(prompt, frames=40, seed=7, steps=6, projection=Projection("end2"))[0]
    assert bone_lengths(finished.joints.astype(np.float64)).std(axis=1).max() < 2e-5  # m
    from_features = finished.features[..., POS].reshape(2, 40, 22, 3).astype(np.float64)
    assert bone_lengths(from_features).std(axis=1).max() < 2e-5
    assert finished.meta["projection"]["finish"] == "rigid"
    assert finished.meta["projection"]["finish_smoothing_s"] == pytest.approx(0.05)  # recorded, reproducible
    assert finished.meta["projection"]["finish_root_accel_mps2"] == 20.0
    assert finished.meta["projection"]["finish_damping"] == 0.3
    assert finished.meta["projection"]["finish_settles"] is True
    assert finished.meta["projection"]["finish_runs"] is True
    assert [s.get("finish", False) for s in finished.meta["projection"]["steps"]] == [False, False, True]
    unfinished = sampler.sample(prompt, frames=40, seed=7, steps=6, projection=Projection("end2", finish="none"))[0]
    assert "finish_smoothing_s" not in unfinished.meta["projection"]
    assert bone_lengths(unfinished.joints.astype(np.float64)).std(axis=1).max() > 1e-3


@pytest.mark.parametrize("prompt,seed", [("two people walk toward each other and shake hands", 0),
                                         ("the first person: jump; the second person: walk", 5)])
def test_default_projected_feet_are_no_faster_than_the_sample_without_projection(prompt, seed):
    """The shipped model, the default projection: no foot joint moves faster from one frame to the
    next than the fastest of the same seed's sample without projection (before the finish was
    bounded by that sample, these two had 1.85 against 1.59 m/s and 2.50 against 1.53 m/s)."""
    from intergen_phys.sampling.projection import Projection
    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint()
    plain = sampler.sample([prompt], frames=120, seed=seed)[0]
    projected = sampler.sample([prompt], frames=120, seed=seed, projection=Projection())[0]
    fastest = fastest_foot_mps(plain.joints, plain.fps)
    assert fastest_foot_mps(projected.joints, projected.fps) <= fastest * (1 + 1e-4)
    finish = projected.meta["projection"]["steps"][-1]
    assert finish["foot_speed_reference"] == "unprojected"
    assert max(finish["foot_speed_bound_mps"]) == pytest.approx(fastest, rel=1e-3)


def test_a_batch_projected_in_worker_processes_is_the_batch_projected_here(tiny_checkpoint):
    """Two worker processes project a batch's samples side by side: the same clips and the same
    diagnostics (but the seconds) as projecting them in this process, the finish included; the
    workers are reused by the next batch and ended by ``close``."""
    from intergen_phys.sampling.projection import Projection
    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint(tiny_checkpoint)
    prompts = ["two people shake hands", "two people walk side by side", "one person pushes the other"]

    def run(workers):
        sampler.projection_workers = workers
        return sampler.sample(prompts, frames=24, seed=3, steps=4, projection=Projection("end2"))

    def steps(clip):
        return [{k: v for k, v in step.items() if k != "seconds"} for step in clip.meta["projection"]["steps"]]

    here, there = run(1), run(2)
    assert sampler._workers is not None and sampler._workers.workers == 2
    for a, b in zip(here, there):
        np.testing.assert_array_equal(a.joints, b.joints)
        np.testing.assert_array_equal(a.features, b.features)
        assert steps(a) == steps(b) and [s.get("finish", False) for s in steps(b)] == [False, False, True]
    pool = sampler._workers
    again = run(2)
    assert sampler._workers is pool  # the same workers
    np.testing.assert_array_equal(again[0].joints, there[0].joints)
    sampler.close()
    assert sampler._workers is None
    sampler.projection_workers = 0
    with pytest.raises(ParameterError, match="projection_workers"):
        sampler.sample(prompts, frames=24, steps=4, projection=Projection("end2"))


def test_an_interrupted_batch_projection_ends_its_workers():
    """Ctrl-C (or a failed job) while the workers project: the step's results are dropped, the
    pool's workers are ended (not left running to the end of their jobs), and the interrupt goes on."""
    from concurrent.futures import Future

    from intergen_phys.motion.normalizer import Normalizer
    from intergen_phys.sampling.physics_hook import ProjectionHook
    from intergen_phys.sampling.projection import Projection

    class InterruptedPool:
        workers, stopped = 2, 0

        def submit(self, fn, *args):
            future = Future()
            future.set_exception(KeyboardInterrupt())
            return future

        def stop(self):
            self.stopped += 1

    pool = InterruptedPool()
    hook = ProjectionHook(Normalizer(np.zeros(262), np.ones(262)), Projection("end2"), steps=10, pool=pool)
    with pytest.raises(KeyboardInterrupt):
        hook.changes(np.zeros((2, 2, 4, 262)), k=0, t=0)
    assert pool.stopped == 1 and hook.diagnostics == {}


def test_a_projection_worker_that_dies_is_one_error_line():
    """A worker killed mid-job (the out-of-memory killer, a crash in native code): the pool is
    ended and the sampler raises the package's error, naming the step and how to avoid the pool
    (the CLI prints it as one line, exit 2), not a traceback."""
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from intergen_phys.motion.normalizer import Normalizer
    from intergen_phys.sampling.physics_hook import ProjectionHook
    from intergen_phys.sampling.projection import Projection

    class DeadPool:
        workers, stopped = 2, 0

        def submit(self, fn, *args):
            future = Future()
            future.set_exception(BrokenProcessPool("A process in the process pool was terminated abruptly"))
            return future

        def stop(self):
            self.stopped += 1

    pool = DeadPool()
    hook = ProjectionHook(Normalizer(np.zeros(262), np.ones(262)), Projection("end2"), steps=10, pool=pool)
    with pytest.raises(IntergenPhysError, match="projection worker process died at DDIM step 1.*--threads 1"):
        hook.changes(np.zeros((2, 2, 4, 262)), k=1, t=0)
    assert pool.stopped == 1


def slide_then_swing(slide_frames=30, swing_frames=20):
    """One standing person whose left foot slides forward on the floor at 0.3 m/s (a planted foot
    the model lets skate) for ``slide_frames``, then lifts 6 cm over 3 frames and swings on at
    the same speed, ``(1, T, 22, 3)``."""
    frames = slide_frames + swing_frames
    clip = standing(frames)
    drag = np.arange(frames)[:, None] * np.array([0.0, 0.0, 0.01])
    lift = np.clip(np.arange(frames) - slide_frames + 1, 0, 3)[:, None] * np.array([0.0, 0.02, 0.0])
    clip[:, [7, 10]] += (drag + lift)[:, None]
    clip[:, 4] += (drag + lift) / 2
    return clip[None]


def test_a_released_foot_catches_up_without_popping():
    """The pinned foot is 29 cm behind the clip's when its contact ends: it returns at most
    ``release_speed_mps`` faster than the clip's foot moves, instead of snapping there (the
    pass used to blend it back over 2 frames: a pop several times the clip's fastest foot). Steps
    off: with them the held foot would step once the clip's toe is 20 cm on."""
    clip = slide_then_swing()
    params = ProjectionParams(stepping=NO_STEPS)
    out = project(clip, 30.0, params).joints
    toe = out[0, :, 10]
    assert np.abs(toe[:30, [0, 2]] - toe[0, [0, 2]]).max() < 1e-6  # held while it slides
    assert fastest_foot_mps(out) <= fastest_foot_mps(clip) + params.release_speed_mps + 1e-6
    behind = np.linalg.norm(toe[:, [0, 2]] - clip[0, :, 10][:, [0, 2]], axis=-1)
    assert behind[29] > 0.25 and behind[-1] < 1e-6  # and it does get back (1.5 m/s: in 6 frames)
    snapping = project(clip, 30.0, ProjectionParams(release_speed_mps=100.0, stepping=NO_STEPS)).joints
    assert fastest_foot_mps(snapping) > 3 * fastest_foot_mps(clip)  # what the limit prevents


def test_a_landing_foot_is_eased_into_its_contact():
    """The ``ease_in_frames`` before a contact move a toe that slides into it over the floor toward
    where it will be held (2/3 and 1/3 of the way in the last two frames before it, as far as the
    leg reaches), so it does not slide into it; without them the toe lands as the clip has it. A
    toe that comes down from the air is landing, not sliding: it is not eased (easing a foot that
    already slows down made a step's landing a 4 m/s spike)."""
    frames, lands = 12, 6
    for height, eased in ((0.025, True), (0.10, False)):
        landing = standing(frames)
        # labelled; not a contact by geometry (2.5 cm is over the 2 cm of a planted toe, and it
        # moves at 0.9 m/s, over the 0.5 of a slow one), and the leg reaches
        landing[:, [7, 10], 1] += height - landing[:, [10], 1]
        drag = np.minimum(np.arange(frames), lands)[:, None] * np.array([0.0, 0.0, 0.03])
        landing[:, [7, 10]] += drag[:, None]
        landing[:, 4] += drag / 2
        labels = np.zeros((1, frames, 2), dtype=bool)
        labels[0, lands:, 0] = True
        anchor = landing[lands, 10, 2]
        short = anchor - landing[:, 10, 2]  # how far the clip's toe is from where it lands
        for ease in (2, 0):
            params = ProjectionParams(fix_ground=False, iterations=1, ease_in_frames=ease)
            toe = project(landing[None], 30.0, params, contacts=labels).joints[0, :, 10, 2]
            left = anchor - toe
            assert np.abs(toe[:lands - 2] - landing[:lands - 2, 10, 2]).max() < 1e-9  # earlier: the clip's
            assert np.abs(left[lands:]).max() < 1e-9  # held from the contact on
            if ease and eased:
                assert (left[lands - 2:lands] < 0.7 * short[lands - 2:lands]).all()
                assert (left[lands - 2:lands] > 0).all()  # approaching, not overshooting
            else:
                assert np.abs(left[lands - 2:lands] - short[lands - 2:lands]).max() < 1e-9


def crouched(drop=0.06):
    """The rest pose with the body lowered ``drop`` m over its feet, knees bent forward by
    two-bone IK (bone lengths kept): a leg that can reach a step ahead, as a standing leg cannot."""
    from intergen_phys.physics.project import _two_bone_knee

    pose = standing(1)[0]
    lengths = bone_lengths(pose[None, None])[0, 0]
    out = pose.copy()
    out[[j for j in range(22) if j not in (4, 5, 7, 8, 10, 11)], 1] -= drop
    for hip, knee, ankle in ((1, 4, 7), (2, 5, 8)):
        out[knee] = _two_bone_knee(out[hip][None], out[ankle][None], (out[knee] + [0, 0, 0.2])[None],
                                   lengths[knee - 1:knee], lengths[ankle - 1:ankle])[0]
    return out


@pytest.mark.parametrize("strength", ["kinematic", "rigid"])
def test_a_person_slid_over_the_floor_on_its_feet_walks_there(strength):
    """A whole person slid at 0.4 m/s on planted feet (as a control that moves a person does):
    with steps each foot is held, then steps ahead lifted 8 cm, so PhysDiff's skate falls by more
    than 85 % and the audit flags no skate, slide or glide, and the body still gets where the clip
    has it. Without steps the kinematic pass drags the feet (skate stays over half) and the rigid
    solve holds them: it keeps the floor clean but leaves the body 25 cm behind, feet never lifted."""
    from intergen_phys.physics.rigid import RigidParams

    frames = 60
    clip = (np.repeat(crouched()[None], frames, 0) + (np.arange(frames) / 30 * 0.4)[:, None, None]
            * np.array([0, 0, 1.0]))[None]
    plain = measure(clip, 30.0)
    assert {"skate", "slide", "glide"} <= set(plain.flags)
    results = {}
    for label, steps in (("steps", Stepping()), ("none", NO_STEPS)):
        params = ProjectionParams(strength=strength, stepping=steps, rigid=RigidParams(stepping=steps))
        out = project(clip, 30.0, params).joints
        results[label] = (out, measure(out, 30.0))
    out, audit = results["steps"]
    assert audit.metrics["skate_mm"] < 0.15 * plain.metrics["skate_mm"]
    assert not {"skate", "slide", "glide"} & set(audit.flags)
    assert (out[0, :, [10, 11], 1].max(axis=1) > 0.06).all()  # both feet step, lifted
    assert np.abs(out[0, -1, 0] - clip[0, -1, 0]).max() < 0.03  # the pelvis where the clip has it
    assert fastest_foot_mps(out) <= 1.5 * Stepping().max_speed_mps
    held, audit = results["none"]
    if strength == "kinematic":
        assert audit.metrics["skate_mm"] > 0.5 * plain.metrics["skate_mm"]
    else:
        assert clip[0, -1, 0, 2] - held[0, -1, 0, 2] > 0.15 and "glide" in audit.flags


def test_a_contact_that_flickers_off_for_a_frame_is_one_stance():
    """Contact labels off for one or two frames inside a contact (the network's often are) do not
    release the toe: it is held through them (``contact_gap_frames``); a gap of three releases it."""
    frames = 16
    skimming = np.repeat(crouched()[None], frames, axis=0)  # bent legs: the held toe stays in reach
    skimming[:, [7, 10], 1] += 0.025 - skimming[:, [10], 1]  # no contact by geometry (2.5 cm, 0.6 m/s)
    drag = np.arange(frames)[:, None] * np.array([0.0, 0.0, 0.02])
    skimming[:, [7, 10]] += drag[:, None]
    skimming[:, 4] += drag / 2
    for gap, held in ((1, True), (2, True), (3, False)):
        labels = np.zeros((1, frames, 2), dtype=bool)
        labels[0, :, 0] = True
        labels[0, 6:6 + gap, 0] = False
        params = ProjectionParams(fix_ground=False, iterations=1)
        toe = project(skimming[None], 30.0, params, contacts=labels).joints[0, :, 10, 2]
        assert (np.ptp(toe) < 1e-9) == held
