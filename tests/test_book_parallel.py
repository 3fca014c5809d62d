"""book/parallel.py: jobs wait for their prerequisites, run at most `workers` at once, and a
failure stops the build without leaving a job running."""

import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "book"))
from parallel import Job, busy_seconds, cpu_seconds, run_jobs  # noqa: E402


def _stamp(folder, name, seconds):
    """Record when the job ran, as ``start end`` in ``folder/name``."""
    t = time.time()
    time.sleep(seconds)
    (Path(folder) / name).write_text(f"{t} {time.time()}")
    return name.upper()


def _meet(folder, name, other, timeout=60.0):
    """Say that this job has started, then wait for job ``other`` to say so too: True if it did
    while this one ran (the two ran at once), whatever the load on the machine."""
    t = time.time()
    (Path(folder) / f"{name}.started").touch()
    end = time.monotonic() + timeout
    while not (met := (Path(folder) / f"{other}.started").exists()) and time.monotonic() < end:
        time.sleep(0.01)
    (Path(folder) / name).write_text(f"{t} {time.time()}")       # as _stamp records it
    return met


def _spin(seconds, child_seconds=0.0):
    """Spend ``seconds`` of CPU here and ``child_seconds`` in a child process waited for."""
    import subprocess

    if child_seconds:
        subprocess.run([sys.executable, "-c", f"import time\nt = time.process_time()\n"
                        f"while time.process_time() - t < {child_seconds}: pass"], check=True)
    t = time.process_time()
    while time.process_time() - t < seconds:
        pass


def _fail():
    raise ValueError("this job failed")


def _span(folder, name):
    return tuple(map(float, (Path(folder) / name).read_text().split()))


def test_prerequisites_order_and_worker_limit(tmp_path):
    # a and b run at once: each waits to see the other start (not a race against a sleep, which
    # a loaded machine loses when starting the second process takes longer than the first job)
    jobs = [Job("a", _meet, (tmp_path, "a", "b")), Job("b", _meet, (tmp_path, "b", "a")),
            Job("c", _stamp, (tmp_path, "c", 0.1), ("a", "b"))]
    done = []
    assert run_jobs(jobs, 2, on_done=lambda job, result, wall, cpu: done.append(job.name)) == {"a": True, "b": True, "c": "C"}
    a, b, c = (_span(tmp_path, n) for n in "abc")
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


def test_each_job_reports_its_wall_and_cpu_seconds(tmp_path):
    # CPU: the job's own and its waited-for child's; a sleeping job spends wall time, not CPU
    seen = {}
    run_jobs([Job("spin", _spin, (0.4, 0.4)), Job("sleep", _stamp, (tmp_path, "sleep", 0.5))], 2,
             on_done=lambda job, result, wall, cpu: seen.update({job.name: (wall, cpu)}))
    assert seen["spin"][1] >= 0.75 and seen["spin"][0] >= 0.75
    assert seen["sleep"][0] >= 0.5 and seen["sleep"][1] < 0.3


@pytest.mark.skipif(not Path("/proc/stat").is_file(), reason="busy_seconds reads Linux's /proc/stat")
def test_the_machine_is_busy_at_least_as_long_as_this_process():
    b, c = busy_seconds(), cpu_seconds()
    _spin(0.5)
    assert busy_seconds() - b >= cpu_seconds() - c - 0.05        # clock ticks of 10 ms, on each core
