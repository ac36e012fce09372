"""Interaction control: a held partner, pelvis targets, approach to a distance, keyframes.

Where each control acts in the sampling loop (:mod:`.loop`):

* **A held person** (reaction generation, person-to-person): one person's motion is taken from
  a clip and held in the model's own feature space by inpainting (every one of its 262
  dimensions, every frame, at every step), so the model generates the other person to fit it.
  The model works in a canonical frame: one person at the origin facing +Z at frame 0, the
  other expressed in that frame (the official two-person alignment). The held person is
  expressed in that frame (:class:`~intergen_phys.motion.heading.FloorFrame`), the generated
  one is produced there, and both are put back in the given clip's world frame, so the held
  person comes out where it went in. Held as person 2, it is canonical in the second slot:
  the official training swaps the two persons at random after the alignment, so the model has
  seen the canonical person in either slot.
* **Pelvis targets** (x, z and optionally yaw of a person at a frame) and **approach**
  (pelvises ``distance`` apart, facing each other, over a frame range) are hard constraints on
  the predicted clean motion: at every step, after the network, each person is moved as a
  whole (turned about its pelvis and shifted on the floor) so that its pelvis meets the targets;
  between target frames the shift is interpolated, beyond the first and last it tapers to zero
  over ``ramp_frames``, so the person walks into place rather than jumping. The next step's
  network sees the corrected motion and fills in legs and feet for it. The targets are met
  exactly by the last step unless a physics projection moves the persons after them (it
  separates penetrating bodies); clip meta records how closely each was met. Approach targets
  follow the motion: the two persons meet around their current midpoint, on the line between them
  at the range's first frame (a per-frame line would flip when generated persons cross).
* **Keyframes**: both persons' poses at chosen frames are set on the predicted clean motion at
  every step, and the difference is blended into ``keyframe_blend`` frames on either side.

Frames of every control are output frames (0-based). Positions are metres in the output's
world frame: the given clip's frame with a held person, the keyframe clip's frame with
keyframes, otherwise the model's frame (floor y = 0, Y up): the canonical frame of its training
data, where person 1 starts at the origin facing +Z, but a sample's persons start wherever the
model puts them (the shipped model: person 1's pelvis 1 to 1.5 m from the origin, facing within
about 30 degrees of +Z); read a sample's start from ``clip.joints[:, 0, 0]`` before writing
targets in its frame. Persons are 0 and 1 here and 1 and 2 on the command line and in files.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from intergen_phys.errors import ParameterError
from intergen_phys.fileio import read_option_text
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.heading import FloorFrame, facing, turn, yaw_of
from intergen_phys.motion.layout import FEATURE_DIM, ROT
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.representation import features_to_joints, joints_to_features
from intergen_phys.motion.resample import resample_frames
from intergen_phys.motion.skeleton import FPS, PELVIS, check_joints
from intergen_phys.sampling.joint_edit import JointSpaceEdit

#: How far a pelvis target may lie from the origin (m): a start within TARGET_REACH_M of it, then
#: at most TARGET_SPEED_MPS (a sprint) for the frames before the target. Beyond that no motion gets
#: there, and the edit would drag a person across the floor (or to kilometres away).
TARGET_REACH_M, TARGET_SPEED_MPS = 10.0, 6.0


@dataclass(frozen=True)
class HeldPerson:
    """One person's motion ``joints`` (T, 22, 3) (m, Y-up, 30 fps, the world frame), held as
    output person ``slot`` (0 or 1); ``rotations`` (T, 126) its 6D local rotations when known."""

    joints: np.ndarray
    slot: int = 0
    rotations: np.ndarray | None = None
    source: str | None = None

    @classmethod
    def from_clip(cls, clip: Clip, person: int = 0) -> HeldPerson:
        """Person ``person`` (0 or 1) of ``clip`` (its only one for a one-person clip) as output
        person ``person``; resampled to 30 fps when the clip has another rate."""
        if person not in (0, 1):
            raise ParameterError("given_person", f"must be 1 or 2, got {person + 1}")
        index = person if clip.num_persons == 2 else 0
        joints = clip.joints[index].astype(np.float64)
        rotations = None if clip.features is None else clip.features[index, :, ROT]
        if abs(clip.fps - FPS) > 1e-6:
            joints = resample_frames(joints, clip.fps, FPS)
            rotations = None  # the 6D rotations do not resample linearly: inverse kinematics instead
        return cls(joints, person, rotations, clip.source)


@dataclass(frozen=True)
class PelvisTarget:
    """Person ``person`` (0 or 1) has its pelvis at ``(x, z)`` (m) and, if given, faces ``yaw``
    (rad, from +Z toward +X) at output frame ``frame``."""

    frame: int
    person: int
    x: float
    z: float
    yaw: float | None = None


@dataclass(frozen=True)
class Approach:
    """The pelvises ``distance`` (m) apart and the persons facing each other over frames
    ``[start, end)``."""

    distance: float
    start: int
    end: int


@dataclass(frozen=True)
class Keyframes:
    """Both persons' poses ``joints`` (2, K, 22, 3) (m, the world frame) at output ``frames`` (K,)."""

    joints: np.ndarray
    frames: tuple[int, ...]
    source: str | None = None

    @classmethod
    def from_clip(cls, clip: Clip, frames: Sequence[int]) -> Keyframes:
        """The poses of ``clip`` at ``frames`` (the same frame numbers in the output)."""
        frames = tuple(int(f) for f in frames)
        if clip.num_persons != 2:
            raise ParameterError("keyframes", "need a two-person clip", clip.source)
        bad = [f for f in frames if not 0 <= f < clip.num_frames]
        if bad:
            raise ParameterError("keyframes.frames", f"{bad} are outside the keyframe clip's 0..{clip.num_frames - 1}",
                                 clip.source)
        return cls(clip.joints[:, list(frames)].astype(np.float64), frames, clip.source)


@dataclass(frozen=True)
class Controls:
    """Every control of one sampling call (see the module docstring)."""

    held: HeldPerson | None = None
    targets: tuple[PelvisTarget, ...] = ()
    approach: Approach | None = None
    keyframes: Keyframes | None = None
    ramp_frames: int = 30
    keyframe_blend: int = 8
    continue_after: int = 0  # long sequences: frames held from the previous window (see ControlEdit)

    @property
    def empty(self) -> bool:
        return self.held is None and not self.targets and self.approach is None and self.keyframes is None

    def check(self, frames: int) -> None:
        """Every control fits a clip of ``frames`` frames; one :class:`ParameterError` otherwise."""
        if self.held is not None:
            held = check_joints(self.held.joints, self.held.source, single_person=True)
            if held.shape[0] < frames:
                raise ParameterError("held", f"has {held.shape[0]} frames at 30 fps, fewer than the {frames} "
                                     "to generate", self.held.source)
        for target in self.targets:
            if not 0 <= target.frame < frames:
                raise ParameterError("targets", f"frame {target.frame} is outside the clip's 0..{frames - 1}")
            if target.person not in (0, 1):
                raise ParameterError("targets", f"person must be 0 or 1 (the first or the second), got {target.person}")
            values = [target.x, target.z] + ([] if target.yaw is None else [target.yaw])
            if not np.isfinite(values).all():
                raise ParameterError("targets", f"frame {target.frame}: NaN or infinite values")
            reach = TARGET_REACH_M + TARGET_SPEED_MPS * target.frame / FPS
            if max(abs(target.x), abs(target.z)) > reach:
                raise ParameterError("targets", f"frame {target.frame}: ({target.x:g}, {target.z:g}) m is out of "
                                     f"reach; at frame {target.frame} a pelvis can be at most {reach:.1f} m from "
                                     f"the origin along x or z ({TARGET_REACH_M:g} m + {TARGET_SPEED_MPS:g} m/s)")
            if self.held is not None and target.person == self.held.slot:
                raise ParameterError("targets", f"person {target.person + 1} is held: its pelvis cannot be moved")
        if len({(t.frame, t.person) for t in self.targets}) != len(self.targets):
            raise ParameterError("targets", "two targets for the same person and frame")
        if self.approach is not None:
            a = self.approach
            if not (np.isfinite(a.distance) and 0.0 < a.distance <= 10.0):
                raise ParameterError("approach", f"distance must be in (0, 10] m, got {a.distance}")
            if a.start >= a.end:
                raise ParameterError("approach", f"frames {a.start}:{a.end} are reversed or empty: the range is "
                                     "START:END with START before END")
            if not 0 <= a.start < a.end <= frames:
                raise ParameterError("approach", f"frames {a.start}:{a.end} do not fit a clip of {frames} frames")
        if self.keyframes is not None:
            k = self.keyframes
            if len(set(k.frames)) != len(k.frames):
                raise ParameterError("keyframes.frames", f"name a frame twice: {list(k.frames)}")
            if any(not 0 <= f < frames for f in k.frames):
                raise ParameterError("keyframes.frames", f"{list(k.frames)} must lie in 0..{frames - 1}")
            if not np.isfinite(k.joints).all():
                raise ParameterError("keyframes", "hold NaN or Inf", k.source)
        if self.ramp_frames < 1 or self.keyframe_blend < 0:
            raise ParameterError("ramp_frames", "must be >= 1 (and keyframe_blend >= 0)")

    def window(self, start: int, frames: int) -> Controls:
        """The controls of output frames ``[start, start + frames)``, renumbered from 0."""
        end = start + frames
        held = None
        if self.held is not None:
            h = self.held
            held = HeldPerson(h.joints[start:end], h.slot, None if h.rotations is None else h.rotations[start:end],
                              h.source)
        targets = tuple(PelvisTarget(t.frame - start, t.person, t.x, t.z, t.yaw) for t in self.targets
                        if start <= t.frame < end)
        approach = None
        if self.approach is not None and self.approach.start < end and self.approach.end > start:
            a = self.approach
            approach = Approach(a.distance, max(a.start, start) - start, min(a.end, end) - start)
        keyframes = None
        if self.keyframes is not None:
            inside = [i for i, f in enumerate(self.keyframes.frames) if start <= f < end]
            if inside:
                k = self.keyframes
                keyframes = Keyframes(k.joints[:, inside], tuple(k.frames[i] - start for i in inside), k.source)
        return Controls(held, targets, approach, keyframes, self.ramp_frames, self.keyframe_blend, self.continue_after)

    def describe(self) -> dict:
        out: dict = {}
        if self.held is not None:
            out["given"] = {"source": self.held.source, "person": self.held.slot + 1}
        if self.targets:
            out["targets"] = [{"frame": t.frame, "person": t.person + 1, "x": t.x, "z": t.z,
                               **({} if t.yaw is None else {"yaw": t.yaw})} for t in self.targets]
        if self.approach is not None:
            a = self.approach
            out["approach"] = {"distance_m": a.distance, "start": a.start, "end": a.end}
        if self.keyframes is not None:
            out["keyframes"] = {"source": self.keyframes.source, "frames": list(self.keyframes.frames)}
        return out


# ---------------------------------------------------------------- reading controls


def parse_approach(text: str) -> Approach:
    """``"D@A:B"`` (e.g. ``0.4@60:120``): pelvises D m apart from frame A to B."""
    try:
        distance, frames = text.split("@")
        start, end = frames.split(":")
        return Approach(float(distance), int(start), int(end))
    except ValueError:
        raise ParameterError("approach", f"must look like D@A:B (e.g. 0.4@60:120), got {text!r}") from None


def parse_frames(text: str) -> tuple[int, ...]:
    """``"0,45,90"`` -> ``(0, 45, 90)``."""
    try:
        frames = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ParameterError("at", f"must be frame numbers like 0,45,90, got {text!r}") from None
    if not frames:
        raise ParameterError("at", "names no frames")
    return frames


_TARGET_KEYS = ("frame", "person", "x", "z")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_targets(path: str | Path) -> tuple[PelvisTarget, ...]:
    """Pelvis targets from a JSON list of objects or a CSV, keys ``frame, person, x, z`` and
    optionally ``yaw`` (person 1 or 2; metres; radians). A CSV whose first row is numbers has no
    header: its columns are taken in that order."""
    path = Path(path)
    text = read_option_text(path, "targets")
    try:
        if path.suffix.lower() == ".json":
            rows = json.loads(text)
            if not isinstance(rows, list):
                raise ValueError("expected a JSON list of objects")
        else:
            lines = [ln for ln in text.splitlines() if ln.strip()]
            first = next(csv.reader(lines[:1]), [])
            headerless = bool(first) and all(_is_number(cell) for cell in first)
            rows = list(csv.DictReader(lines, fieldnames=[*_TARGET_KEYS, "yaw"] if headerless else None))
        targets = []
        for i, row in enumerate(rows):
            missing = [k for k in _TARGET_KEYS if k not in row or row[k] in ("", None)]
            if missing:
                raise ValueError(f"entry {i + 1} lacks {missing}")
            yaw = row.get("yaw")
            person = int(row["person"])
            if person not in (1, 2):  # files count persons 1 and 2, the Python API 0 and 1
                raise ValueError(f"entry {i + 1}: person must be 1 or 2, got {person}")
            targets.append(PelvisTarget(int(row["frame"]), person - 1, float(row["x"]), float(row["z"]),
                                        None if yaw in ("", None) else float(yaw)))
    except (ValueError, TypeError, AttributeError, json.JSONDecodeError) as err:
        raise ParameterError("targets", f"not a target list ({err})", path) from None
    if not targets:
        raise ParameterError("targets", "holds no targets", path)
    return tuple(targets)


# ---------------------------------------------------------------- one window's plan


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


def _wrap(angle: np.ndarray) -> np.ndarray:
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
            dyaw = float(_wrap(yaw_of(facing(joints[person, held - 1])) - yaw_of(facing(joints[person, held]))))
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
            delta = _wrap(np.array([y for _, y in yaw_targets]) - current)
            dyaw = _taper(self.frames, ykeys, delta[:, None], self.controls.ramp_frames)[:, 0]
        turned = _move_person(person, np.zeros((self.frames, 2)), dyaw)
        # the shift is measured after the turn (a turn about the pelvis leaves the pelvis in place)
        return _move_person(turned, _taper(self.frames, keys, shift, self.controls.ramp_frames), np.zeros(self.frames))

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
        ramp, ramp_after = self.controls.ramp_frames, max(self.controls.ramp_frames // 2, 1)
        for person, target in wanted.items():
            shift = target - (p0, p1)[person]
            look = u if person == 0 else -u  # each faces the other
            current = yaw_of(facing(joints[person, frames]))
            delta = _wrap(yaw_of(np.stack([look[:, 0], np.zeros(len(frames)), look[:, 1]], -1)) - current)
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


@dataclass
class WindowPlan:
    """How one sampling call realises its controls: the model frame, the inpainting and the edit."""

    frame: FloorFrame
    held: tuple[int, ...]
    inpaint: tuple[torch.Tensor, torch.Tensor] | None
    edit: ControlEdit | None
    controls: Controls = field(repr=False)

    def fixed_frames(self, frames: int) -> np.ndarray:
        """``(frames,)``: the frames the projection must not move (the keyframes, and the frames a
        long sequence's window takes over from the previous one)."""
        fixed = np.zeros(frames, dtype=bool)
        fixed[:self.controls.continue_after] = True
        if self.controls.keyframes is not None:
            fixed[list(self.controls.keyframes.frames)] = True
        return fixed

    def finish(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model-frame features ``(N, 2, T, 262)`` -> world ``(joints (N, 2, T, 22, 3), features)``."""
        world = self.frame.features_to_world(features)
        return features_to_joints(world), world

    def report(self, joints: np.ndarray) -> dict:
        """How closely one output ``(2, T, 22, 3)`` (world) meets each control (m, rad)."""
        c, out = self.controls, self.controls.describe()
        if c.held is not None:
            given = c.held.joints[: joints.shape[1]]
            out["given"]["max_error_m"] = float(np.abs(joints[c.held.slot] - given).max())
        if c.targets:
            err = [np.linalg.norm(joints[tg.person, tg.frame, PELVIS][[0, 2]] - [tg.x, tg.z]) for tg in c.targets]
            out["targets_error_m"] = {"max": float(max(err)), "mean": float(np.mean(err))}
            yaws = [abs(float(_wrap(yaw_of(facing(joints[tg.person, tg.frame])) - tg.yaw))) for tg in c.targets
                    if tg.yaw is not None]
            if yaws:
                out["targets_yaw_error_rad"] = {"max": max(yaws), "mean": float(np.mean(yaws))}
        if c.approach is not None:
            a = c.approach
            dist = np.linalg.norm((joints[0, a.start:a.end, PELVIS] - joints[1, a.start:a.end, PELVIS])[:, [0, 2]],
                                  axis=-1)
            err = np.abs(dist - a.distance)
            out["approach"].update({"distance_error_m": {"max": float(err.max()), "mean": float(err.mean())},
                                    "distance_m": {"min": float(dist.min()), "max": float(dist.max())}})
        if c.keyframes is not None:
            k = c.keyframes
            err = np.linalg.norm(joints[:, list(k.frames)] - k.joints, axis=-1)
            out["keyframes"]["max_error_m"] = float(err.max())
        return out


def plan_window(controls: Controls, frames: int, normalizer: Normalizer, batch: int,
                overlap: np.ndarray | None = None) -> WindowPlan:
    """The plan of one sampling call of ``frames`` frames and ``batch`` samples.

    ``overlap`` (2, O, 262): world-frame features of both persons held at the first O frames (the
    end of the previous window of a long sequence; one sample).
    """
    controls.check(frames)
    frame, held = FloorFrame(), ()
    known = np.zeros((frames, 2, FEATURE_DIM), dtype=np.float32)
    where = np.zeros_like(known)
    if controls.held is not None:
        h = controls.held
        person = h.joints[:frames]
        frame = FloorFrame.of(person, 0)
        rotations = None if h.rotations is None else h.rotations[:frames]
        known[:, h.slot] = normalizer.normalize(
            joints_to_features(frame.to_model(person), rotations=rotations, keep_length=True))
        where[:, h.slot] = 1.0
        held = (h.slot,)
    elif overlap is not None:
        frame = FloorFrame.of(features_to_joints(overlap[0]).astype(np.float64), 0)
    elif controls.keyframes is not None:
        first = int(np.argmin(controls.keyframes.frames))
        frame = FloorFrame.of(controls.keyframes.joints[0], first)
    if overlap is not None:
        count = overlap.shape[1]
        known[:count] = normalizer.normalize(frame.features_to_model(overlap)).transpose(1, 0, 2)
        where[:count] = 1.0
    inpaint = None
    if where.any():
        shape = (batch, frames, 2 * FEATURE_DIM)
        inpaint = (torch.from_numpy(known.reshape(1, frames, -1)).expand(shape).contiguous(),
                   torch.from_numpy(where.reshape(1, frames, -1)).expand(shape).contiguous())
    if overlap is not None:
        controls = Controls(controls.held, controls.targets, controls.approach, controls.keyframes,
                            controls.ramp_frames, controls.keyframe_blend, continue_after=overlap.shape[1])
    needs_edit = (controls.targets or controls.approach is not None or controls.keyframes is not None
                  or controls.continue_after)
    edit = ControlEdit(normalizer, controls, frame, frames) if needs_edit else None
    return WindowPlan(frame, held, inpaint, edit, controls)
