"""``intergen-phys convert`` and ``intergen-phys inspect``."""

from __future__ import annotations

import argparse
import json
import sys

from intergen_phys.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    EXIT_PARTIAL,
    add_force_option,
    check_output_file,
    error_line,
    normalizer_from_args,
    positive,
    refuse_existing,
    wrote,
)
from intergen_phys.errors import IntergenPhysError
from intergen_phys.formats.convert import KINDS


def register(sub) -> None:
    p = sub.add_parser("convert", help="convert BVH / InterHuman / sampler output / clip into a clip, BVH or "
                                       "SMPL parameters (AMASS layout)")
    p.add_argument("inputs", nargs="+", help="input file(s): 1-2 BVH, an InterHuman person1 .npy, a .npy, a clip")
    p.add_argument("--out", required=True, help="OUT.npz (clip, or SMPL with --to smpl) or OUT.bvh (one SMPL-22 "
                                                "BVH per person); two persons: OUT_p1, OUT_p2 for BVH and SMPL")
    p.add_argument("--to", choices=("clip", "bvh", "smpl"), help="output kind (default: from --out's suffix); "
                   "smpl: AMASS-layout poses (T, 72) axis-angle, trans, betas, gender, mocap_framerate per person")
    p.add_argument("--smpl-model", help="--to smpl: an SMPL model .npz, or a folder of SMPL_<GENDER>.npz, to fit "
                                        "betas to the bone lengths (none needed to export)")
    p.add_argument("--gender", choices=("neutral", "male", "female"), default="neutral",
                   help="--to smpl: the body model (default neutral; picks SMPL_<GENDER>.npz in --smpl-model)")
    p.add_argument("--up", choices=("y", "z"), default="y",
                   help="--to smpl: world up axis (default y, SMPL's and the clip's; z as AMASS captures)")
    p.add_argument("--from", dest="kind", choices=KINDS, help="input kind")
    p.add_argument("--text", help="description stored in the clip")
    p.add_argument("--fps", type=float, default=30.0, help="output frame rate for BVH input (default 30)")
    p.add_argument("--rig", help="BVH input: a JSON joint map (SMPL joint -> the file's joint; formats/rigs.py); "
                                 "default: recognised from the joint names (CMU, Daz, Bandai Namco, SMPL-22)")
    p.add_argument("--units", help="BVH input: m, cm, mm, inch, asf or metres per file unit (default: the rig's, "
                                   "else recognised from the legs' length)")
    p.add_argument("--smooth", type=float, default=0.0, help="sampler input: Gaussian sigma in frames (official: 1)")
    p.add_argument("--rigid", action="store_true", help="BVH output: rotations only, median bone lengths")
    p.add_argument("--mean", help="sampler input is normalised: official global_mean.npy")
    p.add_argument("--std", help="sampler input is normalised: official global_std.npy")
    add_force_option(p)
    p.set_defaults(func=convert)

    p = sub.add_parser("inspect", help="print a summary of clips (or any convertible input)")
    p.add_argument("clips", nargs="+")
    p.add_argument("--from", dest="kind", choices=KINDS)
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.set_defaults(func=inspect)


def convert(args: argparse.Namespace) -> int:
    from intergen_phys.formats.convert import InputOptions, clip_to_bvh, load_input
    from intergen_phys.motion.world_check import world_problems

    to = args.to or ("bvh" if str(args.out).lower().endswith(".bvh") else "clip")
    # Without --to the suffix picks the kind, so either suffix is acceptable.
    suffixes = {"bvh": (".bvh",), "clip": (".npz",), "smpl": (".npz",)}[to] if args.to else (".npz", ".bvh")
    out = check_output_file(args.out, suffixes)
    if to != "smpl" and (args.smpl_model or args.up != "y" or args.gender != "neutral"):
        raise IntergenPhysError("--smpl-model, --gender and --up go with --to smpl")
    positive("fps", args.fps)
    positive("smooth", args.smooth, strict=False)
    options = InputOptions(text=args.text, fps=args.fps, smooth_sigma=args.smooth,
                           normalizer=normalizer_from_args(args), rig=args.rig, units=args.units)
    clip = load_input(args.inputs, args.kind, options)
    per_person = to != "clip" and clip.num_persons == 2  # BVH and SMPL: one file per person
    refuse_existing([out.with_name(f"{out.stem}_p{k}{out.suffix}") for k in (1, 2)] if per_person else [out],
                    args.force)
    for problem in world_problems(clip.joints):
        print(f"warning: {', '.join(args.inputs)}: {problem}", file=sys.stderr)
    if to == "smpl":
        from intergen_phys.formats.smpl import clip_to_smpl, load_smpl_model

        model = load_smpl_model(args.smpl_model, args.gender) if args.smpl_model else None
        for path, arrays in clip_to_smpl(clip, out, model, args.gender, args.up):
            wrote(path, f"SMPL {arrays['gender']}, {len(arrays['poses'])} frames at {clip.fps:g} fps, "
                        f"{arrays['up_axis']}-up, rotations from {arrays['rotation_source']}, forward-kinematics "
                        f"error {100 * float(arrays['fk_error_mean_m']):.1f} cm mean")
        return EXIT_OK
    paths = [clip.save(out)] if to == "clip" else clip_to_bvh(clip, out, rigid=args.rigid)
    for path in paths:
        wrote(path, f"{clip.num_persons} person(s), {clip.num_frames} frames at {clip.fps:g} fps")
    return EXIT_OK


def inspect(args: argparse.Namespace) -> int:
    from intergen_phys.formats.clip import format_summary, summarize
    from intergen_phys.formats.convert import load_input

    failed = 0
    for path in args.clips:
        try:
            summary = summarize(load_input([path], args.kind))
        except IntergenPhysError as err:
            print(f"error: {error_line(err)}", file=sys.stderr)
            failed += 1
            continue
        print(json.dumps({"clip": str(path), **summary}) if args.json else format_summary(summary, str(path)))
    if failed == len(args.clips):
        return EXIT_BAD_INPUT
    return EXIT_PARTIAL if failed else EXIT_OK
