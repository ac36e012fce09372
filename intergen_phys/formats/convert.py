"""Converters between the clip and other formats, and the kind detection ``convert`` uses.

Into clips: BVH (one file: a one-person clip; two files with one timeline: a two-person
clip; any rig with a joint map, :mod:`intergen_phys.formats.rigs`, or this project's SMPL-22
skeleton), InterHuman processed pairs, and
the official sampler's output arrays. Out of clips: SMPL-22 BVH (one file per person).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from intergen_phys.errors import FormatError, ParameterError
from intergen_phys.formats.bvh import read_bvh
from intergen_phys.formats.clip import Clip, load_clip
from intergen_phys.formats.cmu import leading_rest_frames, level_floor, tpose_blend_frames
from intergen_phys.formats.interhuman import load_annotation, load_raw_motion, pair_paths
from intergen_phys.formats.rigs import BUILT_IN, Rig, detect_rig, parse_units, read_rig, rig_to_smpl22
from intergen_phys.formats.smpl_bvh import is_smpl_skeleton, smpl_bvh_to_joints, write_smpl_bvh
from intergen_phys.motion.layout import FEATURE_DIM
from intergen_phys.motion.normalizer import Normalizer
from intergen_phys.motion.representation import features_to_joints
from intergen_phys.motion.resample import resample_frames
from intergen_phys.motion.skeleton import FPS
from intergen_phys.motion.world_check import (
    DENORMALISED_ROTATION_DEVIATION,
    NORMALISED_ROTATION_DEVIATION,
    check_world,
    rotation_norm_deviation,
)

KINDS = ("bvh", "interhuman", "sampler", "clip")


def bvh_to_clip(paths: list[str | Path], fps: float = FPS, text: str | None = None,
                rig: Rig | str | Path | None = None, units: str | float | None = None) -> Clip:
    """One or two BVH files sharing one timeline -> a clip at ``fps``.

    Any rig: the joints are mapped to SMPL-22 by ``rig`` (a :class:`~intergen_phys.formats.rigs.Rig`
    or a JSON map file), else by the built-in rig recognised from the joint names
    (:mod:`intergen_phys.formats.rigs`: CMU's, Daz's, Bandai Namco's); this project's SMPL-22
    export is read as it is. ``units`` (``m``, ``cm``, ``mm``, ``inch``, ``asf`` or metres per
    unit) overrides the rig's units; a rig without units has them recognised from its legs. CMU
    files: the added T-pose first frame (and leading dropouts), then the frames that blend from it
    into the capture (1/15 s), are dropped. Then every rig: resampled with an anti-aliasing filter,
    the tilt of the capture floor (fitted to the planted toes,
    :func:`~intergen_phys.formats.cmu.level_floor`) rotated out, and one vertical shift puts the
    lowest joint of both persons over the whole clip at y = 0 (the InterHuman floor rule, shared so
    the persons stay in one world frame): the feet's joints, standing, are on the floor.
    """
    if len(paths) not in (1, 2):
        raise FormatError(f"give one BVH (one person) or two (a pair), got {len(paths)}")
    files = [read_bvh(p) for p in paths]
    given = read_rig(rig) if isinstance(rig, (str, Path)) else rig
    factor = parse_units(units)
    rigs: list[Rig | None] = []
    for b in files:
        if given is not None:
            rigs.append(given)
        elif is_smpl_skeleton(b):
            rigs.append(None)
        else:
            found = detect_rig(b)
            if found is None:
                shown = ", ".join(b.names[:12]) + (", ..." if len(b.names) > 12 else "")
                raise FormatError(f"unknown BVH skeleton (joints {shown}): none of the built-in rigs "
                                  f"({', '.join(r.name for r in BUILT_IN)}) nor SMPL-22; give a JSON joint map "
                                  "with --rig", b.source)
            rigs.append(found)
    if len({r.name if r else "smpl22" for r in rigs}) > 1:
        raise FormatError(f"the two BVH files use different skeletons: {paths[0]} and {paths[1]}")
    if len(files) == 2:
        a, b = files
        if a.motion.shape[0] != b.motion.shape[0] or abs(a.frame_time - b.frame_time) > 1e-9:
            raise FormatError(
                f"not one timeline: {a.motion.shape[0]} frames at {a.fps:.3f} fps vs "
                f"{b.motion.shape[0]} at {b.fps:.3f} fps",
                b.source,
            )
    source_fps = files[0].fps
    rig = rigs[0]
    meta = {"source": [str(p) for p in paths], "source_fps": round(source_fps, 4),
            "skeleton": rig.name if rig else "smpl22"}
    if rig is None:
        joints = np.stack([smpl_bvh_to_joints(b) for b in files])
    else:
        # The pair shares a timeline: drop the same leading frames from both.
        skip = max(leading_rest_frames(b) for b in files) if rig.tpose else 0
        if skip:  # and the frames that blend from the T-pose into the capture
            skip += tpose_blend_frames(source_fps)
        mapped = [rig_to_smpl22(b, rig, factor) for b in files]
        people = [m[0][skip:] for m in mapped]
        if people[0].shape[0] < 2:
            raise FormatError("BVH has fewer than 2 motion frames" + (" after the T-pose frame" if skip else ""),
                              files[0].source)
        joints = np.stack(people)
        meta["metres_per_unit"] = round(mapped[0][1], 8)
    if round(source_fps, 3) != round(fps, 3):
        joints = resample_frames(joints, source_fps, fps, axis=1)
    if rig is not None:
        joints, tilt = level_floor(joints, fps)
        joints[..., 1] -= joints[..., 1].min()
        meta["floor_tilt_removed_deg"] = round(tilt, 3)
    return Clip(joints=joints, fps=fps, text=text, meta=meta)


def interhuman_to_clip(
    person1: str | Path, person2: str | Path | None = None, annotation: str | Path | None = None
) -> Clip:
    """An InterHuman processed pair -> a two-person clip with official features.

    ``person1`` alone must be a ``motions_processed/person1/N.npy`` path (the partner and
    ``annots/N.txt`` are found beside it). Features are the official ones (person 2 aligned
    into person 1's frame) and the joints are their positions, so the clip is T-1 frames.
    """
    # The official processing computes in float32 torch (bit parity); importing it here keeps
    # reading clips and BVH (and every audit of them) free of torch.
    from intergen_phys.motion.processing import process_pair

    if person2 is None:
        person1, person2, found = pair_paths(person1)
        annotation = annotation or (found if found.is_file() else None)
    raw1, raw2 = load_raw_motion(person1), load_raw_motion(person2)
    if raw1.shape[0] != raw2.shape[0]:
        raise FormatError(f"the two persons have different lengths ({raw1.shape[0]} vs {raw2.shape[0]})", person2)
    features, relative = process_pair(raw1, raw2)
    texts = load_annotation(annotation) if annotation is not None else []
    meta = {"source": [str(person1), str(person2)], "relative": relative.tolist(), "texts": texts}
    return Clip(
        joints=features_to_joints(features), fps=FPS, text=texts[0] if texts else None,
        features=features, meta=meta,
    )


def sampler_to_clip(
    path: str | Path, normalizer: Normalizer | None = None, smooth_sigma: float = 0.0, text: str | None = None
) -> Clip:
    """The official sampler's output array -> clip.

    Accepts ``(T, 2, 262)``, ``(2, T, 262)`` or ``(T, 524)`` (``[person 1 | person 2]``),
    optionally with a leading batch axis of 1. With ``normalizer`` the array is taken as
    normalised network output and de-normalised first. ``smooth_sigma > 0`` applies the
    Gaussian filter over time (frames) that the official ``infer.py`` applies to joints
    (it uses sigma 1); the default keeps the raw output.
    """
    from intergen_phys.fileio import load_numpy

    path = Path(path)
    if not path.exists():
        raise FormatError("no such sampler output file", path)
    arr = load_numpy(path, "sampler output (.npy array)", FormatError)
    if not isinstance(arr, np.ndarray):
        raise FormatError("expected a .npy array", path)
    arr = np.asarray(arr, dtype=np.float32)
    if arr.ndim == 4 and arr.shape[0] == 1:
        arr = arr[0]
    if arr.ndim == 3 and arr.shape[0] == 1 and arr.shape[-1] == 2 * FEATURE_DIM:
        arr = arr[0]
    if arr.ndim == 2 and arr.shape[1] == 2 * FEATURE_DIM:
        features = arr.reshape(arr.shape[0], 2, FEATURE_DIM).transpose(1, 0, 2)
    elif arr.ndim == 3 and arr.shape[1:] == (2, FEATURE_DIM):
        features = arr.transpose(1, 0, 2)
    elif arr.ndim == 3 and arr.shape[0] == 2 and arr.shape[2] == FEATURE_DIM:
        features = arr
    else:
        raise FormatError(f"sampler output must be (T, 2, 262), (2, T, 262) or (T, 524), got {arr.shape}", path)
    if not np.isfinite(features).all():
        raise FormatError("sampler output contains NaN or Inf", path)
    deviation = rotation_norm_deviation(features)
    if normalizer is None and deviation > NORMALISED_ROTATION_DEVIATION:
        raise FormatError(f"looks like normalised network output (its 6D rotations are off unit length by "
                          f"{deviation:.2f}): give the normaliser, --mean and --std", path)
    if normalizer is not None:
        if deviation < DENORMALISED_ROTATION_DEVIATION:
            raise FormatError(f"already de-normalised (its 6D rotations are unit length to {deviation:.3f}): "
                              "drop --mean/--std", path)
        features = normalizer.denormalize(features)
    joints = features_to_joints(features)
    if smooth_sigma > 0:
        from scipy.ndimage import gaussian_filter1d  # here: a third of a second to import, rarely needed

        joints = gaussian_filter1d(joints, smooth_sigma, axis=1, mode="nearest")
    check_world(joints, str(path))
    return Clip(joints=joints, fps=FPS, text=text, features=np.ascontiguousarray(features),
                meta={"source": [str(path)], "smooth_sigma": smooth_sigma})


def clip_to_bvh(clip: Clip, out: str | Path, rigid: bool = False) -> list[Path]:
    """Write each person of ``clip`` as an SMPL-22 BVH; returns the written paths.

    A one-person clip goes to ``out``; a two-person clip to ``<stem>_p1.bvh`` and
    ``<stem>_p2.bvh`` beside it (one armature per file, as Blender imports them).
    ``rigid`` selects a rotations-only skeleton (see :mod:`intergen_phys.formats.smpl_bvh`).
    """
    out = Path(out)
    if clip.num_persons == 1:
        targets = [out]
    else:
        targets = [out.with_name(f"{out.stem}_p{k + 1}{out.suffix}") for k in range(clip.num_persons)]
    for person, target in zip(clip.joints, targets):
        write_smpl_bvh(target, person, clip.fps, rigid)
    return targets


def detect_kind(paths: list[Path]) -> str:
    """Guess the input kind from extensions and, for ``.npy``, the array shape."""
    suffixes = {p.suffix.lower() for p in paths}
    if suffixes == {".bvh"}:
        return "bvh"
    if suffixes == {".npz"} and len(paths) == 1:
        return "clip"
    if suffixes == {".npy"}:
        if any(p.parent.name in ("person1", "person2") for p in paths):
            return "interhuman"
        try:
            shape = np.load(paths[0], mmap_mode="r", allow_pickle=False).shape
        except (ValueError, OSError, EOFError) as err:
            raise FormatError(f"cannot read .npy to detect its kind ({err})", paths[0]) from None
        return "sampler" if shape and shape[-1] in (FEATURE_DIM, 2 * FEATURE_DIM) else "interhuman"
    raise ParameterError("kind", f"is needed: the kind cannot be told from the name (not .npz, .bvh or .npy); "
                                 f"give one of {', '.join(KINDS)}", ", ".join(map(str, paths)))


@dataclass(frozen=True)
class InputOptions:
    """How :func:`load_input` reads inputs: ``text`` to store, ``fps`` of BVH output, for BVH the
    ``rig`` (a JSON joint map; default: recognised) and ``units``, and for sampler output the
    ``normalizer`` (the array is raw network output) and the Gaussian ``smooth_sigma`` (frames) of
    the official ``infer.py``."""

    text: str | None = None
    fps: float = FPS
    normalizer: Normalizer | None = None
    smooth_sigma: float = 0.0
    rig: str | Path | None = None
    units: str | float | None = None


def load_input(paths: str | Path | list[str | Path], kind: str | None = None,
               options: InputOptions = InputOptions()) -> Clip:
    """Load inputs of any supported kind as a clip (``kind`` detected when ``None``)."""
    if isinstance(paths, (str, Path)):  # one path, not a sequence of characters
        paths = [paths]
    paths = [Path(p) for p in paths]
    kind = kind or detect_kind(paths)
    if kind == "bvh":
        return bvh_to_clip(paths, fps=options.fps, text=options.text, rig=options.rig, units=options.units)
    if kind == "interhuman":
        if len(paths) not in (1, 2):
            raise FormatError("give motions_processed/person1/N.npy, or the person1 and person2 files")
        clip = interhuman_to_clip(paths[0], paths[1] if len(paths) == 2 else None)
    elif kind == "sampler":
        if len(paths) != 1:
            raise FormatError("give one sampler output file")
        clip = sampler_to_clip(paths[0], options.normalizer, options.smooth_sigma, options.text)
    elif kind == "clip":
        if len(paths) != 1:
            raise FormatError("give one clip file")
        clip = load_clip(paths[0])
    else:
        raise FormatError(f"unknown input kind {kind!r}; one of {KINDS}")
    if options.text is not None:
        clip.text = options.text
    return clip
