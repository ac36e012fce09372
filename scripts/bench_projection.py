"""Time the projection strengths side by side on one sampled clip, and the default schedule inside
sampling against plain sampling (one run, ratios).

    python scripts/bench_projection.py [--frames 120] [--repeats 5] [--sampling] [--threads 1 2] [--rounds 2]

The clip is the shipped demo checkpoint's plain sample of the demo prompt (seed 0); each
strength projects it ``--repeats`` times on one thread and the mean is reported. With
``--sampling``: 8 prompts (``eval_projection.PROMPTS``) sampled as one batch, plain, with the
default schedule without its rigid finish and with it, in turn at each thread count, the
projection in as many worker processes as threads (the rows of one thread count alternate, so
the ratios share the machine's state).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

# torch and the sampler are imported inside the functions: the projection's worker processes
# import this script as their main module, and a command's workers (the CLI's) do not load torch.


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
    parser.add_argument("--rounds", type=int, default=2, help="runs of each sampling row (the fastest is reported)")
    args = parser.parse_args()
    import torch

    from intergen_phys.physics.project import STRENGTHS, ProjectionParams, project
    from intergen_phys.physics.track import track
    from intergen_phys.sampling.sampler import Sampler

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
        sampling(sampler, args.frames, args.threads, args.rounds)


def sampling(sampler, frames: int, thread_counts: list[int], rounds: int) -> None:
    """Plain, ``end4`` without its finish and ``end4`` (the default) on one batch of 8 prompts, the
    projection in as many worker processes as threads (what ``sample --threads N`` does) and, from
    2 threads, in this process too. Each run starts its workers afresh (a command's cost); the
    rows alternate over ``rounds`` and each row reports its fastest run (the machine is shared)."""
    import sys
    from pathlib import Path

    import torch

    from intergen_phys.sampling.projection import Projection

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from eval_projection import PROMPTS

    for threads in thread_counts:
        torch.set_num_threads(threads)
        rows = {"plain": (None, 1), "end4, no finish": (Projection("end4", finish="none"), threads),
                "end4 (default)": (Projection("end4"), threads)}
        if threads > 1:
            rows["end4, in-process"] = (Projection("end4"), 1)
        seconds: dict[str, float] = {}
        for _ in range(rounds):
            for name, (projection, workers) in rows.items():
                sampler.close()
                sampler.projection_workers = workers
                began = time.perf_counter()
                sampler.sample(PROMPTS, frames=frames, seed=0, batch_size=len(PROMPTS), projection=projection)
                seconds[name] = min(seconds.get(name, np.inf), time.perf_counter() - began)
        sampler.close()
        print(f"sampling {len(PROMPTS)} prompts x {frames} frames, 50 DDIM steps, {threads} thread(s), "
              f"projection workers {threads} unless in-process, fastest of {rounds}:")
        for name, value in seconds.items():
            print(f"  {name:17s} {value:7.1f} s  ({value / seconds['plain']:.2f}x plain)")


if __name__ == "__main__":
    main()
