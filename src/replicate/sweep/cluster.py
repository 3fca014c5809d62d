"""The Dask cluster a sweep runs on: a running scheduler, or a local cluster forked from a
forkserver that has imported the package."""

from __future__ import annotations

import multiprocessing
import os
from contextlib import contextmanager

__all__ = ["connect", "dashboard"]

#: What the local cluster's forkserver imports once, so that every worker process it forks starts
#: with the task functions and their libraries loaded (a spawned worker imports them anew): with
#: the SciPy modules the tasks import on first use (about 1 s of CPU in each worker otherwise).
_PRELOAD = ["distributed", "replicate.sweep.tasks", "scipy.signal", "scipy.stats"]
#: The code version that this process's forkserver imported, once it is set up.
_forkserver_code: str | None = None


def _start_method(code: str) -> str:
    """How the local cluster starts its workers: ``"forkserver"``, or ``"spawn"`` when the package's
    source has changed since this process's forkserver imported it (its workers would run the old
    code under the new code's task keys)."""
    global _forkserver_code
    from distributed.utils import get_mp_context

    if _forkserver_code is None:
        import dask

        with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
            get_mp_context()          # Dask sets its forkserver preload the first time; ours replaces it
        multiprocessing.get_context("forkserver").set_forkserver_preload(_PRELOAD)
        _forkserver_code = code
    return "forkserver" if code == _forkserver_code else "spawn"


@contextmanager
def connect(scheduler: str | None, workers: int | None, code: str):
    """A client of the scheduler at ``scheduler``, or of a new ``LocalCluster`` closed on exit.

    The local workers are forked from a forkserver that has imported the package
    (:func:`_start_method`), not spawned: each spawned worker starts Python and imports Dask,
    NumPy, SciPy and the package anew, seconds of CPU before its first task, paid by every
    cluster and taken from the other workers' cores. The forkserver is single-threaded, so
    forking it is safe; it outlives the cluster and serves the next sweep of the same process.

    Parameters
    ----------
    scheduler : str or None
        A running scheduler's address (``tcp://host:8786``).
    workers : int or None
        The local cluster's worker processes (default: the machine's cores).
    code : str
        The :func:`~replicate.sweep.plan.code_version` of the tasks to run.
    """
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    # the settings must hold while the cluster lives: a nanny restarting a killed worker reads them.
    # Dask's default MALLOC_TRIM_THRESHOLD_ of 64 KiB also turns off glibc's adaptive mmap
    # threshold, so every NumPy array above 128 KiB is mapped, page-faulted and unmapped anew:
    # it doubled the sweep's CPU (most of it system time)
    with dask.config.set({"distributed.worker.multiprocessing-method": _start_method(code),
                          "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}), \
            LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                         dashboard_address=":0") as cluster, Client(cluster) as client:
        yield client


def dashboard(client) -> str | None:
    """The address of the cluster's dashboard, or None where it has none."""
    try:
        return client.dashboard_link if "dashboard" in client.scheduler_info().get("services", {}) else None
    except Exception:                       # a scheduler too old to say: no address to print
        return None
