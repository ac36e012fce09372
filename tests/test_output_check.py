"""The sampler checks its own output (sampling/output_check.py): real motion passes, a run-away
sample is named (window, person, frame) and not written, the others of a batch are."""

import numpy as np
import pytest

from intergen_phys.data.synthetic import example_pair
from intergen_phys.errors import DivergedError
from intergen_phys.sampling.output_check import MAX_JOINT_SPEED_MPS, check_motion, motion_problem

FPS = 30.0


def _pair():
    return example_pair(60).joints.astype(np.float64)


def test_real_looking_motion_passes_and_each_bound_is_held_from_both_sides():
    pair = _pair()
    assert motion_problem(pair, FPS) is None
    step = MAX_JOINT_SPEED_MPS / FPS  # 1 m in one frame at 30 fps
    for extra, bad in ((step * 0.99, False), (step * 1.01, True)):
        moved = pair.copy()
        moved[0, 30:, 20] += [extra, 0.0, 0.0]  # person 1's left wrist jumps from frame 30 on
        problem = motion_problem(moved, FPS, first_frame=100)
        assert (problem is not None) is bad
        if bad:
            assert "person 1's joint 20" in problem and "frame 130" in problem
    gliding = pair.copy()
    gliding[1] += (np.arange(60) * 0.45)[:, None, None] * np.array([1.0, 0.0, 0.0])  # 13.5 m/s
    assert "person 2's pelvis crosses the floor at 13.5 m/s" in motion_problem(gliding, FPS)
    sunk = pair.copy()
    sunk[1, 40:, :, 1] -= 0.02 * np.arange(20)[:, None]  # sinks 0.38 m: inside the bound
    assert motion_problem(sunk, FPS) is None
    sunk[1, 40:, :, 1] -= 0.3
    assert "under the floor" in motion_problem(sunk, FPS)
    broken = pair.copy()
    broken[1, 7, 3] = np.nan
    assert "NaN" in motion_problem(broken, FPS)
    with pytest.raises(DivergedError, match="window 2 of 3 .*diverged"):
        check_motion(broken, FPS, "window 2 of 3 (frames 90-209)")


def test_a_long_sample_that_runs_away_fails_naming_its_window(monkeypatch):
    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint(None)
    real_window = Sampler._window
    calls = []

    def exploding(self, *args, **kwargs):
        joints, world, plan, hook, seconds = real_window(self, *args, **kwargs)
        calls.append(1)
        if len(calls) == 2:  # the second window runs away (the pelvis 1,300 m off in one frame)
            joints = joints.copy()
            joints[0, 0, 50:] += [1300.0, 0.0, 0.0]
        return joints, world, plan, hook, seconds

    monkeypatch.setattr(Sampler, "_window", exploding)
    with pytest.raises(DivergedError, match=r"window 2 of \d+ \(frames \d+-\d+\): the model diverged"):
        sampler.sample_long([(0, 200, "two people walk side by side")], 200, steps=2)
    assert len(calls) == 2  # it stops there: no window builds on the runaway one


def test_the_sample_command_writes_the_good_clips_and_names_the_diverged_one(tmp_path, monkeypatch, capsys):
    from intergen_phys.cli import EXIT_PARTIAL, main
    from intergen_phys.sampling import output_check

    seen: list[int] = []

    def second_one_diverged(joints, fps, first_frame=0):
        seen.append(1)
        return "planted" if len(seen) == 2 else None

    monkeypatch.setattr(output_check, "motion_problem", second_one_diverged)
    out = tmp_path / "clips"
    code = main(["sample", "two people walk side by side", "two people run", "--out", str(out), "--frames", "24",
                 "--steps", "2", "--project", "none"])
    assert code == EXIT_PARTIAL
    err = capsys.readouterr().err
    assert "bad item" in err and "the model diverged: planted" in err
    assert len(list(out.glob("*.npz"))) == 1
