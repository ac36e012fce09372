"""What each control asks for (a held person, pelvis targets, approach, keyframes) and its checks:
frames are output frames, positions metres in the output's world frame (:mod:`intergen_phys.sampling.controls`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from intergen_phys.errors import ParameterError
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.layout import ROT
from intergen_phys.motion.resample import resample_frames
from intergen_phys.motion.skeleton import FPS, check_joints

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
