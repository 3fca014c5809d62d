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


def _child(conn, fn, args) -> None:
    """Run one job in a worker process and send ``(ok, result or exception, seconds)`` back."""
    from replicate.outputs import raise_on_signals

    raise_on_signals()             # a terminate from the parent unwinds the job (its kernel is shut down)
    t = time.perf_counter()
    try:
        conn.send((True, fn(*args), time.perf_counter() - t))
    except BaseException as err:   # noqa: BLE001 -- every failure goes back to the parent
        try:
            conn.send((False, err, time.perf_counter() - t))
        except Exception:          # an exception that does not pickle: its text
            conn.send((False, RuntimeError("".join(traceback.format_exception(err))), time.perf_counter() - t))


def run_jobs(jobs: list[Job], workers: int, on_done: Callable[[Job, Any, float], None] | None = None) -> dict:
    """Run ``jobs``, at most ``workers`` at a time, each in a process of its own; ``{name: result}``.

    ``on_done(job, result, seconds)`` is called in this process as each finishes. The first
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
                    ok, value, seconds = conn.recv()
                except EOFError:
                    ok, value, seconds = False, None, 0.0
                proc.join()
                if not ok:
                    raise value if value is not None else RuntimeError(
                        f"job {job.name!r} died (exit code {proc.exitcode})")
                results[job.name] = value
                if on_done is not None:
                    on_done(job, value, seconds)
    finally:
        for _, proc in running.values():
            proc.terminate()
        for _, proc in running.values():
            proc.join()
    return results
