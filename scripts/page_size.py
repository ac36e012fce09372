"""How big the report page is: an audit of N two-person clips of F frames from real CMU capture.

Each clip pairs two single-person CMU trials of ``../shared/data/cmu/single`` (resampled to
30 fps, cropped or played back and forth to F frames, the second person 1.5 m to the side),
audited with the page's data as ``intergen-phys audit`` does; prints the page's size and what
it is made of. The budget: 20 clips of 300 frames in at most 3 MB. (A trial shorter than F
frames plays back and forth; the turns read as teleports: these clips measure size, not motion.)

    python scripts/page_size.py [--clips 20] [--frames 300] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from intergen_phys.audit import run_audit
from intergen_phys.data.compose import ping_pong
from intergen_phys.formats.clip import Clip
from intergen_phys.formats.convert import load_input
from intergen_phys.motion.resample import resample_frames
from intergen_phys.page import VIEW_FOLDER
from intergen_phys.page.html import _asset, write_report_page

SINGLE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu" / "single"


def person(path: Path, frames: int) -> np.ndarray:
    clip = load_input([str(path)])
    joints = resample_frames(clip.joints[0], clip.fps, 30.0)
    return joints[:frames] if len(joints) >= frames else ping_pong(joints, frames)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=20)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--keep", help="write the clips, the report and the page here (default: a temp folder)")
    args = parser.parse_args()
    trials = sorted(SINGLE.glob("*.bvh"))
    if len(trials) < 2:
        print(f"needs the CMU single trials in {SINGLE}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep or tmp)
        (root / "clips").mkdir(parents=True, exist_ok=True)
        for i in range(args.clips):
            a, b = trials[(2 * i) % len(trials)], trials[(2 * i + 1) % len(trials)]
            second = person(b, args.frames) + np.array([1.5, 0.0, 0.0], dtype=np.float32)
            Clip(np.stack([person(a, args.frames), second]), 30.0, text=f"{a.stem} beside {b.stem}").save(
                root / "clips" / f"clip{i:02d}.npz")
        report = run_audit([root / "clips"], view_dir=root / VIEW_FOLDER, progress=False)
        page = write_report_page(report, root / "report.html", [root / VIEW_FOLDER])
        total = page.stat().st_size
        three = len(_asset("three.bundle.min.js").encode())
        views = sum(len(json.dumps(v, separators=(",", ":"))) for v in
                    (json.loads(p.read_text()) for p in (root / VIEW_FOLDER).glob("*.json")))
        print(f"{len(report['clips'])} two-person clips of {args.frames} frames: report.html {total / 1e6:.2f} MB "
              f"(three.js {three / 1e6:.2f} MB, clip payloads {views / 1e6:.2f} MB, "
              f"{views / max(len(report['clips']), 1) / 1e3:.1f} kB per clip, table and script the rest)")
        if args.keep:
            print(f"kept in {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
