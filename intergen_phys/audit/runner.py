"""Running the audit over many items: one process or several workers, a report dict."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from intergen_phys.audit.baseline import verdict
from intergen_phys.audit.items import Item, collect_items, file_stem, shard_items, unique_names
from intergen_phys.errors import IntergenPhysError, ParameterError
from intergen_phys.formats.clip import Clip
from intergen_phys.motion.world_check import check_world
from intergen_phys.physics.metrics import ARTIFACTS, ClipMetrics, MetricParams, measure, params_dict
from intergen_phys.threads import worker_environment

SUMMARY_METRICS = ("penetration_max_m", "penetration_mean_m", "penetration_frame_ratio", "separation_depth_max_m",
                   "collision_rate",
                   "penetration_sum_m", "contact_frame_ratio", "min_distance_m", "ground_penetrate_mm", "float_mm",
                   "float_unsupported_mm", "skate_mm", "skate_ratio", "skate_load_mps", "skate_load_relative",
                   "phys_err_mm", "bone_length_std_max_mm", "bone_length_std_mean_mm", "foot_contact_agreement",
                   "jitter")


def audit_clip(clip: Clip, params: MetricParams | None = None) -> ClipMetrics:
    """Metrics of one clip; its projection diagnostics (clip meta) travel along.

    Wrong units, axes or a non-skeleton raise :class:`~intergen_phys.errors.ClipError` first
    (:mod:`intergen_phys.motion.world_check`); a floor far from y = 0 is audited (it shows as
    floating or ground penetration) and named in ``metrics["warnings"]``.
    """
    warnings = check_world(clip.joints, clip.source)
    result = measure(clip.joints, clip.fps, clip.features, params, clip.source)
    if warnings:
        result.metrics["warnings"] = warnings
    if "projection" in clip.meta:
        result.metrics["projection"] = clip.meta["projection"]
    return result


#: Fault injection for the tests: a worker auditing the clip of this name dies at once, as a
#: segfault in a native library would kill it.
CRASH_ON = "INTERGEN_PHYS_TEST_CRASH_ON"


#: Fault injection for the tests: each clip takes at least this many seconds (an interrupt can then
#: land while clips are in flight).
DELAY = "INTERGEN_PHYS_TEST_DELAY_S"


#: Key of the report page's payload in a worker's result (the driver writes it and drops it).
VIEW_KEY = "_view"


def _audit_one(args: tuple[Item, MetricParams, Path | None, bool]) -> tuple[str, dict | None, str | None]:
    item, params, plot_dir, with_view = args
    if os.environ.get(CRASH_ON) == item.name:
        os._exit(70)
    if os.environ.get(DELAY):
        import time

        time.sleep(float(os.environ[DELAY]))
    try:
        clip = item.load()
        result = audit_clip(clip, params)
        if plot_dir is not None:
            from intergen_phys.viz import plot_metrics

            plot_metrics(result, plot_dir / f"{file_stem(item.name)}.png", title=item.name)
        metrics = {**result.metrics, "flags": result.flags,
                   "verdict": verdict(result.metrics, result.flags, params.thresholds)}
        if with_view:  # built where the scene is (a worker), written by the driver (a Ray node has other disks)
            from intergen_phys.page.payload import clip_payload

            metrics[VIEW_KEY] = clip_payload(item.name, clip, result, params)
        return item.name, metrics, None
    except IntergenPhysError as err:
        return item.name, None, str(err)
    except (ValueError, OSError, KeyError) as err:  # malformed data deep in a loader
        return item.name, None, f"{item.paths[0]}: {type(err).__name__}: {err}"


#: Worker environment: one compute thread each (numpy's BLAS), so N workers use N cores.
_ONE_THREAD = worker_environment(1)


def _finite(values: Iterable) -> list[float]:
    return [float(v) for v in values if isinstance(v, (int, float)) and math.isfinite(v)]


def summarize(clips: dict[str, dict]) -> dict:
    """Means of the numeric metrics, the artifact counts and rates (fraction of clips with each flag)."""
    n = len(clips)
    summary: dict = {"clips": n}
    for key in SUMMARY_METRICS:
        vals = _finite(c.get(key) for c in clips.values())
        summary[f"mean_{key}"] = float(np.mean(vals)) if vals else None
    counts = {a: sum(a in c["flags"] for c in clips.values()) for a in ARTIFACTS}
    summary["artifact_counts"] = counts
    summary["artifact_rates"] = {a: (k / n if n else 0.0) for a, k in counts.items()}
    return summary


class AuditInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped an audit; ``report`` holds the clips finished so far, marked ``partial`` with
    the names still to do (``audit --resume`` finishes them)."""

    def __init__(self, report: dict) -> None:
        super().__init__("audit interrupted")
        self.report = report


def run_audit(paths: Sequence[str | Path] | str | Path, params: MetricParams | None = None, workers: int = 1,
              shard: tuple[int, int] | None = None, plot_dir: str | Path | None = None, progress: bool = True,
              ray_address: str | None = None, resume: dict | None = None, view_dir: str | Path | None = None
              ) -> dict:
    """Audit everything under ``paths``; returns the report dict (see :func:`write_report`).

    ``workers > 1`` runs the clips in local processes; ``ray_address`` (``local``, ``auto`` or
    a cluster address) as Ray tasks instead (:mod:`intergen_phys.audit.backends`). Results
    are the same whichever runs them. ``resume``: an earlier (partial) report of the same inputs and
    parameters; its clips are kept and only the others audited. Ctrl-C raises
    :class:`AuditInterrupted` carrying the partial report. ``view_dir``: write each clip's report-page
    payload there as it finishes (:mod:`intergen_phys.page`; ``report.html`` is made from them).
    """
    from intergen_phys.audit import backends

    if isinstance(paths, (str, Path)):  # one path, not a sequence of characters
        paths = [paths]
    if params is not None and not isinstance(params, MetricParams):
        raise ParameterError("params", f"must be MetricParams, got {type(params).__name__} {params!r}; run_audit "
                             "returns the report: write it with write_report(report, folder)")
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ParameterError("workers", f"must be an int >= 1 (processes), got {workers!r}")
    params = MetricParams() if params is None else params
    items, bad = collect_items(paths)
    items = unique_names(shard_items(items, shard))
    clips: dict[str, dict] = {}
    if resume is not None:
        if resume.get("params") != params_dict(params):
            raise IntergenPhysError("the report being resumed was made with other metric parameters")
        clips.update(resume.get("clips", {}))
        done = set(clips)
        items = [it for it in items if it.name not in done]
    plot_dir = None if plot_dir is None else Path(plot_dir)
    if plot_dir is not None:
        plot_dir.mkdir(parents=True, exist_ok=True)
    view_dir = None if view_dir is None else Path(view_dir)
    jobs = [(it, params, plot_dir, view_dir is not None) for it in items]
    name_of = lambda job: job[0].name  # noqa: E731
    bar = tqdm(total=len(jobs), desc="audit", disable=not progress or not jobs, unit="clip")
    sources = {it.name: list(it.paths) for it in items}

    def report_of(partial: bool) -> dict:
        ordered = dict(sorted(clips.items()))
        report = {"clips": ordered, "bad": dict(sorted(bad.items())), "summary": summarize(ordered),
                  "params": params_dict(params), "shard": None if shard is None else f"{shard[0]}/{shard[1]}",
                  "inputs": [str(p) for p in paths]}
        if partial:
            report["partial"] = {"remaining": sorted(n for n in sources if n not in clips and n not in bad)}
        return report

    try:
        if ray_address is not None:
            results: Iterable = backends.ray_results(_audit_one, jobs, ray_address, max(workers, 1), name_of,
                                                     env=_ONE_THREAD)
        elif workers > 1 and len(jobs) > 1:
            results = backends.pool_results(_audit_one, jobs, workers, name_of)
        else:
            results = backends.serial_results(_audit_one, jobs)
        for name, metrics, reason in results:
            bar.update(1)
            if metrics is None:
                bad[name] = reason
                continue
            view = metrics.pop(VIEW_KEY, None)
            if view is not None:
                from intergen_phys.page.html import write_view

                write_view(view_dir, name, view)
            clips[name] = {**metrics, "source": sources.get(name)}
    except KeyboardInterrupt:
        bar.close()
        raise AuditInterrupted(report_of(partial=True)) from None
    bar.close()
    return report_of(partial=False)
