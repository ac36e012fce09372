"""What the audit detects: artifacts of graded sizes planted into real clips, the fraction flagged.

    python scripts/detection_power.py [--per-corpus 60] [--seed 0]

Real clips: CMU (singles and the real pairs of pairs/ and pairs30/) and Bandai Namco, up to
``--per-corpus`` of each (a seeded sample). Each artifact of ``audit.plant.PLANTERS`` (hover, a
sliding planted foot, a stretching bone, two real persons shifted into each other, jitter, a
one-frame teleport, feet that keep only part of their lift where the person travels) is planted
at each size into every clip its flag does not already fire on (and applies to), and the clip
audited with the shipped thresholds. Prints, per artifact and size, the fraction
detected by its own flag (and by any flag), with the exact 95 % interval. Target: >= 95 % at the
middle size.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def real_pairs(cmu: Path):
    from intergen_phys.formats.convert import bvh_to_clip

    for a, b, folder in (("18_01", "19_01", "pairs"), ("22_07", "23_07", "pairs30"), ("20_12", "21_12", "pairs30"),
                         ("22_16", "23_16", "pairs30")):
        files = [cmu / folder / f"{a}.bvh", cmu / folder / f"{b}.bvh"]
        if all(f.is_file() for f in files):
            yield f"{a}+{b}", bvh_to_clip(files)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cmu", default=str(ROOT.parent / "shared" / "data" / "cmu"))
    parser.add_argument("--bandai", default=str(ROOT.parent / "shared" / "data" / "bandai"))
    parser.add_argument("--per-corpus", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    from tqdm import tqdm

    from intergen_phys.audit.calibrate import bandai_clips, rate_interval, real_clips
    from intergen_phys.audit.plant import PLANTERS
    from intergen_phys.audit.runner import audit_clip
    from intergen_phys.formats.clip import Clip

    rng = np.random.default_rng(args.seed)
    corpora = []
    for clips in (list(real_clips(args.cmu)), list(bandai_clips(args.bandai))):
        pick = rng.permutation(len(clips))[: args.per_corpus]
        corpora += [(clips[i][0], clips[i][2]) for i in sorted(pick)]
    pairs = list(real_pairs(Path(args.cmu)))
    audited = {name: audit_clip(clip) for name, clip in corpora + pairs}
    base = {name: set(result.flags) for name, result in audited.items()}
    print(f"{len(corpora)} real clips ({args.per_corpus} per corpus at most), {len(pairs)} real pairs")
    print("| artifact | size | detected by its flag | 95 % interval | by any flag |")
    print("|---|---|---|---|---|")
    for label, planter in PLANTERS.items():
        pool = pairs if planter.pairs_only else corpora
        for size in planter.sizes:
            hits = anything = n = 0
            for k, (name, clip) in enumerate(tqdm(pool, desc=f"{label} {size:g}", leave=False)):
                if planter.artifact in base[name]:
                    continue  # already flagged: planting cannot show detection
                if planter.needs and audited[name].metrics.get(planter.needs) is None:
                    continue  # the flag does not apply (a glide needs a person who travels)
                planted = planter.plant(clip.joints.astype(np.float64), size, np.random.default_rng([args.seed, k]))
                flags = set(audit_clip(Clip(joints=planted, fps=clip.fps)).flags)
                n += 1
                hits += planter.artifact in flags
                anything += bool(flags - base[name])
            low, high = rate_interval(hits, n)
            rate = hits / n if n else 0.0
            print(f"| {label} ({planter.artifact}) | {size:g} {planter.unit} | {hits}/{n} = {rate:.0%} | "
                  f"{low:.0%}-{high:.0%} | {anything / n if n else 0:.0%} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
