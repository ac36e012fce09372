"""Local worker processes: spawned (a fork would inherit thread pools mid-state), one compute
thread each, deaf to Ctrl-C (the terminal sends SIGINT to the whole process group; the parent
decides what stops and ends its workers itself, without a traceback from each).

Used by the audit's pool of processes (:mod:`intergen_phys.audit.backends`) and by the
projection of a sampled batch (:class:`intergen_phys.sampling.physics_hook.ProjectionHook`).
"""

from __future__ import annotations

import contextlib
import importlib
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor

from intergen_phys.threads import worker_environment


def quiet_worker() -> None:
    """A pool worker's start: Ctrl-C ignored, one compute thread (set before the worker's jobs
    import numpy or MuJoCo, which read it once)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.update(worker_environment(1))


@contextlib.contextmanager
def one_thread_environment() -> Iterator[None]:
    """The environment of one compute thread each, around the submits that spawn workers (a pool
    spawns its processes as jobs arrive; a spawned process inherits the environment at start, and
    a user script that is the main module is imported by each worker before its initializer runs)."""
    wanted = worker_environment(1)
    saved = {k: os.environ.get(k) for k in wanted}
    os.environ.update(wanted)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def spawn_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes started by :func:`quiet_worker`."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=quiet_worker)


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """End a pool now: queued jobs cancelled, running workers terminated (a job is whole or absent)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # shutdown() forgets them
    for process in processes:
        if process.is_alive():
            process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(timeout=2)


def _import(module: str) -> int:
    """A warm-up job: import ``module`` in the worker; its process id (a module does not pickle)."""
    importlib.import_module(module)
    return os.getpid()


class WorkerPool:
    """A pool of ``workers`` spawned processes that starts on first use (:meth:`submit`) and starts
    afresh after :meth:`stop`; :meth:`warm` starts the workers ahead of their first jobs."""

    def __init__(self, workers: int):
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def submit(self, fn, /, *args) -> Future:
        if self._pool is None:
            self._pool = spawn_pool(self.workers)
        with one_thread_environment():  # the pool spawns its processes as the first jobs arrive
            return self._pool.submit(fn, *args)

    def warm(self, module: str) -> list[Future]:
        """Start every worker now, importing ``module`` (the jobs' own), while this process goes on;
        the warm-up jobs' futures (each worker's process id)."""
        return [self.submit(_import, module) for _ in range(self.workers)]

    def stop(self) -> None:
        """End the workers now (Ctrl-C, a failed job): queued jobs cancelled, running ones terminated."""
        if self._pool is not None:
            stop_workers(self._pool)
            self._pool = None

    def close(self) -> None:
        """Let the workers finish what they have and exit."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
