"""The audit report: ``report.json``, ``report.csv`` and ``report.md``."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from intergen_phys.audit.baseline import ratio_to_real, reference
from intergen_phys.audit.runner import SUMMARY_METRICS
from intergen_phys.fileio import atomic_write_text
from intergen_phys.physics.metrics import ARTIFACTS

CSV_METRICS = ("frames", "fps", "persons") + SUMMARY_METRICS


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def report_markdown(report: dict) -> str:
    s = report["summary"]
    thresholds = report["params"]["thresholds"]
    lines = ["# Physics audit", "", f"{s['clips']} clips audited, {len(report['bad'])} bad items. Flags compare each "
             "clip with thresholds derived from real motion capture (`scripts/real_baseline.py`).", ""]
    if report.get("partial"):
        remaining = report["partial"]["remaining"]
        lines += [f"**Partial report**: interrupted with {len(remaining)} clip(s) not audited; "
                  "`intergen-phys audit --resume REPORT_FOLDER` audits them and completes this report.", ""]
    lines += ["## Verdicts", ""]
    lines += [f"- `{name}`: {m.get('verdict', ', '.join(m['flags']) or 'clean')}"
              for name, m in report["clips"].items()]
    lines += ["", "## Artifact rates (fraction of clips flagged)", "",
              "| artifact | judged on | threshold | rate | clips |", "|---|---|---|---|---|"]
    counts = s.get("artifact_counts", {})
    for artifact, rate in s["artifact_rates"].items():
        metric = ARTIFACTS.get(artifact, "-")
        lines.append(f"| {artifact} | {metric} | {_fmt(thresholds.get(metric))} | {rate:.3f} | "
                     f"{counts.get(artifact, round(rate * s['clips']))}/{s['clips']} |")
    lines += ["", "## Metrics beside real capture", "",
              "Real capture: the CMU trials of the shipped baseline, per clip (mean / 99th percentile over clips).", "",
              "| metric | mean over these clips | real mean | real p99 | ratio to real mean |", "|---|---|---|---|---|"]
    for key in SUMMARY_METRICS:
        ref = reference(key)
        mean = s.get(f"mean_{key}")
        real = (_fmt(ref["mean"]), _fmt(ref["p99"])) if ref else ("-", "-")
        lines.append(f"| {key} | {_fmt(mean)} | {real[0]} | {real[1]} | {_fmt(ratio_to_real(mean, key))} |")
    cols = ("penetration_max_m", "penetration_frame_ratio", "collision_rate", "min_distance_m", "ground_penetrate_mm",
            "float_mm", "float_unsupported_mm", "skate_mm", "skate_ratio", "skate_load_relative", "phys_err_mm",
            "bone_length_std_max_mm", "jitter", "contact_frame_ratio")
    lines += ["", "## Clips", "", "| clip | " + " | ".join(cols) + " | flags |", "|---" * (len(cols) + 2) + "|"]
    for name, m in report["clips"].items():
        lines.append(f"| {name} | " + " | ".join(_fmt(m.get(c)) for c in cols) + f" | {', '.join(m['flags']) or '-'} |")
    projected = {n: m["projection"] for n, m in report["clips"].items() if "projection" in m}
    if projected:
        lines += ["", "## Projection diagnostics (from the clips' meta)", "",
                  "| clip | steps | strength | penetration before -> after (m) | mean displacement (m) |",
                  "|---|---|---|---|---|"]
        for name, p in projected.items():
            steps = p.get("steps", [])
            before = max((st.get("penetration_before_m", 0.0) for st in steps), default=0.0)
            after = max((st.get("penetration_after_m", 0.0) for st in steps), default=0.0)
            disp = np.mean([st.get("mean_displacement_m", 0.0) for st in steps]) if steps else 0.0
            strength = p.get("strength", "kinematic")
            if fallbacks := sum(bool(st.get("simulation_unstable")) for st in steps):
                strength += f" (unstable, kinematic at {fallbacks} step(s))"
            lines.append(f"| {name} | {len(steps)} | {strength} | {before:.4f} -> {after:.4f} | {disp:.4f} |")
    if report.get("gate"):
        failures = report["gate"]["failures"]
        lines += ["", "## Gate", "", f"Baseline `{report['gate']['baseline']}`: "
                  + ("passed." if not failures else f"{len(failures)} artifact rate(s) rose:"), ""]
        lines += [f"- {f}" for f in failures]
    warned = {n: m["warnings"] for n, m in report["clips"].items() if m.get("warnings")}
    if warned:
        lines += ["", "## Warnings (audited, but check the data)", ""]
        lines += [f"- `{name}`: {w}" for name, warnings in warned.items() for w in warnings]
    if report["bad"]:
        lines += ["", "## Bad items", ""] + [f"- `{k}`: {v}" for k, v in report["bad"].items()]
    return "\n".join(lines) + "\n"


def report_csv(report: dict) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["clip", "source", *CSV_METRICS, "flags"])
    for name, m in report["clips"].items():
        writer.writerow([name, ";".join(m.get("source") or []), *(m.get(k) for k in CSV_METRICS),
                         ";".join(m["flags"])])
    return buf.getvalue()


def write_report(report: dict, out: str | Path, views: Sequence[str | Path] | None = None,
                 title: str = "Physics audit") -> list[Path]:
    """``report.json``, ``report.csv`` and ``report.md`` in ``out`` (each written atomically), and
    ``report.html`` (:mod:`intergen_phys.page`, titled ``title``) from the clips' page payloads in
    the ``views`` folders when given."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"report.json": json.dumps(report, indent=1, default=_json_default) + "\n",
             "report.csv": report_csv(report), "report.md": report_markdown(report)}
    for name, text in files.items():
        atomic_write_text(out / name, text)
    written = [out / n for n in files]
    if views is not None:
        from intergen_phys.page.html import write_report_page

        written.append(write_report_page(report, out / "report.html", views, title))
    return written


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
