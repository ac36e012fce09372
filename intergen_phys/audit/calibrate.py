"""Calibration on real capture: the real clips of a CMU folder, their metric distributions and the
flag thresholds derived from them.

:func:`build_baseline` audits every real clip of a CMU folder (``../shared/data/cmu``: the
single-person trials and the real two-person captures), collects each metric's distribution
over clips (overall and per activity, the activity read from the CMU index's description)
and derives every flag's threshold by one documented rule (:data:`THRESHOLD_RULES`). The
derived statistics (never the motion) ship as ``intergen_phys/assets/real_baseline.json``;
``scripts/real_baseline.py`` rebuilds them; :mod:`.baseline` reads them for reports.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from intergen_phys.errors import DatasetError
from intergen_phys.formats.clip import Clip
from intergen_phys.physics.metrics import ARTIFACTS, MetricParams, beyond

#: Metrics whose real-capture distribution the baseline records (flagged ones included).
BASELINE_METRICS = (
    "penetration_frame_ratio", "collision_rate", "penetration_sum_m", "penetration_max_m", "separation_depth_max_m",
    "contact_frame_ratio",
    "ground_penetrate_mm", "float_mm", "float_unsupported_mm", "skate_mm", "skate_ratio", "skate_load_mps",
    "skate_load_relative", "stance_drift_mps", "phys_err_mm", "bone_length_std_max_mm", "bone_length_std_mean_mm",
    "jitter", "jitter_relative", "pelvis_accel_max", "lowest_point_median_mm", "swing_clearance_m", "steps_per_m",
)


@dataclass(frozen=True)
class ThresholdRule:
    """``threshold = max(floor, margin * quantile(real values, q))``: above what real capture
    shows (``q``, ``margin``), and never below a physical tolerance (``floor``). For a metric
    where less is worse (:data:`~intergen_phys.physics.metrics.LOWER_IS_WORSE`) the rule is
    mirrored: ``min(floor, margin * quantile)`` with ``margin < 1``, below what real capture
    shows and never above ``floor``. Clips where the metric does not apply (``None``) are left
    out of the quantile."""

    q: float
    margin: float
    floor: float
    why: str
    lower_is_worse: bool = False

    def apply(self, values: np.ndarray) -> float:
        values = np.array([v for v in values if v is not None], dtype=float)
        if not values.size:
            return float(self.floor)
        scaled = self.margin * np.quantile(values, self.q)
        return float(min(self.floor, scaled) if self.lower_is_worse else max(self.floor, scaled))


#: One rule per flagged metric. The physically judged ones are zero on clean capture: any
#: unexplained flight worth more than 1 mm is a flag, and the real clips above it really float
#: (walking over obstacles with no single floor, hanging from a bar, a file whose time base makes
#: its jump non-ballistic, dropout frames). Load-bearing slip relative to speed and ground
#: penetration sit a margin above the real 99th percentile; jitter (acceleration per speed), the
#: pelvis' peak acceleration and the median lowest point a margin above the 95th or 90th (the
#: clips beyond them are the broken and the uneven-terrain files); bone drift 1.5 times
#: above the 95th and at least 5 mm (two real files really change their bone lengths by more; the
#: two-person captures, with their occluded markers, reach 3.3 mm). Person-person penetration: any
#: frame deeper than the 1 cm tolerance is a flag, and the four real pairs (handshake, hand on
#: shoulder, low-five, jumping jacks side by side) have none. A glide: swings that lift the toe
#: less than 0.6 x the lowest real clips' (1st percentile), never more than 5 cm.
THRESHOLD_RULES: dict[str, ThresholdRule] = {
    "penetration_frame_ratio": ThresholdRule(1.0, 1.0, 0.0, "any frame with a pair deeper than 1 cm"),
    "ground_penetrate_mm": ThresholdRule(0.99, 1.5, 2.0, "1.5 x the real 99th percentile, at least 2 mm"),
    "float_unsupported_mm": ThresholdRule(0.5, 1.0, 1.0, "unexplained flight worth more than 1 mm on average"),
    "skate_load_relative": ThresholdRule(0.99, 1.25, 0.3, "1.25 x the real 99th percentile, at least 0.3"),
    "stance_drift_mps": ThresholdRule(0.95, 1.25, 0.06, "1.25 x the real 95th percentile, at least 6 cm/s"),
    "bone_length_std_max_mm": ThresholdRule(0.95, 1.5, 5.0, "1.5 x the real 95th percentile, at least 5 mm"),
    "jitter_relative": ThresholdRule(0.95, 1.5, 1.0, "1.5 x the real 95th percentile"),
    "pelvis_accel_max": ThresholdRule(0.95, 1.5, 20.0, "1.5 x the real 95th percentile, at least 20 m/s^2"),
    "lowest_point_median_mm": ThresholdRule(0.9, 1.5, 30.0, "1.5 x the real 90th percentile, at least 30 mm"),
    "swing_clearance_m": ThresholdRule(0.01, 0.6, 0.05, "0.6 x the real 1st percentile, at most 5 cm",
                                       lower_is_worse=True),
}

#: Activities by the words of the CMU description, first match wins.
ACTIVITIES = (("uneven terrain", "uneven"), ("grab", "reach"), ("shake hands", "pair"), ("shoulder", "pair"),
              ("five", "pair"), ("jump", "jump"),
              ("run", "run"), ("jog", "run"), ("walk", "walk"))


def activity_of(description: str) -> str:
    text = description.lower()
    return next((name for words, name in ACTIVITIES if words in text), "other")


def real_clips(cmu_dir: str | Path) -> Iterator[tuple[str, str, Clip]]:
    """``(name, activity, clip)`` for every real clip of a CMU folder: each single trial and each
    real two-person capture (``two_person_trials.tsv`` rows whose files are present in ``pairs/``
    (120 fps) or ``pairs30/`` (30 fps))."""
    import csv

    from intergen_phys.data.cmu_build import clean_description, read_index
    from intergen_phys.formats.convert import bvh_to_clip

    cmu_dir = Path(cmu_dir)
    if not (cmu_dir / "single").is_dir():
        raise DatasetError("not a CMU folder: no single/ trials", cmu_dir)
    index = read_index(cmu_dir / "cmu-mocap-index.csv")
    for path in sorted((cmu_dir / "single").glob("*.bvh")):
        yield path.stem, activity_of(index.get(path.stem, "")), bvh_to_clip([path])
    tsv = cmu_dir / "two_person_trials.tsv"
    rows = list(csv.DictReader(tsv.open(encoding="utf-8"), delimiter="\t")) if tsv.is_file() else []
    for row in rows:
        for folder in ("pairs", "pairs30"):
            files = [cmu_dir / folder / f"{row[k]}.bvh" for k in ("file_A", "file_B")]
            if all(f.is_file() for f in files):
                name = f"{row['file_A']}+{row['file_B']}"
                yield name, activity_of(clean_description(row["description_A"])), bvh_to_clip(files)
                break


def bandai_clips(folder: str | Path) -> Iterator[tuple[str, str, Clip]]:
    """``(name, content, clip)`` for every BVH of a Bandai Namco Research folder
    (``dataset-1_{content}_{style}_{id}.bvh``; ``../shared/data/bandai``)."""
    from intergen_phys.formats.convert import bvh_to_clip

    files = sorted(Path(folder).glob("*.bvh"))
    if not files:
        raise DatasetError("no BVH files (a Bandai Namco Research folder is expected)", folder)
    for path in files:
        parts = path.stem.split("_")
        yield path.stem, parts[1] if len(parts) > 2 else "other", bvh_to_clip([path])


def group_of(name: str) -> str:
    """The group a real clip is left out with: the CMU subject (``02`` of ``02_01``, the pair's
    first subject) or the Bandai style (``happy`` of ``dataset-1_walk_happy_001``)."""
    parts = name.split("_")
    return parts[2] if name.startswith("dataset-") and len(parts) > 3 else parts[0]


def per_clip_metrics(clips: Iterator[tuple[str, str, Clip]], progress: bool = False) -> dict[str, dict]:
    """Every clip audited without thresholds: ``{name: {"activity", metric: value, ...}}`` for
    :data:`BASELINE_METRICS`."""
    from tqdm import tqdm

    from intergen_phys.audit.runner import audit_clip  # the audit itself, as every clip gets it

    unflagged = MetricParams(thresholds={})
    out: dict[str, dict] = {}
    for name, activity, clip in tqdm(list(clips), desc="real clips", disable=not progress):
        metrics = audit_clip(clip, unflagged).metrics
        out[name] = {"activity": activity, **{k: metrics[k] for k in BASELINE_METRICS}}
    return out


def fit_thresholds(per_clip: dict[str, dict]) -> dict[str, float]:
    """Each flag's threshold by its rule (:data:`THRESHOLD_RULES`) from these clips' metrics."""
    return {metric: round(rule.apply(np.array([c[metric] for c in per_clip.values()])), 6)
            for metric, rule in THRESHOLD_RULES.items()}


def flagged_clips(per_clip: dict[str, dict], thresholds: dict[str, float]) -> dict[str, list[str]]:
    """Artifact -> the clips its threshold flags."""
    return {artifact: sorted(n for n, c in per_clip.items() if beyond(metric, c.get(metric), thresholds[metric]))
            for artifact, metric in ARTIFACTS.items() if metric in thresholds}


def rate_interval(count: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a rate ``count / n``."""
    from scipy.stats import binomtest

    if n == 0:
        return 0.0, 1.0
    interval = binomtest(count, n).proportion_ci(confidence, method="exact")
    return float(interval.low), float(interval.high)


def false_alarms(fit_on: dict[str, dict], test_on: dict[str, dict]) -> dict[str, dict]:
    """Thresholds fitted on ``fit_on``, applied to clips they never saw (``test_on``): per artifact
    the clips flagged, the rate and its 95 % interval (all real capture: every flag is false)."""
    flagged = flagged_clips(test_on, fit_thresholds(fit_on))
    n = len(test_on)
    return {a: {"count": len(v), "clips": n, "rate": len(v) / n if n else 0.0,
                "interval": rate_interval(len(v), n), "flagged": v} for a, v in flagged.items()}


def leave_groups_out(per_clip: dict[str, dict]) -> dict[str, dict]:
    """Leave-one-group-out within a corpus (:func:`group_of`): each group's clips flagged by the
    thresholds fitted on the other groups, pooled over groups, per artifact."""
    groups = sorted({group_of(n) for n in per_clip})
    counts = {a: [] for a in ARTIFACTS}
    for group in groups:
        held = {n: c for n, c in per_clip.items() if group_of(n) == group}
        rest = {n: c for n, c in per_clip.items() if group_of(n) != group}
        if not rest:
            continue
        for artifact, entry in false_alarms(rest, held).items():
            counts[artifact] += entry["flagged"]
    n = len(per_clip)
    return {a: {"count": len(v), "clips": n, "rate": len(v) / n if n else 0.0, "interval": rate_interval(len(v), n),
                "flagged": sorted(v), "groups": len(groups)} for a, v in counts.items()}


def distribution(values) -> dict:
    values = np.asarray([v for v in values if v is not None], dtype=float)
    if not values.size:
        return {"n": 0}
    q = np.quantile(values, [0.5, 0.95, 0.99])
    return {"n": int(values.size), "mean": float(values.mean()), "median": float(q[0]), "p95": float(q[1]),
            "p99": float(q[2]), "max": float(values.max())}


def build_baseline(cmu_dir: str | Path, progress: bool = False) -> dict:
    """Audit every real clip of ``cmu_dir`` and derive the thresholds (the shipped baseline's content)."""
    clips = per_clip_metrics(real_clips(cmu_dir), progress)
    if not clips:
        raise DatasetError("no real clips found", cmu_dir)
    overall = {k: distribution(c[k] for c in clips.values()) for k in BASELINE_METRICS}
    activities = sorted({c["activity"] for c in clips.values()})
    per_activity = {a: {"clips": sum(c["activity"] == a for c in clips.values()),
                        **{k: distribution(c[k] for c in clips.values() if c["activity"] == a)
                           for k in BASELINE_METRICS}} for a in activities}
    thresholds = fit_thresholds(clips)
    flagged = flagged_clips(clips, thresholds)
    return {
        "source": "scripts/real_baseline.py on the CMU Graphics Lab Motion Capture Database (../shared/data/cmu)",
        "clips": len(clips), "metrics": overall, "per_activity": per_activity,
        "thresholds": thresholds,
        "rules": {m: {"q": r.q, "margin": r.margin, "floor": r.floor, "lower_is_worse": r.lower_is_worse, "why": r.why}
                  for m, r in THRESHOLD_RULES.items()},
        "real_clips_flagged": flagged,
        "per_clip": clips,
    }


__all__ = ["ACTIVITIES", "BASELINE_METRICS", "THRESHOLD_RULES", "ThresholdRule", "activity_of", "bandai_clips",
           "build_baseline", "distribution", "false_alarms", "fit_thresholds", "flagged_clips", "group_of",
           "leave_groups_out", "per_clip_metrics", "rate_interval", "real_clips"]
