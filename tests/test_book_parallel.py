"""book/parallel.py: jobs wait for their prerequisites, run at most `workers` at once, and a
failure stops the build without leaving a job running."""

import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "book"))
from parallel import Job, run_jobs  # noqa: E402


def _stamp(folder, name, seconds):
    """Record when the job ran, as ``start end`` in ``folder/name``."""
    t = time.time()
    time.sleep(seconds)
    (Path(folder) / name).write_text(f"{t} {time.time()}")
    return name.upper()


def _fail():
    raise ValueError("this job failed")


def _span(folder, name):
    return tuple(map(float, (Path(folder) / name).read_text().split()))


def test_prerequisites_order_and_worker_limit(tmp_path):
    jobs = [Job("a", _stamp, (tmp_path, "a", 0.3)), Job("b", _stamp, (tmp_path, "b", 0.3)),
            Job("c", _stamp, (tmp_path, "c", 0.1), ("a", "b"))]
    done = []
    assert run_jobs(jobs, 2, on_done=lambda job, result, s: done.append(job.name)) == {"a": "A", "b": "B", "c": "C"}
    a, b, c = (_span(tmp_path, n) for n in "abc")
    assert a[0] < b[1] and b[0] < a[1]                  # a and b ran at once
    assert c[0] >= max(a[1], b[1]) and done[-1] == "c"  # c after both
    run_jobs([Job(n, _stamp, (tmp_path, n, 0.2)) for n in ("x", "y")], 1)
    assert _span(tmp_path, "y")[0] >= _span(tmp_path, "x")[1]   # one worker: one after the other


def test_a_failure_stops_the_running_jobs(tmp_path):
    t = time.perf_counter()
    with pytest.raises(ValueError, match="this job failed"):
        run_jobs([Job("slow", _stamp, (tmp_path, "slow", 30)), Job("bad", _fail),
                  Job("later", _stamp, (tmp_path, "later", 0), ("slow",))], 2)
    assert time.perf_counter() - t < 20                 # the slow job was stopped, not awaited
    assert not (tmp_path / "slow").exists() and not (tmp_path / "later").exists()
