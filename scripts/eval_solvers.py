"""Fewer steps at equal quality? DPM-Solver++(2M) at 10/15/20/25 steps beside the official DDIM-50,
from the same noise, with the shipped model; write a table (Markdown + JSON).

    python scripts/eval_solvers.py [--out out/eval_solvers] [--seeds 4] [--frames 120]
        [--evaluator EVAL.pt --data DATA_DIR [--replications 3]]

Rows: DDIM at 50 steps (the reference), DDIM at 15 (the official sampler at the fast rows' cost),
DPM-Solver++(2M) at 10, 15, 20, 25. Each row samples the model card's 16
prompts (scripts/model_card_stats.py: stand, walk, run, approach; training texts and held-out
phrasings) x ``--seeds`` seeds plain (no projection), prompt i of seed s with seed 1000 s + i, the
same noise in every row. Per row:

* the joint difference to DDIM-50 of the same noise (cm): mean, median and 90th percentile over
  samples of each sample's mean joint distance, and the largest single joint distance;
* the calibrated audit's flag rates (95 % Wilson interval) and its metric means;
* the model card's text-following figures: per class the fraction of samples that do what the text
  says, run faster than walk faster than stand;
* the difference to DDIM-50 of every rate and mean with a 95 % paired bootstrap interval (samples
  resampled with their DDIM-50 twin): a row is *indistinguishable* where every interval holds 0;
* with ``--evaluator`` and ``--data``: the evaluation protocol's FID, R-precision and MM-Dist
  (``intergen-phys eval``'s, reduced sizes, its 95 % intervals) for DDIM-50 and DPM-Solver++ at 10
  and 15 steps (``PROTOCOL_ROWS``).

The fewest steps that are worse than DDIM-50 in nothing is ``--fast``'s step count
(``intergen_phys.model.schedule.FAST_STEPS``).

Wall time per row in this one run, and its ratio to DDIM-50. ``--int8``: the quality cost of int8
(DDIM-50 and DPM-Solver++(2M) 10 with the Linear layers quantised) against DDIM-50 in fp32 instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from intergen_phys.audit import audit_clip
from intergen_phys.fileio import atomic_write_text
from intergen_phys.physics.metrics import ARTIFACTS
from intergen_phys.sampling.sampler import Sampler

sys.path.insert(0, str(Path(__file__).resolve().parent))
from model_card_stats import DOES, PROMPTS, measure  # noqa: E402  (the model card's own definitions)

ROWS = [("ddim", 50), ("ddim", 15), ("dpm++2m", 10), ("dpm++2m", 15), ("dpm++2m", 20), ("dpm++2m", 25)]
REFERENCE = ("ddim", 50)
#: The rows the evaluation protocol also measures (each DDIM-50 replication costs ~10 min here).
PROTOCOL_ROWS = [REFERENCE, ("dpm++2m", 10), ("dpm++2m", 15)]
METRICS = ["phys_err_mm", "penetration_frame_ratio", "float_mm", "skate_mm", "ground_penetrate_mm",
           "bone_length_std_max_mm", "swing_clearance_m", "pelvis_accel_max"]
TEXT = [(cls, t) for cls, (train, held) in PROMPTS.items() for t in train + held]
#: Measures where more is better (a fall is a loss); for every other measure and flag more is worse.
HIGHER_IS_BETTER = {"swing_clearance_m", "does_what_text_says"}
BOOTSTRAP = 2000


def row_name(solver: str, steps: int, precision: str = "fp32") -> str:
    return f"{'DDIM' if solver == 'ddim' else 'DPM-Solver++(2M)'} {steps}" + ("" if precision == "fp32" else
                                                                             f" {precision}")


def wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return 0.0, 1.0
    z, p = 1.96, k / n
    centre, half = (p + z * z / (2 * n)) / (1 + z * z / n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (
        1 + z * z / n)
    return float(centre - half), float(centre + half)


def sample_row(sampler: Sampler, solver: str, steps: int, seeds: int, frames: int) -> tuple[list, float]:
    texts = [t for _, t in TEXT]
    began = time.perf_counter()
    clips = []
    for s in range(seeds):
        clips += sampler.sample(texts, frames=frames, seed=1000 * s, steps=steps, solver=solver, batch_size=8)
    return clips, time.perf_counter() - began


def per_sample(clips: list) -> list[dict]:
    out = []
    for i, clip in enumerate(clips):
        cls = TEXT[i % len(TEXT)][0]
        audit = audit_clip(clip)
        values = {k: np.nan if audit.metrics.get(k) is None else float(audit.metrics[k]) for k in METRICS}
        values.update({f"flag:{a}": float(a in audit.flags) for a in ARTIFACTS})
        shape = measure(clip.joints, clip.fps)
        values["does_what_text_says"] = float(DOES[cls](shape))
        values["speed_mps"] = shape["speed_mps"]
        out.append({"class": cls, **values})
    return out


def ordering(rows: list[dict], faster: str, slower: str, seeds: int) -> float:
    per_seed = len(TEXT)
    wins = total = 0
    for s in range(seeds):
        block = rows[s * per_seed:(s + 1) * per_seed]
        fast = [r["speed_mps"] for r in block if r["class"] == faster]
        slow = [r["speed_mps"] for r in block if r["class"] == slower]
        wins += sum(f > w for f in fast for w in slow)
        total += len(fast) * len(slow)
    return wins / max(total, 1)


def paired_interval(mine: np.ndarray, reference: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float]:
    """The mean difference ``mine - reference`` over paired samples and its 95 % bootstrap interval."""
    keep = np.isfinite(mine) & np.isfinite(reference)
    d = (mine - reference)[keep]
    if len(d) == 0:
        return float("nan"), float("nan"), float("nan")
    means = d[rng.integers(0, len(d), (BOOTSTRAP, len(d)))].mean(axis=1)
    return float(d.mean()), float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def protocol_rows(sampler: Sampler, args: argparse.Namespace, out: Path) -> dict:
    """FID, R-precision, MM-Dist (the evaluation protocol, reduced sizes) for DDIM-50 and the DPM rows."""
    from intergen_phys.evaluation.interclip import load_evaluator
    from intergen_phys.evaluation.protocol import EvalOptions, run_protocol

    evaluator = load_evaluator(args.evaluator)
    table = {}
    for solver, steps in PROTOCOL_ROWS:
        options = EvalOptions(split=args.split, batch_size=32, replications=args.replications, mm_samples=4,
                              mm_repeats=3, mm_times=2, diversity_times=args.diversity_times, steps=steps,
                              solver=solver, projections=(), sample_batch=16, physics=False)
        began = time.perf_counter()
        result = run_protocol(sampler, evaluator, args.data, out / "protocol" / f"{solver}_{steps}", options,
                              "shipped demo checkpoint", str(args.evaluator), progress=False)
        table[row_name(solver, steps)] = {"generated": result["table"]["plain"],
                                          "ground_truth": result["table"]["ground truth"],
                                          "motions_per_replication": result["motions_per_replication"],
                                          "seconds": time.perf_counter() - began}
        print(f"protocol {row_name(solver, steps)}: " + ", ".join(
            f"{k} {v['mean']:.3f} ± {v['interval']:.3f}" for k, v in result["table"]["plain"].items()
            if k in ("R_precision_top1", "R_precision_top3", "FID", "MM_Dist")), flush=True)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/eval_solvers")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--evaluator", help="an evaluator checkpoint (train-evaluator) for FID and R-precision")
    parser.add_argument("--data", help="the InterHuman-layout folder the evaluator reads (data build-cmu)")
    parser.add_argument("--split", default="train")
    parser.add_argument("--replications", type=int, default=2)
    parser.add_argument("--diversity-times", type=int, default=100)
    parser.add_argument("--render", metavar="RESULTS", help="only write the tables again from a run's results.json")
    parser.add_argument("--int8", action="store_true",
                        help="the quality cost of int8 (dynamic quantisation of the Linear layers) instead: DDIM-50 "
                             "fp32 (the reference) beside DDIM-50 and DPM-Solver++(2M) 10 in int8")
    args = parser.parse_args()
    out = Path(args.out)
    if args.render:
        saved = json.loads(Path(args.render).read_text())
        for entry in saved["rows"].values():
            judge(entry)
        args.seeds = saved["seeds"]
        args.frames = saved["frames"]
        report = render(saved["rows"], saved["protocol"], args)
        atomic_write_text(out / "table.md", report)
        print(report)
        return
    sampler = Sampler.from_checkpoint()
    samplers = {"fp32": sampler, "int8": Sampler.from_checkpoint(precision="int8") if args.int8 else None}
    rows = [(*REFERENCE, "fp32"), ("ddim", 50, "int8"), ("dpm++2m", 10, "int8")] if args.int8 else [
        (solver, steps, "fp32") for solver, steps in ROWS]
    rng = np.random.default_rng(0)

    joints, samples, seconds = {}, {}, {}
    for solver, steps, precision in rows:
        clips, spent = sample_row(samplers[precision], solver, steps, args.seeds, args.frames)
        name = row_name(solver, steps, precision)
        joints[name], samples[name], seconds[name] = np.stack([c.joints for c in clips]), per_sample(clips), spent
        print(f"{name}: {spent:.1f} s", flush=True)

    ref_name = row_name(*REFERENCE)
    ref_joints, ref_rows = joints[ref_name], samples[ref_name]
    keys = METRICS + [f"flag:{a}" for a in ARTIFACTS] + ["does_what_text_says"]
    table = {}
    for solver, steps, precision in rows:
        name = row_name(solver, steps, precision)
        distance = np.linalg.norm(joints[name] - ref_joints, axis=-1)  # (N, 2, T, 22) m
        per = distance.mean(axis=(1, 2, 3)) * 100
        rows = samples[name]
        entry = {"solver": solver, "steps": steps, "precision": precision, "seconds": seconds[name],
                 "time_vs_ddim50": seconds[name] / seconds[ref_name],
                 "joint_difference_cm": {"mean": float(per.mean()), "median": float(np.median(per)),
                                         "p90": float(np.quantile(per, 0.9)), "max": float(distance.max() * 100)},
                 "values": {}, "differences": {}}
        for k in keys:
            mine = np.array([r[k] for r in rows])
            entry["values"][k] = float(np.mean(mine[np.isfinite(mine)])) if np.isfinite(mine).any() else np.nan
            if k.startswith("flag:") or k == "does_what_text_says":
                entry["values"][k + ":interval"] = wilson(int(mine.sum()), len(mine))
            entry["differences"][k] = paired_interval(mine, np.array([r[k] for r in ref_rows]), rng)
        for cls in PROMPTS:
            entry["values"][f"does:{cls}"] = float(np.mean([r["does_what_text_says"] for r in rows
                                                            if r["class"] == cls]))
        entry["values"]["run_faster_than_walk"] = ordering(rows, "run", "walk", args.seeds)
        entry["values"]["walk_faster_than_stand"] = ordering(rows, "walk", "stand", args.seeds)
        judge(entry)
        table[name] = entry

    protocol = protocol_rows(sampler, args, out) if args.evaluator and args.data else {}
    report = render(table, protocol, args)
    atomic_write_text(out / "table.md", report)
    atomic_write_text(out / "results.json", json.dumps({"rows": table, "protocol": protocol, "seeds": args.seeds,
                                                        "frames": args.frames}, indent=1) + "\n")
    print(report)


def judge(entry: dict) -> None:
    """Where a row's paired interval excludes 0: ``distinguished_by`` (either way) and ``worse_in``
    (the side that is worse: more of an artifact, less text following or swing clearance)."""
    differs = {k: d for k, (d, lo, hi) in entry["differences"].items() if np.isfinite(lo) and not lo <= 0 <= hi}
    entry["distinguished_by"] = list(differs)
    entry["worse_in"] = [k for k, d in differs.items() if (d < 0) == (k in HIGHER_IS_BETTER)]
    entry["indistinguishable"] = not differs


def render(table: dict, protocol: dict, args: argparse.Namespace) -> str:
    n = args.seeds * len(TEXT)
    lines = [f"Shipped checkpoint, {len(TEXT)} prompts x {args.seeds} seeds = {n} clips of {args.frames} frames per "
             "row, plain, the same noise in every row (scripts/eval_solvers.py, one run).", "",
             "| row | wall time | vs DDIM-50 | joint diff. to DDIM-50 mean / median / p90 / max (cm) | Phys-Err (mm) "
             "| float (mm) | skate (mm) | text followed | run>walk | walk>stand | differs from DDIM-50 in | "
             "worse than DDIM-50 in |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, e in table.items():
        v, j = e["values"], e["joint_difference_cm"]
        lo, hi = v["does_what_text_says:interval"]
        lines.append(f"| {name} | {e['seconds']:.0f} s | {e['time_vs_ddim50']:.2f}x | {j['mean']:.1f} / "
                     f"{j['median']:.1f} / {j['p90']:.1f} / {j['max']:.0f} | {v['phys_err_mm']:.1f} | "
                     f"{v['float_mm']:.1f} | {v['skate_mm']:.1f} | {v['does_what_text_says']:.2f} ({lo:.2f}-{hi:.2f}) "
                     f"| {v['run_faster_than_walk']:.2f} | {v['walk_faster_than_stand']:.2f} | "
                     f"{', '.join(e['distinguished_by']) or 'nothing'} | {', '.join(e['worse_in']) or 'nothing'} |")
    flags = [a for a in ARTIFACTS]
    lines += ["", "Flag rates of the calibrated audit (95 % Wilson interval):", "",
              "| row | " + " | ".join(flags) + " |", "|---" * (len(flags) + 1) + "|"]
    for name, e in table.items():
        v = e["values"]
        lines.append(f"| {name} | " + " | ".join(
            f"{v['flag:' + a]:.2f} ({v['flag:' + a + ':interval'][0]:.2f}-{v['flag:' + a + ':interval'][1]:.2f})"
            for a in flags) + " |")
    lines += ["", "Difference to DDIM-50 (paired bootstrap 95 % interval):", "",
              "| row | " + " | ".join(METRICS + ["text followed"]) + " |", "|---" * (len(METRICS) + 2) + "|"]
    for name, e in list(table.items())[1:]:
        d = e["differences"]
        lines.append(f"| {name} | " + " | ".join(f"{d[k][0]:+.3g} ({d[k][1]:+.3g}, {d[k][2]:+.3g})"
                                                 for k in METRICS + ["does_what_text_says"]) + " |")
    if protocol:
        first = next(iter(protocol.values()))
        lines += ["", f"Evaluation protocol ({args.replications} replications, batches of 32, "
                      f"{first['motions_per_replication']} motions per replication, split {args.split}; "
                      "± 1.96 std / sqrt(replications)):", "",
                  "| row | R@1 | R@3 | FID | MM-Dist | Diversity | wall time |", "|---|---|---|---|---|---|---|"]
        gt = first["ground_truth"]
        lines.append("| ground truth | " + " | ".join(f"{gt[k]['mean']:.3f} ± {gt[k]['interval']:.3f}" for k in
                                                     ("R_precision_top1", "R_precision_top3", "FID", "MM_Dist",
                                                      "Diversity")) + " | - |")
        for name, p in protocol.items():
            g = p["generated"]
            lines.append(f"| {name} | " + " | ".join(f"{g[k]['mean']:.3f} ± {g[k]['interval']:.3f}" for k in
                                                     ("R_precision_top1", "R_precision_top3", "FID", "MM_Dist",
                                                      "Diversity")) + f" | {p['seconds']:.0f} s |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
