"""The audit's thresholds checked on real capture they were not fitted on.

    python scripts/calibration_check.py [--cmu ../shared/data/cmu] [--bandai ../shared/data/bandai] [--json F]

Audits every real clip of both studios without thresholds, then, per artifact, the false-alarm
rate (every real clip flagged is a false alarm) with its exact 95 % interval:

* leave one corpus out: thresholds fitted (``audit.calibrate.THRESHOLD_RULES``) on CMU, measured
  on Bandai Namco, and the other way;
* leave one group out within each corpus: each CMU subject / Bandai style judged by thresholds
  fitted on the others.

The target (issue: the audit tells the truth about real motion): at most 5 % of real clips flagged
for any artifact, in clips the thresholds never saw.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def table(title: str, result: dict) -> None:
    print(f"\n{title}")
    print("| artifact | flagged | rate | 95 % interval | clips flagged |")
    print("|---|---|---|---|---|")
    for artifact, entry in result.items():
        low, high = entry["interval"]
        shown = ", ".join(entry["flagged"][:6]) + (" ..." if len(entry["flagged"]) > 6 else "")
        print(f"| {artifact} | {entry['count']}/{entry['clips']} | {entry['rate']:.1%} | {low:.1%}-{high:.1%} | "
              f"{shown or '-'} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cmu", default=str(ROOT.parent / "shared" / "data" / "cmu"))
    parser.add_argument("--bandai", default=str(ROOT.parent / "shared" / "data" / "bandai"))
    parser.add_argument("--json", help="also write the tables here")
    args = parser.parse_args()
    from intergen_phys.audit.calibrate import (
        bandai_clips,
        false_alarms,
        leave_groups_out,
        per_clip_metrics,
        real_clips,
    )

    cmu = per_clip_metrics(real_clips(args.cmu), progress=True)
    bandai = per_clip_metrics(bandai_clips(args.bandai), progress=True)
    results = {
        "fit CMU, test Bandai": false_alarms(cmu, bandai),
        "fit Bandai, test CMU": false_alarms(bandai, cmu),
        "CMU, leave one subject out": leave_groups_out(cmu),
        "Bandai, leave one style out": leave_groups_out(bandai),
    }
    print(f"{len(cmu)} real CMU clips, {len(bandai)} real Bandai Namco clips")
    for title, result in results.items():
        table(title, result)
    worst = max(e["rate"] for r in results.values() for e in r.values())
    print(f"\nworst false-alarm rate in clips the thresholds never saw: {worst:.1%} (target <= 5 %)")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
