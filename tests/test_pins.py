"""Planted feet frame by frame: holding, letting go and stepping (physics/pins.py)."""

import numpy as np
import pytest

from intergen_phys.physics.pins import FootPins, Stepping

FPS = 30.0


def glide(pins: FootPins, speed_mps: float, frames: int, contact=None):
    """Drive ``pins`` with both clip toes gliding along x at ``speed_mps`` (2-D, horizontal; in
    contact throughout, or the left as ``contact`` ``(T,)`` says); per side the targets ``(T, 2)``,
    weights ``(T,)``, lifts ``(T,)`` and on-floor flags ``(T,)``."""
    out = {side: ([], [], [], []) for side in (0, 1)}
    for t in range(frames):
        clip_toe = np.array([speed_mps * t / FPS, 0.0])
        touching = np.array([True if contact is None else bool(contact[t]), True])
        for side, pin in enumerate(pins.frame(0, touching, np.stack([clip_toe, clip_toe]))):
            for store, value in zip(out[side], (pin.where, pin.weight, pin.lift, pin.on_floor)):
                store.append(value)
    return {side: tuple(np.array(v) for v in values) for side, values in out.items()}


def clip_x(speed_mps: float, frames: int) -> np.ndarray:
    return speed_mps * np.arange(frames) / FPS


def test_a_held_foot_the_clip_outruns_steps_ahead_and_is_held_again():
    """A toe in contact that the clip glides at 1 m/s (the other foot too): held, then, once the clip's toe is more
    than ``lag_m`` away, swung (lifted, at ``speed_mps`` relative to the clip's toe) to ``lag_m / 2``
    beyond it and held there. It steps as soon as it trails by ``lag_m`` (the first time: later the
    other foot's swing can make it wait)."""
    step = Stepping()
    where, weight, lift = glide(FootPins(1, 0.5, FPS, dims=2, stepping=step), 1.0, 90)[0][:3]
    x = where[:, 0]
    assert (weight == 1).all()
    moving = np.abs(np.diff(x)) > 1e-9
    lifted = lift[1:] > 0
    # held between steps (never lifted there); a swing is lifted but for its first and last frames
    assert moving.sum() >= 10 and (lifted <= moving).all() and lifted.sum() >= 0.7 * moving.sum()
    trail = clip_x(1.0, 90) - x
    assert np.flatnonzero(moving)[0] + 1 == np.flatnonzero(clip_x(1.0, 90) - x[0] > step.lag_m)[0]
    assert trail.max() < 2.5 * step.lag_m
    swings = np.flatnonzero(np.diff(moving.astype(int)) == -1) + 1  # the frames where a swing ends
    assert len(swings) >= 3
    for end in swings:
        lead = x[end] - clip_x(1.0, 90)[end]
        assert lead == pytest.approx(step.lag_m / 2, abs=1.5 / FPS)  # landed ahead, by about lag / 2
    per_frame = np.abs(np.diff(x))
    assert per_frame.max() <= 1.5 * step.max_speed_mps / FPS + 1e-9  # the step's speed, no faster
    starts = np.flatnonzero(np.diff(moving.astype(int)) == 1) + 1
    for a, b in zip(starts, swings[swings > starts[0]]):  # leaves and lands at rest: slow first and last frames
        assert max(per_frame[a], per_frame[b - 1]) < 0.5 * per_frame[a:b].max()
    assert lift.max() == pytest.approx(step.clearance_m, abs=0.01)  # the arc's top, mid-swing
    held, never = glide(FootPins(1, 0.5, FPS, dims=2, stepping=Stepping(lag_m=0.0)), 1.0, 90)[0][:2]
    assert np.ptp(held[:, 0]) == 0.0 and (never == 1).all()  # without steps: held however far the clip goes


def test_only_one_foot_of_a_person_steps_at_a_time():
    """Both feet held and the whole person slid at 1.2 m/s (a control moving it): the feet take
    turns; a foot steps only once the other has been held ``support_frames`` (this frame
    included), and the held one is then on the floor (it bears the person); a foot whose clip
    toe is not in contact (it swings in the clip) keeps the other from stepping."""
    support = Stepping().support_frames
    result = glide(FootPins(1, 0.5, FPS, dims=2), 1.2, 120)
    x = np.stack([result[side][0][:, 0] for side in (0, 1)])  # (2, T)
    on_floor = np.stack([result[side][3] for side in (0, 1)])
    swinging = np.diff(x, axis=1) != 0  # [k]: the toe moves from frame k to k + 1
    assert swinging[0].sum() > 10 and swinging[1].sum() > 10  # the person keeps stepping
    assert not (swinging[0] & swinging[1]).any()
    for side in (0, 1):
        begins = np.flatnonzero(swinging[side] & ~np.r_[False, swinging[side][:-1]]) + 1  # first frame moved
        for t in begins:
            other = x[1 - side, t - support + 1:t + 1]
            assert len(other) == support and np.ptp(other) == 0.0  # the other held all along
        assert on_floor[1 - side][result[side][2] > 0].all()  # the other bears the person while it swings
    assert not (on_floor.all(axis=0)).any()

    pins = FootPins(1, 0.5, FPS, dims=2)
    for t in range(60):  # the right foot swings in the clip all along: the left is held however far
        clip_toe = np.array([1.2 * t / FPS, 0.0])
        left, right = pins.frame(0, np.array([True, False]), np.stack([clip_toe, clip_toe]))
        assert left.where[0] == 0.0 and not left.on_floor


def test_a_released_foot_is_lifted_only_when_it_swings_far():
    """A toe held while the clip glides 20 cm, then released: it catches up at ``catch_up_mps``
    relative and, the swing being longer than ``min_swing_m``, clears the floor; a 3 cm catch-up
    stays on it."""
    frames = 40
    for slide_frames, lifted in ((6, True), (1, False)):
        contact = np.arange(frames) < slide_frames
        where, weight, lift, _ = glide(FootPins(1, 1.0, FPS, dims=2), 1.0, frames, contact=contact)[0]
        assert (lift.max() > 0.5 * Stepping().clearance_m) == lifted
        assert (lift[:slide_frames] == 0).all()
        assert weight[-1] == 0.0 and where[-1, 0] == pytest.approx(clip_x(1.0, frames)[-1])  # caught up


def test_a_step_the_clip_lifts_is_let_go_from_where_it_is():
    """The clip lifts the foot while it steps: the step stops there and the toe returns to the
    clip's as a release does (at ``catch_up_mps`` relative, no jump), ending where the clip has it."""
    frames, lifted_at = 60, 11
    contact = np.arange(frames) < lifted_at  # the left steps from frame 7 (lag 0.2 m at 1 m/s)
    where, weight, _, _ = glide(FootPins(1, 1.0, FPS, dims=2), 1.0, frames, contact=contact)[0]
    x = where[:, 0]
    assert x[lifted_at - 1] > x[0]  # it was stepping
    assert abs(x[lifted_at] - x[lifted_at - 1]) <= (1.0 + 1.0) / FPS + 1e-9  # the clip's speed plus the catch-up
    assert weight[-1] == 0.0 and x[-1] == pytest.approx(clip_x(1.0, frames)[-1])


def run_glide(speed_mps: float, frames: int, rule: Stepping | None, switch_at: int = 0):
    """Both clip toes in contact, gliding along x at ``speed_mps``, each frame stepped by ``rule``
    (from frame ``switch_at`` on; before it, the pins' own walk rule): the toes' x ``(2, T)``."""
    pins = FootPins(1, 0.5, FPS, dims=2)
    x = np.zeros((2, frames))
    for t in range(frames):
        clip_toe = np.array([speed_mps * t / FPS, 0.0])
        pair = pins.frame(0, np.array([True, True]), np.stack([clip_toe, clip_toe]),
                          stepping=rule if t >= switch_at else None)
        x[:, t] = [pin.where[0] for pin in pair]
    return x


def test_a_runner_steps_in_a_runs_rhythm():
    """Held feet under a body gliding at 3 m/s (a network's runner): with the run's rule
    (``RUN_STEPPING``: no double support, a step in at most ``max_step_frames``) the feet take turns,
    each swing at most that long, and neither trails the clip's toe by more than a stride; with a
    walk's rule (steps only while the other foot has been held 3 frames, at most 2.5 m/s over the
    floor) the steps last 10+ frames and a foot trails by more than a metre: the body, held back by
    it, sinks (the rigid solve's runners before the run's rule)."""
    from intergen_phys.physics.rigid import RUN_STEPPING

    frames, speed = 90, 3.0
    x = run_glide(speed, frames, RUN_STEPPING)
    swinging = np.diff(x, axis=1) != 0
    assert swinging[0].sum() > 10 and swinging[1].sum() > 10
    # one foot at a time: the other leaves at the earliest in the frame this one lands
    assert all(b - a == 1 for a, b in _runs(swinging[0] & swinging[1]))
    for side in (0, 1):
        lengths = [b - a for a, b in _runs(swinging[side])]
        assert len(lengths) >= 4 and max(lengths) <= RUN_STEPPING.max_step_frames
    trail = clip_x(speed, frames)[None] - x
    assert trail.max() < 0.8
    walked = run_glide(speed, frames, None)
    walk_swings = [b - a for side in (0, 1) for a, b in _runs(np.diff(walked[side]) != 0)]
    assert max(walk_swings) >= 10 and (clip_x(speed, frames)[None] - walked).max() > 1.0


def test_a_walks_step_goes_on_in_a_runs_rhythm_once_the_body_runs():
    """A step planned by the walk's rule at 2.4 m/s (30 frames) while the body then runs: from the
    frame the run's rule applies, the rest of it takes at most ``max_step_frames``, from where it
    is (no jump: each frame's move within the run's top speed)."""
    from intergen_phys.physics.rigid import RUN_STEPPING

    frames, speed = 60, 2.4
    walked = run_glide(speed, frames, None)
    first = np.flatnonzero(np.diff(walked, axis=1).any(axis=0))[0]  # the first step's first move
    side = int(np.flatnonzero(np.diff(walked[:, first:first + 2], axis=1)[:, 0])[0])
    walk_lengths = [b - a for a, b in _runs(np.diff(walked[side]) != 0)]
    assert walk_lengths[0] > 10
    switch = first + 3
    x = run_glide(speed, frames, RUN_STEPPING, switch_at=switch)
    moving = np.diff(x[side]) != 0
    first_run = [(a, b) for a, b in _runs(moving)][0]
    assert first_run[0] == first and first_run[1] - switch <= RUN_STEPPING.max_step_frames
    assert np.abs(np.diff(x[side])).max() <= 1.5 * RUN_STEPPING.max_speed_mps / FPS + 0.05


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True in ``mask``."""
    edges = np.diff(np.r_[0, mask.astype(int), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))
