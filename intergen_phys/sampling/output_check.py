"""The sampler checks its own output: motion no person can make means the model diverged.

Tried as a new user would, long sequences could run away with exit 0 (a 600-frame run reached
1,845 m/s in its fourth window, 1,313 m in one frame, feet 101 m under the floor). Real capture
stays far inside the bounds below (CMU and Bandai Namco at 30 fps: a joint moves at most 0.34 m
in a frame, 10 m/s, in a kick; the pelvis at most 4.7 m/s over the floor, in a dash; every
joint between 0 and 2.0 m high), so they are set where no human motion reaches (a sprinter's
pelvis 12 m/s; any joint 30 m/s; half a metre under the floor, 3.5 m over it) and only a
diverged sample crosses them.
"""

from __future__ import annotations

import numpy as np

from intergen_phys.errors import DivergedError

MAX_JOINT_SPEED_MPS = 30.0
MAX_PELVIS_SPEED_MPS = 12.0
LOWEST_M = -0.5
HIGHEST_M = 3.5


def motion_problem(joints: np.ndarray, fps: float, first_frame: int = 0) -> str | None:
    """What makes joints ``(P, T, 22, 3)`` (m, Y-up) at ``fps`` impossible for a person, or ``None``.
    Frames are reported counted from ``first_frame``."""
    joints = np.asarray(joints, dtype=np.float64)
    if not np.isfinite(joints).all():
        p, t = np.argwhere(~np.isfinite(joints))[0][:2]
        return f"person {p + 1} has NaN or infinite joints at frame {first_frame + t}"
    for p, person in enumerate(joints):
        if person.shape[0] > 1:
            step = np.linalg.norm(np.diff(person, axis=0), axis=-1) * fps  # (T-1, 22) m/s
            if step.max() > MAX_JOINT_SPEED_MPS:
                t, j = np.unravel_index(step.argmax(), step.shape)
                return (f"person {p + 1}'s joint {j} moves {step[t, j] / fps:.2f} m in one frame (frame "
                        f"{first_frame + t + 1}, {step[t, j]:.0f} m/s; people stay under {MAX_JOINT_SPEED_MPS:g} m/s)")
            pelvis = np.linalg.norm(np.diff(person[:, 0, [0, 2]], axis=0), axis=-1) * fps
            if pelvis.max() > MAX_PELVIS_SPEED_MPS:
                t = int(pelvis.argmax())
                return (f"person {p + 1}'s pelvis crosses the floor at {pelvis[t]:.1f} m/s at frame "
                        f"{first_frame + t + 1} (a sprinter's reaches {MAX_PELVIS_SPEED_MPS:g})")
        low, high = person[..., 1].min(), person[..., 1].max()
        if low < LOWEST_M or high > HIGHEST_M:
            t = int(np.argmin(person[..., 1].min(axis=1)) if low < LOWEST_M else np.argmax(person[..., 1].max(axis=1)))
            where = f"{-low:.2f} m under the floor" if low < LOWEST_M else f"{high:.2f} m high"
            return f"person {p + 1} reaches {where} at frame {first_frame + t}"
    return None


def check_motion(joints: np.ndarray, fps: float, what: str, first_frame: int = 0) -> None:
    """Raise :class:`DivergedError` naming ``what`` (e.g. "window 4 of 5 (frames 270-389)") when
    :func:`motion_problem` finds one."""
    problem = motion_problem(joints, fps, first_frame)
    if problem:
        raise DivergedError(f"{what}: the model diverged: {problem} (another seed, fewer frames or no projection "
                            "may not)")
