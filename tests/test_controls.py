"""Interaction control: a held partner, pelvis targets, approach, keyframes and long sequences."""

import json

import numpy as np
import pytest
from conftest import write_tiny_checkpoint

from intergen_phys.cli import EXIT_BAD_INPUT, EXIT_OK, main
from intergen_phys.data.synthetic import example_pair
from intergen_phys.errors import ParameterError
from intergen_phys.formats.clip import Clip, load_clip
from intergen_phys.motion.heading import FloorFrame, facing, yaw_of
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.physics.project import ProjectionParams
from intergen_phys.sampling.controls import (
    Approach,
    Controls,
    HeldPerson,
    Keyframes,
    PelvisTarget,
    parse_approach,
    read_targets,
)
from intergen_phys.sampling.controls.edit import ControlEdit
from intergen_phys.sampling.projection import FINISH_PLACED_PELVIS_WEIGHT, Projection
from intergen_phys.sampling.sampler import Sampler


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny.pt", info={"max_length": 40})


def _partner(frames=30):
    """A two-person clip away from the origin and turned, so the held person's frame is not the model's."""
    clip = example_pair(frames)
    joints = clip.joints.astype(float)
    frame = FloorFrame(0.7, (1.5, -2.0))
    return Clip(joints=frame.to_world(joints), fps=30.0, text="walk")


def test_floor_frame_round_trip():
    joints = _partner().joints.astype(float)
    frame = FloorFrame.of(joints[1], 0)
    model = frame.to_model(joints[1])
    assert np.abs(model[0, 0, [0, 2]]).max() < 1e-9 and abs(yaw_of(facing(model[0]))) < 1e-9
    np.testing.assert_allclose(frame.to_world(model), joints[1], atol=1e-12)


@pytest.mark.parametrize("slot", [0, 1])
def test_a_held_person_comes_out_unchanged_where_it_went_in(tiny, slot):
    given = _partner()
    sampler = Sampler.from_checkpoint(tiny)
    for projection in (None, Projection("end2")):
        clip = sampler.sample(["they react"], frames=30, steps=4, projection=projection,
                              controls=Controls(held=HeldPerson.from_clip(given, slot)))[0]
        assert np.abs(clip.joints[slot] - given.joints[slot]).max() < 1e-5
        assert clip.meta["controls"]["given"]["max_error_m"] < 1e-5
        assert not np.allclose(clip.joints[1 - slot], given.joints[1 - slot], atol=0.01)  # the other is generated
        # the features are in the same world frame as the joints
        np.testing.assert_allclose(clip.features[..., :66].reshape(clip.joints.shape), clip.joints, atol=1e-6)


def test_a_held_person_stays_out_of_the_simulated_projection(tiny):
    given = _partner()
    clip = Sampler.from_checkpoint(tiny).sample(
        ["they react"], frames=30, steps=3, projection=Projection("end1", ProjectionParams(strength="simulation")),
        controls=Controls(held=HeldPerson.from_clip(given, 0)))[0]
    assert np.abs(clip.joints[0] - given.joints[0]).max() < 1e-5


def test_pelvis_targets_and_approach_are_met(tiny):
    sampler = Sampler.from_checkpoint(tiny)
    targets = (PelvisTarget(0, 0, 0.0, 0.0, 0.0), PelvisTarget(29, 0, 0.5, 1.5, np.pi / 2),
               PelvisTarget(29, 1, 1.5, 1.5))
    clip = sampler.sample(["walk"], frames=30, steps=4, controls=Controls(targets=targets))[0]
    report = clip.meta["controls"]
    assert report["targets_error_m"]["max"] < 1e-5 and report["targets_yaw_error_rad"]["max"] < 1e-4
    assert np.linalg.norm(clip.joints[1, 29, 0, [0, 2]] - [1.5, 1.5]) < 1e-5
    clip = sampler.sample(["meet"], frames=30, steps=4, controls=Controls(approach=Approach(0.45, 10, 30)))[0]
    a = clip.meta["controls"]["approach"]
    assert a["distance_error_m"]["max"] < 1e-5
    between = clip.joints[1, 20, 0] - clip.joints[0, 20, 0]
    assert facing(clip.joints[0, 20]) @ between > 0.99 * np.linalg.norm(between * [1, 0, 1])  # they face each other


def test_keyframes_are_met_at_their_frames(tiny):
    key = _partner(40)
    controls = Controls(keyframes=Keyframes.from_clip(key, [0, 20, 39]))
    clip = Sampler.from_checkpoint(tiny).sample(["pose"], frames=40, steps=4, controls=controls)[0]
    assert clip.meta["controls"]["keyframes"]["max_error_m"] < 1e-5
    np.testing.assert_allclose(clip.joints[:, [0, 20, 39]], key.joints[:, [0, 20, 39]], atol=1e-5)


def test_a_far_keyframe_moves_the_person_there_without_a_jump():
    from intergen_phys.sampling.controls import ControlEdit

    walk = example_pair(40).joints.astype(np.float64)
    far = walk + np.array([3.0, 0.0, -2.0])  # the same motion 3.6 m away on the floor
    keys = [0, 20, 39]
    controls = Controls(keyframes=Keyframes(far[:, keys], tuple(keys), None))
    edit = ControlEdit(Normalizer(np.zeros(262), np.ones(262)), controls, FloorFrame(), 40)
    out = edit._keyframes(walk)
    np.testing.assert_allclose(out[:, keys], far[:, keys], atol=1e-12)
    step = lambda j: np.linalg.norm(np.diff(j, axis=1), axis=-1).max()  # noqa: E731
    # the floor offset is carried between the keyframes (blended over the pose's 8 frames alone,
    # it made the joints jump 3.6 m / 9 = 0.4 m a frame, and 1.4-1.7 m on shipped-model samples)
    assert step(out) <= step(walk) + 1e-9
    np.testing.assert_allclose(out, far, atol=1e-9)


@pytest.mark.parametrize("strength", ["kinematic", "rigid"])
def test_keyframes_survive_the_projection(tiny, strength):
    key = _partner(40)
    controls = Controls(keyframes=Keyframes.from_clip(key, [0, 20, 39]))
    projection = Projection("end4", ProjectionParams(strength=strength))
    clip = Sampler.from_checkpoint(tiny).sample(["pose"], frames=40, steps=4, controls=controls,
                                                projection=projection)[0]
    assert clip.meta["projection"]["steps"]  # the projection ran (and moved the clip elsewhere)
    assert max(st["mean_displacement_m"] for st in clip.meta["projection"]["steps"]) > 0.005
    assert clip.meta["controls"]["keyframes"]["max_error_m"] < 0.01  # within 1 cm (measured: exact)


def test_the_projection_leaves_fixed_frames_and_ramps_back():
    from intergen_phys.sampling.physics_hook import fixed_taper

    fixed = np.zeros(20, dtype=bool)
    fixed[:5] = True
    fixed[12] = True
    taper = fixed_taper(fixed, 4)
    assert (taper[:5] == 0).all() and taper[12] == 0
    np.testing.assert_allclose(taper[[5, 6, 7, 8, 9, 10, 11]], [0.25, 0.5, 0.75, 1.0, 0.75, 0.5, 0.25])
    np.testing.assert_allclose(taper[13:], [0.25, 0.5, 0.75, 1.0, 1.0, 1.0, 1.0])


def test_a_long_sequence_continues_across_its_windows():
    sampler = Sampler.from_checkpoint()  # the shipped model: a real motion to stitch
    window = 60
    clip = sampler.sample_long([(0, 100, "two people walk side by side"), (100, 150, "two people stand face to face")],
                               150, steps=10, window=window, overlap=15)
    long = clip.meta["long"]
    assert clip.num_frames == 150 and [w["start"] for w in long["windows"]] == [0, 45, 90]
    assert long["windows"][-1]["text"] == "two people stand face to face"
    assert long["seam_jump_max_m"] <= long["inner_jump_max_m"]
    assert np.isfinite(clip.joints).all()


def test_control_parsing_and_bad_input(tmp_path):
    assert parse_approach("0.4@60:120") == Approach(0.4, 60, 120)
    with pytest.raises(ParameterError, match="D@A:B"):
        parse_approach("0.4 60-120")
    (tmp_path / "t.csv").write_text("frame,person,x,z,yaw\n10,1,0.5,1.0,\n20,2,1,2,1.57\n")
    assert read_targets(tmp_path / "t.csv") == (PelvisTarget(10, 0, 0.5, 1.0), PelvisTarget(20, 1, 1.0, 2.0, 1.57))
    (tmp_path / "t.json").write_text(json.dumps([{"frame": 3, "person": 2, "x": 0, "z": 1}]))
    assert read_targets(tmp_path / "t.json") == (PelvisTarget(3, 1, 0.0, 1.0),)
    bad = {
        "outside": Controls(targets=(PelvisTarget(30, 0, 0, 0),)),
        "NaN": Controls(targets=(PelvisTarget(3, 0, np.nan, 0),)),
        "held": Controls(held=HeldPerson.from_clip(_partner(), 0), targets=(PelvisTarget(3, 0, 0, 0),)),
        "fewer than": Controls(held=HeldPerson.from_clip(_partner(20), 0)),
        "do not fit": Controls(approach=Approach(0.4, 20, 40)),
        "name a frame twice": Controls(keyframes=Keyframes.from_clip(_partner(), [3, 3])),
    }
    for message, controls in bad.items():
        with pytest.raises(ParameterError, match=message):
            controls.check(30)


def test_cli_controls_and_their_errors(tiny, tmp_path, capsys):
    given = tmp_path / "given.npz"
    _partner().save(given)
    base = ["sample", "they react", "--checkpoint", str(tiny), "--steps", "3"]
    out = tmp_path / "r.npz"
    assert main(base + ["--given", str(given), "--given-person", "2", "--out", str(out)]) == EXIT_OK
    clip = load_clip(out)
    assert clip.num_frames == 30 and clip.meta["controls"]["given"]["person"] == 2
    assert np.abs(clip.joints[1] - load_clip(given).joints[1]).max() < 1e-5
    targets = tmp_path / "t.csv"
    targets.write_text("frame,person,x,z\n5,1,0.2,0.3\n")
    long_out = tmp_path / "long.npz"
    assert main(base + ["--frames", "70", "--approach", "0.5@40:70", "--targets", str(targets),
                        "--out", str(long_out)]) == EXIT_OK  # 70 frames > the 40-frame window
    assert load_clip(long_out).meta["long"]["window"] == 40
    timeline = tmp_path / "timeline.txt"
    timeline.write_text("# per window\n0:40 walk\n40:60 stop\n")
    assert main(["sample", "--timeline", str(timeline), "--checkpoint", str(tiny), "--steps", "3",
                 "--out", str(tmp_path / "tl.npz")]) == EXIT_OK
    assert load_clip(tmp_path / "tl.npz").num_frames == 60
    cases = [
        (["--targets", str(tmp_path / "absent.csv")], "--targets"),
        (["--approach", "near"], "--approach"),
        (["--frames", "40", "--approach", "0.4@30:50"], "--approach"),
        (["--given", str(given), "--frames", "40"], "--given"),
        (["--keyframes", str(given)], "--keyframes and --at"),
        (["--keyframes", str(given), "--at", "1,1"], "--at"),
        (["--frames", "80", "--window", "40", "--overlap", "40"], "--overlap"),
    ]
    capsys.readouterr()
    for extra, message in cases:
        target = tmp_path / "bad.npz"
        assert main(base + extra + ["--out", str(target)]) == EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1 and "Traceback" not in err
        assert not target.exists()


def test_approach_keeps_one_line_when_the_persons_cross():
    """Person B walks through person A's place during the approach range: the targets stay on the
    persons' line at the range's first frame (B on its side, both facing each other), rather than
    flipping sides with the per-frame line (which swung both persons round by 180 degrees)."""
    from intergen_phys.motion.skeleton import rest_pose
    from intergen_phys.sampling.controls import ControlEdit

    frames = 40
    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    a = np.repeat(pose[None], frames, axis=0)
    b = a.copy()
    b[:, :, 0] += np.linspace(1.0, -1.0, frames)[:, None]  # from 1 m on A's +X side to 1 m on its -X side
    controls = Controls(approach=Approach(0.5, 10, 30), ramp_frames=5)
    edit = ControlEdit(Normalizer(np.zeros(262), np.ones(262)), controls, FloorFrame(), frames)
    out = edit.change(0, np.zeros((2, frames, 262)), np.stack([a, b]), k=0, t=0)
    line = out[1, 10:30, 0, [0, 2]].T - out[0, 10:30, 0, [0, 2]].T  # (20, 2)
    np.testing.assert_allclose(np.linalg.norm(line, axis=-1), 0.5, atol=1e-9)
    start = b[10, 0, [0, 2]] - a[10, 0, [0, 2]]
    np.testing.assert_allclose(line / 0.5, np.repeat((start / np.linalg.norm(start))[None], 20, 0), atol=1e-9)
    yaw_a = yaw_of(facing(out[0, 10:30]))
    np.testing.assert_allclose(np.cos(yaw_a - yaw_of(np.array([1.0, 0.0, 0.0]))), 1.0, atol=1e-9)  # A faces +X, at B


def test_library_errors_name_python_parameters_and_the_cli_its_flags(tmp_path):
    """A Python caller reads its own names and 0-based persons; the command line its flags and 1 and 2."""
    from intergen_phys.cli.common import error_line
    from intergen_phys.sampling.controls import HeldPerson, Keyframes, PelvisTarget, read_targets

    with pytest.raises(ParameterError, match=r"^targets person must be 0 or 1 \(the first or the second\), got 2"):
        Controls(targets=(PelvisTarget(5, 2, 0.0, 0.0),)).check(30)
    short = HeldPerson(np.zeros((10, 22, 3)) + [0, 0.9, 0], 0)
    with pytest.raises(ParameterError, match="^held has 10 frames") as held:
        Controls(held=short).check(30)
    assert error_line(held.value).startswith("--given has 10 frames")
    keys = Keyframes(np.zeros((2, 2, 22, 3)), (3, 3))
    with pytest.raises(ParameterError, match=r"^keyframes.frames name a frame twice") as twice:
        Controls(keyframes=keys).check(30)
    assert error_line(twice.value).startswith("--at name a frame twice")
    (tmp_path / "t.csv").write_text("frame,person,x,z\n5,3,0,0\n")
    with pytest.raises(ParameterError, match="person must be 1 or 2, got 3"):
        read_targets(tmp_path / "t.csv")


def test_the_rigid_finish_keeps_an_approach_and_leaves_targets_out(tiny):
    """An approach places persons by their pelvises: the finish keeps it (its pelvises held there,
    the feet stepping after them). Targets slide whole persons at frames of their own: their
    windows keep the steps' strength alone. A held partner keeps the finish."""
    sampler = Sampler.from_checkpoint(tiny)
    approach = sampler.sample(["they meet"], frames=30, steps=3, projection=Projection("end1"),
                              controls=Controls(approach=Approach(0.5, 10, 30)))[0]
    assert approach.meta["projection"]["finish"] == "rigid"
    assert [s.get("finish", False) for s in approach.meta["projection"]["steps"]] == [False, True]
    assert approach.meta["projection"]["steps"][-1]["placed_pelvis_weight"] == FINISH_PLACED_PELVIS_WEIGHT
    assert approach.meta["controls"]["approach"]["distance_error_m"]["max"] < 0.05
    targets = sampler.sample(["they meet"], frames=30, steps=3, projection=Projection("end1"),
                             controls=Controls(targets=(PelvisTarget(20, 0, 0.0, 1.0),)))[0]
    assert targets.meta["projection"]["finish"] == "none"
    placement = ControlEdit(None, Controls(approach=Approach(0.5, 10, 20), ramp_frames=4), None, 30).placement()
    assert placement[:, [5, 6, 8, 10, 19, 20, 21, 22]] == pytest.approx(np.array([[0, 0, 0.5, 1, 1, 0.5, 0, 0]] * 2))
    assert not any(s.get("finish") for s in targets.meta["projection"]["steps"])
    held = sampler.sample(["they react"], frames=30, steps=3, projection=Projection("end1"),
                          controls=Controls(held=HeldPerson.from_clip(_partner(), 0)))[0]
    assert held.meta["projection"]["finish"] == "rigid"
