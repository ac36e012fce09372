"""``intergen-phys view``, ``render`` and ``export-scene``: looking at clips."""

from __future__ import annotations

import argparse
import tempfile

from intergen_phys.cli.common import (
    EXIT_OK,
    EXIT_PARTIAL,
    add_force_option,
    check_output_file,
    check_output_folder,
    load_clip_arg,
    positive,
    refuse_existing,
    report_bad_items,
    wrote,
)
from intergen_phys.errors import IntergenPhysError


def register(sub) -> None:
    p = sub.add_parser("view", help="write the report page (3D player, traces, table) for clips, without an audit "
                                    "report: a quick look")
    p.add_argument("clips", nargs="+", help="clips (.npz), folders, BVH files (in pairs), InterHuman person1 .npy: "
                                            "what `audit` takes")
    p.add_argument("--out", required=True, help="the page, OUT.html (one self-contained file; open it in a browser)")
    p.add_argument("--title", default="Quick look", help="the page's title (default 'Quick look')")
    add_force_option(p)
    p.set_defaults(func=view)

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


def view(args: argparse.Namespace) -> int:
    """The clips measured as the audit measures them (flags included), shown on one page; no
    report files are written."""
    out = check_output_file(args.out, (".html", ".htm"))
    refuse_existing([out], args.force)
    from intergen_phys.audit import run_audit
    from intergen_phys.page.html import write_report_page

    with tempfile.TemporaryDirectory(prefix="intergen-phys-view-") as views:
        report = run_audit(args.clips, view_dir=views)
        report_bad_items(report["bad"], len(report["clips"]), args.clips, "read")
        path = write_report_page(report, out, [views], title=args.title)
    wrote(path, f"{len(report['clips'])} clip(s); open it in a browser: {path.resolve().as_uri()}")
    return EXIT_PARTIAL if report["bad"] else EXIT_OK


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
