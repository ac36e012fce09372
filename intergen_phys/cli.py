"""The ``intergen-phys`` command line (also ``python -m intergen_phys``).

Exit codes: 0 success, 1 some items of a batch failed (the rest were done), 2 bad input
or usage (nothing written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from intergen_phys.errors import IntergenPhysError
from intergen_phys.formats.convert import KINDS

EXIT_OK, EXIT_PARTIAL, EXIT_BAD_INPUT = 0, 1, 2


def _cmd_convert(args: argparse.Namespace) -> int:
    from intergen_phys.formats.convert import clip_to_bvh, load_any
    from intergen_phys.normalizer import Normalizer

    options = {"text": args.text, "fps": args.fps, "smooth_sigma": args.smooth}
    if args.mean or args.std:
        if not (args.mean and args.std):
            raise IntergenPhysError("--mean and --std go together")
        options["normalizer"] = Normalizer.load_official(args.mean, args.std)
    clip = load_any(args.inputs, args.kind, **options)
    out = Path(args.out)
    if out.suffix == ".npz":
        clip.save(out)
        written = [out]
    elif out.suffix == ".bvh":
        written = clip_to_bvh(clip, out, rigid=args.rigid)
    else:
        raise IntergenPhysError("--out must end in .npz (clip) or .bvh (SMPL-22 BVH)", out)
    for path in written:
        print(f"wrote {path} ({clip.num_persons} person(s), {clip.num_frames} frames at {clip.fps:g} fps)")
    return EXIT_OK


def _cmd_inspect(args: argparse.Namespace) -> int:
    from intergen_phys.formats.convert import load_any
    from intergen_phys.inspect_clip import format_summary, summarize

    status = EXIT_OK
    for path in args.clips:
        try:
            summary = summarize(load_any([path], args.kind))
        except IntergenPhysError as err:
            print(f"error: {err}", file=sys.stderr)
            status = EXIT_PARTIAL
            continue
        print(json.dumps({"clip": str(path), **summary}) if args.json else format_summary(summary, str(path)))
    return status


def _cmd_build_cmu(args: argparse.Namespace) -> int:
    from intergen_phys.data.cmu_build import build_cmu

    result = build_cmu(args.cmu_dir, args.out, partners_per_trial=args.partners, seed=args.seed)
    print(f"wrote {result.out}: {len(result.real)} real two-person capture(s), {len(result.composed)} composed pairs")
    for name, why in result.bad:
        print(f"skipped {name}: {why}", file=sys.stderr)
    return EXIT_PARTIAL if result.bad else EXIT_OK


def _cmd_demo(args: argparse.Namespace) -> int:
    from intergen_phys.formats.convert import clip_to_bvh
    from intergen_phys.inspect_clip import format_summary, summarize
    from intergen_phys.synthetic import example_pair

    out = Path(args.out)
    clip = example_pair()
    clip_path = clip.save(out / "example.npz")
    bvhs = clip_to_bvh(clip, out / "example.bvh")
    print(format_summary(summarize(clip), str(clip_path)))
    print("outputs:")
    for path in [clip_path, *bvhs]:
        print(f"  {path}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="intergen-phys", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("convert", help="convert BVH / InterHuman / sampler output / clip into a clip or BVH")
    p.add_argument("inputs", nargs="+", help="input file(s): 1-2 BVH, an InterHuman person1 .npy, a .npy, a clip")
    p.add_argument("--out", required=True, help="OUT.npz (clip) or OUT.bvh (one SMPL-22 BVH per person)")
    p.add_argument("--from", dest="kind", choices=KINDS, help="input kind")
    p.add_argument("--text", help="description stored in the clip")
    p.add_argument("--fps", type=float, default=30.0, help="output frame rate for BVH input (default 30)")
    p.add_argument("--smooth", type=float, default=0.0, help="sampler input: Gaussian sigma in frames (official: 1)")
    p.add_argument("--rigid", action="store_true", help="BVH output: rotations only, median bone lengths")
    p.add_argument("--mean", help="sampler input is normalised: official global_mean.npy")
    p.add_argument("--std", help="sampler input is normalised: official global_std.npy")
    p.set_defaults(func=_cmd_convert)

    p = sub.add_parser("inspect", help="print a summary of clips (or any convertible input)")
    p.add_argument("clips", nargs="+")
    p.add_argument("--from", dest="kind", choices=KINDS)
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.set_defaults(func=_cmd_inspect)

    p = sub.add_parser("data", help="dataset preparation")
    data_sub = p.add_subparsers(dest="data_command", required=True)
    q = data_sub.add_parser("build-cmu", help="write ../shared/data/cmu in the InterHuman layout")
    q.add_argument("cmu_dir")
    q.add_argument("--out", required=True)
    q.add_argument("--partners", type=int, default=2, help="composed partners per single trial (default 2)")
    q.add_argument("--seed", type=int, default=0)
    q.set_defaults(func=_cmd_build_cmu)

    p = sub.add_parser("demo", help="the main job on the built-in example")
    p.add_argument("--out", default="out/demo")
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except IntergenPhysError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
