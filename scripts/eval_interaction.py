"""Projection where the bodies really meet: controlled close-distance samples, plain and projected.

    python scripts/eval_interaction.py [--checkpoint PATH] [--out out/eval_interaction] [--seeds 4]

Part 1: 8 interaction prompts x ``--seeds`` seeds, 120 frames, each sample brought to hug or
handshake distance by the approach control (pelvises 0.30-0.50 m apart, facing each other, over
frames 60-120, i.e. 2 s), sampled plain, with the default projection (``end4``: kinematic steps,
the last finished by the rigid solve), without its finish, and with the simulation strength
(without the finish), on the same noise; every sample audited. The table gives the
person-person penetration frame ratio, mean and max depth, the separation depth, the contact
frame ratio, Phys-Err, how closely the approach distance was met, the largest frame-to-frame
move of a pelvis and of any joint over the samples, how many samples each calibrated artifact
flag fires on, and wall time relative to plain (one run, side by side).

Part 2: reaction generation against the real captured handshake: each of 18_01 and 19_01 held
in turn, the partner generated, plain and projected.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from intergen_phys.audit.runner import audit_clip
from intergen_phys.fileio import atomic_write_text
from intergen_phys.physics.metrics import ARTIFACTS
from intergen_phys.physics.project import ProjectionParams
from intergen_phys.sampling.projection import Projection

# The sampler and the controls (torch) load inside the functions: the projection's worker
# processes import this script as their main module.

ROOT = Path(__file__).resolve().parents[1]
PROMPTS = [
    "two people walk toward each other and stop face to face",
    "two people approach each other and stop in front of each other",
    "one person walks up to another person who stands still, and stops face to face",
    "two people stand face to face",
    "two people hug",
    "two people shake hands",
    "two people walk, shake hands",
    "two people meet and stand close together",
]
# plain, the default (kinematic steps, rigid finish), the same without the finish (the default
# before it) and the simulation strength without the finish.
RUNS = (("plain", None), ("end4", Projection("end4")), ("end4 no finish", Projection("end4", finish="none")),
        ("end4 simulation no finish", Projection("end4", ProjectionParams(strength="simulation"), finish="none")))
COLUMNS = ("penetration_frame_ratio", "penetration_mean_m", "penetration_max_m", "separation_depth_max_m",
           "collision_rate", "contact_frame_ratio", "phys_err_mm", "float_mm", "skate_mm")
FRAMES, START, END = 120, 60, 120


def distance_of(seed: int, seeds: int) -> float:
    """Hug to handshake distance, spread over the seeds: 0.30 ... 0.50 m."""
    return round(0.30 + 0.20 * seed / max(seeds - 1, 1), 3)


def approach_rows(sampler, seeds: int, runs: tuple = RUNS) -> tuple[dict, list]:
    from intergen_phys.sampling.controls import Approach, Controls

    rows, per_sample = {}, []
    for name, projection in runs:
        began = time.perf_counter()
        clips = []
        for seed in range(seeds):
            controls = Controls(approach=Approach(distance_of(seed, seeds), START, END))
            clips += sampler.sample(PROMPTS, frames=FRAMES, seed=seed * 1000, projection=projection, controls=controls)
        seconds = time.perf_counter() - began
        audited = [audit_clip(c) for c in clips]
        audits = [a.metrics for a in audited]
        row = {k: float(np.mean([a[k] for a in audits])) for k in COLUMNS}
        row["penetration_max_m"] = float(np.max([a["penetration_max_m"] for a in audits]))
        row["separation_depth_max_m"] = float(np.max([a["separation_depth_max_m"] for a in audits]))
        errors = [c.meta["controls"]["approach"]["distance_error_m"] for c in clips]
        row["target_error_mean_m"] = float(np.mean([e["mean"] for e in errors]))
        row["target_error_max_m"] = float(np.max([e["max"] for e in errors]))
        moves = [np.linalg.norm(np.diff(c.joints, axis=1), axis=-1) for c in clips]  # (2, T-1, 22) each, m
        row["pelvis_step_max_m"] = float(max(m[..., 0].max() for m in moves))
        row["joint_step_max_m"] = float(max(m.max() for m in moves))
        row["flagged"] = {f: sum(f in a.flags for a in audited) for f in ARTIFACTS}
        row["seconds"], row["clips"] = seconds, len(clips)
        rows[name] = row
        per_sample += [{"run": name, "text": c.text, "seed": c.meta["seed"], **{k: a[k] for k in COLUMNS}}
                       for c, a in zip(clips, audits)]
    for row in rows.values():
        row["time_vs_plain"] = row["seconds"] / rows["plain"]["seconds"]
    return rows, per_sample


def reaction_rows(sampler, cmu: Path, seeds: int, runs: tuple = RUNS) -> list[dict]:
    from intergen_phys.formats.convert import bvh_to_clip
    from intergen_phys.sampling.controls import Controls, HeldPerson

    handshake = bvh_to_clip([cmu / "pairs" / "18_01.bvh", cmu / "pairs" / "19_01.bvh"])
    rows = []
    for person, name in ((0, "18_01"), (1, "19_01")):
        controls = Controls(held=HeldPerson.from_clip(handshake, person))
        for run, projection in runs[:2]:  # plain and the default
            clips = sampler.sample(["two people walk, shake hands"] * seeds, frames=handshake.num_frames,
                                   seed=7, projection=projection, controls=controls)
            audits = [audit_clip(c).metrics for c in clips]
            rows.append({"held": name, "run": run,
                         "held_max_error_m": max(c.meta["controls"]["given"]["max_error_m"] for c in clips),
                         **{k: float(np.mean([a[k] for a in audits])) for k in
                            ("min_distance_m", "penetration_frame_ratio", "penetration_max_m", "contact_frame_ratio",
                             "phys_err_mm")}})
    return rows


def markdown(rows: dict, reaction: list[dict]) -> str:
    head = list(COLUMNS) + ["target_error_mean_m", "target_error_max_m", "pelvis_step_max_m", "joint_step_max_m",
                            "time_vs_plain"]
    lines = ["| run | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    for name, row in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{row[k]:.4g}" for k in head) + " |")
    lines += ["", "| run | " + " | ".join(ARTIFACTS) + " |", "|---" * (len(ARTIFACTS) + 1) + "|"]
    for name, row in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{row['flagged'][f]}/{row['clips']}" for f in ARTIFACTS) + " |")
    plain, default = rows["plain"], rows["end4"]
    change = {k: default[k] / plain[k] - 1 if plain[k] else 0.0 for k in ("penetration_frame_ratio",
                                                                         "penetration_mean_m", "phys_err_mm")}
    lines += ["", "default projection vs plain: " + ", ".join(f"{k} {v:+.0%}" for k, v in change.items())
              + f", wall time {default['time_vs_plain']:.2f}x"]
    if reaction:
        keys = [k for k in reaction[0] if k not in ("held", "run")]
        lines += ["", "| held | run | " + " | ".join(keys) + " |", "|---" * (len(keys) + 2) + "|"]
        for r in reaction:
            lines.append(f"| {r['held']} | {r['run']} | " + " | ".join(f"{r[k]:.4g}" for k in keys) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint")
    parser.add_argument("--out", default="out/eval_interaction")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--cmu", default=str(ROOT.parent / "shared" / "data" / "cmu"))
    parser.add_argument("--runs", nargs="+", metavar="NAME",
                        help=f"only these rows of {[name for name, _ in RUNS[2:]]} (plain and the default end4 "
                             "always run)")
    args = parser.parse_args()
    runs = tuple(run for run in RUNS if run[0] in ("plain", "end4") or not args.runs or run[0] in args.runs)
    import torch

    from intergen_phys.sampling.sampler import Sampler

    sampler = Sampler.from_checkpoint(args.checkpoint)
    sampler.projection_workers = torch.get_num_threads()  # as `sample --threads N` does
    rows, per_sample = approach_rows(sampler, args.seeds, runs)
    reaction = reaction_rows(sampler, Path(args.cmu), args.seeds, runs) if Path(args.cmu).is_dir() else []
    table = markdown(rows, reaction)
    out = Path(args.out)
    atomic_write_text(out / "table.md", table)
    atomic_write_text(out / "results.json", json.dumps({"rows": rows, "reaction": reaction, "samples": per_sample},
                                                       indent=1) + "\n")
    print(table)
    print(f"wrote {out / 'table.md'} and {out / 'results.json'}")


if __name__ == "__main__":
    main()
