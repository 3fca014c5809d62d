"""How worker processes start: forked where that is safe, spawned where it could hang."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

__all__ = ["start_method"]

#: Threads that a fork leaves consistent: jemalloc's background purger (pyarrow's allocator,
#: imported with papermill) is stopped and restarted around a fork by jemalloc's own handlers.
FORK_SAFE_THREADS = frozenset({"jemalloc_bg_thd"})


def start_method() -> str:
    """``"fork"`` where this process runs a single thread, else ``"spawn"``.

    A forked child inherits every lock as it was at the fork but only the forking thread: a lock
    another thread held (the allocator's, the logging module's, OpenCV's or Dask's thread pools',
    as in a test process or a notebook kernel) is never released in the child, which then hangs
    on it. Forking is cheap, so a single-threaded command-line process (``make data``, the book's
    build) still forks. The kernel's list (``/proc/self/task``) includes the threads native
    libraries start, which :mod:`threading` does not see; :data:`FORK_SAFE_THREADS` are not
    counted.
    """
    tasks = Path("/proc/self/task")
    if not tasks.is_dir():              # not Linux: the platform's default is its safe choice
        return multiprocessing.get_start_method()
    names = []
    for task in tasks.iterdir():
        try:
            names.append((task / "comm").read_text().strip())
        except OSError:                 # a thread that ended meanwhile
            pass
    return "fork" if sum(n not in FORK_SAFE_THREADS for n in names) == 1 else "spawn"
