"""Two jobs on one machine: `sample` alone, two at once at the default threads, two at once with
`--threads 1` each, side by side in one run (wall seconds of the sampling each reports, and ratios).

    python scripts/bench_threads.py [--steps 50] [--frames 120]

What it shows: the default (every usable core) is right for one job; two jobs at the default
oversubscribe the cores, and `--threads N/jobs` each is what a shared machine wants.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path


def run_jobs(count: int, threads: int | None, steps: int, frames: int, folder: Path,
             wait_policy: str | None = None) -> list[float]:
    """Start ``count`` ``sample`` runs at once; the sampling seconds each printed. ``wait_policy``
    sets ``OMP_WAIT_POLICY`` (unset: the project's default)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OMP_WAIT_POLICY")}
    env["HF_HUB_OFFLINE"] = "1"
    if wait_policy:
        env["OMP_WAIT_POLICY"] = wait_policy
    procs = []
    for k in range(count):
        cmd = [sys.executable, "-m", "intergen_phys", "sample", "two people walk toward each other", "--out",
               str(folder / f"job{count}_{threads}_{k}.npz"), "--steps", str(steps), "--frames", str(frames),
               "--project", "none", "--force"] + ([] if threads is None else ["--threads", str(threads)])
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True))
    seconds = []
    for proc in procs:
        out, _ = proc.communicate()
        found = re.search(r"plain, ([0-9.]+) s", out)
        if proc.returncode != 0 or not found:
            raise SystemExit(f"sample failed: {out[-500:]}")
        seconds.append(float(found.group(1)))
    return seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--frames", type=int, default=120)
    args = parser.parse_args()
    from intergen_phys.threads import usable_cores

    cores = usable_cores()
    print(f"{cores} usable cores; `sample` of one 120-frame clip, {args.steps} DDIM steps, the shipped model")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        alone = run_jobs(1, None, args.steps, args.frames, folder)[0]
        share = max(cores // 2, 1)
        rows = [("one job, default", [alone]),
                ("one job, OMP_WAIT_POLICY=ACTIVE", run_jobs(1, None, args.steps, args.frames, folder, "ACTIVE")),
                ("two jobs at once, default", run_jobs(2, None, args.steps, args.frames, folder)),
                ("two jobs at once, OMP_WAIT_POLICY=ACTIVE",
                 run_jobs(2, None, args.steps, args.frames, folder, "ACTIVE")),
                (f"two jobs at once, --threads {share} each", run_jobs(2, share, args.steps, args.frames, folder))]
    print(f"{'setting':44s} {'sampling s per job':>20s} {'x one job':>10s}")
    for name, seconds in rows:
        shown = ", ".join(f"{s:.1f}" for s in seconds)
        print(f"{name:44s} {shown:>20s} {max(seconds) / alone:10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
