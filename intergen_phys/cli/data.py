"""``intergen-phys data build-cmu``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from intergen_phys.cli.common import (
    EXIT_OK,
    EXIT_PARTIAL,
    add_force_option,
    check_output_folder,
    positive,
    refuse_existing,
)
from intergen_phys.errors import IntergenPhysError


def register(sub) -> None:
    p = sub.add_parser("data", help="dataset preparation")
    data_sub = p.add_subparsers(dest="data_command", required=True)
    q = data_sub.add_parser("build-cmu", help="write ../shared/data/cmu in the InterHuman layout")
    q.add_argument("cmu_dir")
    q.add_argument("--out", required=True)
    q.add_argument("--partners", type=int, default=2, help="independent composed partners per motion (default 2)")
    q.add_argument("--families", default="all",
                   help="interaction families, comma-separated, 'all' (default) or 'none': approach_one, "
                        "approach_both, pass, side_by_side, run_side, stand_face")
    q.add_argument("--seed", type=int, default=0)
    add_force_option(q)
    q.set_defaults(func=build_cmu)


def build_cmu(args: argparse.Namespace) -> int:
    from intergen_phys.data.cmu_build import build_cmu as build
    from intergen_phys.data.families import MAKERS

    out = check_output_folder(args.out)
    refuse_existing([out / "motions_processed", out / "annots", out / "split"], args.force)
    positive("partners", args.partners, strict=False)
    if not Path(args.cmu_dir).is_dir():
        raise IntergenPhysError("no such CMU folder", args.cmu_dir)

    chosen = [f.strip() for f in args.families.split(",") if f.strip() and f.strip() != "none"]
    families = tuple(MAKERS) if args.families == "all" else tuple(chosen)
    result = build(args.cmu_dir, args.out, partners_per_trial=args.partners, seed=args.seed, families=families)
    print(f"wrote {result.out}: {len(result.real)} real two-person capture(s), {len(result.composed)} composed pairs")
    for name, why in result.bad:
        print(f"skipped {name}: {why}", file=sys.stderr)
    return EXIT_PARTIAL if result.bad else EXIT_OK
