"""How worker processes start: forked where that is safe, spawned where it could hang."""

from __future__ import annotations

import multiprocessing
import os

__all__ = ["start_method"]


def start_method() -> str:
    """``"fork"`` where this process runs a single thread, else ``"spawn"``.

    A forked child inherits every lock as it was at the fork but only the forking thread: a lock
    another thread held (the allocator's, the logging module's, OpenCV's or Dask's thread pools',
    as in a test process or a notebook kernel) is never released in the child, which then hangs
    on it. Forking is cheap, so a single-threaded command-line process (``make data``, the book's
    build) still forks. The kernel's count (``/proc/self/task``) includes the threads native
    libraries start, which :mod:`threading` does not see.
    """
    try:
        threads = len(os.listdir("/proc/self/task"))
    except OSError:                     # not Linux: the platform's default is its safe choice
        return multiprocessing.get_start_method()
    return "fork" if threads == 1 else "spawn"
