"""Where audit jobs (and ``project``'s clips) run: in this process, in a pool of local processes, or as Ray
tasks.

Every backend yields ``(name, metrics, reason)`` per job as jobs finish, so results stream into
one report however many machines produce them. A job whose worker dies (a segfault in a native
library, the out-of-memory killer) is reported as a bad item naming the crash, and the other
jobs finish:

* **local processes** (``workers > 1``): ``concurrent.futures`` with spawned workers
  (:mod:`intergen_phys.workers`). A dead worker breaks the whole pool, so the jobs it
  took down are retried in a fresh pool, and those that fail again each in a pool of their own:
  only the job that kills its worker is reported.
* **Ray** (``ray_address``, ``pip install 'intergen-phys[ray]'``): one task per job on the
  cluster at the address (``auto`` for the one this machine belongs to, ``local`` to start one
  here); a task whose worker dies raises Ray's worker-crash error for that task alone.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import as_completed
from concurrent.futures.process import BrokenProcessPool

from intergen_phys.cluster import ray_session
from intergen_phys.workers import one_thread_environment, spawn_pool, stop_workers

Result = tuple[str, "dict | None", "str | None"]

CRASHED = "the worker process died on this clip ({})"


def serial_results(run: Callable, jobs: Sequence) -> Iterator[Result]:
    yield from map(run, jobs)


def _pool_round(run: Callable, jobs: Sequence, workers: int, broken: list) -> Iterator[Result]:
    """Run ``jobs`` in one pool, yielding each result as it finishes; the jobs a broken pool took
    down are appended to ``broken``. Interrupted (Ctrl-C, or the caller stops iterating), the
    workers are ended at once."""
    pool = spawn_pool(workers)
    finished = False
    try:
        with one_thread_environment():  # the pool spawns its processes as these jobs arrive
            futures = {pool.submit(run, job): job for job in jobs}
        for future in as_completed(futures):
            try:
                result = future.result()
            except BrokenProcessPool:
                broken.append(futures[future])
                continue
            yield result
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:
            stop_workers(pool)


def pool_results(run: Callable, jobs: Sequence, workers: int, name_of: Callable) -> Iterator[Result]:
    """Jobs in ``workers`` spawned processes, streamed as they finish; a crashing job is isolated and
    reported (module docstring)."""
    broken: list = []
    yield from _pool_round(run, jobs, workers, broken)
    if not broken:
        return
    again: list = []
    yield from _pool_round(run, broken, workers, again)  # the jobs the crash took down, again
    for job in again:  # each alone: only the one that kills its worker fails
        crashed: list = []
        yield from _pool_round(run, [job], 1, crashed)
        for job in crashed:
            yield name_of(job), None, CRASHED.format("its process exited abruptly")


def ray_results(run: Callable, jobs: Sequence, address: str, workers: int, name_of: Callable,
                env: dict[str, str] | None = None) -> Iterator[Result]:
    """One Ray task per job on the cluster at ``address`` (:func:`ray_session`); ``env`` is set in
    the workers (one compute thread each)."""
    with ray_session(address, workers, env) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(run)
        pending = {remote.remote(job): job for job in jobs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError,
                        ray.exceptions.NodeDiedError) as err:
                    yield name_of(job), None, CRASHED.format(f"Ray: {type(err).__name__}")
