"""Merging the reports of sharded audits (``--shard K/N``, as a SLURM array runs them) into the
report one unsharded run would have written (``intergen-phys audit merge REPORT... --out DIR``).

The shards must share their parameters (thresholds included) and cover disjoint clips; the
merged report has every clip and bad item, sorted by name, the summary recomputed from the
clips, and no shard.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from intergen_phys.audit.gate import read_report
from intergen_phys.audit.runner import summarize
from intergen_phys.errors import IntergenPhysError


def merge_reports(reports: Sequence[dict], sources: Sequence[str] | None = None) -> dict:
    """One report from shard reports (dicts as :func:`~intergen_phys.audit.run_audit` returns)."""
    if not reports:
        raise IntergenPhysError("nothing to merge: give the shards' report.json files")
    sources = list(sources or [f"report {i + 1}" for i in range(len(reports))])
    params = reports[0]["params"]
    clips: dict[str, dict] = {}
    bad: dict[str, str] = {}
    owner: dict[str, str] = {}
    for report, source in zip(reports, sources):
        if json.dumps(report["params"], sort_keys=True) != json.dumps(params, sort_keys=True):
            raise IntergenPhysError(f"was audited with other parameters than {sources[0]} (thresholds, "
                                    "tolerances): shards of one audit share them", source)
        for table, target in ((report["clips"], clips), (report.get("bad", {}), bad)):
            for name, entry in table.items():
                if target is bad and bad.get(name) == entry:
                    continue  # a path that could not be read at all is reported by every shard
                if name in owner:
                    raise IntergenPhysError(f"clip {name!r} is also in {owner[name]}: shards of one audit are "
                                            "disjoint (the same shard given twice?)", source)
                owner[name] = source
                target[name] = entry
    clips = dict(sorted(clips.items()))
    merged = {"clips": clips, "bad": dict(sorted(bad.items())), "summary": summarize(clips), "params": params,
              "shard": None}
    inputs = list(dict.fromkeys(i for report in reports for i in report.get("inputs", [])))
    if inputs:  # shards of one audit name the same inputs
        merged["inputs"] = inputs
    return merged


def merge_report_files(paths: Sequence[str | Path]) -> dict:
    """:func:`merge_reports` of ``report.json`` files (or the folders holding them)."""
    files = [Path(p) / "report.json" if Path(p).is_dir() else Path(p) for p in paths]
    return merge_reports([read_report(f) for f in files], [str(f) for f in files])
