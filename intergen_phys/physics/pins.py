"""Planted feet, decided frame by frame: where a toe is held while in contact, and how it lets go.

One rule serves both projections that pin feet (the kinematic strength's foot pass in
:mod:`.project` and the rigid solve's planted-toe targets in :mod:`.rigid`):

* when a contact begins, the toe is held where it is *shown* at that frame (where the
  projection has it, not where the clip has it), so consecutive contacts never jump;
* while the contact lasts, it stays there;
* when the contact ends, the toe returns to the clip's toe at most ``catch_up_mps`` faster than
  the clip's own toe moves (the remaining offset shrinks by ``catch_up_mps / fps`` per frame), so
  a released foot does not snap to where the clip has it. Snapping is what made feet pop: a
  foot the clip slides 30 cm during a contact jumped those 30 cm in the frames after it.

Positions are vectors of any dimension (metres): the kinematic pass holds the horizontal
components only, the rigid solve whole 3-D targets.
"""

from __future__ import annotations

import numpy as np


class FootPins:
    """The pinned toes of ``persons`` persons (two sides each), one frame at a time in order."""

    def __init__(self, persons: int, catch_up_mps: float, fps: float, dims: int = 3):
        self.anchor: list[list[np.ndarray | None]] = [[None, None] for _ in range(persons)]
        self.offset = np.zeros((persons, 2, dims))  # shown minus clip, while letting go
        self.step = catch_up_mps / fps  # m per frame

    def target(self, person: int, side: int, in_contact: bool, clip_toe: np.ndarray,
               hold_at: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """The toe's target this frame and the pin's weight (1 while held or letting go, else 0).

        ``hold_at`` is where to hold the toe should a contact begin this frame; by default where it
        is shown (the clip's toe plus what is left of an earlier release's offset); the rigid solve
        gives its solved toe, kept over the floor."""
        anchor = self.anchor[person][side]
        if in_contact:
            if anchor is None:
                shown = clip_toe + self.offset[person, side] if hold_at is None else hold_at
                anchor = np.array(shown, dtype=np.float64)
                self.anchor[person][side] = anchor
            return anchor.copy(), 1.0
        if anchor is not None:  # released: glide back from where it was held
            self.offset[person, side] = anchor - clip_toe
            self.anchor[person][side] = None
        offset = self.offset[person, side]
        size = float(np.linalg.norm(offset))
        if size <= 1e-3:
            self.offset[person, side] = 0.0
            return np.array(clip_toe, dtype=np.float64), 0.0
        offset *= max(size - self.step, 0.0) / size
        return clip_toe + offset, 1.0
