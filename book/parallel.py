"""Running the build's independent jobs in worker processes, within the machine's cores.

A job is a function call (its result must pickle) with the names of the jobs it must wait for. Of the jobs
whose prerequisites are done, the one listed first starts first, so listing the longest chain
first (the 20000-frame dialog) keeps it off the end of the build. Each job runs in its own
process, the same whatever the number of workers, so the results do not depend on it.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import resource
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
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


def busy_seconds() -> float | None:
    """Core-seconds the whole machine has spent busy since boot (``/proc/stat``: all but idle and
    I/O wait), or None where there is no such file. Unlike :func:`cpu_seconds`, it also counts
    processes that are not this one's waited-for children, such as a Dask cluster's workers
    (forked from a forkserver) that a notebook starts, and anything else the machine runs."""
    try:
        ticks = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    return (sum(ticks[:8]) - ticks[3] - ticks[4]) / os.sysconf("SC_CLK_TCK")


def _child(conn, fn, args) -> None:
    """Run one job in a worker process and send ``(ok, result or exception, (wall, CPU seconds))``
    back: the CPU of this process from here on and of the children it waited for (a notebook's
    kernel, a pool's workers); a new process has waited for none yet."""
    from replicate.outputs import raise_on_signals

    raise_on_signals()             # a terminate from the parent unwinds the job (its kernel is shut down)
    t, c = time.perf_counter(), cpu_seconds()

    def spent():
        return time.perf_counter() - t, cpu_seconds() - c

    try:
        value = fn(*args)
        conn.send((True, value, spent()))
    except BaseException as err:   # noqa: BLE001 -- every failure goes back to the parent
        try:
            conn.send((False, err, spent()))
        except Exception:          # an exception that does not pickle: its text
            conn.send((False, RuntimeError("".join(traceback.format_exception(err))), spent()))


def run_jobs(jobs: list[Job], workers: int,
             on_done: Callable[[Job, Any, float, float], None] | None = None) -> dict:
    """Run ``jobs``, at most ``workers`` at a time, each in a process of its own; ``{name: result}``.

    ``on_done(job, result, wall seconds, CPU seconds)`` is called in this process as each finishes. The first
    exception a job raises is raised here; on it, or on any exception in this process (an
    interrupt), the running jobs are terminated and waited for, so none outlives the build.
    """
    names = [j.name for j in jobs]
    unknown = {a for j in jobs for a in j.after} - set(names)
    if unknown or len(set(names)) != len(names):
        raise ValueError(f"jobs: unknown prerequisites {sorted(unknown)} or repeated names")
    from replicate.processes import start_method

    ctx = multiprocessing.get_context(start_method())    # the build forks; a test process spawns
    results: dict[str, Any] = {}
    waiting = list(jobs)
    running: dict = {}
    try:
        while waiting or running:
            ready = [j for j in waiting if all(a in results for a in j.after)]
            for job in ready[:max(1, workers) - len(running)]:
                waiting.remove(job)
                parent, child = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_child, args=(child, job.fn, job.args), name=job.name)
                proc.start()
                child.close()
                running[parent] = (job, proc)
            if not running:
                raise ValueError(f"jobs waiting on each other: {[j.name for j in waiting]}")
            for conn in multiprocessing.connection.wait(list(running)):
                job, proc = running.pop(conn)
                try:
                    ok, value, (wall, cpu) = conn.recv()
                except EOFError:
                    ok, value, wall, cpu = False, None, 0.0, 0.0
                proc.join()
                if not ok:
                    raise value if value is not None else RuntimeError(
                        f"job {job.name!r} died (exit code {proc.exitcode})")
                results[job.name] = value
                if on_done is not None:
                    on_done(job, value, wall, cpu)
    finally:
        for _, proc in running.values():
            proc.terminate()
        for _, proc in running.values():
            proc.join()
    return results
