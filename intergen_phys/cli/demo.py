"""``intergen-phys demo``: the main job on the built-in default."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from intergen_phys.cli.common import (
    EXIT_OK,
    add_force_option,
    add_projection_options,
    check_output_folder,
    projection_from_args,
    refuse_existing,
    schedule_of,
)
from intergen_phys.errors import IntergenPhysError

DEFAULT_PROMPT = "two people walk toward each other and stop face to face"
DEFAULT_PARTNER_PROMPT = "two people walk, shake hands"
CANNOT = ("The shipped model has seen one real interaction (the CMU handshake) and scenes composed from "
          "single-person capture: it walks, runs, stands, approaches, passes and walks beside; it does not "
          "make hand contact, hug, fight or dance (see MODEL_CARD.md).")


def register(sub) -> None:
    p = sub.add_parser("demo", help="the main job: sample (plain and projected), a reaction to a captured "
                                    "partner, audit, render")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--prompt", default=DEFAULT_PROMPT, help=f"default {DEFAULT_PROMPT!r}")
    p.add_argument("--frames", type=int, default=120, help="default 120 (the shipped model's training window)")
    p.add_argument("--seed", type=int, default=0)
    add_projection_options(p, "end4")
    p.add_argument("--checkpoint", help="default: the shipped demo checkpoint")
    p.add_argument("--partner", nargs="+", metavar="CLIP_OR_BVH",
                   help="a captured partner for the reaction sample: a clip, or one or two BVH files (e.g. the "
                        "CMU handshake 18_01.bvh 19_01.bvh, which `make demo` passes when ../shared is beside "
                        "the clone); without it the reaction sample is skipped")
    p.add_argument("--partner-person", type=int, choices=(1, 2), default=2,
                   help="which person of --partner is held (and its place in the reaction; default 2, "
                        "1 for a one-person input)")
    p.add_argument("--partner-prompt", default=DEFAULT_PARTNER_PROMPT,
                   help=f"the reaction sample's prompt (default {DEFAULT_PARTNER_PROMPT!r})")
    p.add_argument("--no-render", action="store_true", help="skip the animation")
    add_force_option(p)
    p.set_defaults(func=demo)


def demo(args: argparse.Namespace) -> int:
    """Sample with the shipped checkpoint (plain and physics-projected, same seed), generate a
    reaction to a real captured partner, audit them, render the projected one, and say where
    everything is."""
    out = check_output_folder(args.out)
    refuse_existing([out / name for name in ("plain.npz", "projected.npz", "reaction.npz", "report.json",
                                             "report.html")],
                    args.force)
    projection = projection_from_args(args)
    held = _held_partner(args.partner, args.partner_person) if args.partner else None  # read before the model

    from intergen_phys.audit import run_audit, write_report
    from intergen_phys.page import VIEW_FOLDER
    from intergen_phys.sampling.controls import Controls
    from intergen_phys.sampling.sampler import Sampler
    from intergen_phys.viz import render_clip

    sampler = Sampler.from_checkpoint(args.checkpoint)
    plain, projected = (sampler.sample([args.prompt], frames=args.frames, seed=args.seed, projection=schedule)[0]
                        for schedule in (None, projection))
    paths = {"plain": plain.save(out / "plain.npz"), "projected": projected.save(out / "projected.npz")}
    reaction = None
    if held is not None:
        reaction = sampler.sample([args.partner_prompt], frames=held.joints.shape[0], seed=args.seed,
                                  projection=projection, controls=Controls(held=held))[0]
        paths["reaction"] = reaction.save(out / "reaction.npz")
    report = run_audit(list(paths.values()), plot_dir=out / "plots", progress=False, view_dir=out / VIEW_FOLDER)
    files = write_report(report, out, [out / VIEW_FOLDER], title="intergen-phys demo")  # the page last
    strength = "none" if projection is None else projection.params.strength + (
        ", rigid finish" if projection.finishes_rigid else "")
    print(f"prompt: {args.prompt!r}  seed {args.seed}, {args.frames} frames; plain = the model's own output, "
          f"projected = the same noise with the physics projection {schedule_of(args)} ({strength})")
    print(f"sampling: {plain.meta['seconds']:.1f} s plain, {projected.meta['seconds']:.1f} s projected")
    names = list(paths)
    keys = ("penetration_frame_ratio", "penetration_max_m", "phys_err_mm", "ground_penetrate_mm", "float_mm",
            "float_unsupported_mm", "skate_mm", "skate_load_relative", "bone_length_std_max_mm", "min_distance_m")
    print(f"{'metric':26s} " + " ".join(f"{n:>10s}" for n in names))
    for key in keys:
        print(f"{key:26s} " + " ".join(f"{report['clips'][n].get(key):10.4f}" for n in names))
    for name in names:
        print(f"{name}: {report['clips'][name]['verdict']}")
    if reaction is not None:
        given = reaction.meta["controls"]["given"]
        print(f"reaction: the captured partner {Path(given['source']).name if given['source'] else ''} held as person "
              f"{given['person']} (unchanged to {given['max_error_m']:.1e} m), the other generated")
    else:
        print("reaction sample skipped: no --partner given (a captured clip or BVH pair to hold)")
    outputs = [*paths.values(), *files, *sorted((out / "plots").glob("*.png"))]
    if not args.no_render:
        animation, backend = render_clip(projected, out / "projected.gif", width=320, height=240, progress=True)
        outputs.append(animation)
        print(f"animation rendered with {backend}")
    print(CANNOT)
    print("outputs:")
    for path in outputs:
        print(f"  {path}")
    print(f"the report page (open it in a browser): {files[-1].resolve().as_uri()}")
    return EXIT_OK


def _held_partner(paths: list[str], person: int):
    """The captured partner the reaction sample holds as person ``person`` (1-based): that person of
    a two-person clip or BVH pair, or the only person of a one-person input; read and checked before
    the model loads."""
    from intergen_phys.formats.convert import load_input
    from intergen_phys.motion.world_check import check_world
    from intergen_phys.sampling.controls import HeldPerson

    if len(paths) > 2:
        raise IntergenPhysError(f"--partner takes one clip or one or two BVH files, got {len(paths)} paths")
    clip = load_input(paths)
    for warning in check_world(clip.joints, paths[0]):
        print(f"warning: {paths[0]}: {warning}", file=sys.stderr)
    held = HeldPerson.from_clip(clip, person - 1)
    source = paths[person - 1] if len(paths) == 2 else paths[0]  # the held person's own file
    return HeldPerson(held.joints, held.slot, held.rotations, source)
