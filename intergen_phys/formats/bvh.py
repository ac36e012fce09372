"""BVH files: a parser with forward kinematics, and a writer for SMPL-22 skeletons.

Written here rather than taken from a package because the few BVH packages on PyPI
neither validate truncated files nor compute forward kinematics vectorised over frames;
the format is small and fully specified by its hierarchy and channel lists.

Conventions: rotation channels are intrinsic Euler angles in degrees, applied in the
listed order (``Zrotation Yrotation Xrotation`` means ``R = Rz Ry Rx``); position channels
replace the joint's offset (as Blender reads them).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from intergen_phys.errors import FormatError
from intergen_phys.fileio import atomic_open

_ROT = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray  # (3,) in file units
    channels: list[str]
    channel_start: int
    end_site: np.ndarray | None = None  # (3,) offset of the joint's End Site, if any


@dataclass
class Bvh:
    """A parsed BVH: its joints (End Sites excluded), ``motion`` (F, C) and frame time (s)."""

    joints: list[BvhJoint]
    motion: np.ndarray
    frame_time: float
    source: str

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise FormatError(f"BVH has no joint {name!r}", self.source) from None

    def global_positions(self) -> np.ndarray:
        """Joint positions ``(F, J, 3)`` in file units by forward kinematics."""
        return self.forward_kinematics()[0]

    def end_site_positions(self, pos: np.ndarray, rot: np.ndarray) -> dict[str, np.ndarray]:
        """Positions ``(F, 3)`` of each joint's End Site, keyed by the joint's name.

        ``pos``/``rot`` are the output of :meth:`forward_kinematics` (passed in so one
        FK pass serves both joints and End Sites).
        """
        return {
            j.name: pos[:, k] + rot[:, k] @ j.end_site for k, j in enumerate(self.joints) if j.end_site is not None
        }

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """Global joint positions ``(F, J, 3)`` and rotations ``(F, J, 3, 3)``."""
        frames = self.motion.shape[0]
        count = len(self.joints)
        rot = np.zeros((frames, count, 3, 3))
        pos = np.zeros((frames, count, 3))
        for k, joint in enumerate(self.joints):
            cols = self.motion[:, joint.channel_start : joint.channel_start + len(joint.channels)]
            local_t = np.broadcast_to(joint.offset, (frames, 3)).copy()
            axes = "".join(_ROT[c] for c in joint.channels if c in _ROT)
            rot_columns = [cols[:, i] for i, c in enumerate(joint.channels) if c in _ROT]
            angles = np.stack(rot_columns, axis=-1) if axes else None
            for i, c in enumerate(joint.channels):
                if c in _POS:
                    local_t[:, _POS[c]] = cols[:, i]
            local_r = Rotation.from_euler(axes, angles, degrees=True).as_matrix() if axes else np.eye(3)
            if joint.parent < 0:
                rot[:, k], pos[:, k] = local_r, local_t
            else:
                p = joint.parent
                pos[:, k] = pos[:, p] + np.einsum("fij,fj->fi", rot[:, p], local_t)
                rot[:, k] = rot[:, p] @ local_r
        return pos, rot


def read_bvh(path: str | Path) -> Bvh:
    """Parse a BVH file; a malformed or truncated file raises :class:`FormatError` naming it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except FileNotFoundError:
        raise FormatError("no such BVH file", path) from None
    except (UnicodeDecodeError, OSError) as err:
        raise FormatError(f"cannot read BVH: {err}", path) from None
    head, sep, body = text.partition("MOTION")
    if not sep:
        raise FormatError("not a BVH file: no MOTION section", path)
    joints, channel_count = _parse_hierarchy(head, path)
    motion, frame_time = _parse_motion(body, channel_count, path)
    return Bvh(joints, motion, frame_time, str(path))


def _parse_hierarchy(head: str, path: Path) -> tuple[list[BvhJoint], int]:
    """The joints of a ``HIERARCHY`` section and the total number of channels."""
    tokens = head.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise FormatError("not a BVH file: does not start with HIERARCHY", path)
    joints: list[BvhJoint] = []
    stack: list[int] = []  # open blocks: a joint's index, or -2 for an End Site
    channel_count = 0
    i = 1
    pending_end = False
    try:
        while i < len(tokens):
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                joints.append(BvhJoint(tokens[i + 1], stack[-1] if stack else -1, np.zeros(3), [], 0))
                i += 2
            elif tok == "End":
                pending_end = True
                i += 2
            elif tok == "{":
                stack.append(-2 if pending_end else len(joints) - 1)
                pending_end = False
                i += 1
            elif tok == "}":
                stack.pop()
                i += 1
            elif tok == "OFFSET":
                offset = np.array([float(v) for v in tokens[i + 1 : i + 4]])
                if stack and stack[-1] >= 0:
                    joints[stack[-1]].offset = offset
                elif len(stack) >= 2 and stack[-1] == -2 and stack[-2] >= 0:
                    joints[stack[-2]].end_site = offset
                i += 4
            elif tok == "CHANNELS":
                n = int(tokens[i + 1])
                names = tokens[i + 2 : i + 2 + n]
                if len(names) != n or any(c not in _ROT and c not in _POS for c in names):
                    raise FormatError(f"bad CHANNELS line for joint {joints[-1].name!r}", path)
                joints[-1].channels, joints[-1].channel_start = list(names), channel_count
                channel_count += n
                i += 2 + n
            else:
                raise FormatError(f"unexpected token {tok!r} in HIERARCHY", path)
    except (IndexError, ValueError) as err:
        raise FormatError(f"malformed HIERARCHY ({err})", path) from None
    # End Site blocks push -2; real joints keep their own index as parent references.
    if any(joint.parent == -2 for joint in joints):
        raise FormatError("malformed HIERARCHY nesting", path)
    if stack or not joints:
        raise FormatError("malformed HIERARCHY: unbalanced braces or no joints", path)
    return joints, channel_count


def _parse_motion(body: str, channel_count: int, path: Path) -> tuple[np.ndarray, float]:
    """The ``MOTION`` section: ``(frames, channels)`` values and the frame time (s)."""
    lines = [ln for ln in body.strip().splitlines() if ln.strip()]
    try:
        frames_line, time_line = lines[0], lines[1]
        num_frames = int(frames_line.split(":")[1])
        frame_time = float(time_line.split(":")[1])
    except (IndexError, ValueError):
        raise FormatError("missing or malformed 'Frames:' / 'Frame Time:' lines", path) from None
    if frame_time <= 0 or not np.isfinite(frame_time):
        raise FormatError(f"frame time must be positive, got {frame_time}", path)
    rows = lines[2:]
    if num_frames < 1:
        raise FormatError(f"header says {num_frames} frames: a motion needs at least one", path)
    if len(rows) < num_frames:
        raise FormatError(f"truncated: header says {num_frames} frames, file has {len(rows)}", path)
    if len(rows) > num_frames:  # a wrong header or two files run together: which frames are meant is unknown
        raise FormatError(f"header says {num_frames} frames, but the file has {len(rows)} motion rows", path)
    for number, row in enumerate(rows, start=1):  # a cut or short row, named (before numpy sees ragged rows)
        width = len(row.split())
        if width != channel_count:
            cut = " (cut off: the file ends inside it)" if number == len(rows) and width < channel_count else ""
            raise FormatError(f"motion row {number} of {len(rows)} has {width} values, the hierarchy's channels "
                              f"need {channel_count}{cut}", path)
    try:
        motion = np.array([[float(v) for v in row.split()] for row in rows], dtype=np.float64)
    except ValueError as err:
        raise FormatError(f"non-numeric motion data ({err})", path) from None
    if not np.isfinite(motion).all():
        raise FormatError("motion data contains NaN or Inf", path)
    return motion, frame_time


def write_bvh(
    path: str | Path,
    names: list[str],
    parents: list[int],
    offsets: np.ndarray,
    root_positions: np.ndarray,
    local_rotations: np.ndarray,
    frame_time: float,
    end_sites: dict[int, np.ndarray] | None = None,
    translations: dict[int, np.ndarray] | None = None,
) -> None:
    """Write a BVH: 6-channel root, 3-channel joints (``Zrotation Yrotation Xrotation``).

    ``offsets`` (J, 3), ``root_positions`` (F, 3) and ``local_rotations`` (F, J, 3, 3)
    in the units and frame the file should carry. ``translations`` maps a joint to per-frame
    translations (F, 3) written as its own position channels (6 channels), which replace
    its offset. ``parents`` must be topologically ordered. Written atomically.
    """
    frames, count = local_rotations.shape[:2]
    end_sites = end_sites or {}
    translations = translations or {}
    children: dict[int, list[int]] = {j: [] for j in range(count)}
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    out: list[str] = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        kind = "ROOT" if parents[j] < 0 else "JOINT"
        out.append(f"{pad}{kind} {names[j]}")
        out.append(f"{pad}{{")
        ox, oy, oz = offsets[j]
        out.append(f"{pad}\tOFFSET {ox:.6f} {oy:.6f} {oz:.6f}")
        if parents[j] < 0 or j in translations:
            out.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
        else:
            out.append(f"{pad}\tCHANNELS 3 Zrotation Yrotation Xrotation")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            ex, ey, ez = end_sites.get(j, np.zeros(3))
            out.append(f"{pad}\tEnd Site")
            out.append(f"{pad}\t{{")
            out.append(f"{pad}\t\tOFFSET {ex:.6f} {ey:.6f} {ez:.6f}")
            out.append(f"{pad}\t}}")
        out.append(f"{pad}}}")

    emit(0, 0)
    euler = Rotation.from_matrix(local_rotations.reshape(-1, 3, 3)).as_euler("ZYX", degrees=True)
    euler = euler.reshape(frames, count, 3)
    out.append("MOTION")
    out.append(f"Frames: {frames}")
    out.append(f"Frame Time: {frame_time:.10f}")
    # Channels are listed in hierarchy (depth-first) order.
    cols = []
    for j in _depth_first(children):
        if parents[j] < 0:
            cols.append(root_positions)
        elif j in translations:
            cols.append(translations[j])
        cols.append(euler[:, j])
    rows = np.concatenate(cols, axis=1)
    with atomic_open(path, "w") as handle:
        handle.write("\n".join(out) + "\n")
        np.savetxt(handle, rows, fmt="%.6f")


def _depth_first(children: dict[int, list[int]]) -> list[int]:
    order: list[int] = []

    def visit(j: int) -> None:
        order.append(j)
        for c in children[j]:
            visit(c)

    visit(0)
    return order
