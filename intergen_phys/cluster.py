"""Ray for the jobs that scale out (the audit's clips, batch sampling's prompts): one way to
connect, and to leave the cluster as it was found."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def ray_session(address: str, workers: int, env: dict[str, str] | None = None) -> Iterator:
    """Ray, connected to the cluster at ``address`` (``local``: one started here with ``workers``
    CPUs; ``auto``, ``ray://host:10001``, ``host:6379``: that cluster), ``env`` set in its workers;
    shut down on leaving (Ctrl-C included) when this call started it. Yields the ``ray`` module."""
    try:
        import ray
    except ImportError:
        from intergen_phys.errors import IntergenPhysError

        raise IntergenPhysError("--ray needs Ray: pip install 'intergen-phys[ray]'") from None
    started = not ray.is_initialized()
    if started:
        runtime_env = {"env_vars": dict(env or {})}
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, runtime_env=runtime_env)
        else:
            ray.init(address=address, log_to_driver=False, runtime_env=runtime_env)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()
