"""Regression tests on artifact rates, for a user's own test suite.

    from intergen_phys.testing import check_artifact_rates

    def test_my_generator_does_not_float_more_than_before():
        check_artifact_rates("out/new_samples/", "baselines/report.json", artifacts=["float", "skate"])

:func:`check_artifact_rates` audits clips (or reads an audit report), compares every artifact
rate with the baseline by the gate's rule (:mod:`intergen_phys.audit.gate`: a rise larger than
``tolerance`` that is significant at ``alpha`` by Fisher's exact test) and raises
:class:`ArtifactRateError` (an ``AssertionError``, so pytest shows it as a failure) naming
each artifact that rose, by how much, and on which clips.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

from intergen_phys.audit.gate import (
    DEFAULT_GATE_ALPHA,
    DEFAULT_GATE_TOLERANCE,
    RateChange,
    Rates,
    baseline_rates,
    compare,
    is_report,
    report_rates,
)
from intergen_phys.errors import ParameterError
from intergen_phys.formats.clip import Clip


class ArtifactRateError(AssertionError):
    """Artifact rates rose above the baseline; ``changes`` holds every comparison."""

    def __init__(self, failed: list[RateChange], changes: list[RateChange]) -> None:
        self.failed, self.changes = failed, changes
        super().__init__("artifact rates rose above the baseline:\n  " + "\n  ".join(c.describe() for c in failed))


def _rates(source, what: str) -> Rates:
    """Rates of a report dict, a ``report.json`` path, clips, clip paths or folders (audited here)."""
    if is_report(source):
        return baseline_rates(source)
    items = [source] if isinstance(source, (str, Path, Clip)) else list(source)
    if not items:
        raise ParameterError(what, "holds no clips")
    from intergen_phys.audit.runner import audit_clip, run_audit, summarize

    if all(isinstance(item, Clip) for item in items):
        clips = {}
        for i, clip in enumerate(items):
            result = audit_clip(clip)
            clips[clip.source or f"clip{i}"] = {**result.metrics, "flags": result.flags}
        return report_rates({"clips": clips, "summary": summarize(clips)})
    return report_rates(run_audit(items, progress=False))


def check_artifact_rates(current: dict | str | Path | Clip | Iterable, baseline: dict | str | Path,
                         alpha: float = DEFAULT_GATE_ALPHA, tolerance: float = DEFAULT_GATE_TOLERANCE,
                         artifacts: Sequence[str] | None = None) -> list[RateChange]:
    """Compare ``current`` with ``baseline``; raise :class:`ArtifactRateError` when a rate rose.

    ``current``: an audit report (dict or ``report.json``), clips, or clip files / folders.
    ``baseline``: the same kinds, or ``"real"`` for the shipped real-capture baseline.
    ``artifacts`` limits the check (default: every artifact). Returns the comparisons.
    """
    changes = compare(_rates(current, "current"), _rates(baseline, "baseline"), alpha, tolerance)
    if artifacts is not None:
        unknown = sorted(set(artifacts) - {c.artifact for c in changes})
        if unknown:
            raise ParameterError("artifacts", f"unknown: {unknown}; known: {[c.artifact for c in changes]}")
        changes = [c for c in changes if c.artifact in artifacts]
    failed = [c for c in changes if c.failed]
    if failed:
        raise ArtifactRateError(failed, changes)
    return changes
