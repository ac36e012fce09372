"""The regression gate on artifact rates, as a user's test suite would use it
(:func:`intergen_phys.testing.check_artifact_rates`), on samples of the shipped model."""

import json

import numpy as np
import pytest

from intergen_phys.audit import run_audit, write_report
from intergen_phys.audit.gate import Rates, compare
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.skeleton import bone_lengths, with_bone_lengths
from intergen_phys.sampling.sampler import Sampler
from intergen_phys.testing import ArtifactRateError, check_artifact_rates

PROMPTS = ["two people walk side by side", "two people stand face to face", "two people walk past each other",
           "two people run side by side", "the first person: walk; the second person: run",
           "two people walk toward each other and stop face to face"]


@pytest.fixture(scope="module")
def sampled(tmp_path_factory):
    """Two sets of 12 samples of the shipped model with different seeds, written as clips."""
    sampler = Sampler.from_checkpoint()
    root = tmp_path_factory.mktemp("sampled")
    sets = {}
    for name, seed in (("base", 0), ("again", 5000)):
        clips = sampler.sample(PROMPTS * 2, frames=60, seed=seed, steps=10)
        for i, clip in enumerate(clips):
            clip.save(root / name / f"{i:02d}.npz")
        sets[name] = clips
    return root, sets


def _raise_artifact(clip: Clip, artifact: str) -> Clip:
    joints = clip.joints.astype(float)
    if artifact == "penetration":
        joints[1] = joints[0] + [0.0, 0.0, 0.15]  # B stands inside A
    elif artifact == "bone_drift":
        lengths = bone_lengths(joints)
        lengths[:, joints.shape[1] // 2:] += 0.03
        joints = with_bone_lengths(joints, lengths)
    else:  # float: both persons held 15 cm up for the whole clip
        joints[..., 1] += 0.15
    return Clip(joints=joints, fps=clip.fps, text=clip.text)


def test_the_gate_passes_the_model_against_itself_and_fails_a_raised_artifact(sampled, tmp_path):
    root, sets = sampled
    base = run_audit([root / "base"], progress=False)
    write_report(base, tmp_path / "base")
    changes = check_artifact_rates(root / "again", tmp_path / "base" / "report.json")  # other seeds: passes
    assert {c.artifact for c in changes} >= {"penetration", "float", "skate", "bone_drift"}
    rates = base["summary"]["artifact_rates"]
    artifact = min(("penetration", "bone_drift", "float"), key=lambda a: rates[a])
    assert rates[artifact] <= 0.5, f"the model flags {artifact} in {rates[artifact]:.0%} of clips"
    raised = [_raise_artifact(clip, artifact) for clip in sets["again"]]
    with pytest.raises(ArtifactRateError) as caught:
        check_artifact_rates(raised, base)
    assert caught.value.failed[0].artifact == artifact and str(caught.value).count("\n") == len(caught.value.failed)
    assert f"{artifact}: 1.000 (12/12 clips) vs baseline" in str(caught.value)
    # Limited to the other artifacts, the same set passes.
    others = [a for a in rates if a != artifact and a not in {"penetration", "bone_drift", "float"}]
    check_artifact_rates(raised, base, artifacts=others)


def test_one_clip_more_is_noise_and_a_real_rise_is_not():
    def rates(flagged, clips=20):
        return Rates(clips, {"skate": flagged}, {"skate": [f"c{i}" for i in range(flagged)]})

    assert not compare(rates(3), rates(2))[0].failed  # 2/20 -> 3/20
    assert not compare(rates(1), rates(0))[0].failed  # 0/20 -> 1/20: p = 0.5
    rise = compare(rates(5), rates(0))[0]  # 0/20 -> 5/20: p = 0.024
    assert rise.failed and rise.p_value == pytest.approx(0.0237, abs=1e-3)
    assert not compare(rates(5), rates(0), alpha=0.01)[0].failed
    assert not compare(rates(5), rates(0), tolerance=0.25)[0].failed  # the rise (0.25) is tolerated
    assert compare(rates(5), rates(0), tolerance=0.249)[0].failed


def test_real_capture_as_the_baseline_and_bad_arguments(tmp_path):
    from intergen_phys.errors import ParameterError
    from intergen_phys.motion.skeleton import rest_pose

    pose = rest_pose()
    pose[:, 1] -= pose[:, 1].min()
    standing = np.repeat(pose[None], 40, axis=0)
    clean = [Clip(joints=np.stack([standing, standing + [2.5 + 0.1 * i, 0, 0]])) for i in range(6)]  # T-pose arms apart
    check_artifact_rates(clean, "real")
    with pytest.raises(ParameterError, match="unknown"):
        check_artifact_rates(clean, "real", artifacts=["skating"])
    with pytest.raises(ParameterError, match="alpha"):
        check_artifact_rates(clean, "real", alpha=1.5)
    (tmp_path / "r.json").write_text(json.dumps({"clips": {}}))
    with pytest.raises(Exception, match="not an audit report"):
        check_artifact_rates(clean, tmp_path / "r.json")
    assert np.isfinite([c.p_value for c in check_artifact_rates(clean, "real")]).all()


def _report(counts: dict[str, int], clips: int, with_counts: bool = True) -> dict:
    names = {a: [f"{a}{i}" for i in range(k)] for a, k in counts.items()}
    per_clip = {f"{a}{i}": {"flags": [a]} for a, n in names.items() for i in range(len(n))}
    summary = {"clips": clips, "artifact_rates": {a: k / clips for a, k in counts.items()}}
    if with_counts:
        summary["artifact_counts"] = dict(counts)
    return {"summary": summary, "clips": per_clip}


def test_rates_of_reports_with_and_without_counts():
    from intergen_phys.audit.gate import report_rates

    full = report_rates(_report({"skate": 3, "float": 0}, 20))
    assert full.clips == 20 and full.counts == {"skate": 3, "float": 0}
    assert full.flagged["skate"] == ["skate0", "skate1", "skate2"] and full.rate("skate") == 0.15
    assert full.rate("penetration") == 0.0 and Rates(0, {}, {}).rate("skate") == 0.0
    old = report_rates(_report({"skate": 3}, 20, with_counts=False))  # counts from the rates
    assert old.counts == {"skate": 3}
    missing_clips = report_rates({"summary": {"clips": 4, "artifact_rates": {"skate": 0.5}}})
    assert missing_clips.counts == {"skate": 2} and missing_clips.flagged == {"skate": []}


def test_every_artifact_is_compared_and_the_failure_line_says_why():
    from intergen_phys.audit.gate import gate

    current = _report({"penetration": 6, "skate": 1, "float": 0, "bone_drift": 6, "jitter": 0,
                       "ground_penetration": 6}, 20)
    baseline = _report({"penetration": 0, "skate": 1, "float": 0, "bone_drift": 0, "jitter": 0}, 20)
    failures = gate(current, baseline)
    assert [f.split(":")[0] for f in failures] == ["penetration", "bone_drift", "ground_penetration"]
    assert failures[0] == ("penetration: 0.300 (6/20 clips) vs baseline 0.000 (0/20), +0.300, p = 0.0101; "
                           "flagged: penetration0, penetration1, penetration2, penetration3, penetration4, "
                           "penetration5")
    assert gate(current, baseline, tolerance=0.3) == []  # a rise of exactly the tolerance is allowed
    assert len(gate(current, baseline, tolerance=0.29)) == 3
    many = _report({"skate": 12}, 20)
    line = gate(many, _report({"skate": 0}, 20))[0]
    assert line.endswith("skate4, skate5 (+4 more)")  # eight names (sorted), then the count


def test_gate_reads_a_baseline_path_and_checks_its_options(tmp_path):
    from intergen_phys.audit.gate import check_options, gate, read_report
    from intergen_phys.errors import IntergenPhysError, ParameterError

    path = tmp_path / "report.json"
    path.write_text(json.dumps(_report({"skate": 0}, 20)))
    assert gate(_report({"skate": 6}, 20), path)[0].startswith("skate: 0.300")
    assert gate(_report({"skate": 6}, 20), str(path)) == gate(_report({"skate": 6}, 20), read_report(path))
    assert read_report(tmp_path) == read_report(path)  # the report's folder names it too (as audit merge takes)
    (tmp_path / "empty").mkdir()
    for bad, match in ((tmp_path / "none.json", "not found"), (tmp_path / "empty", "holds no report.json")):
        with pytest.raises(IntergenPhysError, match=match):
            read_report(bad)
    (tmp_path / "text.json").write_text("not json")
    with pytest.raises(IntergenPhysError, match="text.json: not an audit report"):
        read_report(tmp_path / "text.json")
    for alpha, tolerance in ((0.0, 0.0), (1.0, 0.0), (0.05, -0.01), (0.05, 1.0)):
        with pytest.raises(ParameterError):
            check_options(alpha, tolerance)
    check_options(1e-9, 0.0)
    check_options(0.999, 0.999)


def test_an_empty_set_never_fails():
    assert not compare(Rates(0, {"skate": 0}, {}), Rates(20, {"skate": 0}, {}))[0].failed
    change = compare(Rates(20, {"skate": 20}, {}), Rates(0, {}, {}))[0]
    assert change.p_value == 1.0 and not change.failed and change.baseline == 0


@pytest.mark.parametrize("flagged, names", [
    ([], "-"),
    ([f"c{i}" for i in range(8)], "c0, c1, c2, c3, c4, c5, c6, c7"),
    ([f"c{i}" for i in range(9)], "c0, c1, c2, c3, c4, c5, c6, c7 (+1 more)"),
])
def test_a_rate_change_reads_with_both_rates_the_rise_and_the_clips(flagged, names):
    from intergen_phys.audit.gate import RateChange

    change = RateChange("float", current=3, current_clips=4, baseline=1, baseline_clips=5, p_value=0.0123,
                        failed=True, clips=flagged)
    assert change.describe() == (f"float: 0.750 (3/4 clips) vs baseline 0.200 (1/5), +0.550, p = 0.0123; "
                                 f"flagged: {names}")
    empty = RateChange("float", current=0, current_clips=0, baseline=1, baseline_clips=1, p_value=1.0,
                       failed=False, clips=[])
    assert empty.describe().startswith("float: 0.000 (0/0 clips) vs baseline 1.000 (1/1), -1.000")


def test_the_gate_uses_fishers_one_sided_test_on_both_counts_and_a_strict_alpha():
    from scipy.stats import fisher_exact

    from intergen_phys.audit.gate import compare

    def rates(clips, count):
        return Rates(clips, {"float": count}, {"float": [f"c{i}" for i in range(count)]})

    # The module docstring's examples: 0 -> 1 of 20 passes (p = 0.5), 0 -> 5 of 20 fails (p = 0.024).
    assert compare(rates(20, 1), rates(20, 0))[0].p_value == pytest.approx(0.5)
    five = compare(rates(20, 5), rates(20, 0))[0]
    assert five.p_value == pytest.approx(0.0236, abs=1e-4) and five.failed
    # With flagged clips on both sides the table holds both complements.
    change = compare(rates(20, 8), rates(30, 2))[0]
    assert change.p_value == pytest.approx(fisher_exact([[8, 12], [2, 28]], alternative="greater")[1])
    # Significant means p strictly below alpha: at p == alpha the rise passes.
    assert not compare(rates(20, 8), rates(30, 2), alpha=change.p_value)[0].failed
    assert compare(rates(20, 8), rates(30, 2), alpha=change.p_value * 1.0001)[0].failed


def test_the_gates_false_alarms_on_real_capture_an_a_a_test():
    """Two disjoint random halves of the real capture gated against each other (200 splits): the
    default alpha passes at least 95 % of them; a gate at alpha 0.5 (one that cries wolf) does not."""
    from intergen_phys.audit.gate import aa_pass_rate
    from intergen_phys.physics.metrics import shipped_baseline

    baseline = shipped_baseline()
    clips, flags = sorted(baseline["per_clip"]), baseline["real_clips_flagged"]
    rate, failed_by = aa_pass_rate(flags, clips, splits=200, seed=0)
    assert rate >= 0.95, (rate, failed_by)
    loose, _ = aa_pass_rate(flags, clips, splits=200, alpha=0.5, seed=0)
    assert loose < 0.95
    assert aa_pass_rate(flags, clips, splits=50, seed=1) == aa_pass_rate(flags, clips, splits=50, seed=1)
