"""The real-capture baseline as ``scripts/real_baseline.py`` builds it: per-clip metrics, the
distributions, the documented threshold rules and the clips they flag, on a small CMU folder
linked from ../shared (a run, a jump, a reach and the real handshake pair)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CMU

from intergen_phys.audit.baseline import ratio_to_real
from intergen_phys.audit.calibrate import (
    BASELINE_METRICS,
    THRESHOLD_RULES,
    activity_of,
    build_baseline,
    distribution,
    real_clips,
)
from intergen_phys.errors import DatasetError
from intergen_phys.physics.metrics import ARTIFACTS, LOWER_IS_WORSE, shipped_baseline

SINGLES = {"09_10": "run", "13_11": "jump", "14_07": "reach"}
PAIR = "18_01+19_01"
#: The rules as the README and the baseline's docstring state them: (quantile, margin, floor).
DOCUMENTED_RULES = {  # q, margin, floor (a cap where less is worse), lower_is_worse
    "penetration_frame_ratio": (1.0, 1.0, 0.0, False),
    "ground_penetrate_mm": (0.99, 1.5, 2.0, False),
    "float_unsupported_mm": (0.5, 1.0, 1.0, False),
    "skate_load_relative": (0.99, 1.25, 0.3, False),
    "stance_drift_mps": (0.95, 1.25, 0.06, False),
    "bone_length_std_max_mm": (0.95, 1.5, 5.0, False),
    "jitter_relative": (0.95, 1.5, 1.0, False),
    "pelvis_accel_max": (0.95, 1.5, 20.0, False),
    "lowest_point_median_mm": (0.9, 1.5, 30.0, False),
    "swing_clearance_m": (0.01, 0.6, 0.05, True),
}


@pytest.fixture(scope="module")
def small_cmu(tmp_path_factory):
    if not CMU.is_dir():
        pytest.skip(f"{CMU} is absent: ../shared (CMU data) is not beside this clone")
    cmu = CMU
    root = tmp_path_factory.mktemp("cmu")
    (root / "single").mkdir()
    (root / "pairs").mkdir()
    for name in SINGLES:
        (root / "single" / f"{name}.bvh").symlink_to(cmu / "single" / f"{name}.bvh")
    for name in PAIR.split("+"):
        (root / "pairs" / f"{name}.bvh").symlink_to(cmu / "pairs" / f"{name}.bvh")
    (root / "cmu-mocap-index.csv").symlink_to(cmu / "cmu-mocap-index.csv")
    # The real trial table, plus a trial with one of its two files present: it is skipped.
    rows = (cmu / "two_person_trials.tsv").read_text(encoding="utf-8").splitlines()[:2]
    half = rows[1].split("\t")
    half[0], half[2] = "99", "19_99"
    (root / "two_person_trials.tsv").write_text("\n".join(rows + ["\t".join(half)]) + "\n", encoding="utf-8")
    return root


@pytest.fixture
def built(small_cmu):
    # Built per test (1.5 s), not once per module: mutation testing (mutmut) maps each function to
    # the tests that call it, and a cached fixture would credit only the first test with the build.
    return build_baseline(small_cmu)


def test_real_clips_are_the_singles_and_the_present_pair_with_their_activities(small_cmu):
    found = {name: (activity, clip.num_persons) for name, activity, clip in real_clips(small_cmu)}
    assert found == {**{n: (a, 1) for n, a in SINGLES.items()}, PAIR: ("pair", 2)}


def test_per_clip_metrics_are_the_shipped_baselines(built):
    shipped = shipped_baseline()["per_clip"]
    assert built["clips"] == 4
    for name, clip in built["per_clip"].items():
        assert clip["activity"] == shipped[name]["activity"]
        for metric in BASELINE_METRICS:
            if shipped[name][metric] is None:  # does not apply to this clip (a glide needs travel)
                assert clip[metric] is None, (name, metric)
                continue
            assert clip[metric] == pytest.approx(shipped[name][metric], rel=1e-6, abs=1e-9), (name, metric)


def test_distributions_over_clips_and_per_activity(built):
    for metric in BASELINE_METRICS:
        values = np.array([c[metric] for c in built["per_clip"].values() if c[metric] is not None])
        stats = built["metrics"][metric]
        assert stats["n"] == len(values) and (
            len(values) == 4 or metric in ("swing_clearance_m", "steps_per_m", "stance_drift_mps"))
        assert stats["mean"] == pytest.approx(values.mean())
        assert stats["median"] == pytest.approx(np.median(values))
        assert stats["max"] == pytest.approx(values.max())
        assert stats["p95"] == pytest.approx(np.percentile(values, 95))
        assert stats["p99"] == pytest.approx(np.percentile(values, 99))
    assert sorted(built["per_activity"]) == ["jump", "pair", "reach", "run"]
    for activity, stats in built["per_activity"].items():
        name = PAIR if activity == "pair" else next(n for n, a in SINGLES.items() if a == activity)
        assert stats["clips"] == 1
        assert stats["jitter"]["n"] == 1 and stats["jitter"]["mean"] == pytest.approx(built["per_clip"][name]["jitter"])


def test_thresholds_follow_the_documented_rules_and_flag_the_clips_above_them(built):
    assert {m: (r.q, r.margin, r.floor, r.lower_is_worse) for m, r in THRESHOLD_RULES.items()} == DOCUMENTED_RULES
    assert built["rules"] == {m: {"q": q, "margin": k, "floor": f, "lower_is_worse": low,
                                  "why": THRESHOLD_RULES[m].why}
                              for m, (q, k, f, low) in DOCUMENTED_RULES.items()}
    clips = built["per_clip"]
    for metric, (q, margin, floor, low) in DOCUMENTED_RULES.items():
        values = np.array([c[metric] for c in clips.values() if c[metric] is not None])
        scaled = margin * np.quantile(values, q)
        assert built["thresholds"][metric] == pytest.approx(min(floor, scaled) if low else max(floor, scaled),
                                                            abs=1e-6)
    for artifact, metric in ARTIFACTS.items():
        limit = built["thresholds"][metric]
        expected = sorted(n for n, c in clips.items() if c[metric] is not None
                          and (c[metric] < limit if metric in LOWER_IS_WORSE else c[metric] > limit))
        assert built["real_clips_flagged"][artifact] == expected
    # As in the full baseline: 09_10 (a dropout-ridden run) floats, the jump 13_11 is clean.
    assert "09_10" in built["real_clips_flagged"]["float"]
    assert "13_11" not in sum(built["real_clips_flagged"].values(), [])


def test_distribution_skips_missing_values_and_is_empty_without_any():
    assert distribution([None, None]) == {"n": 0}
    stats = distribution([3.0, None, 1.0, 2.0])
    assert stats == {"n": 3, "mean": 2.0, "median": 2.0, "p95": pytest.approx(2.9), "p99": pytest.approx(2.98),
                     "max": 3.0}


@pytest.mark.parametrize("description, activity", [
    ("walk on uneven terrain", "uneven"), ("Walk, grab a cup", "reach"), ("walk, shake hands", "pair"),
    ("run and jump", "jump"), ("JOG", "run"), ("run", "run"), ("slow walk", "walk"), ("salsa", "other"),
    ("", "other"),
])
def test_activity_from_the_description_first_match_wins(description, activity):
    assert activity_of(description) == activity


def test_a_folder_without_single_trials_is_refused(tmp_path):
    with pytest.raises(DatasetError, match="no single/ trials"):
        list(real_clips(tmp_path))


def test_ratio_to_real_divides_by_the_real_mean_and_is_none_without_one():
    baseline = {"metrics": {"float_mm": {"n": 3, "mean": 4.0}, "jitter": {"n": 0}, "skate_mm": {"n": 2, "mean": 0.0}}}
    assert ratio_to_real(10.0, "float_mm", baseline) == 2.5
    assert ratio_to_real(None, "float_mm", baseline) is None
    assert ratio_to_real(1.0, "jitter", baseline) is None  # no real values
    assert ratio_to_real(1.0, "skate_mm", baseline) is None  # a real mean of 0
    assert ratio_to_real(1.0, "unknown", baseline) is None
    real = shipped_baseline()["metrics"]["float_mm"]["mean"]
    assert ratio_to_real(2 * real, "float_mm") == pytest.approx(2.0)  # the shipped baseline by default
