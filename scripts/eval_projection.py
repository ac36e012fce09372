"""Does physics-projected sampling help? Sample a fixed set of prompts x seeds with the shipped
demo checkpoint, without projection and with several schedules, audit everything, and write
a table (Markdown + JSON); also project captured CMU clips and report how little they change.

    python scripts/eval_projection.py [--out out/eval_projection] [--frames 120]

Everything is measured in this one run (wall times relative to plain sampling, same prompts
and seeds; the projection in as many worker processes as torch has threads, as ``sample`` does).
The prompts are PROMPTS below; prompt i of seed group s uses seed 1000*s + i.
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
from intergen_phys.motion.skeleton import fastest_foot_mps
from intergen_phys.physics.metrics import ARTIFACTS
from intergen_phys.physics.project import STRENGTHS, ProjectionParams, project
from intergen_phys.sampling.projection import Projection

# The sampler (and torch) load inside main(): the projection's worker processes import this script
# as their main module.

PROMPTS = [
    "two people walk toward each other and shake hands",
    "two people walk side by side",
    "one person walks toward the other, who stands still",
    "two people run past each other",
    "the first person: walk; the second person: run",
    "the first person: jump; the second person: walk",
    "one person does this: walk, while another person nearby does this: slow walk",
    "two people walk toward each other and stop face to face",
]
SEEDS = 4
# (schedule, strength, finish): plain, the default (kinematic steps, the last one finished by the
# rigid solve), the same without the finish (the default before it), two other schedules, the
# default schedule with the simulation-based strength, and the rigid constrained solve at every
# step of the default schedule and at the last step only; "unsettled": the rigid finish without
# its second solve of the quiet stances the audit sees (``Projection.finish_settles``); "no run steps":
# the rigid finish stepping runners by the walk's rule (``Projection.finish_runs``); "no audit
# feet": without its second solve of the feet the audit sees under the floor (``finish_audit_feet``).
RUNS = [("none", "kinematic", "none"), ("end4", "kinematic", "rigid"), ("end4", "kinematic", "unsettled"),
        ("end4", "kinematic", "no run steps"), ("end4", "kinematic", "no audit feet"),
        ("end4", "kinematic", "none"),
        ("end8", "kinematic", "none"), ("every10", "kinematic", "none"), ("end4", "simulation", "none"),
        ("end4", "rigid", "rigid"), ("end1", "rigid", "rigid")]
#: The rows whose finish is the rigid one with one of its settings off: the finish's name -> that setting.
FINISH_VARIANTS = {"unsettled": {"finish_settles": False}, "no run steps": {"finish_runs": False},
                   "no audit feet": {"finish_audit_feet": False}}


def run_name(schedule: str, strength: str, finish: str) -> str:
    """A row's name: the schedule, the strength where not kinematic, "no finish" where left out."""
    name = schedule if strength == STRENGTHS[0] else f"{schedule} {strength}"
    if finish in FINISH_VARIANTS:
        return f"{name} {finish}"
    return name if schedule == "none" or strength == "rigid" or finish != "none" else f"{name} no finish"
METRICS = ["penetration_frame_ratio", "penetration_max_m", "phys_err_mm", "skate_ratio", "float_mm",
           "ground_penetrate_mm", "skate_mm", "float_unsupported_mm", "skate_load_relative", "bone_length_std_max_mm"]
#: Flags whose rates stand beside real capture's (the calibrated audit): all of them.
RATES = list(ARTIFACTS)
CAPTURED = [["pairs/18_01.bvh", "pairs/19_01.bvh"], ["single/07_01.bvh"], ["single/12_02.bvh"],
            ["single/09_02.bvh"], ["single/13_11.bvh"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/eval_projection")
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--cmu", default=str(Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"))
    parser.add_argument("--seeds", type=int, default=SEEDS, help=f"seeds per prompt (default {SEEDS})")
    parser.add_argument("--runs", nargs="+", metavar="NAME",
                        help="only these rows (e.g. 'end4' 'end4 no finish'); plain sampling always runs, for "
                             "the wall-time ratio")
    args = parser.parse_args()
    out = Path(args.out)
    # Checked before the model loads and the hour of sampling: one line, exit 2.
    if args.seeds < 1 or args.frames < 1:
        parser.error(f"--seeds and --frames must be at least 1, got {args.seeds} and {args.frames}")
    if out.exists() and not out.is_dir():
        parser.error(f"--out {out}: exists and is not a folder")
    import torch

    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint()
    sampler.projection_workers = torch.get_num_threads()  # as `sample --threads N` does
    rows = {}
    plain_feet = None  # each plain sample's fastest foot, for the same noise projected
    for schedule, strength, finish in RUNS:
        name = run_name(schedule, strength, finish)
        if args.runs and name != "none" and name not in args.runs:
            continue
        params = ProjectionParams(strength=strength)
        began = time.perf_counter()
        clips = []
        for seed in range(args.seeds):  # one batch of the 8 prompts per seed; prompt i gets seed*1000 + i
            clips += sampler.sample(PROMPTS, frames=args.frames, seed=seed * 1000, batch_size=8,
                                    projection=None if schedule == "none" else Projection(
                                        schedule, params, finish="rigid" if finish in FINISH_VARIANTS else finish,
                                        **FINISH_VARIANTS.get(finish, {})))
        seconds = time.perf_counter() - began
        audits = [audit_clip(c).metrics for c in clips]
        row = {k: float(np.mean([a[k] for a in audits])) for k in METRICS}
        flags = [audit_clip(c).flags for c in clips]
        row["flag_rates"] = {a: float(np.mean([a in f for f in flags])) for a in RATES}
        displacement = [np.mean([s["mean_displacement_m"] for s in c.meta["projection"]["steps"]])
                        for c in clips if "projection" in c.meta]
        row["mean_displacement_m"] = float(np.mean(displacement)) if displacement else 0.0
        # Feet that pop: the fastest frame-to-frame foot joint (ankle, toe) speed, m/s, of all clips,
        # and how many samples have a foot faster than the plain sample of the same noise has anywhere.
        feet = np.array([fastest_foot_mps(c.joints, c.fps) for c in clips])
        plain_feet = feet if plain_feet is None else plain_feet
        row["foot_speed_max_mps"] = float(feet.max())
        row["feet_faster_than_plain"] = int((feet > plain_feet + 1e-6).sum())
        row["seconds"] = seconds
        row["clips"] = len(clips)
        if strength == "simulation":
            row["simulation_unstable_steps"] = sum(bool(st.get("simulation_unstable")) for c in clips
                                                   for st in c.meta["projection"]["steps"])
        rows[name] = row
        print(f"{name:18s} {seconds:6.1f} s " + " ".join(f"{k}={row[k]:.4f}" for k in METRICS))
    plain = rows["none"]["seconds"]
    for row in rows.values():
        row["wall_time_vs_plain"] = row["seconds"] / plain

    captured = {}
    cmu = Path(args.cmu)
    if cmu.is_dir():
        from intergen_phys.formats.convert import load_input

        for files in CAPTURED:
            clip = load_input([cmu / f for f in files])
            name = "+".join(Path(f).stem for f in files)
            captured[name] = {}
            for strength in STRENGTHS:
                result = project(clip.joints, clip.fps, ProjectionParams(strength=strength))
                captured[name][strength] = {k: result.diagnostics[k] for k in
                                            ("mean_displacement_m", "max_bone_change_m", "penetration_before_m",
                                             "penetration_after_m", "seconds")}

    from intergen_phys.audit.baseline import reference
    from intergen_phys.physics.metrics import shipped_baseline

    real = shipped_baseline()
    real_row = {k: (reference(k) or {}).get("mean") for k in METRICS}
    real_rates = {a: len(real["real_clips_flagged"].get(a, [])) / real["clips"] for a in RATES}
    lines = [f"Demo checkpoint, {len(PROMPTS)} prompts x {args.seeds} seeds = {len(PROMPTS) * args.seeds} clips of "
             f"{args.frames} frames per row (scripts/eval_projection.py, one run).", "",
             "| schedule | " + " | ".join(METRICS) + " | max foot speed (m/s) | samples with a foot faster than "
             "plain's | mean displacement (m) | wall time vs plain |",
             "|---" * (len(METRICS) + 5) + "|"]
    for name, row in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{row[k]:.4f}" for k in METRICS)
                     + f" | {row['foot_speed_max_mps']:.2f} | {row['feet_faster_than_plain']}/{row['clips']} "
                       f"| {row['mean_displacement_m']:.4f} "
                       f"| {row['wall_time_vs_plain']:.2f}x |")
    lines.append(f"| real capture (CMU, {real['clips']} clips) | "
                 + " | ".join("-" if real_row[k] is None else f"{real_row[k]:.4f}" for k in METRICS)
                 + " | - | - | - | - |")
    lines += ["", "Fraction of clips flagged by the calibrated audit (thresholds from real capture):", "",
              "| schedule | " + " | ".join(RATES) + " |", "|---" * (len(RATES) + 1) + "|"]
    for name, row in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{row['flag_rates'][a]:.2f}" for a in RATES) + " |")
    lines.append(f"| real capture (CMU, {real['clips']} clips) | "
                 + " | ".join(f"{real_rates[a]:.2f}" for a in RATES) + " |")
    if captured:
        lines += ["", "Captured CMU clips through the projection (every strength):", "",
                  "| clip | strength | mean displacement (m) | max bone-length change (m) | "
                  "penetration before -> after (m) | seconds |", "|---|---|---|---|---|---|"]
        for name, by_strength in captured.items():
            for strength, d in by_strength.items():
                lines.append(f"| {name} | {strength} | {d['mean_displacement_m']:.4f} | {d['max_bone_change_m']:.2e} | "
                             f"{d['penetration_before_m']:.4f} -> {d['penetration_after_m']:.4f} | "
                             f"{d['seconds']:.2f} |")
    table = "\n".join(lines) + "\n"
    atomic_write_text(out / "table.md", table)
    atomic_write_text(out / "results.json", json.dumps({"rows": rows, "captured": captured,
                                                        "prompts": PROMPTS, "seeds": args.seeds,
                                                        "frames": args.frames}, indent=1) + "\n")
    print(table)


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:  # the tables are written at the end only (atomically): nothing is half-written
        print("interrupted: nothing was written", file=sys.stderr)
        sys.exit(130)
