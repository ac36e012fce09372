"""The report page: one self-contained HTML file (``report.html``) that works offline.

The page inlines its style, its script, the vendored three.js bundle (``assets/web``, with its
licence) and its data: the report's clip table and, per clip, the payload of
:mod:`intergen_phys.page.payload` (read from the ``view/`` folders the audit wrote). Nothing is
fetched: a ``file://`` page may not load scripts beside it as modules, and a CI artifact is opened
from anywhere.
"""

from __future__ import annotations

import html
import json
import math
import re
from collections.abc import Iterable
from importlib import resources
from pathlib import Path

from intergen_phys.audit.baseline import reference
from intergen_phys.audit.items import file_stem
from intergen_phys.audit.runner import SUMMARY_METRICS
from intergen_phys.fileio import atomic_write_text
from intergen_phys.page.payload import VERSION
from intergen_phys.physics.metrics import ARTIFACTS, LOWER_IS_WORSE

#: Table columns after the clip, verdict and flags: the summary metrics, then the flagged metrics
#: the summary does not hold.
COLUMNS = tuple(dict.fromkeys((*SUMMARY_METRICS, *ARTIFACTS.values())))


def view_path(view_dir: str | Path, name: str) -> Path:
    """Where the payload of clip ``name`` lives (``/`` of a folder-relative name becomes ``__``)."""
    return Path(view_dir) / f"{file_stem(name)}.json"


def write_view(view_dir: str | Path, name: str, payload: dict) -> Path:
    path = view_path(view_dir, name)
    atomic_write_text(path, json.dumps(payload, separators=(",", ":")))
    return path


def read_views(names: Iterable[str], view_dirs: Iterable[str | Path]) -> dict[str, dict]:
    """The payloads of ``names`` found in ``view_dirs`` (first found wins); a clip without one
    (audited without the page, or a payload of another version) is left out: the page lists it
    without a player."""
    dirs = [Path(d) for d in view_dirs]
    views: dict[str, dict] = {}
    for name in names:
        for folder in dirs:
            path = view_path(folder, name)
            if not path.is_file():
                continue
            try:
                payload = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if isinstance(payload, dict) and payload.get("version") == VERSION and payload.get("name") == name:
                views[name] = payload
                break
    return views


def _gate(report: dict) -> dict | None:
    gate = report.get("gate")
    if not gate:
        return None
    failures = []
    for text in gate.get("failures", []):
        artifact = text.split(":", 1)[0].strip()
        clips = [n for n, m in report["clips"].items() if artifact in m.get("flags", [])]
        # The page links the flagged clips itself: the text's own list of names goes.
        failures.append({"artifact": artifact, "text": text.split("; flagged:", 1)[0], "clips": clips})
    return {"baseline": gate.get("baseline"), "failures": failures}


def _number(value):
    """A table value the page can hold: a finite number, else ``None`` (shown as "-")."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    return value


def page_data(report: dict, views: dict[str, dict], title: str) -> dict:
    """What the page's script reads: the table, the real-capture references, the gate, the payloads."""
    thresholds = report.get("params", {}).get("thresholds", {})
    # Every number a clip's entry holds: the summary and flagged metrics first, then the rest
    # (frames, fps, flights, stances, steps per metre, ...) by name.
    others = sorted({k for m in report["clips"].values() for k, v in m.items()
                     if k not in COLUMNS and _number(v) is not None})
    columns = [*COLUMNS, *others]
    clips = {name: {"verdict": m.get("verdict", ""), "flags": m.get("flags", []),
                    "values": {c: _number(m.get(c)) for c in columns}}
             for name, m in report["clips"].items()}
    refs = {}
    for column in columns:
        ref = reference(column)
        if ref:
            refs[column] = {"mean": ref["mean"], "p99": ref["p99"]}
    return {"title": title, "columns": columns, "reference": refs, "thresholds": thresholds,
            "flagged_metric": dict(ARTIFACTS), "lower_is_worse": sorted(LOWER_IS_WORSE),
            "clips": clips, "bad": report.get("bad", {}), "partial": bool(report.get("partial")),
            "gate": _gate(report), "views": views}


def _asset(name: str) -> str:
    return resources.files("intergen_phys").joinpath("assets", "web", name).read_text(encoding="utf-8")


def _script_safe(text: str, name: str) -> str:
    """Our own script ``name``, checked to hold nothing that ends or escapes its ``<script>`` element."""
    lowered = text.lower()
    if "</script" in lowered or "<!--" in lowered:
        raise ValueError(f"{name} holds '</script' or '<!--': it cannot be inlined as it is")
    return text


def _json_in_script(data: dict) -> str:
    """JSON that no string in it can break out of the ``<script>`` element: ``<``, ``>`` and ``&``
    written as JSON escapes (the parsed data is unchanged)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def report_page(report: dict, views: dict[str, dict], title: str = "Physics audit") -> str:
    """The page's HTML (one string)."""
    parts = {"STYLE": _asset("page.css"), "THREE": _script_safe(_asset("three.bundle.min.js"), "three.bundle.min.js"),
             "APP": _script_safe(_asset("page.js"), "page.js"),
             "DATA": _json_in_script(page_data(report, views, title)), "TITLE": html.escape(title)}
    # One pass over the template: what is put in is not searched again.
    return re.sub(r"/\*(STYLE|THREE|APP|DATA|TITLE)\*/", lambda m: parts[m.group(1)], _asset("page.html"))


def write_report_page(report: dict, path: str | Path, view_dirs: Iterable[str | Path],
                      title: str = "Physics audit") -> Path:
    """``report_page`` of ``report`` with the payloads in ``view_dirs``, written atomically to ``path``."""
    path = Path(path)
    views = read_views(report["clips"], view_dirs)
    atomic_write_text(path, report_page(report, views, title))
    return path
