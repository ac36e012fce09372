"""The real-capture baseline as reports read it: each metric's real distribution beside a clip's
value (:func:`reference`, :func:`ratio_to_real`) and the one-sentence verdict on a clip.

The baseline itself (``intergen_phys/assets/real_baseline.json``) is built by
:func:`intergen_phys.audit.calibrate.build_baseline` (``scripts/real_baseline.py``).
"""

from __future__ import annotations

from intergen_phys.physics.metrics import ARTIFACTS, LOWER_IS_WORSE, shipped_baseline


def reference(metric: str, baseline: dict | None = None) -> dict | None:
    """The real-capture distribution of ``metric`` (``None`` when the baseline has none)."""
    stats = (baseline or shipped_baseline())["metrics"].get(metric)
    return stats if stats and stats.get("n") else None


def ratio_to_real(value: float | None, metric: str, baseline: dict | None = None) -> float | None:
    """``value`` over the real-capture mean (``None`` when either is missing or the mean is 0)."""
    ref = reference(metric, baseline)
    if value is None or ref is None or not ref["mean"]:
        return None
    return float(value) / ref["mean"]


#: How each flagged metric reads in a verdict.
METRIC_WORDS = {
    "penetration_frame_ratio": ("person-person penetration", "of frames"),
    "ground_penetrate_mm": ("ground penetration", "mm"),
    "float_unsupported_mm": ("unsupported floating", "mm"),
    "skate_load_relative": ("load-bearing foot slip", "x (passing speed + 0.2 m/s)"),
    "bone_length_std_max_mm": ("bone-length drift", "mm std"),
    "jitter": ("jitter", "m/s^2"),
    "jitter_relative": ("joint acceleration per speed", "1/s"),
    "pelvis_accel_max": ("peak pelvis acceleration", "m/s^2"),
    "lowest_point_median_mm": ("median height of the lowest body point", "mm"),
    "swing_clearance_m": ("toe lift of the swings while travelling", "m"),
}


def verdict(metrics: dict, flags: list[str], thresholds: dict[str, float], baseline: dict | None = None) -> str:
    """One sentence on a clip: its artifacts, each against its threshold and real capture."""
    if not flags:
        return "clean: every flagged metric within the real-capture thresholds"
    parts = []
    for artifact in flags:
        metric = ARTIFACTS[artifact]
        words, unit = METRIC_WORDS.get(metric, (metric, ""))
        value, limit = metrics[metric], thresholds[metric]
        ref = reference(metric, baseline)
        real = f"real capture median {ref['median']:.3g}, p99 {ref['p99']:.3g}" if ref else "no real reference"
        if metric in LOWER_IS_WORSE:
            times = f", under the threshold {limit:.3g}"
        else:
            times = f", {value / limit:.1f}x the threshold" if limit > 0 else ""
        parts.append(f"{artifact} ({words} {value:.3g} {unit}{times}; {real})")
    return "; ".join(parts)


__all__ = ["METRIC_WORDS", "ratio_to_real", "reference", "verdict"]
