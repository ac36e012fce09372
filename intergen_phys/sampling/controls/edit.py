"""The controls' edit of the predicted clean motion at every step: persons moved as a whole to
their targets and approach, keyframe poses set and blended in, a window continuing the last.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from intergen_phys.motion.heading import FloorFrame, facing, turn, yaw_of
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.skeleton import PELVIS
from intergen_phys.sampling.controls.specs import Approach, Controls, PelvisTarget
from intergen_phys.sampling.joint_edit import JointSpaceEdit


def _taper(frames: int, keys: Sequence[int], values: np.ndarray, ramp: int, ramp_after: int | None = None
           ) -> np.ndarray:
    """Per frame ``(T, D)``: ``values`` ``(K, D)`` at the sorted ``keys``, linear in between, falling
    linearly to zero over ``ramp`` frames before the first key and ``ramp_after`` after the last."""
    ramp_after = ramp if ramp_after is None else ramp_after
    t = np.arange(frames, dtype=np.float64)
    keys = np.asarray(keys, dtype=np.float64)
    out = np.stack([np.interp(t, keys, values[:, d]) for d in range(values.shape[1])], axis=-1)
    before = np.clip(1 - (keys[0] - t) / ramp, 0, 1)
    after = np.clip(1 - (t - keys[-1]) / max(ramp_after, 1), 0, 1)
    weight = np.where(t < keys[0], before, np.where(t > keys[-1], after, 1.0))
    return out * weight[:, None]


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def _move_person(joints: np.ndarray, shift_xz: np.ndarray, dyaw: np.ndarray) -> np.ndarray:
    """Each frame of one person ``(T, 22, 3)`` turned by ``dyaw`` (T,) about its pelvis, then
    shifted on the floor by ``shift_xz`` (T, 2)."""
    out = joints.copy()
    for t in np.flatnonzero((np.abs(dyaw) > 1e-12) | (np.abs(shift_xz).sum(-1) > 1e-12)):
        out[t] = turn(joints[t], float(dyaw[t]), joints[t, PELVIS])
        out[t, :, 0] += shift_xz[t, 0]
        out[t, :, 2] += shift_xz[t, 1]
    return out


class ControlEdit(JointSpaceEdit):
    """The targets, approach and keyframes of one window as an edit of the loop (model frame)."""

    def __init__(self, normalizer: Normalizer, controls: Controls, frame: FloorFrame, frames: int) -> None:
        super().__init__(normalizer)
        self.controls, self.frame, self.frames = controls, frame, frames
        self.held = () if controls.held is None else (controls.held.slot,)
        self.keyframes = None
        if controls.keyframes is not None:
            self.keyframes = frame.to_model(controls.keyframes.joints)  # (2, K, 22, 3)

    def change(self, b: int, features: np.ndarray, joints: np.ndarray, k: int, t: int) -> np.ndarray:
        c = self.controls
        out = self._continue(joints, c.continue_after) if c.continue_after else joints.copy()
        for person in (0, 1):
            mine = sorted((tg for tg in c.targets if tg.person == person), key=lambda tg: tg.frame)
            if mine:
                out[person] = self._to_targets(out[person], mine)
        if c.approach is not None:
            out = self._approach(out, c.approach)
        if self.keyframes is not None:
            out = self._keyframes(out)
        return out

    def _continue(self, joints: np.ndarray, held: int) -> np.ndarray:
        """Long sequences: each person's own motion after the ``held`` frames taken over from the
        previous window, turned and shifted as a whole so that it starts where the held motion
        leads (the pelvis one step on at its last velocity, the same facing), and its pose blended
        over ``keyframe_blend`` frames from the held motion's continuation into its own. The
        network fills the rest in; without this it may start its own motion elsewhere (inpainting
        holds the frames it is given, not the place the free frames begin)."""
        out = joints.copy()
        if held < 2 or held >= self.frames:
            return out
        for person in range(2):
            if person in self.held:
                continue
            lead = 2 * joints[person, held - 1, PELVIS] - joints[person, held - 2, PELVIS]
            dyaw = float(wrap_angle(yaw_of(facing(joints[person, held - 1])) - yaw_of(facing(joints[person, held]))))
            after = np.arange(self.frames) >= held
            turned = joints[person].copy()
            turned[after] = turn(joints[person, after], dyaw, joints[person, held, PELVIS])
            shift = (lead - turned[held, PELVIS]) * [1.0, 0.0, 1.0]
            turned[after] += shift
            gap = 2 * joints[person, held - 1] - joints[person, held - 2] - turned[held]  # (22, 3)
            blend = max(self.controls.keyframe_blend, 1)
            weight = np.clip(1 - (np.arange(self.frames) - held) / blend, 0, 1) * after
            out[person] = turned + weight[:, None, None] * gap
        return out

    def _to_targets(self, person: np.ndarray, targets: list[PelvisTarget]) -> np.ndarray:
        keys = [tg.frame for tg in targets]
        wanted = self.frame.to_model(np.array([[tg.x, 0.0, tg.z] for tg in targets]))[:, [0, 2]]
        shift = wanted - person[keys, PELVIS][:, [0, 2]]
        yaw_targets = [(tg.frame, self.frame.yaw_to_model(tg.yaw)) for tg in targets if tg.yaw is not None]
        dyaw = np.zeros(self.frames)
        if yaw_targets:
            ykeys = [f for f, _ in yaw_targets]
            current = yaw_of(facing(person[ykeys]))
            delta = wrap_angle(np.array([y for _, y in yaw_targets]) - current)
            dyaw = _taper(self.frames, ykeys, delta[:, None], self.controls.ramp_frames)[:, 0]
        turned = _move_person(person, np.zeros((self.frames, 2)), dyaw)
        # the shift is measured after the turn (a turn about the pelvis leaves the pelvis in place)
        return _move_person(turned, _taper(self.frames, keys, shift, self.controls.ramp_frames), np.zeros(self.frames))

    @property
    def _approach_ramps(self) -> tuple[int, int]:
        """Frames over which an approach's moves ramp in before its frames and out after them."""
        return self.controls.ramp_frames, max(self.controls.ramp_frames // 2, 1)

    def placement(self) -> np.ndarray | None:
        """``(2, T)`` in [0, 1]: how fully this edit places each person by its pelvis per frame (1
        over an approach's frames, ramped in and out as :meth:`_approach` moves them), for the
        sampling finish to keep; ``None`` without an approach."""
        a = self.controls.approach
        if a is None:
            return None
        ramp, ramp_after = self._approach_ramps
        weight = _taper(self.frames, np.arange(a.start, a.end), np.ones((a.end - a.start, 1)), ramp, ramp_after)[:, 0]
        return np.stack([weight, weight])

    def _approach(self, joints: np.ndarray, a: Approach) -> np.ndarray:
        frames = np.arange(a.start, a.end)
        p0, p1 = joints[0, frames, PELVIS][:, [0, 2]], joints[1, frames, PELVIS][:, [0, 2]]
        # One line for the whole range (the persons' line at its first frame): a per-frame line
        # flips when the generated persons cross, which would swing them round and swap them.
        line = p1[0] - p0[0]
        length = np.linalg.norm(line)
        u0 = line / length if length > 1e-3 else facing(joints[0, a.start:a.start + 1])[0, [0, 2]]
        u = np.repeat(u0[None], len(frames), axis=0)
        if self.held:
            fixed = self.held[0]
            anchor = (p0, p1)[fixed]
            sign = 1.0 if fixed == 0 else -1.0  # the free person sits on the far side of the line
            wanted = {1 - fixed: anchor + sign * a.distance * u}
        else:
            middle = (p0 + p1) / 2
            wanted = {0: middle - a.distance / 2 * u, 1: middle + a.distance / 2 * u}
        out = joints.copy()
        ramp, ramp_after = self._approach_ramps
        for person, target in wanted.items():
            shift = target - (p0, p1)[person]
            look = u if person == 0 else -u  # each faces the other
            current = yaw_of(facing(joints[person, frames]))
            delta = wrap_angle(yaw_of(np.stack([look[:, 0], np.zeros(len(frames)), look[:, 1]], -1)) - current)
            dyaw = _taper(self.frames, frames, delta[:, None], ramp, ramp_after)[:, 0]
            turned = _move_person(joints[person], np.zeros((self.frames, 2)), dyaw)
            out[person] = _move_person(turned, _taper(self.frames, frames, shift, ramp, ramp_after),
                                       np.zeros(self.frames))
        return out

    def _keyframes(self, joints: np.ndarray) -> np.ndarray:
        frames = list(self.controls.keyframes.frames)
        order = np.argsort(frames)
        keys = np.array(frames)[order]
        gaps = np.diff(keys)
        blend = min(self.controls.keyframe_blend, int(gaps.min() // 2) if len(gaps) else self.controls.keyframe_blend)
        # Where a keyframe puts a person elsewhere on the floor, the person is moved there as a whole
        # the way targets move one: the floor offset interpolated between keyframes and tapered over
        # ramp_frames beyond them (blended over the pose's few frames, metres of offset made the
        # joints jump 1.4-1.7 m in one frame); the pose is then blended in over `blend` frames.
        floor_offset = (self.keyframes[:, order, PELVIS] - joints[:, keys, PELVIS]) * [1.0, 0.0, 1.0]  # (2, K, 3)
        out = joints + np.stack([_taper(self.frames, keys, floor_offset[p], self.controls.ramp_frames)
                                 for p in range(2)])[:, :, None, :]
        t = np.arange(self.frames)
        moved = out.copy()
        for i, f in zip(order, keys):
            weight = np.clip(1 - np.abs(t - f) / (blend + 1), 0, 1) if blend else (t == f).astype(float)
            offset = self.keyframes[:, i] - moved[:, f]  # (2, 22, 3)
            out += weight[None, :, None, None] * offset[:, None]
        out[:, keys] = self.keyframes[:, order]
        return out
