"""Thresholds judged on real capture they were not fitted on (audit/calibrate.py, scripts/calibration_check.py)."""

from __future__ import annotations

import pytest
from conftest import BANDAI, need

from intergen_phys.audit.calibrate import (
    BASELINE_METRICS,
    bandai_clips,
    false_alarms,
    fit_thresholds,
    group_of,
    leave_groups_out,
    per_clip_metrics,
    rate_interval,
)
from intergen_phys.physics.metrics import ARTIFACTS, beyond, shipped_baseline


def _clip(float_mm: float = 0.0, **values) -> dict:
    base = {metric: 0.0 for metric in BASELINE_METRICS} | {"swing_clearance_m": None, "steps_per_m": None}
    return {"activity": "walk", **base, "float_unsupported_mm": float_mm, **values}


def test_the_shipped_cmu_thresholds_flag_at_most_5_percent_of_a_studio_they_never_saw():
    bandai = per_clip_metrics(bandai_clips(need(BANDAI)))
    assert len(bandai) >= 100
    thresholds = shipped_baseline()["thresholds"]
    for artifact, metric in ARTIFACTS.items():
        flagged = [n for n, c in bandai.items() if beyond(metric, c[metric], thresholds[metric])]
        assert len(flagged) / len(bandai) <= 0.05, (artifact, flagged)


def test_false_alarms_use_thresholds_fitted_on_the_other_clips_only():
    fit = {f"02_{k:02d}": _clip(float_mm=0.0) for k in range(10)}  # the float rule: at least 1 mm
    held = {"a": _clip(float_mm=0.9), "b": _clip(float_mm=1.1), "c": _clip()}
    result = false_alarms(fit, held)["float"]
    assert result["flagged"] == ["b"] and result["count"] == 1 and result["clips"] == 3  # 1 mm from both sides
    low, high = result["interval"]
    assert low < 1 / 3 < high
    assert fit_thresholds(fit)["float_unsupported_mm"] == 1.0


def test_leave_one_group_out_judges_each_group_by_the_others():
    per_clip = {**{f"02_{k:02d}": _clip() for k in range(5)}, **{f"05_{k:02d}": _clip() for k in range(5)},
                "07_01": _clip(jitter_relative=50.0)}
    # subject 07 alone holds the high jitter: judged by 02 and 05 it is flagged; in-sample it would set
    # the threshold itself (1.5 x the 95th percentile) and pass
    result = leave_groups_out(per_clip)
    assert result["jitter"]["flagged"] == ["07_01"] and result["jitter"]["groups"] == 3
    assert result["glide"]["flagged"] == []  # no clip travels: the glide flag does not apply
    assert group_of("02_01") == "02" and group_of("18_01+19_01") == "18"
    assert group_of("dataset-1_walk_happy_001") == "happy"


def test_rate_interval_is_exact():
    assert rate_interval(0, 130)[1] == pytest.approx(0.028, abs=0.001)  # the rule of three: 3/130
    low, high = rate_interval(6, 53)
    assert low == pytest.approx(0.043, abs=0.001) and high == pytest.approx(0.230, abs=0.001)
