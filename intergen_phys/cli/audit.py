"""``intergen-phys audit``: physics audit of many clips, with a report and a regression gate."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from intergen_phys.cli.common import (
    EXIT_GATE,
    EXIT_OK,
    EXIT_PARTIAL,
    add_force_option,
    check_output_folder,
    refuse_existing,
    report_bad_items,
    wrote,
)
from intergen_phys.errors import IntergenPhysError
from intergen_phys.page import VIEW_FOLDER


def register(sub) -> None:
    p = sub.add_parser("audit", help="physics audit of clips, BVH pairs or InterHuman pairs; "
                                     "`audit merge REPORT...` merges sharded reports")
    p.add_argument("paths", nargs="*", help="clips (.npz), folders (their clips and BVH files: NAME_p1.bvh with "
                                            "NAME_p2.bvh as a pair, others alone), BVH files (in pairs), InterHuman "
                                            "person1 .npy; or `merge` and the shards' report.json files (or their "
                                            "folders)")
    p.add_argument("--out", help="folder for report.json, report.csv, report.md (and plots/); with --resume, "
                                 "default the resumed report's folder")
    p.add_argument("--resume", metavar="REPORT",
                   help="finish an interrupted audit: REPORT is its folder or report.json; its clips are kept, the "
                        "rest of its inputs (or the PATHS given) audited")
    p.add_argument("--workers", type=int, default=1,
                   help="parallel processes (default 1; at most the cores this process may use), one thread each")
    p.add_argument("--shard", help="K/N: audit the K-th of N interleaved shards (sorted by name)")
    p.add_argument("--gate", metavar="BASELINE",
                   help="a baseline audit (its report.json or folder), or 'real' for the shipped real-capture "
                        "baseline: exit 3 when an artifact rate rises significantly above it")
    p.add_argument("--gate-alpha", type=float, default=0.05,
                   help="significance level of a rise (one-sided Fisher exact test; default 0.05)")
    p.add_argument("--gate-tolerance", type=float, default=0.0,
                   help="rise of a rate allowed even when significant (default 0)")
    p.add_argument("--plots", action="store_true", help="write a PNG per clip to OUT/plots/")
    p.add_argument("--no-html", action="store_true",
                   help="skip OUT/report.html (the page: clip table, a 3D player of each clip, traces) and the "
                        "per-clip data it is made of (OUT/view/)")
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="run the clips as Ray tasks: alone, on a Ray instance started here with --workers CPUs; "
                        "with an address (auto, ray://host:10001, host:6379), on that cluster (the ray extra)")
    add_force_option(p)
    p.set_defaults(func=audit)


def audit(args: argparse.Namespace) -> int:
    from intergen_phys.audit import gate, parse_shard, run_audit, write_report
    from intergen_phys.audit.gate import baseline_rates, check_options, read_report
    from intergen_phys.audit.runner import AuditInterrupted
    from intergen_phys.threads import at_most_usable_cores

    shard = parse_shard(args.shard)
    if args.workers < 1:
        raise IntergenPhysError(f"--workers must be >= 1, got {args.workers}")
    if not args.ray:  # a Ray cluster's CPUs are not this machine's
        args.workers = at_most_usable_cores(args.workers, "--workers")
    resumed = None
    if args.resume:
        resumed = read_report(args.resume, "report to resume")
        if not resumed.get("partial"):
            print(f"notice: {args.resume} is a complete report; only inputs it does not hold are audited",
                  file=sys.stderr)
        args.paths = args.paths or resumed.get("inputs") or []
        if args.out is None:
            given = Path(args.resume)
            args.out = str(given.parent if given.suffix == ".json" else given)
    if not args.paths:
        raise IntergenPhysError("give the clips or folders to audit (or --resume REPORT)")
    if args.out is None:
        raise IntergenPhysError("--out is required: the folder for report.json, report.csv and report.md")
    out = check_output_folder(args.out)
    if resumed is None:
        refuse_existing([out / "report.json", *([] if args.no_html else [out / "report.html"])], args.force)
    check_options(args.gate_alpha, args.gate_tolerance)
    baseline = baseline_rates(args.gate) if args.gate else None  # a bad baseline fails before the audit runs
    if args.paths[0] == "merge" and not Path("merge").exists():
        from intergen_phys.audit.merge import merge_report_files

        if args.shard or args.workers != 1 or args.plots or args.ray:
            raise IntergenPhysError("audit merge takes reports: --shard, --workers, --plots and --ray go with an "
                                    "audit")
        report = merge_report_files(args.paths[1:])
        view_dirs = [(Path(p) if Path(p).is_dir() else Path(p).parent) / VIEW_FOLDER for p in args.paths[1:]]
    else:
        try:
            report = run_audit(args.paths, workers=args.workers, shard=shard,
                               plot_dir=out / "plots" if args.plots else None, ray_address=args.ray, resume=resumed,
                               view_dir=None if args.no_html else out / VIEW_FOLDER)
            view_dirs = [out / VIEW_FOLDER]
        except AuditInterrupted as stopped:
            partial = stopped.report
            if partial["clips"]:
                for path in write_report(partial, out, None if args.no_html else [out / VIEW_FOLDER]):
                    wrote(path, "partial")
                print(f"interrupted after {len(partial['clips'])} clip(s), "
                      f"{len(partial['partial']['remaining'])} left: finish with intergen-phys audit --resume {out}",
                      file=sys.stderr)
            raise KeyboardInterrupt from None
    report_bad_items(report["bad"], len(report["clips"]), args.paths, "audited")
    for name, entry in report["clips"].items():
        for warning in entry.get("warnings", []):
            print(f"warning {name}: {warning}", file=sys.stderr)
    failures = gate(report, baseline, args.gate_tolerance, args.gate_alpha) if baseline is not None else []
    report["gate"] = {"baseline": args.gate, "failures": failures} if args.gate else None
    files = write_report(report, out, None if args.no_html else view_dirs)
    if args.plots:
        files += sorted((out / "plots").glob("*.png"))
    rates = report["summary"]["artifact_rates"]
    print(f"audited {len(report['clips'])} clips ({len(report['bad'])} bad): "
          + ", ".join(f"{k} {v:.2f}" for k, v in rates.items()))
    for path in files:
        print(f"  {path}")
    for failure in failures:
        print(f"gate failed: {failure}", file=sys.stderr)
    if failures:
        return EXIT_GATE
    return EXIT_PARTIAL if report["bad"] else EXIT_OK

