"""A local Ray, as every part of this package that starts one starts it (Ray, the ``sweep`` extra, is imported inside
the functions only)."""

from __future__ import annotations

import contextlib
import os

LOCAL_RAY_ENV = {"RAY_memory_monitor_refresh_ms": "0"}
"""Environment of a local Ray started by this package (the sweeps' :func:`~trafficsmooth.studies.sweep.train_sweep`,
the evaluation engine's Ray backend); a value already set wins. Ray's memory monitor kills a worker, an
OutOfMemoryError deep in Ray, as soon as the machine's memory use passes its threshold (95 %), whichever process
uses the memory; a refresh period of 0 switches the monitor off (Ray's documented switch), so a memory spike of
another process does not stop the work. A real shortage is then the kernel's to handle, and a killed worker fails
its sweep or study with its message."""


@contextlib.contextmanager
def local_ray_env():
    """Set :data:`LOCAL_RAY_ENV` (where not already set) while the block starts a local Ray; restore after. The
    raylet, the process that monitors memory, inherits the environment when it starts."""
    saved = {k: os.environ.get(k) for k in LOCAL_RAY_ENV}
    for key, value in LOCAL_RAY_ENV.items():
        os.environ.setdefault(key, value)
    try:
        yield
    finally:
        for key, old in saved.items():
            if old is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = old


def init_local_ray(cpus: int | None = None, verbose: int = 1) -> None:
    """Start a local Ray with ``cpus`` CPUs (default: all) and :data:`LOCAL_RAY_ENV`."""
    import ray

    with local_ray_env():
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=verbose > 1, configure_logging=False)
