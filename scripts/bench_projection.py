"""Time the projection strengths side by side on one sampled clip, and the default schedule inside
sampling against plain sampling (one run, ratios).

    python scripts/bench_projection.py [--frames 120] [--repeats 5] [--sampling] [--threads 1 2]

The clip is the shipped demo checkpoint's plain sample of the demo prompt (seed 0); each
strength projects it ``--repeats`` times on one thread and the mean is reported. With
``--sampling``: 8 prompts (``eval_projection.PROMPTS``) sampled as one batch, plain, with the
default schedule without its rigid finish and with it, in turn at each thread count (the rows of
one thread count back to back, so the ratios share the machine's state).
"""

from __future__ import annotations

import argparse
import time

import torch

from intergen_phys.physics.project import STRENGTHS, ProjectionParams, project
from intergen_phys.physics.track import track
from intergen_phys.sampling.projection import Projection
from intergen_phys.sampling.sampler import Sampler


def _mean_seconds(fn, repeats: int) -> float:
    fn()  # warm-up (scene compilation caches, imports)
    began = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - began) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sampling", action="store_true", help="also time the default schedule in sampling")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    torch.set_num_threads(1)
    sampler = Sampler.from_checkpoint()
    clip = sampler.sample(["two people walk toward each other and shake hands"],
                                            frames=args.frames, seed=0)[0]
    joints = clip.joints
    times = {s: _mean_seconds(lambda s=s: project(joints, clip.fps, ProjectionParams(strength=s)), args.repeats)
             for s in STRENGTHS}
    physics = _mean_seconds(lambda: track(joints, clip.fps), args.repeats)
    print(f"{args.frames}-frame two-person clip, mean of {args.repeats}:")
    for strength, seconds in times.items():
        print(f"  project {strength:10s} {seconds * 1000:7.1f} ms  ({times[strength] / times[STRENGTHS[0]]:.2f}x)")
    print(f"  track (physics only)  {physics * 1000:7.1f} ms  ({physics / args.frames * 1000:.2f} ms per frame)")
    if args.sampling:
        sampling(sampler, args.frames, args.threads)


def sampling(sampler: Sampler, frames: int, thread_counts: list[int]) -> None:
    """Plain, ``end4`` without its finish and ``end4`` (the default) on one batch of 8 prompts."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from eval_projection import PROMPTS

    rows = {"plain": None, "end4, no finish": Projection("end4", finish="none"), "end4 (default)": Projection("end4")}
    for threads in thread_counts:
        torch.set_num_threads(threads)
        seconds = {}
        for name, projection in rows.items():
            began = time.perf_counter()
            sampler.sample(PROMPTS, frames=frames, seed=0, batch_size=len(PROMPTS), projection=projection)
            seconds[name] = time.perf_counter() - began
        print(f"sampling {len(PROMPTS)} prompts x {frames} frames, 50 DDIM steps, {threads} thread(s):")
        for name, value in seconds.items():
            print(f"  {name:16s} {value:7.1f} s  ({value / seconds['plain']:.2f}x plain)")


if __name__ == "__main__":
    main()
