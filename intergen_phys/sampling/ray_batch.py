"""Batch sampling on Ray: chunks of prompts as tasks of long-lived workers, each of which loads the
model once, results handed back as they finish.

A run is cut into :class:`SampleJob` s the way a local run batches its prompts: chunk ``c`` holds
prompts ``start .. start + batch_size - 1`` and is sampled with seed ``seed + start`` (prompt ``i``'s
noise comes from ``seed + i`` either way), so a clip does not depend on where it was sampled: the
same files as a local run, up to float rounding of another thread count. A clip longer than the
model's window is one job per prompt (:meth:`~intergen_phys.sampling.sampler.Sampler.sample_long`,
seed ``seed + i``), as locally.

Workers are Ray actors (one CPU and one compute thread each), ``workers`` of them, each built from a
:class:`SamplerSpec` (checkpoint, normaliser files, precision: paths, never a pickled model). A job
whose prompts the model diverges on comes back as its bad items; a worker that dies (a crash, a
lost node) fails its job's prompts with the reason, and the other workers go on.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

from intergen_phys.errors import DivergedError, IntergenPhysError
from intergen_phys.formats.clip import Clip
from intergen_phys.sampling.controls import Controls
from intergen_phys.sampling.projection import Projection

#: What a job yields per prompt: its index in the run and its clip, or the reason it has none.
Outcome = tuple[int, "Clip | str"]


@dataclass(frozen=True)
class SamplerSpec:
    """What a worker needs to build the driver's sampler: files and names, no tensors."""

    checkpoint: str | None = None
    mean: str | None = None
    std: str | None = None
    precision: str = "fp32"

    def build(self):
        from intergen_phys.motion.normalizer import Normalizer
        from intergen_phys.sampling.sampler import Sampler

        normalizer = Normalizer.load_official(self.mean, self.std) if self.mean else None
        return Sampler.from_checkpoint(self.checkpoint, normalizer, precision=self.precision)


@dataclass(frozen=True)
class SampleJob:
    """Prompts ``start .. start + len(prompts) - 1`` of a run and how to sample them."""

    start: int
    prompts: tuple[str, ...]
    frames: int
    seed: int
    steps: int = 50
    solver: str = "ddim"
    guidance: float = 3.5
    projection: Projection | None = None
    controls: Controls = field(default_factory=Controls)
    window: int | None = None
    overlap: int | None = None
    long: bool = False

    def run(self, sampler) -> list[Outcome]:
        """This job's outcomes with ``sampler`` (in a worker, or here)."""
        if not self.long:
            clips = sampler.sample(list(self.prompts), frames=self.frames, seed=self.seed + self.start,
                                   steps=self.steps, guidance=self.guidance, batch_size=len(self.prompts),
                                   projection=self.projection, controls=self.controls, overlap=self.overlap,
                                   solver=self.solver)
            return [(self.start + i, clip) for i, clip in enumerate(clips)]
        out: list[Outcome] = []
        for i, text in enumerate(self.prompts):
            try:
                out.append((self.start + i, sampler.sample_long(
                    [(0, self.frames, text)], self.frames, seed=self.seed + self.start + i, steps=self.steps,
                    guidance=self.guidance, projection=self.projection, controls=self.controls, window=self.window,
                    overlap=self.overlap, solver=self.solver)))
            except DivergedError as err:
                out.append((self.start + i, str(err)))
        return out


def plan_jobs(prompts: Sequence[str], frames: int, model_window: int, batch_size: int, **options) -> list[SampleJob]:
    """The run's jobs: ``batch_size`` prompts each (one each for clips longer than the window: ``options``'
    ``window``, else ``model_window``); ``options`` are :class:`SampleJob`'s fields."""
    long = frames > (options.get("window") or model_window)
    size = 1 if long else batch_size
    return [SampleJob(start, tuple(prompts[start:start + size]), frames, long=long, **options)
            for start in range(0, len(prompts), size)]


class _Worker:
    """A Ray actor: one sampler, built once, for every job it is given."""

    def __init__(self, spec: SamplerSpec) -> None:
        self.sampler = spec.build()

    def run(self, job: SampleJob) -> list[Outcome]:
        try:
            return job.run(self.sampler)
        except IntergenPhysError as err:  # a readable problem with these prompts: their bad items
            return [(job.start + i, str(err)) for i in range(len(job.prompts))]


def ray_sample(spec: SamplerSpec, jobs: Sequence[SampleJob], address: str, workers: int | None = None,
               env: dict[str, str] | None = None) -> Iterator[Outcome]:
    """Every job's outcomes, as jobs finish, from ``workers`` actors on the Ray cluster at
    ``address`` (:func:`intergen_phys.cluster.ray_session`; ``local`` starts one here with
    ``workers`` CPUs). ``workers`` None: one per CPU the cluster has free (an actor asked for beyond
    them would wait for a CPU that never comes)."""
    from intergen_phys.cluster import ray_session

    with ray_session(address, workers or 1, env) as ray:
        if workers is None:
            workers = max(1, int(ray.available_resources().get("CPU", 1)))
        actor = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(_Worker)
        idle = [actor.remote(spec) for _ in range(max(1, min(workers, len(jobs))))]
        queue, running = list(jobs), {}
        while queue or running:
            while queue and idle:
                worker = idle.pop()
                job = queue.pop(0)
                running[worker.run.remote(job)] = (worker, job)
            ready, _ = ray.wait(list(running), num_returns=1)
            worker, job = running.pop(ready[0])
            try:
                outcomes = ray.get(ready[0])
            except (ray.exceptions.RayActorError, ray.exceptions.RayTaskError,
                    ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError) as err:
                reason = f"the sampling worker died on it (Ray: {type(err).__name__})"
                outcomes = [(job.start + i, reason) for i in range(len(job.prompts))]
                if not isinstance(err, ray.exceptions.RayTaskError):
                    worker = None  # that actor is gone: the others take the rest
            yield from outcomes
            if worker is not None:
                idle.append(worker)
            elif not idle and not running:  # every worker died: what is left cannot run
                for job in queue:
                    yield from ((job.start + i, "no sampling worker left on the Ray cluster")
                                for i in range(len(job.prompts)))
                queue = []
