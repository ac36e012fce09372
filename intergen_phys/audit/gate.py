"""The regression gate: artifact rates compared with a baseline, with a statistical margin.

An artifact rate is a count of flagged clips out of a number of clips, so a rise from 2 of 20
to 3 of 20 is what noise does. The gate fails an artifact only when both hold:

* the rise is larger than ``tolerance`` (absolute, in rate; default 0), and
* it is significant: Fisher's exact test (one-sided, "the current set has the artifact more
  often than the baseline") gives ``p < alpha`` (default 0.05).

So 0 of 20 -> 1 of 20 passes (p = 0.5) and 0 of 20 -> 5 of 20 fails (p = 0.024). Each failure
says which artifact rose, from what to what, its p-value and on which clips.

Baselines are audit reports (``report.json``, or the dict) or the shipped real-capture
baseline (:func:`real_capture_rates`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from intergen_phys.errors import IntergenPhysError, ParameterError

DEFAULT_GATE_TOLERANCE = 0.0   # absolute rise in an artifact rate that is allowed
DEFAULT_GATE_ALPHA = 0.05      # significance level of the rise


@dataclass(frozen=True)
class Rates:
    """Per artifact: how many clips are flagged, of how many, and which."""

    clips: int
    counts: dict[str, int]
    flagged: dict[str, list[str]]

    def rate(self, artifact: str) -> float:
        return self.counts.get(artifact, 0) / self.clips if self.clips else 0.0


@dataclass(frozen=True)
class RateChange:
    artifact: str
    current: int
    current_clips: int
    baseline: int
    baseline_clips: int
    p_value: float
    failed: bool
    clips: list[str]

    @property
    def rise(self) -> float:
        return self.current / max(self.current_clips, 1) - self.baseline / max(self.baseline_clips, 1)

    def describe(self) -> str:
        names = ", ".join(self.clips[:8]) + (f" (+{len(self.clips) - 8} more)" if len(self.clips) > 8 else "")
        current_rate = self.current / max(self.current_clips, 1)
        return (f"{self.artifact}: {current_rate:.3f} ({self.current}/{self.current_clips} "
                f"clips) vs baseline {self.baseline / max(self.baseline_clips, 1):.3f} ({self.baseline}/"
                f"{self.baseline_clips}), {self.rise:+.3f}, p = {self.p_value:.3g}; flagged: {names or '-'}")


def report_rates(report: dict) -> Rates:
    """The artifact counts of an audit report (reports without counts: from the rates)."""
    summary, clips = report["summary"], report.get("clips", {})
    n = int(summary["clips"])
    flagged = {a: sorted(name for name, c in clips.items() if a in c.get("flags", ()))
               for a in summary["artifact_rates"]}
    counts = summary.get("artifact_counts") or {a: round(r * n) for a, r in summary["artifact_rates"].items()}
    return Rates(n, {a: int(c) for a, c in counts.items()}, flagged)


def real_capture_rates(baseline: dict | None = None) -> Rates:
    """The shipped real-capture baseline as rates (its clips flagged by its own thresholds)."""
    from intergen_phys.physics.metrics import shipped_baseline

    baseline = baseline or shipped_baseline()
    flagged = {a: list(names) for a, names in baseline["real_clips_flagged"].items()}
    return Rates(int(baseline["clips"]), {a: len(v) for a, v in flagged.items()}, flagged)


def read_report(path: str | Path, what: str = "baseline report") -> dict:
    """An audit report from ``report.json`` (or the report folder holding it); one clear error,
    naming it as ``what``, when it is missing or not a report."""
    path = Path(path)
    if path.is_dir():
        if not (path / "report.json").is_file():
            raise IntergenPhysError("folder holds no report.json (an audit report folder is expected)", path)
        path = path / "report.json"
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
        report["summary"]["artifact_rates"], report["summary"]["clips"]
    except FileNotFoundError:
        raise IntergenPhysError(f"{what} not found", path) from None
    except IsADirectoryError:
        raise IntergenPhysError("is a folder, not a report.json", path) from None
    except (json.JSONDecodeError, KeyError, TypeError, UnicodeDecodeError) as err:
        raise IntergenPhysError(f"not an audit report (no summary.artifact_rates): {err}", path) from None
    return report


def check_options(alpha: float, tolerance: float) -> None:
    """The gate's significance level in (0, 1) and tolerated rise in [0, 1)."""
    if not 0 < alpha < 1:
        raise ParameterError("alpha", f"must be in (0, 1), got {alpha}")
    if not 0 <= tolerance < 1:
        raise ParameterError("tolerance", f"must be in [0, 1), got {tolerance}")


def compare(current: Rates, baseline: Rates, alpha: float = DEFAULT_GATE_ALPHA,
            tolerance: float = DEFAULT_GATE_TOLERANCE) -> list[RateChange]:
    """Every artifact of ``current`` against ``baseline`` (see the module docstring)."""
    check_options(alpha, tolerance)
    # imported here: scipy.stats takes 1.4 s to import, and every audit (each of its worker
    # processes too) imports this module, while only a gated audit compares rates
    from scipy.stats import fisher_exact

    changes = []
    for artifact, count in current.counts.items():
        base = baseline.counts.get(artifact, 0)
        table = [[count, current.clips - count], [base, baseline.clips - base]]
        p_value = float(fisher_exact(table, alternative="greater")[1]) if current.clips and baseline.clips else 1.0
        change = RateChange(artifact, count, current.clips, base, baseline.clips, p_value, False,
                            current.flagged.get(artifact, []))
        failed = change.rise > tolerance and p_value < alpha
        changes.append(RateChange(**{**change.__dict__, "failed": failed}))
    return changes


#: The name of the shipped real-capture baseline wherever a baseline is asked for.
REAL = "real"


def _names_real(source) -> bool:
    return isinstance(source, str) and source == REAL and not Path(source).exists()


def is_report(source) -> bool:
    """Whether ``source`` names a baseline rather than clips: a report dict, ``"real"``, a
    ``report.json`` path or a folder holding one."""
    if isinstance(source, dict) or _names_real(source):
        return True
    if not isinstance(source, (str, Path)):
        return False
    return Path(source).suffix == ".json" or (Path(source) / "report.json").is_file()


def baseline_rates(baseline: dict | str | Path) -> Rates:
    """The rates of a baseline: an audit report (a dict, its ``report.json`` or its folder) or
    ``"real"``, the shipped real-capture baseline. The CLI's ``--gate`` and the Python gates read
    baselines through this one function."""
    if isinstance(baseline, dict):
        return report_rates(baseline)
    if _names_real(baseline):
        return real_capture_rates()
    return report_rates(read_report(baseline))


def gate(report: dict, baseline: dict | str | Path | Rates, tolerance: float = DEFAULT_GATE_TOLERANCE,
         alpha: float = DEFAULT_GATE_ALPHA) -> list[str]:
    """The failures (one line each) of ``report`` against a baseline (see :func:`baseline_rates`)."""
    rates = baseline if isinstance(baseline, Rates) else baseline_rates(baseline)
    changes = compare(report_rates(report), rates, alpha, tolerance)
    return [c.describe() for c in changes if c.failed]


def aa_pass_rate(flags: dict[str, list[str]], clips: Sequence[str], splits: int = 200,
                 alpha: float = DEFAULT_GATE_ALPHA, tolerance: float = DEFAULT_GATE_TOLERANCE,
                 seed: int = 0) -> tuple[float, dict[str, int]]:
    """The gate's false alarms measured by an A/A test: ``splits`` random splits of ``clips`` into
    two disjoint halves of one population (real capture), each half gated against the other
    (:func:`compare`, both directions). Returns the fraction of splits with no failure and, per
    artifact, how many splits it failed. ``flags``: artifact -> the clips it flags.

    Both halves come from one population, so every failure is a false alarm: at ``alpha`` a
    one-sided test on each of the artifacts should pass most splits (Fisher's exact test is
    conservative).
    """
    import numpy as np

    names = list(clips)
    if len(names) < 4:
        raise ParameterError("clips", f"an A/A test needs at least 4 clips, got {len(names)}")
    rng = np.random.default_rng(seed)
    failed_by: dict[str, int] = {a: 0 for a in flags}
    passed = 0
    for _ in range(splits):
        order = rng.permutation(len(names))
        halves = [{names[i] for i in order[: len(names) // 2]}, {names[i] for i in order[len(names) // 2:]}]
        rates = [Rates(len(h), {a: sum(c in h for c in v) for a, v in flags.items()},
                       {a: sorted(c for c in v if c in h) for a, v in flags.items()}) for h in halves]
        failures = {c.artifact for first, second in ((0, 1), (1, 0))
                    for c in compare(rates[first], rates[second], alpha, tolerance) if c.failed}
        for artifact in failures:
            failed_by[artifact] += 1
        passed += not failures
    return passed / splits, failed_by
