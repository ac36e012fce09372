"""How many compute threads this process uses: one setting for PyTorch, OpenMP and the BLAS.

Each library sizes its thread pool to the machine by default. Two jobs on one 2-core machine then
run four busy threads on two cores, and OpenMP's threads, which spin while they wait for work
(``OMP_WAIT_POLICY=ACTIVE`` behaviour), slow both by an order of magnitude (measured with
``scripts/bench_threads.py``: two ``sample`` runs at once took 18x the time of one). So the CLI
makes waiting threads sleep (``OMP_WAIT_POLICY=PASSIVE``, unless the user set a policy), which
removes most of that, and :func:`limit_threads` sets one count for all the pools: the CLI calls it
from ``--threads`` (default: the cores this process may run on, :func:`usable_cores`); each audit
worker of a pool takes one thread.
"""

from __future__ import annotations

import os
import sys

#: The environment variables the native thread pools read when they start (spawned workers,
#: and torch when it has not been imported yet).
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, e.g. under ``taskset`` or a
    container's cpuset), never more than the machine has; at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def at_most_usable_cores(count: int, option: str) -> int:
    """``count`` lowered to :func:`usable_cores`, with a one-line notice on stderr naming ``option``
    when it was more (``--threads``, ``--workers``: never more than this process may use)."""
    cores = usable_cores()
    if count > cores:
        print(f"notice: {option} {count} is more than the {cores} core(s) this process may use; using {cores}",
              file=sys.stderr)
        return cores
    return count


def limit_threads(count: int) -> int:
    """Use ``count`` compute threads from now on (PyTorch intra-op, OpenMP, OpenBLAS/MKL); returns it.

    Sets the environment (read by torch at import and by spawned workers), torch's pool when torch
    is already loaded, and the already loaded BLAS pools through threadpoolctl.
    """
    if count < 1:
        from intergen_phys.errors import ParameterError

        raise ParameterError("threads", f"must be >= 1, got {count}")
    for name in THREAD_VARIABLES:
        os.environ[name] = str(count)
    # Read by OpenMP when torch loads it: waiting threads sleep instead of spinning on shared cores.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(count)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=count)
    return count


def worker_environment(count: int = 1) -> dict[str, str]:
    """The environment variables that give a worker process ``count`` threads."""
    return {name: str(count) for name in THREAD_VARIABLES}
