"""The rigid projection (physics/rigid.py, ``project(..., strength="rigid")``): rigid bones, planted
feet held by geometry, collision constraints from both sides, real contact kept, no popping feet,
a held partner untouched."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import CMU, need

from intergen_phys.audit.plant import stretch
from intergen_phys.data.synthetic import walk
from intergen_phys.errors import IntergenPhysError
from intergen_phys.motion.skeleton import TOES, bone_lengths, fastest_foot_mps, rest_pose
from intergen_phys.physics.metrics import measure
from intergen_phys.physics.pins import fill_gaps
from intergen_phys.physics.project import ProjectionParams, project

RIGID = ProjectionParams(strength="rigid")
FPS = 30.0


def _standing(frames=12, offset=(0.0, 0.0, 0.0)):
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    return np.repeat((pose + np.asarray(offset))[None], frames, axis=0)


def test_a_stretched_input_comes_out_rigid():
    one = walk(60)[None].astype(np.float64)
    stretched = stretch(one, 0.02, np.random.default_rng(0))
    assert bone_lengths(stretched).std(axis=1).max() > 0.01
    result = project(stretched, FPS, RIGID)
    assert bone_lengths(result.joints).std(axis=1).max() < 1e-9
    assert result.diagnostics["bone_length_std_max_mm"] < 1e-6
    assert np.linalg.norm(result.joints - stretched, axis=-1).mean() < 0.02  # it still tracks the clip
    given = bone_lengths(one)[:, 0] * 1.05  # a rest skeleton the caller gives
    rest = project(stretched, FPS, RIGID, rest_lengths=given)
    assert np.abs(bone_lengths(rest.joints) - given[:, None]).max() < 1e-9


def test_a_sliding_planted_foot_is_held_by_geometry_without_labels():
    """A left foot on the floor slides forward at 0.15 m/s under a still body; no contact labels."""
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    sliding = np.repeat(pose[None], 30, axis=0)
    drag = np.arange(30)[:, None] * np.array([0.0, 0.0, 0.005])
    sliding[:, [7, 10]] += drag[:, None]
    sliding[:, 4] += drag / 2
    result = project(sliding[None], FPS, RIGID).joints[0]
    moved = np.abs(result[-1, 10, [0, 2]] - result[0, 10, [0, 2]]).max()
    assert moved < 0.2 * 0.145  # the toe slid 14.5 cm; held, it moves less than a fifth of that
    assert np.abs(result[:, 0] - sliding[:, 0]).max() < 0.03  # the body stays where it was


def _pair_at(gap_target: float) -> np.ndarray:
    """Two standing persons front to back whose bodies (hands left out) are ``gap_target`` apart."""
    def gap(dz):
        return measure(np.stack([_standing(), _standing(offset=(0, 0, dz))]), FPS).per_frame["body_distance_m"].min()

    lo, hi = 0.05, 0.6
    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if gap(mid) < gap_target else (lo, mid)
    return np.stack([_standing(), _standing(offset=(0, 0, (lo + hi) / 2))])


def test_collision_constraints_from_both_sides():
    apart = _pair_at(0.002)  # 2 mm apart: nothing to resolve
    kept = project(apart, FPS, RIGID).joints
    assert np.abs(kept - apart).max() < 0.005
    inside = _pair_at(-0.02)  # 2 cm inside each other: comes out to the solve's 5 mm tolerance
    assert measure(inside, FPS).metrics["penetration_max_m"] > 0.015
    out = project(inside, FPS, RIGID)
    # The audit re-derives each foot's twist from the joints (the solve's own is free), which
    # moves the heel a little: measured, under the audit's 1 cm penetration tolerance.
    after = measure(out.joints, FPS).metrics
    assert after["penetration_max_m"] < 0.008 and after["penetration_frame_ratio"] == 0


def test_the_floor_is_a_constraint():
    sunk = _standing(offset=(0, -0.03, 0))[None]
    assert measure(sunk, FPS).metrics["ground_penetrate_mm"] > 25
    assert measure(project(sunk, FPS, RIGID).joints, FPS).metrics["ground_penetrate_mm"] <= 3.0


def test_a_held_partner_stays_exactly_and_the_other_gives_way():
    inside = _pair_at(-0.03)
    result = project(inside, FPS, RIGID, movable=(False, True))
    assert np.array_equal(result.joints[0], inside[0])
    assert measure(result.joints, FPS).metrics["penetration_frame_ratio"] == 0  # none deeper than 1 cm


def test_a_held_partner_under_the_floor_leaves_the_others_limits_on():
    """A held person whose feet are 1 cm under the floor (a capture's floor) cannot be moved out
    of it: its floor rows are left out, so the other's frames keep their collision limits (with
    them, every frame had no solution and was solved without any) and it still gives way."""
    from intergen_phys.physics.retarget import scene_for
    from intergen_phys.physics.rigid import RigidParams, solve

    inside = _pair_at(-0.03)
    sunk = inside - np.array([[[[0.0, 0.01, 0.0]]], [[[0.0, 0.0, 0.0]]]])
    contact = np.zeros((2, sunk.shape[1], 2), dtype=bool)
    solved = solve(scene_for(sunk), sunk, FPS, contact, (False, True), RigidParams())
    assert not solved.relaxed.any()
    assert np.array_equal(project(sunk, FPS, RIGID, movable=(False, True)).joints[0], sunk[0])
    assert measure(project(sunk, FPS, RIGID, movable=(False, True)).joints, FPS).metrics["penetration_frame_ratio"] == 0


def test_a_frame_without_a_collision_solution_is_solved_without_the_collision_limits():
    """A person 5 cm beside a held one, nearly the same place: no joint speed pushes it out in a
    frame, so the collision QP has no solution; those frames drop the collision limits (reported)
    instead of failing, the bones stay rigid and the held person exactly where it was."""
    pair = np.stack([_standing(20), _standing(20, offset=(0.05, 0.0, 0.0))])
    pair[0] = stretch(pair[:1], 0.02, np.random.default_rng(0))[0]
    result = project(pair, FPS, RIGID, movable=(True, False))
    assert result.diagnostics["rigid_relaxed_frames"] == 20
    assert bone_lengths(result.joints).std(axis=1).max() < 1e-9
    assert np.array_equal(result.joints[1], pair[1])
    assert "rigid_relaxed_frames" not in project(_pair_at(0.02), FPS, RIGID).diagnostics  # apart: none relaxed


def _mink_form(movable):
    """``BoxedQP.velocity``'s solve in mink's own form, from the solve's definition rather than the
    reduced QP's fields: the held persons' and the leaf joints' dofs frozen by equality rows, the
    ball joints' speeds by ``mink.VelocityLimit``, the roots' box as two general rows per dof; the
    branching bodies' helper joints (``*_attach``) frozen too."""
    import mink
    from mink.limits.limit import Constraint

    from intergen_phys.motion.skeleton import JOINT_NAMES
    from intergen_phys.physics.rigid import LEAVES
    from intergen_phys.physics.scene import PREFIXES

    def solve(qp, configuration, tasks, dt, damping, collisions, roots=None):
        model = configuration.model
        names = [model.joint(j).name for j in range(model.njnt)]
        leaves = {f"{PREFIXES[p]}{JOINT_NAMES[j]}" for p in range(len(movable)) for j in LEAVES}
        held = tuple(PREFIXES[p] for p, free in enumerate(movable) if not free)
        frozen = [int(model.jnt_dofadr[j]) + k for j, name in enumerate(names)
                  if name in leaves or name.endswith("_attach") or name.startswith(held or ("-",))
                  for k in range(3 if model.jnt_type[j] else 6)]
        speeds = mink.VelocityLimit(model, {name: np.full(3, RIGID.rigid.max_joint_speed_rad_s)
                                            for j, name in enumerate(names) if model.jnt_type[j] == 1})
        lower, upper = roots.bounds(configuration, dt)
        select = np.eye(model.nv)[roots.dofs]

        class RootBox(mink.Limit):
            def compute_qp_inequalities(self, configuration, dt):
                return Constraint(G=np.vstack([select, -select]), h=np.concatenate([upper, -lower]))

        return mink.solve_ik(configuration, tasks, dt, solver="daqp", damping=damping,
                             limits=[*collisions, speeds, RootBox()],
                             constraints=[mink.DofFreezingTask(model, dof_indices=sorted(frozen))])
    return solve


@pytest.mark.parametrize("movable", [(True, True), (False, True)])
def test_the_boxed_qp_solves_the_same_qp_as_mink(monkeypatch, movable):
    """The reduced QP (frozen dofs left out, per-dof limits as bounds) gives mink's own solution
    where every kind of limit binds: persons 3 cm inside each other (collision rows), one of them
    moving 40 cm in a frame at times (the root's travel box) and swinging its arms (joint speeds),
    the other held (frozen dofs)."""
    from intergen_phys.physics import rigid

    pair = _pair_at(-0.03)
    pair[1, ::4] += np.array([0.4, 0.0, 0.0])
    pair[1, :, 16:] = pair[1, ::-1, 16:]  # the arm joints run backwards: fast turns
    bound = {"hit": 0}
    original = rigid.BoxedQP.velocity

    def counting(self, configuration, tasks, dt, damping, collisions, roots=None):
        velocity = original(self, configuration, tasks, dt, damping, collisions, roots)
        upper = self.speed * dt
        if roots is not None:
            upper[roots.dofs] = np.abs(roots.bounds(configuration, dt)).max(axis=0)
        bound["hit"] += int((np.abs(velocity * dt) >= upper - 1e-9).any())
        return velocity

    monkeypatch.setattr(rigid.BoxedQP, "velocity", counting)
    boxed = project(pair, FPS, RIGID, movable=movable)
    assert bound["hit"] > 0  # the bounds bind somewhere
    monkeypatch.setattr(rigid.BoxedQP, "velocity", _mink_form(movable))
    reference = project(pair, FPS, RIGID, movable=movable)
    assert boxed.diagnostics.get("rigid_relaxed_frames") == reference.diagnostics.get("rigid_relaxed_frames")
    assert np.abs(boxed.joints - reference.joints).max() < 1e-6


def test_feet_do_not_pop_on_a_walk():
    one = walk(90)[None].astype(np.float64)
    result = project(one, FPS, RIGID).joints
    # Not above the clip's fastest foot by more than 5 % (measured 3 %: the ankle, turned to the
    # audit's own foot orientation while its toe is held); a pin released does not snap.
    assert fastest_foot_mps(result, FPS) <= 1.05 * fastest_foot_mps(one, FPS)
    # ... and the foot speed limit does not slow the walk's own swings
    assert fastest_foot_mps(result, FPS) >= 0.9 * fastest_foot_mps(one, FPS)


def _popping_foot(frames=40, at=20, hold=10, jump=0.3):
    """A standing person whose left foot (ankle and toe) jumps ``jump`` m forward, outward and up
    in one frame at ``at`` (a diagonal: the limit's polytope reaches farthest there), stays there
    ``hold`` frames and jumps back: an input with popping feet."""
    clean = _standing(frames)[None]
    popped = clean.copy()
    popped[0, at:at + hold, 7:11:3] += jump / np.sqrt(3)
    return clean, popped


def test_feet_move_no_faster_than_the_clip_they_began_from():
    """The solve's feet stay within the reference clip's fastest foot (exactly: no floor) and, by
    default (the clip its own reference), within the 2 m/s floor a step needs and real capture's
    12 m/s; without the limit it follows a 9 m/s pop."""
    clean, popped = _popping_foot()
    # the reference moves the same foot the same way, at 1.5 m/s (0.3 m over 6 frames)
    reference = clean.copy()
    ramp = np.clip((np.arange(len(clean[0])) - 19) / 6, 0, 1) - np.clip((np.arange(len(clean[0])) - 29) / 6, 0, 1)
    reference[0, :, 7:11:3] += (0.3 / np.sqrt(3)) * ramp[:, None, None]
    allowed = fastest_foot_mps(reference, FPS)
    assert 1.4 < allowed < 1.6
    bounded = project(popped, FPS, RIGID, speed_reference=reference).joints
    assert fastest_foot_mps(bounded, FPS) <= allowed * (1 + 1e-6)
    unlimited = replace(RIGID, rigid=replace(RIGID.rigid, limit_foot_speed=False))
    followed = project(popped, FPS, unlimited, speed_reference=reference).joints
    assert fastest_foot_mps(followed, FPS) > 5.0  # measured 8.5 m/s
    # the bounded foot still gets there, in the frames that speed allows (the toe 15 cm forward)
    reached = lambda j: np.linalg.norm(j[0, 29, 10] - clean[0, 29, 10])  # noqa: E731
    assert reached(bounded) > 0.95 * reached(followed) > 0.1
    # a reference that stands still holds the foot (no floor under a given reference)
    held = project(popped, FPS, RIGID, speed_reference=clean).joints
    assert fastest_foot_mps(held, FPS) < 0.2
    # the reference is the popping clip itself: its 9 m/s is allowed
    assert fastest_foot_mps(project(popped, FPS, RIGID).joints, FPS) > 5.0
    # a 1 m jump in a frame (30 m/s) is faster than any real foot: held to 12 m/s
    _, leaping = _popping_foot(jump=1.0)
    fastest = fastest_foot_mps(project(leaping, FPS, RIGID).joints, FPS)
    assert 0.8 * RIGID.rigid.max_foot_speed_mps < fastest <= RIGID.rigid.max_foot_speed_mps * (1 + 1e-6)
    with pytest.raises(IntergenPhysError, match="speed_reference"):
        project(popped, FPS, RIGID, speed_reference=clean[:, :10])
    with pytest.raises(IntergenPhysError, match="speed_reference: only the rigid"):
        project(popped, FPS, ProjectionParams(), speed_reference=clean)


@pytest.mark.parametrize("files", [("pairs", "18_01", "19_01"), ("pairs30", "22_07", "23_07"),
                                   ("pairs30", "20_12", "21_12")], ids=["handshake", "hand_on_shoulder", "low_five"])
def test_real_contact_is_kept_on_the_real_touching_pairs(files):
    """The real touching pairs move at most 1 cm on average (measured 0.68, 0.53, 0.86 cm; 0.91,
    0.62, 1.18 at the damping of 0.3 the solve had before) and keep their contact frames within
    10 % (the handshake 0.149 -> 0.135, the hand on the shoulder 1 -> 1), the low-five's single
    contact frame within one: the frame before the slap, hands 2.2 cm apart, reads 1.96 cm after
    (the capture's own bones differ from its median ones, so its geometry lies 5 mm off its joints
    there, the projected clip's on them), under the 2 cm at which hands touch."""
    from intergen_phys.formats.convert import bvh_to_clip

    folder, first, second = files
    clip = bvh_to_clip([need(CMU / folder / f"{first}.bvh"), need(CMU / folder / f"{second}.bvh")])
    joints = clip.joints.astype(np.float64)
    before = measure(joints, clip.fps).metrics
    result = project(joints, clip.fps, RIGID)
    after = measure(result.joints, clip.fps).metrics
    allowed = 1.0 / len(joints[0]) if first == "20_12" else 0.1 * max(before["contact_frame_ratio"], 0.1)
    assert before["contact_frame_ratio"] > 0
    assert abs(after["contact_frame_ratio"] - before["contact_frame_ratio"]) <= allowed + 1e-9
    assert np.linalg.norm(result.joints - joints, axis=-1).mean() <= 0.01
    assert after["penetration_max_m"] == 0


def test_contact_gaps_are_closed_and_bad_rest_lengths_refused():
    contact = np.zeros((1, 10, 2), dtype=bool)
    contact[0, [1, 2, 4, 8], 0] = True  # a one-frame gap at 3, a three-frame gap at 5-7
    filled = fill_gaps(contact, 2)
    assert filled[0, 1:5, 0].all() and not filled[0, 5:8, 0].any()
    one = walk(10)[None].astype(np.float64)
    with pytest.raises(IntergenPhysError, match="rest_lengths"):
        project(one, FPS, RIGID, rest_lengths=np.ones((2, 21)))
    with pytest.raises(IntergenPhysError, match="rigid"):
        project(one, FPS, ProjectionParams(), rest_lengths=np.ones((1, 21)))


def test_the_project_command_projects_finished_clips_and_reports_bad_ones(tmp_path, capsys):
    from intergen_phys.cli import EXIT_BAD_INPUT, EXIT_PARTIAL, main
    from intergen_phys.data.synthetic import example_pair
    from intergen_phys.formats.clip import Clip, load_clip

    folder = tmp_path / "clips"
    folder.mkdir()
    pair = example_pair(40)
    stretched = Clip(joints=stretch(pair.joints.astype(np.float64), 0.02, np.random.default_rng(1)).astype(np.float32),
                     fps=pair.fps, text="two people walk toward each other")
    stretched.save(folder / "walk.npz")
    (folder / "broken.npz").write_bytes(b"not a zip")
    out = tmp_path / "projected"
    assert main(["project", str(folder), "--out", str(out)]) == EXIT_PARTIAL
    err = capsys.readouterr().err
    assert "bad item broken" in err and "projected 1 of 2" in err
    result = load_clip(out / "walk.npz")
    assert bone_lengths(result.joints.astype(np.float64)).std(axis=1).max() < 1e-6  # float32 file
    meta = result.meta["projection"]
    assert meta["strength"] == "rigid" and meta["source"] == [str(folder / "walk.npz")]
    assert result.text == stretched.text and result.features is None
    # outputs are not overwritten without --force; a held person stays exactly
    assert main(["project", str(folder / "walk.npz"), "--out", str(out)]) == EXIT_BAD_INPUT
    assert "already exists" in capsys.readouterr().err
    assert main(["project", str(folder / "walk.npz"), "--out", str(out), "--force", "--hold", "1"]) == 0
    held = load_clip(out / "walk.npz")
    assert np.array_equal(held.joints[0], stretched.joints[0]) and held.meta["projection"]["held_person"] == 1
    assert main(["project", str(folder / "walk.npz"), "--out", str(out), "--force", "--strength", "kinematic",
                 "--rest", str(folder / "walk.npz")]) == EXIT_BAD_INPUT
    assert "--rest" in capsys.readouterr().err
    # nothing readable: bad input, one line, nothing written
    assert main(["project", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "none")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "nothing could be projected" in err and err.count("error:") == 1
    assert not (tmp_path / "none").exists() or not any((tmp_path / "none").iterdir())


def test_a_foot_twist_flip_of_the_retargeting_is_not_followed():
    from scipy.spatial.transform import Rotation

    from intergen_phys.physics.rigid import continuous_twist

    axis = np.array([[0.89, 0.2, -0.41]])
    smooth = Rotation.from_rotvec(np.linspace(0, 0.6, 20)[:, None] * [[0.0, 0.0, 1.0]])
    quat = smooth.as_quat()[:, [3, 0, 1, 2]][:, None]  # (T, 1, 4) w, x, y, z
    flipped = quat.copy()
    half = Rotation.from_rotvec(np.pi * axis[0] / np.linalg.norm(axis[0]))
    for t in range(6, 11):  # the minimal rotation's half turn about the foot axis, for 5 frames
        flipped[t, 0] = (Rotation.from_quat(quat[t, 0, [1, 2, 3, 0]]) * half).as_quat()[[3, 0, 1, 2]]

    def turns(q):
        return 2 * np.degrees(np.arccos(np.clip(np.abs((q[1:] * q[:-1]).sum(-1)), 0, 1)))

    assert turns(flipped).max() > 170
    out = continuous_twist(flipped, axis)
    assert turns(out).max() < 5  # the input's own turn per frame: 1.8 degrees
    assert np.allclose(np.abs((out * quat).sum(-1)), 1.0, atol=1e-9)  # the same orientations up to sign
    assert np.allclose(np.abs((continuous_twist(quat, axis, 0.2) * quat).sum(-1)), 1.0, atol=1e-9)
    # a half turn spread over two frames (80 + 90 degrees): with the twist rate bounded (0.2 rad a
    # frame) the target moves at most that, and ends where the input ends, modulo half a turn
    gradual = quat.copy()
    for t, angle in ((6, 80.0), (7, 170.0), (8, 180.0), (9, 180.0)):
        turn = Rotation.from_rotvec(np.radians(angle) * axis[0] / np.linalg.norm(axis[0]))
        gradual[t, 0] = (Rotation.from_quat(quat[t, 0, [1, 2, 3, 0]]) * turn).as_quat()[[3, 0, 1, 2]]
    assert turns(gradual).max() > 80
    out = continuous_twist(gradual, axis, 0.2)
    assert turns(out).max() < np.degrees(0.2) + 2
    assert abs(np.abs((out[-1] * quat[-1]).sum(-1)) - 1.0) < 1e-9


@pytest.fixture(scope="module")
def sampled_walk():
    """A shipped-model sample whose rigid projection used to swing a leg 0.75 m out and back in one
    frame (a foot-twist flip of the retargeting) and jump person 2's pelvis 0.41 m (its root
    catching up with the clip's in one frame after a pinned foot let go)."""
    from intergen_phys.sampling.sampler import Sampler

    clip = Sampler.from_checkpoint().sample(["two people walk toward each other and stop face to face"],
                                            frames=120, seed=7)[0]
    return clip, project(clip.joints, clip.fps, RIGID).joints


def test_the_root_travels_at_most_the_clips_pelvis_travel_plus_the_catch_up(sampled_walk):
    clip, out = sampled_walk
    slack = RIGID.rigid.root_catch_up_mps / clip.fps
    allowed = np.abs(np.diff(clip.joints[:, :, 0], axis=1)) + slack
    assert (np.abs(np.diff(out[:, :, 0], axis=1)) <= allowed + 1e-6).all()
    # No joint moves farther from one frame to the next than the clip's largest move (0.147 m;
    # measured 0.139 m; 0.241 m, a knee, with the twist's rate unbounded, where the retargeting's
    # foot twist swings 80 degrees a frame for two frames; 0.75 m before any of these limits).
    step = lambda j: np.linalg.norm(np.diff(j, axis=1), axis=-1).max()  # noqa: E731
    assert step(out) <= step(clip.joints)


def test_the_project_command_projects_a_folder_in_worker_processes(tmp_path, capsys, recorded_pools):
    """``project --workers 2``: a pool of 2 processes, the same files as one process (each clip
    whole in one worker), the bad item reported and the good ones written; a bad count refused
    before anything runs."""
    from intergen_phys.cli import EXIT_BAD_INPUT, EXIT_PARTIAL, main
    from intergen_phys.data.synthetic import example_pair
    from intergen_phys.formats.clip import load_clip

    pools = recorded_pools

    folder = tmp_path / "clips"
    folder.mkdir()
    for i in range(3):
        example_pair(30 + 5 * i).save(folder / f"c{i}.npz")
    (folder / "broken.npz").write_bytes(b"not a zip")
    assert main(["project", str(folder), "--out", str(tmp_path / "one")]) == EXIT_PARTIAL
    assert pools == []
    assert main(["project", str(folder), "--out", str(tmp_path / "two"), "--workers", "2"]) == EXIT_PARTIAL
    assert pools == [2]
    err = capsys.readouterr().err
    assert "bad item broken" in err and "projected 3 of 4" in err
    for i in range(3):
        one, two = load_clip(tmp_path / "one" / f"c{i}.npz"), load_clip(tmp_path / "two" / f"c{i}.npz")
        np.testing.assert_array_equal(one.joints, two.joints)
        assert {k: v for k, v in one.meta["projection"].items() if k != "seconds"} == \
            {k: v for k, v in two.meta["projection"].items() if k != "seconds"}
    assert main(["project", str(folder), "--out", str(tmp_path / "three"), "--workers", "0"]) == EXIT_BAD_INPUT
    assert "--workers must be >= 1" in capsys.readouterr().err and not (tmp_path / "three").exists()


def _capsule_ends(scene, qpos):
    """Both ends ``(T, ngeom, 2, 3)`` (m, Z-up) of every geom of ``scene`` at ``qpos`` (a sphere's
    are its centre twice), by the audit's own :func:`geom_capsules`."""
    from intergen_phys.physics.capsules import geom_capsules
    from intergen_phys.physics.scene import run_poses

    poses = run_poses(scene, qpos)
    start, end, _ = geom_capsules(scene.model, poses.geom_xpos, poses.geom_xmat, np.arange(scene.model.ngeom))
    return np.stack([start, end], axis=2)


@pytest.mark.parametrize("source", ["synthetic", "handshake"])
def test_the_solve_collides_the_bodies_the_audit_sees(source):
    """The solve's own capsules are where the audit puts them when it retargets the solved joints:
    the trunk capsules on the branching bodies (hips, belly, shoulders, upper chest) within 1 mm,
    every other capsule (a foot's twist is the solve's own) within 1.5 cm. With the branching
    bodies' helper joints left free, the solve turned the trunk capsules away from collisions by
    2-8 cm that the audit then saw."""
    from intergen_phys.physics.project import toe_contacts
    from intergen_phys.physics.retarget import retarget, scene_for
    from intergen_phys.physics.rigid import solve

    if source == "synthetic":  # pressed 3 cm into each other, bones noisy as a network's
        pair = _pair_at(-0.03)
        pair = stretch(pair, 0.015, np.random.default_rng(1))
    else:
        from intergen_phys.formats.convert import bvh_to_clip

        clip = bvh_to_clip([need(CMU / "pairs" / "18_01.bvh"), need(CMU / "pairs" / "19_01.bvh")])
        pair = clip.joints.astype(np.float64)
    scene = scene_for(pair)
    solved = solve(scene, pair, FPS, toe_contacts(pair, FPS, RIGID), (True, True), RIGID.rigid)
    ends = _capsule_ends(scene, solved.qpos)
    seen = _capsule_ends(scene, retarget(scene, solved.joints))
    apart = np.minimum(np.linalg.norm(ends - seen, axis=-1).max(-1),
                       np.linalg.norm(ends - seen[:, :, ::-1], axis=-1).max(-1)).max(axis=0)  # (ngeom,)
    names = [scene.model.geom(g).name for g in range(scene.model.ngeom)]
    trunk = [g for g, name in enumerate(names) if name[2:] in ("hips", "belly", "shoulders", "upper_chest")]
    assert len(trunk) == 8
    assert apart[trunk].max() < 1e-3
    assert apart.max() < 0.015


def test_smoothing_takes_the_shake_out_and_keeps_the_steps():
    """``smoothing_s`` (the sampling finish's 1.5 frames): a walk whose every joint shakes by
    +-1.5 cm from frame to frame (a network's prediction) comes out under the real-capture
    thresholds of the jitter and teleport flags, and its swings keep their height; without the
    smoothing the shake stays."""
    from intergen_phys.physics.metrics import shipped_thresholds
    from intergen_phys.sampling.projection import FINISH_DAMPING, FINISH_SMOOTHING_S

    thresholds = shipped_thresholds()
    clean = walk(90)[None].astype(np.float64)
    shake = 0.015 * np.where(np.arange(90) % 2, 1.0, -1.0)[None, :, None, None] * np.array([1.0, 0.3, 1.0])
    shaken = clean + shake
    assert measure(shaken, FPS).metrics["jitter_relative"] > thresholds["jitter_relative"]
    smooth = replace(RIGID, rigid=replace(RIGID.rigid, smoothing_s=FINISH_SMOOTHING_S, damping=FINISH_DAMPING))
    out = project(shaken, FPS, smooth).joints
    metrics = measure(out, FPS).metrics
    assert metrics["jitter_relative"] < thresholds["jitter_relative"]
    assert metrics["pelvis_accel_max"] < thresholds["pelvis_accel_max"]
    swing = clean[0, :, 10, 1].max() - clean[0, :, 10, 1].min()
    # measured 1.06x (0.66x at 4 frames' smoothing); the clean walk's own swing 0.92x
    assert 0.9 * swing < out[0, :, 10, 1].max() - out[0, :, 10, 1].min() < 1.2 * swing
    calm = project(clean, FPS, smooth).joints
    assert 0.85 * swing < calm[0, :, 10, 1].max() - calm[0, :, 10, 1].min() < 1.05 * swing
    kept = measure(project(shaken, FPS, RIGID).joints, FPS).metrics
    assert kept["jitter_relative"] > thresholds["jitter_relative"]


def test_a_root_bounded_in_acceleration_does_not_jump_with_the_clip():
    """``max_root_accel_mps2`` (the sampling finish's 20 m/s^2): a walk whose whole body jumps
    30 cm sideways for one frame and back (a network's teleport) comes out under the teleport
    flag's real-capture threshold, the root's second difference within the bound on each axis;
    without the bound it jumps; the walk itself is still tracked."""
    from intergen_phys.physics.metrics import shipped_thresholds

    limit = shipped_thresholds()["pelvis_accel_max"]
    clean = walk(60)[None].astype(np.float64)
    jumped = clean.copy()
    jumped[0, 30] += np.array([0.3, 0.0, 0.0])
    bounded = replace(RIGID, rigid=replace(RIGID.rigid, max_root_accel_mps2=20.0))
    out = project(jumped, FPS, bounded).joints
    accel = np.abs(out[0, 2:, 0] - 2 * out[0, 1:-1, 0] + out[0, :-2, 0]) * FPS**2  # (T-2, 3), m/s^2
    assert accel.max() <= 20.0 * 1.05
    assert measure(out, FPS).metrics["pelvis_accel_max"] < limit
    assert measure(project(jumped, FPS, RIGID).joints, FPS).metrics["pelvis_accel_max"] > limit
    assert np.linalg.norm(out[0, :, 0] - clean[0, :, 0], axis=-1).mean() < 0.03


def test_a_bounded_root_still_stops_at_a_held_person(monkeypatch):
    """Walkers at 1.2 and 2 m/s into a person held where it stands: the acceleration box would
    carry them on, so the collision rows look as far as the box reaches, and a frame whose QP
    then has no solution is loosened to let the root stop (counted here) before any is solved
    without the collision limits. They end no deeper in the held person than without the bound
    (measured 1.4 and 5.9 cm against 3.0 and 14.3; at 3 m/s the bound is worse, 15.9 against
    3.4 cm: the README says so)."""
    from intergen_phys.physics import rigid

    loosened = {"n": 0}
    original = rigid.RootTravelLimit.loosen

    def counting(self):
        loosened["n"] += 1
        original(self)

    monkeypatch.setattr(rigid.RootTravelLimit, "loosen", counting)
    bounded = replace(RIGID, rigid=replace(RIGID.rigid, max_root_accel_mps2=20.0))
    for speed in (1.2, 2.0):
        pair = np.stack([_standing(45, offset=(0.0, 0.0, 0.3)), walk(45, speed=speed, start=(0.0, -1.0))])
        pair = pair.astype(np.float64)
        assert measure(pair, FPS).metrics["penetration_max_m"] > 0.15  # the clip walks 18 cm into it
        depth = measure(project(pair, FPS, bounded, movable=(False, True)).joints, FPS).metrics["penetration_max_m"]
        free = measure(project(pair, FPS, RIGID, movable=(False, True)).joints, FPS).metrics["penetration_max_m"]
        assert depth <= free
    assert loosened["n"] > 0


def _toe_up_and_drifting(frames=60, drift_per_frame=0.003):
    """A person standing still whose left foot drifts forward (0.09 m/s at 3 mm a frame) with
    its toe held 4 cm up, the heel down: the audit sees the foot bear the person in a quiet stance
    (and flags it sliding), but the toe is too high for a contact, so no pin holds it."""
    clip = _standing(frames).copy()
    clip[:, 10, 1] += 0.04
    drag = np.arange(frames)[:, None] * np.array([0.0, 0.0, drift_per_frame])
    clip[:, [7, 10]] += drag[:, None]
    clip[:, 4] += drag / 2
    return clip[None]


def test_sliding_stances_are_the_quiet_stances_of_the_feet_the_slide_flag_flags():
    from intergen_phys.physics.metrics import sliding_stances

    clip = _toe_up_and_drifting()
    sliding = sliding_stances(clip, FPS)
    assert sliding.shape == (1, 60, 2) and sliding[0, :, 0].all()  # the drifting left foot throughout
    assert not sliding[0, :, 1].any()  # the right foot stands still under the still person
    assert not sliding_stances(_toe_up_and_drifting(drift_per_frame=0.002), FPS).any()  # 6 cm/s: under the flag
    assert not sliding_stances(walk(90)[None].astype(np.float64), FPS).any()  # a walker's stances are not quiet
    from intergen_phys.physics.metrics import MetricParams, shipped_thresholds

    lenient = MetricParams(thresholds={**shipped_thresholds(), "stance_drift_mps": 0.2})  # the caller's threshold
    assert not sliding_stances(clip, FPS, lenient).any()


def test_a_sliding_stance_no_contact_pinned_is_settled():
    """``settle_sliding_stances``: the stance the audit sees sliding is solved again held where the
    person's planted toes are, and its slide (m/s of drift) falls under the real-capture threshold; without it the
    foot drifts with the clip, over the threshold."""
    from intergen_phys.physics.metrics import shipped_thresholds

    threshold = shipped_thresholds()["stance_drift_mps"]
    clip = _toe_up_and_drifting()
    assert measure(clip, FPS).metrics["stance_drift_mps"] > threshold
    drifting = project(clip, FPS, RIGID).joints
    assert measure(drifting, FPS).metrics["stance_drift_mps"] > threshold
    settle = replace(RIGID, rigid=replace(RIGID.rigid, settle_sliding_stances=True))
    settled = project(clip, FPS, settle).joints
    metrics = measure(settled, FPS)
    assert metrics.metrics["stance_drift_mps"] < 0.1 * threshold and "slide" not in metrics.flags
    assert np.abs(settled[0, -1, 10, [0, 2]] - settled[0, 0, 10, [0, 2]]).max() < 0.01  # measured 0.4 mm
    assert settled[0, :, 10, 1].max() < 0.02  # on the floor (the toe joint over its capsule's radius)
    assert np.abs(settled[0, :, 0] - clip[0, :, 0]).max() < 0.02  # the body stays where it was
    assert bone_lengths(settled).std(axis=1).max() < 1e-9
    # held at the person's planted toe height, not at y = 0: a clip standing 2 cm up keeps its floor
    lifted = project(clip + np.array([0.0, 0.02, 0.0]), FPS, settle).joints
    assert lifted[0, :, 10, 1].min() > lifted[0, :, 11, 1].mean() > 0.018  # measured 2.8 and 2.1 cm


def test_a_resumed_solve_is_the_full_solve():
    """``solve(..., resume=earlier)`` takes the earlier solve's frames up to the first one whose
    contacts or hold heights differ and goes on from its state there: the same joints, pins and
    configuration as solving from the first frame, to the bit (with the finish's root bound: its
    box starts from the frame before)."""
    from intergen_phys.physics.retarget import scene_for
    from intergen_phys.physics.rigid import RigidParams, solve

    clip = np.concatenate([_toe_up_and_drifting(45), walk(45)[None].astype(np.float64) + [0.0, 0.0, 1.5]])
    clip[1, 20:] += [0.3, 0.0, 0.0]  # the walker jumps sideways where the solve resumes: the box binds
    scene = scene_for(clip)
    params = RigidParams(max_root_accel_mps2=20.0, smoothing_s=0.05)
    contact = np.zeros((2, 45, 2), dtype=bool)
    contact[1, :, 0] = clip[1, :, 10, 1] < 0.03
    first = solve(scene, clip, FPS, contact, (True, True), params)
    more = contact.copy()
    more[0, 20:, 0] = True
    floor = np.where(more & ~contact, 0.0, np.nan)  # the added contacts held on the floor
    full = solve(scene, clip, FPS, more, (True, True), params, hold_height=floor)
    resumed = solve(scene, clip, FPS, more, (True, True), params, hold_height=floor, resume=first)
    assert np.array_equal(resumed.qpos, full.qpos) and np.array_equal(resumed.joints, full.joints)
    assert np.array_equal(resumed.planted, full.planted) and np.array_equal(resumed.relaxed, full.relaxed)
    assert np.array_equal(resumed.qpos[:20], first.qpos[:20]) and not np.array_equal(resumed.qpos, first.qpos)
    same = solve(scene, clip, FPS, contact, (True, True), params, resume=first)
    assert np.array_equal(same.qpos, first.qpos)
    shorter = solve(scene, clip[:, :30], FPS, contact[:, :30], (True, True), params)
    with pytest.raises(IntergenPhysError, match="resume: not a solve of this clip"):
        solve(scene, clip, FPS, contact, (True, True), params, resume=shorter)


def test_a_settled_solve_that_walks_into_the_partner_is_not_kept(monkeypatch):
    """The settling pass keeps its second solve only where the persons penetrate each other no
    deeper than in the first solve (or the tolerance): a held foot changes the path after it."""
    from intergen_phys.physics import project as project_module
    from intergen_phys.physics.project import _settled_apart
    from intergen_phys.physics.retarget import scene_for

    clip = _toe_up_and_drifting()
    settle = replace(RIGID, rigid=replace(RIGID.rigid, settle_sliding_stances=True))
    refused = []
    monkeypatch.setattr(project_module, "_settled_apart", lambda *args: refused.append(args) and False)
    kept_first = project(clip, FPS, settle).joints
    assert len(refused) == 1 and np.array_equal(kept_first, project(clip, FPS, RIGID).joints)
    monkeypatch.undo()

    apart, inside, touching = _pair_at(0.02), _pair_at(-0.03), _pair_at(-0.004)
    scene = scene_for(apart)
    assert not _settled_apart(inside, apart, scene, 0.005)  # 3 cm deep where the first was apart
    assert _settled_apart(apart, inside, scene, 0.005)
    assert _settled_apart(touching, apart, scene, 0.005)  # within the tolerance
    assert not _settled_apart(touching, apart, scene, 0.001)
    assert _settled_apart(inside, inside, scene, 0.005)  # no deeper than the first
    assert _settled_apart(inside[:1], apart[:1], scene_for(apart[:1]), 0.005)  # one person: nothing to part


def test_the_project_command_settles_sliding_stances_on_request(tmp_path, capsys):
    from intergen_phys.cli import EXIT_BAD_INPUT, main
    from intergen_phys.formats.clip import Clip, load_clip
    from intergen_phys.physics.metrics import shipped_thresholds

    threshold = shipped_thresholds()["stance_drift_mps"]
    Clip(joints=_toe_up_and_drifting().astype(np.float32), fps=FPS, text="stands").save(tmp_path / "stand.npz")
    out = tmp_path / "out"
    assert main(["project", str(tmp_path / "stand.npz"), "--out", str(out), "--settle", "--strength", "kinematic"]) \
        == EXIT_BAD_INPUT
    assert "--settle: only the rigid strength" in capsys.readouterr().err and not out.exists()
    assert main(["project", str(tmp_path / "stand.npz"), "--out", str(out)]) == 0
    plain = load_clip(out / "stand.npz")
    assert measure(plain.joints.astype(np.float64), FPS).metrics["stance_drift_mps"] > threshold
    assert "settle_sliding_stances" not in plain.meta["projection"]
    assert main(["project", str(tmp_path / "stand.npz"), "--out", str(out), "--settle", "--force"]) == 0
    settled = load_clip(out / "stand.npz")
    assert measure(settled.joints.astype(np.float64), FPS).metrics["stance_drift_mps"] < 0.1 * threshold
    assert settled.meta["projection"]["settle_sliding_stances"] is True


def test_the_project_command_steps_runners_on_request(tmp_path, capsys):
    """``project --run-steps`` applies the run's rule (recorded in the meta; the rigid strength only)."""
    from intergen_phys.cli import EXIT_BAD_INPUT, main
    from intergen_phys.formats.clip import Clip, load_clip

    runner = walk(60, speed=3.0)[None] + np.array([0.0, 0.04, 0.0])
    Clip(joints=runner.astype(np.float32), fps=FPS, text="runs").save(tmp_path / "run.npz")
    out = tmp_path / "out"
    assert main(["project", str(tmp_path / "run.npz"), "--out", str(out), "--run-steps", "--strength", "simulation"]) \
        == EXIT_BAD_INPUT
    assert "--run-steps: only the rigid strength" in capsys.readouterr().err and not out.exists()
    assert main(["project", str(tmp_path / "run.npz"), "--out", str(out)]) == 0
    plain = load_clip(out / "run.npz")
    assert "run_steps" not in plain.meta["projection"]
    assert main(["project", str(tmp_path / "run.npz"), "--out", str(out), "--run-steps", "--force"]) == 0
    stepped = load_clip(out / "run.npz")
    assert stepped.meta["projection"]["run_steps"] is True
    slip = [measure(c.joints.astype(np.float64), FPS).metrics["skate_load_relative"] for c in (plain, stepped)]
    assert slip[1] < 0.5 * slip[0]


def test_a_gliding_runner_steps_in_a_runs_rhythm():
    """A person whose feet glide over the floor at a run's pace, a few cm up (the synthetic walk
    driven at 3 m/s, 4 cm up: its stance feet slide with the body, as a network's runner's do),
    through the sampling finish (feet bounded at real capture's 10 m/s): with the run's rule its low toes are held on
    the floor and step alternately, and the skate and glide flags go; without it they stay. The
    rule is off for a capture's projection, and a walker (1.2 m/s) is solved to the bit as without it."""
    from intergen_phys.physics.rigid import RUN_STEPPING, RigidParams, running_frames
    from intergen_phys.sampling.projection import Projection

    runner = walk(90, speed=3.0)[None].astype(np.float64) + np.array([0.0, 0.04, 0.0])  # gliding 4 cm up
    assert running_frames(runner, FPS, RigidParams().run_speed_mps).all()
    assert {"skate", "glide"} <= set(measure(runner, FPS).flags)
    results = {}
    for runs in (False, True):
        params = Projection(finish_runs=runs).finish_params
        params = replace(params, rigid=replace(params.rigid, min_foot_speed_mps=10.0))
        results[runs] = project(runner, FPS, params).joints
    assert {"skate", "glide"} <= set(measure(results[False], FPS).flags)
    stepped = measure(results[True], FPS)
    assert not {"skate", "glide", "jitter", "float", "hover", "teleport"} & set(stepped.flags)  # held on the floor
    assert stepped.metrics["skate_load_relative"] < 0.1
    toe_speed = np.linalg.norm(np.diff(results[True][0][:, list(TOES)][..., [0, 2]], axis=0), axis=-1) * FPS
    assert (toe_speed < 0.05).mean() > 0.3  # planted a third of the time and more, each foot
    on_floor = runner[0, :, 0, 1] - 0.04  # the clip's pelvis with the feet on the floor
    assert np.abs(results[True][0, :, 0, 1] - on_floor).max() < 0.15  # the body does not sink far
    assert ProjectionParams().rigid.run_stepping is None
    assert Projection().finish_params.rigid.run_stepping == RUN_STEPPING

    walker = walk(60, speed=1.2)[None].astype(np.float64)
    assert not running_frames(walker, FPS, RigidParams().run_speed_mps).any()
    plain, with_rule = (project(walker, FPS, Projection(finish_runs=runs).finish_params).joints
                        for runs in (False, True))
    assert np.array_equal(plain, with_rule)


def test_a_person_a_control_places_walks_there_on_its_own_feet():
    """A standing person slid 0.9 m forward over half a second, feet and all, as an approach slides
    one (the network's labels say its feet stay planted): with the pelvis held where the control
    places it and the placed persons' stepping, the finish keeps it within a few cm while its feet
    step after it, planted feet not sliding and the body upright. Held less hard, the pins hold it
    back (12 cm); with the walk's stepping it sinks to a crouch. (Its last step lands 10 cm past
    where the slide stops, the step's lead, and the foot comes back: the slide flag's quiet drift
    sees that, as on 5 of the 32 approach samples of ``scripts/eval_interaction.py``.)"""
    from intergen_phys.sampling.projection import FINISH_PLACED_PELVIS_WEIGHT, Projection

    frames = 70
    clip = np.repeat(_standing(1), frames, axis=0)
    clip[:, :, 2] += np.clip((np.arange(frames) - 20) / 15, 0, 1)[:, None] * 0.9
    labels = np.ones((1, frames, 2), dtype=bool)
    weight = 1 + (FINISH_PLACED_PELVIS_WEIGHT - 1) * np.clip((np.arange(frames) - 10) / 30, 0, 1)[None]

    def finish(params, pelvis_weight):
        out = project(clip[None], FPS, params, contacts=labels, pelvis_weight=pelvis_weight).joints[0]
        lag = np.linalg.norm((out[:, 0] - clip[:, 0])[:, [0, 2]], axis=-1)
        return out, lag, float(clip[0, 0, 1] - out[:, 0, 1].min())

    placed = Projection().placed_finish_params
    out, lag, sank = finish(placed, weight)
    assert lag[20:40].max() < 0.05 and lag[45:].max() < 0.01 and sank < 0.15
    toes = out[:, list(TOES)]
    speed = np.linalg.norm(np.diff(toes[..., [0, 2]], axis=0), axis=-1) * FPS
    for side in range(2):  # each foot steps, lifted, and stands still between its steps
        stepping = speed[:, side] > 0.05
        assert 3 <= stepping.sum() <= 25 and toes[1:, side, 1][stepping].max() > 0.05
    audit = measure(out[None], FPS)
    assert not {"skate", "float", "hover", "teleport", "glide", "jitter"} & set(audit.flags)
    assert audit.metrics["skate_load_relative"] < 0.05

    assert finish(placed, None)[1][20:40].max() > 0.1  # held back by its pins
    assert finish(Projection().finish_params, weight)[2] > 0.3  # the walk's steps: a crouch
    with pytest.raises(IntergenPhysError, match="pelvis_weight"):
        project(clip[None], FPS, placed, pelvis_weight=np.ones((1, 3)))
    with pytest.raises(IntergenPhysError, match="only the rigid strength"):
        project(clip[None], FPS, ProjectionParams(), pelvis_weight=weight)


def test_the_finish_solves_again_where_the_audit_sees_a_foot_under_the_floor(sampled_walk):
    """The solve keeps its own feet on the floor, but the audit re-derives a foot's twist from the
    joints and can find the heel under it: with ``audit_feet`` (the sampling finish's default, off
    for captures) the finish solves again from the first frame where the audit sees a person deeper
    under the floor than the tolerance, the ankles held as the audit derives them. The frames before
    are the first solve's to the bit; the audit's ground penetration falls, no flag is added."""
    from intergen_phys.physics.rigid import RigidParams
    from intergen_phys.sampling.projection import Projection

    clip, _ = sampled_walk
    params = Projection(finish_settles=False).finish_params  # the settling pass left out: one change at a time
    assert params.rigid.audit_feet and not RigidParams().audit_feet
    assert not Projection(finish_audit_feet=False).finish_params.rigid.audit_feet
    once = project(clip.joints, clip.fps, replace(params, rigid=replace(params.rigid, audit_feet=False))).joints
    again = project(clip.joints, clip.fps, params).joints
    before, after = measure(once, clip.fps), measure(again, clip.fps)
    under = (before.per_frame["lowest_point_m"] < -params.rigid.floor_tolerance_m).any(axis=0)
    first = int(under.argmax())
    assert under.any() and first > 0
    assert np.array_equal(again[:, :first], once[:, :first]) and not np.array_equal(again, once)
    assert after.metrics["ground_penetrate_mm"] < 0.6 * before.metrics["ground_penetrate_mm"]
    assert set(after.flags) <= set(before.flags)
    assert bone_lengths(again).std(axis=1).max() < 1e-9
