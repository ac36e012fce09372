"""``intergen-phys render`` and ``intergen-phys export-scene``: looking at a clip."""

from __future__ import annotations

import argparse

from intergen_phys.cli.common import (
    EXIT_OK,
    add_force_option,
    check_output_file,
    check_output_folder,
    load_clip_arg,
    positive,
    refuse_existing,
    wrote,
)
from intergen_phys.errors import IntergenPhysError


def register(sub) -> None:
    p = sub.add_parser("render", help="animate a clip (MuJoCo offscreen, matplotlib fallback)")
    p.add_argument("clip", help="a clip or any single convertible input")
    p.add_argument("--out", required=True, help="OUT.mp4 or OUT.gif")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--fps", type=float, help="animation rate (default: the clip's; GIF at most 15)")
    p.add_argument("--backend", choices=["auto", "mujoco", "matplotlib"], default="auto")
    p.add_argument("--caption", help="caption on every frame (default: the clip's text, plain or projected)")
    add_force_option(p)
    p.set_defaults(func=render)

    p = sub.add_parser("export-scene", help="write the clip's MuJoCo scene with one keyframe per frame")
    p.add_argument("clip")
    p.add_argument("--out", required=True, help="folder; writes scene.xml")
    add_force_option(p)
    p.set_defaults(func=export_scene)


def render(args: argparse.Namespace) -> int:
    out = check_output_file(args.out, (".mp4", ".gif"))
    refuse_existing([out], args.force)
    for name in ("width", "height"):
        positive(name, getattr(args, name), minimum=32)
        if getattr(args, name) > 4096:
            raise IntergenPhysError(f"--{name} must be at most 4096, got {getattr(args, name)}")
    positive("fps", args.fps)
    clip = load_clip_arg(args.clip)
    from intergen_phys.viz import render_clip

    path, backend = render_clip(clip, out, width=args.width, height=args.height, fps=args.fps,
                                backend=args.backend, caption=args.caption, progress=True)
    wrote(path, f"{backend}, {args.width}x{args.height}")
    return EXIT_OK


def export_scene(args: argparse.Namespace) -> int:
    from intergen_phys.viz import export_scene as write_scene

    out = check_output_folder(args.out)
    refuse_existing([out / "scene.xml"], args.force)
    path = write_scene(load_clip_arg(args.clip), out)
    wrote(path, f"view it: python -m mujoco.viewer --mjcf {path}")
    return EXIT_OK
