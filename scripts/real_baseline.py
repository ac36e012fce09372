"""The real-capture baseline: audit every real CMU clip, derive the flag thresholds, ship them.

    python scripts/real_baseline.py [CMU_DIR] [--out intergen_phys/assets/real_baseline.json]

Prints per metric the real distribution (mean / median / 95th / 99th percentile / max over
clips), the threshold its rule derives, and which real clips each flag would fire on; writes
the JSON the package ships (the statistics only, never the motion). Then validates the
person-person measures on real contact: the captured handshake moved 5-20 cm closer along the
line between the pelvises.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from intergen_phys.audit.calibrate import THRESHOLD_RULES, build_baseline
from intergen_phys.fileio import atomic_write_text
from intergen_phys.physics.metrics import ARTIFACTS

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cmu", nargs="?", default=str(ROOT.parent / "shared" / "data" / "cmu"))
    parser.add_argument("--out", default=str(ROOT / "intergen_phys" / "assets" / "real_baseline.json"))
    args = parser.parse_args()
    baseline = build_baseline(args.cmu, progress=True)
    print(f"{baseline['clips']} real clips")
    print("| metric | mean | median | p95 | p99 | max | threshold (rule) |")
    print("|---|---|---|---|---|---|---|")
    for metric, stats in baseline["metrics"].items():
        rule = THRESHOLD_RULES.get(metric)
        flag = f"{baseline['thresholds'][metric]:.4g} ({rule.why})" if rule else "-"
        print(f"| {metric} | {stats['mean']:.4g} | {stats['median']:.4g} | {stats['p95']:.4g} | {stats['p99']:.4g} "
              f"| {stats['max']:.4g} | {flag} |")
    print("\nreal clips each flag fires on:")
    for artifact, names in baseline["real_clips_flagged"].items():
        print(f"  {artifact} ({ARTIFACTS[artifact]}): {len(names)} of {baseline['clips']}: {', '.join(names) or '-'}")
    atomic_write_text(args.out, json.dumps(baseline, indent=1, sort_keys=True) + "\n")
    print(f"\nwrote {args.out}")
    from intergen_phys.audit.gate import aa_pass_rate

    clips, flags = sorted(baseline["per_clip"]), baseline["real_clips_flagged"]
    print("\nA/A test of the gate (200 random halves of these clips, each gated against the other):")
    for alpha in (0.05, 0.01, 0.5):
        rate, failed_by = aa_pass_rate(flags, clips, splits=200, alpha=alpha, seed=0)
        print(f"  alpha {alpha}: {rate:.1%} of splits pass; failures by artifact: "
              + ", ".join(f"{a} {n}" for a, n in failed_by.items() if n) or "none")
    shifted_handshake(Path(args.cmu))


def shifted_handshake(cmu: Path) -> None:
    """The real handshake moved closer by known distances: what each person-person measure reports."""
    from intergen_phys.formats.convert import bvh_to_clip
    from intergen_phys.physics.metrics import measure

    joints = bvh_to_clip([cmu / "pairs" / "18_01.bvh", cmu / "pairs" / "19_01.bvh"]).joints.astype(float)
    line = (joints[0, :, 0] - joints[1, :, 0]) * [1, 0, 1]
    line /= np.linalg.norm(line, axis=-1, keepdims=True)
    original = measure(joints, 30.0)
    gap, body_gap = original.metrics["min_distance_m"], original.per_frame["body_distance_m"].min()
    print(f"\nthe captured handshake (closest capsules {gap * 100:.2f} cm apart, {body_gap * 100:.1f} cm without the "
          "hands) moved closer along the pelvis line:")
    print("| moved closer (cm) | separation_depth_max_m (cm) | penetration_max_m (cm) "
          "| penetration_frame_ratio | contact_frame_ratio | collision_rate | penetration_sum_m (cm) | deepest pair |")
    print("|---|---|---|---|---|---|---|---|")
    for closer in (0.0, 0.10, 0.20, body_gap, body_gap + 0.05, body_gap + 0.10, body_gap + 0.15, body_gap + 0.20):
        moved = joints.copy()
        moved[1] += closer * line[:, None]
        m = measure(moved, 30.0).metrics
        pair = next(iter(m["penetration_pairs"]), "-")
        print(f"| {closer * 100:.1f} | {m['separation_depth_max_m'] * 100:.2f} | "
              f"{m['penetration_max_m'] * 100:.2f} | {m['penetration_frame_ratio']:.3f} | "
              f"{m['contact_frame_ratio']:.3f} | {m['collision_rate']:.3f} | "
              f"{m['penetration_sum_m'] * 100:.3f} | {pair} |")


if __name__ == "__main__":
    main()
