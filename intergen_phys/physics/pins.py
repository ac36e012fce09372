"""Planted feet, decided frame by frame: where a toe is held while in contact, how it lets go, and
when a held foot the body outruns takes a step.

One rule serves both projections that pin feet (the kinematic strength's foot pass in
:mod:`.project` and the rigid solve's planted-toe targets in :mod:`.rigid`):

* when a contact begins, the toe is held where it is *shown* at that frame (where the
  projection has it, not where the clip has it), so consecutive contacts never jump;
* while the contact lasts, it stays there;
* when the contact ends, the toe returns to the clip's toe at most ``catch_up_mps`` faster than
  the clip's own toe moves (the remaining offset shrinks by ``catch_up_mps / fps`` per frame), so
  a released foot does not snap to where the clip has it. Snapping is what made feet pop: a
  foot the clip slides 30 cm during a contact jumped those 30 cm in the frames after it;
* **a held foot steps** (:class:`Stepping`): when the clip's toe has moved more than ``lag_m``
  away from where the toe is held, horizontally, while the contact still lasts (a foot the clip
  glides over the floor, or a whole person a control slides into place), the foot steps to
  ``lag_m / 2`` *beyond* where the clip's toe will be when it lands (in the direction it went, at
  its mean speed over the hold carried on over the step: it lands ahead, as a walking foot does,
  and the next step comes after ``1.5 lag_m`` of glide instead of ``lag_m``), then is held there.
  The step runs between those two points fixed in the world, ``3u^2 - 2u^3`` of the way at ``u``
  in [0, 1] of its frames, so the foot leaves and lands at rest; it takes the frames that move it
  off relative to the clip's toe at a mean ``speed_mps``, or ``speed_ratio`` times the clip's toe
  speed where that is more (both feet must step while one is held), but at most ``max_speed_mps``
  over the floor. A first version stepped relative to the clip's toe: it landed at the glide's
  speed and stopped dead in the next frame, and the kinematic pass's second iteration, easing
  that landing in, made it a 4.4 m/s spike. A foot steps only while the person's other foot has
  been held for ``support_frames`` (one foot at a time, with both on the floor between steps,
  as in walking; never into a flight), and never while the other steps (``support_frames = 0``:
  a run's alternation, with flights between), and the held one is then ``on_floor``: the caller puts it
  on the floor, where it bears the person (held only horizontally, a toe 1 cm up left the person
  floating while the other swung). Should the clip lift the foot mid-step, the step stops and
  the toe returns from there as a release. Without steps a glide becomes a foot held until the
  leg runs out and then dragged (the PhysDiff skate that controls leave), or, with the contact
  ending, a pop.
* **a running person steps in a run's rhythm**: the caller may give each frame its own
  :class:`Stepping` (the rigid solve gives a person who runs ``RigidParams.run_stepping``): a
  step then takes at most ``max_step_frames`` (a run's swing lasts about 0.1 s), and a step
  planned slower (a walk's, the body since sped up) does the rest of its way from where it is in
  that many frames. A walk's steps, bounded to ``max_speed_mps`` over the floor, take ever longer
  as the body nears that speed (30 frames at 2.4 m/s), while the other foot stays held and the
  body, held back, sank to the floor (64 sampled predictions: pelvises 10-60 cm down in 20 persons).
* every swing longer than ``min_swing_m`` (a step, or a release that catches up far) lifts the
  toe at least ``clearance_m * sqrt(4 u (1 - u))`` over the floor, ``u`` the fraction of the swing done
  (of its frames for a step, of its distance for a release): a swinging foot clears the floor as
  real ones do (the foot joint of real CMU walks peaks 7.6-12.6 cm) instead of skimming it.

Positions are vectors of any dimension (metres) whose first two components are horizontal: the
kinematic pass holds the horizontal components only (x and z of the clip's Y-up frame), the
rigid solve whole 3-D targets (Z-up). The lift is returned apart, as a height over the floor,
and so is ``on_floor``: the callers know which way is up.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


def fill_gaps(contact: np.ndarray, longest: int) -> np.ndarray:
    """Contacts ``(P, T, 2)`` with gaps of at most ``longest`` frames between two contacts closed
    (a label that flickers off for a frame is still the same stance)."""
    out = contact.copy()
    persons, frames = contact.shape[:2]
    for p in range(persons):
        for side in range(2):
            on = np.flatnonzero(contact[p, :, side])
            for a, b in zip(on[:-1], on[1:]):
                if 1 < b - a <= longest + 1:
                    out[p, a:b, side] = True
    return out


@dataclass(frozen=True)
class Stepping:
    """When a held foot steps and how it swings (metres, m/s); ``lag_m = 0`` never steps."""

    lag_m: float = 0.2  # the clip's toe this far from the held toe (horizontally): step
    speed_mps: float = 1.0  # a step's mean speed relative to the clip's toe, at least
    # ... and at least this many times the clip's toe speed: both feet must step within one
    # foot's hold, which lasts the 1.5 lag_m of glide, or the waiting foot is dragged.
    speed_ratio: float = 2.0
    max_speed_mps: float = 2.5  # a step's mean speed over the floor, at most (its peak: 1.5 x)
    clearance_m: float = 0.08  # the toe's lowest height over the floor at mid-swing
    min_swing_m: float = 0.05  # shorter swings are not lifted
    support_frames: int = 3  # a foot steps only while the other has been held this long (both on the floor)
    max_step_frames: int = 0  # a step lasts at most this many frames (0: no bound); at least 2


@dataclass(frozen=True)
class Pin:
    """A toe's target this frame: ``where`` (m), ``weight`` (1 while held, letting go or stepping,
    else 0), ``lift`` (m over the floor the toe must at least reach; 0: none) and ``on_floor``
    (held while the other foot steps: the toe belongs on the floor, or the person floats)."""

    where: np.ndarray
    weight: float
    lift: float = 0.0
    on_floor: bool = False


def _arc(clearance_m: float, done: float) -> float:
    """The toe's least height (m) ``done`` of the way through a swing: ``clearance_m`` at the middle,
    the floor at the ends, and steep there (a square root of the parabola ``4 u (1 - u)``): a toe
    that skimmed the floor in its first and last frames would read as planted to the next pass."""
    return clearance_m * float(np.sqrt(max(4 * done * (1 - done), 0.0)))


class FootPins:
    """The pinned toes of ``persons`` persons (two sides each), one frame at a time in order (both
    sides of a frame before the next frame: a step waits for the other foot's)."""

    def __init__(self, persons: int, catch_up_mps: float, fps: float, dims: int = 3,
                 stepping: Stepping = Stepping()):
        self.anchor: list[list[np.ndarray | None]] = [[None, None] for _ in range(persons)]
        self.offset = np.zeros((persons, 2, dims))  # shown minus clip, while letting go
        self.swing = np.zeros((persons, 2))  # a release's length when it began (m)
        self.held = np.zeros((persons, 2), dtype=int)  # frames each toe has been held since it last moved
        self.held_from = np.zeros((persons, 2, dims))  # the clip's toe when the hold began
        # A step in progress: where it starts and lands (world), its frames and how many are done.
        self.step_from = np.zeros((persons, 2, dims))
        self.step_to = np.zeros((persons, 2, dims))
        self.step_frames = np.zeros((persons, 2), dtype=int)  # 0: not stepping
        self.step_lead = np.zeros((persons, 2, dims))  # the landing's lead on the clip's toe, and the
        self.step_glide = np.zeros((persons, 2, dims))  # clip toe's velocity carried over the step (m/s)
        self.step_done = np.zeros((persons, 2), dtype=int)
        self.release_step = catch_up_mps / fps  # m per frame
        self.fps = fps
        self.params = stepping

    def frame(self, person: int, in_contact: np.ndarray, clip_toes: np.ndarray,
              hold_at: np.ndarray | None = None, stepping: Stepping | None = None) -> tuple[Pin, Pin]:
        """Both toes' targets of ``person`` this frame (see the module docstring): ``in_contact``
        ``(2,)``, the clip's toes ``(2, dims)`` (m).

        ``hold_at`` ``(2, dims)`` is where to hold a toe should its contact begin this frame; by
        default where it is shown (the clip's toe plus what is left of an earlier release's
        offset); the rigid solve gives its solved toe, kept over the floor. A toe held while the
        other steps is ``on_floor``: it bears the person. ``stepping``: this frame's stepping
        rule instead of the pins' own (a person who runs)."""
        rule = self.params if stepping is None else stepping
        pins = [self._target(person, side, bool(in_contact[side]), np.asarray(clip_toes[side], dtype=np.float64),
                             None if hold_at is None else hold_at[side], rule) for side in range(2)]
        for side in range(2):
            if self.step_frames[person, 1 - side] and self.anchor[person][side] is not None:
                pins[side] = replace(pins[side], on_floor=True)
        return pins[0], pins[1]

    def _target(self, person: int, side: int, in_contact: bool, clip_toe: np.ndarray,
                hold_at: np.ndarray | None, rule: Stepping) -> Pin:
        if self.step_frames[person, side]:
            if in_contact:
                return self._step(person, side, clip_toe, rule)
            # The clip lifts the foot mid-step: its own swing takes over, from where the step is.
            self.offset[person, side] = self._step_position(person, side) - clip_toe
            self.step_frames[person, side] = 0
            self.swing[person, side] = float(np.linalg.norm(self.offset[person, side][:2]))
        anchor = self.anchor[person][side]
        if in_contact:
            if anchor is None:
                shown = clip_toe + self.offset[person, side] if hold_at is None else hold_at
                anchor = np.array(shown, dtype=np.float64)
                self.anchor[person][side] = anchor
            if self.held[person, side] == 0:
                self.held_from[person, side] = clip_toe
            self.held[person, side] += 1
            lag = (clip_toe - anchor)[:2]
            distance = float(np.linalg.norm(lag))
            if (rule.lag_m > 0 and distance > rule.lag_m and not self.step_frames[person, 1 - side]
                    and self.held[person, 1 - side] >= rule.support_frames):
                # How fast the clip's toe moves: over the whole hold (a frame's difference is as
                # noisy as the network's toe).
                glided = float(np.linalg.norm((clip_toe - self.held_from[person, side])[:2]))
                glide_mps = min(glided * self.fps / max(self.held[person, side] - 1, 1), rule.max_speed_mps)
                self._begin_step(person, side, anchor, clip_toe, lag / distance, glide_mps, rule)
                return self._step(person, side, clip_toe, rule)
            return Pin(anchor.copy(), 1.0)
        self.held[person, side] = 0
        if anchor is not None:  # released: back from where it was held
            self.offset[person, side] = anchor - clip_toe
            self.swing[person, side] = float(np.linalg.norm(self.offset[person, side][:2]))
            self.anchor[person][side] = None
        offset = self.offset[person, side]
        size = float(np.linalg.norm(offset))
        if size <= 1e-3:
            self.offset[person, side] = 0.0
            return Pin(clip_toe.copy(), 0.0)
        offset *= max(size - self.release_step, 0.0) / size
        length = self.swing[person, side]
        lift = 0.0
        if length > rule.min_swing_m:
            lift = _arc(rule.clearance_m, 1.0 - min(float(np.linalg.norm(offset[:2])) / length, 1.0))
        return Pin(clip_toe + offset, 1.0, lift)

    def _begin_step(self, person: int, side: int, anchor: np.ndarray, clip_toe: np.ndarray, ahead: np.ndarray,
                    glide_mps: float, rule: Stepping) -> None:
        """Plan a step from the held ``anchor`` to ``lag_m / 2`` beyond where the clip's toe will be
        when it lands (``ahead``: the unit horizontal direction the clip's toe went, at ``glide_mps``,
        carried on over the step's frames). Both ends are fixed in the world: the foot leaves and
        lands at rest, as a foot does, instead of landing at the clip toe's speed and stopping dead
        in the next frame."""
        lead = np.zeros_like(anchor)
        lead[:2] = ahead * (rule.lag_m / 2)
        velocity = np.zeros_like(anchor)
        velocity[:2] = ahead * glide_mps
        relative = max(rule.speed_mps, rule.speed_ratio * glide_mps)
        gap = float(np.linalg.norm((clip_toe + lead - anchor)[:2]))
        # over the floor the step covers the gap plus the glide meanwhile: at most max_speed_mps
        relative = min(relative, max(rule.max_speed_mps - glide_mps, 0.2 * rule.max_speed_mps))
        frames = max(2, int(np.ceil(gap / relative * self.fps)))  # ``_step`` bounds it by ``max_step_frames``
        land = clip_toe + lead + velocity * frames / self.fps
        land[2:] = anchor[2:]  # at the height it was held (the rigid solve's floor)
        self.step_from[person, side], self.step_to[person, side] = anchor, land
        self.step_lead[person, side], self.step_glide[person, side] = lead, velocity
        self.step_frames[person, side], self.step_done[person, side] = frames, 0
        self.anchor[person][side] = None
        self.held[person, side] = 0

    def _step_position(self, person: int, side: int) -> np.ndarray:
        """Where the step in progress has the toe after its frames done (world, m)."""
        u = self.step_done[person, side] / self.step_frames[person, side]
        start, land = self.step_from[person, side], self.step_to[person, side]
        return start + (land - start) * (3 * u**2 - 2 * u**3)

    def _step(self, person: int, side: int, clip_toe: np.ndarray, rule: Stepping) -> Pin:
        """One frame of a step in progress (world positions, ``3u^2 - 2u^3`` of the way); on its
        last frame it lands and is held there."""
        left = self.step_frames[person, side] - self.step_done[person, side]
        if rule.max_step_frames and left > rule.max_step_frames:
            # Longer than ``rule`` allows (just planned, or a walk's step and the body since sped
            # up): the rest of it from where it is, in ``max_step_frames``, to where the clip's toe
            # will be then (the landing planned for the slow step lay as far ahead as the glide over
            # all its frames).
            frames = max(2, rule.max_step_frames)
            start = self._step_position(person, side)
            land = clip_toe + self.step_lead[person, side] + self.step_glide[person, side] * frames / self.fps
            land[2:] = self.step_to[person, side][2:]
            self.step_from[person, side], self.step_to[person, side] = start, land
            self.step_frames[person, side], self.step_done[person, side] = frames, 0
        self.step_done[person, side] += 1
        done, frames = self.step_done[person, side], self.step_frames[person, side]
        u = done / frames
        start, land = self.step_from[person, side], self.step_to[person, side]
        where = self._step_position(person, side)
        if done < frames:
            long_enough = float(np.linalg.norm((land - start)[:2])) > rule.min_swing_m
            return Pin(where, 1.0, _arc(rule.clearance_m, u) if long_enough else 0.0)
        self.step_frames[person, side] = 0
        self.anchor[person][side] = land.copy()
        self.held[person, side] = 1
        self.held_from[person, side] = clip_toe
        self.offset[person, side] = 0.0
        return Pin(land.copy(), 1.0)
