"""Running the build's independent jobs in worker processes, within the machine's cores.

A job is a picklable function call with the names of the jobs it must wait for. Of the jobs
whose prerequisites are done, the one listed first starts first, so listing the longest chain
first (the 20000-frame dialog) keeps it off the end of the build. Each job runs in its own
process, the same whatever the number of workers, so the results do not depend on it.
"""

from __future__ import annotations

import multiprocessing
import os
import resource
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any, Callable


@dataclass
class Job:
    """``fn(*args)`` once every job named in ``after`` has finished."""

    name: str
    fn: Callable
    args: tuple = ()
    after: tuple = field(default_factory=tuple)


def default_workers() -> int:
    """The cores this process may use (``REPLICATE_BUILD_WORKERS`` overrides)."""
    return int(os.environ.get("REPLICATE_BUILD_WORKERS") or len(os.sched_getaffinity(0)))


def cpu_seconds() -> float:
    """User and system CPU time of this process and of its finished children."""
    return sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
               for f in ("ru_utime", "ru_stime"))


def _timed(fn, args):
    t = time.perf_counter()
    return fn(*args), time.perf_counter() - t


def run_jobs(jobs: list[Job], workers: int, on_done: Callable[[Job, Any, float], None] | None = None) -> dict:
    """Run ``jobs`` on ``workers`` processes; ``{name: result}``.

    ``on_done(job, result, seconds)`` is called in this process as each finishes. The first
    exception a job raises is raised here, after the running jobs have finished (no new one starts).
    """
    names = [j.name for j in jobs]
    unknown = {a for j in jobs for a in j.after} - set(names)
    if unknown or len(set(names)) != len(names):
        raise ValueError(f"jobs: unknown prerequisites {sorted(unknown)} or repeated names")
    results: dict[str, Any] = {}
    waiting = list(jobs)
    running = {}
    # a fresh interpreter per worker: nothing of this process's state (threads, imports) is inherited
    with ProcessPoolExecutor(max(1, workers), mp_context=multiprocessing.get_context("spawn")) as pool:
        while waiting or running:
            ready = [j for j in waiting if all(a in results for a in j.after)]
            for job in ready[:max(1, workers) - len(running)]:
                waiting.remove(job)
                running[pool.submit(_timed, job.fn, job.args)] = job
            if not running:
                raise ValueError(f"jobs waiting on each other: {[j.name for j in waiting]}")
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                job = running.pop(future)
                try:
                    result, seconds = future.result()
                except BaseException:
                    waiting.clear()
                    wait(running)
                    raise
                results[job.name] = result
                if on_done is not None:
                    on_done(job, result, seconds)
    return results
