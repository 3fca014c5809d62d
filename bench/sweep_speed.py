"""The sweep on Dask: speed-up of 2 local workers against 1, scheduler overhead per task, and the
cost of a large sweep scaled from the per-task costs measured here.

The sweep: the synthetic V1 and V2 (with their second takes; rendered into data/synth/ if
missing, as `make data` does) x the book's sensitivity grid (K in auto, 4, 12, 20 x n in auto,
10, 40: 12 settings) x 3 seeds. A first sweep tracks the two videos (and times it); the timed
runs on 1 and 2 workers start from output folders holding only those two track tasks, so they
time the grid: every fit, seed and setting task.

Two timings of the grid, each on 1 and on 2 workers:

- in this process (the target's; the definition is unchanged): ``run_sweep`` from the call to
  its return, starting and closing its own ``LocalCluster`` (cluster start, the grid, the
  tables). The workers are forked from the forkserver that the first (tracking) sweep started,
  which has imported the package; so, as in any process running more than one sweep, neither
  run pays the workers' imports, which a fresh process pays once (the cold timings include it);
- cold: ``python -m replicate.cli sweep`` in a new process each, from its start to its exit
  (Python and the package imported, the forkserver started, the cluster, the tables).

Beside each wall time, the CPU seconds of this process (client and scheduler) and of the
workers, so that a run on a shared machine can be read: other processes on the same cores
lower the speed-up, not the CPU seconds.

    .venv/bin/python bench/sweep_speed.py [--seeds 3] [--keep DIR]

Targets: speed-up of 2 workers over 1 >= 1.7 (in this process). The machine's load average is
printed beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "synth"
TARGET_SPEEDUP = 1.7
#: The scaled sweep of the issue: videos x settings x seeds, on these core counts.
SCALE = (100, 27, 5)
CORES = (1, 2, 64)
GRID = {"n_groups": ["auto", 4, 12, 20], "n_neighbours": ["auto", 10, 40]}


def sweep_file(folder: Path, seeds: int) -> Path:
    lines = [f"seed = 0\nn_seeds = {seeds}\n"]
    for name, scenario in (("V1", "no"), ("V2", "expressions")):
        lines.append(f'[[videos]]\nname = "{name}"\nvideo = "{DATA / scenario / "video.mp4"}"\n'
                     f'annotations = "{DATA / scenario / "annotations"}"\n'
                     f'reference_video = "{DATA / f"{scenario}-take2" / "video.mp4"}"\n'
                     f'reference_annotations = "{DATA / f"{scenario}-take2" / "annotations"}"\n')
    lines.append("[grid]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in GRID.items()))
    path = folder / "sweep.toml"
    path.write_text("\n".join(lines))
    return path


def task_seconds(out: Path) -> dict:
    """Per stage, the compute seconds of every stored task (from its JSON); a setting task's own
    time is its ``generate_and_score`` less its seeds'."""
    def read(pattern):
        return [json.loads(p.read_text()) for p in (out / "tasks").glob(pattern)]

    seeds = read("seed/*/record.json")
    by_setting: dict = {}
    for r in seeds:
        by_setting[r["video"], r["setting"]] = by_setting.get((r["video"], r["setting"]), 0.0) + r["seconds"]
    return {"track": {r["video"]: r["seconds"] for r in read("track/*/track.json")},
            "fit": [r["seconds"] for r in read("fit/*/fit.json")],
            "seed": [r["seconds"] for r in seeds],
            "setting": [r["timings"]["generate_and_score"] - by_setting[r["video"], r["setting"]]
                        for r in read("setting/*/results.json")]}


def overhead_per_task(workers: int = 2, n: int = 500) -> float:
    """Wall seconds per no-op task through a local cluster, submitted and awaited as the sweep does."""
    from dask.distributed import Client, LocalCluster, as_completed

    with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        client.submit(abs, -1).result()          # warm up
        t = time.perf_counter()
        list(as_completed([client.submit(abs, -i, key=f"noop-{i}") for i in range(n)]))
        return (time.perf_counter() - t) / n


def cpu_seconds() -> tuple[float, float]:
    """CPU seconds so far of this process, and of its children with what they have reaped (the
    forkserver reaps the workers it forked)."""
    import psutil

    own = os.times()
    kids = [p.cpu_times() for p in psutil.Process().children()]
    return (own.user + own.system, own.children_user + own.children_system
            + sum(t.user + t.system + t.children_user + t.children_system for t in kids))


def fresh(out: Path, tracked: Path) -> None:
    """``out``: an earlier sweep's folder holding only ``tracked``'s track tasks."""
    from replicate.outputs import MARKER

    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(tracked / "tasks" / "track", out / "tasks" / "track")
    shutil.copy2(tracked / MARKER, out / MARKER)


def main(argv=None) -> int:
    from data_synth.generate import render_sequence
    from replicate.sweep import code_version, run_sweep
    from replicate.sweep.cluster import connect
    from replicate.sweepfile import read_sweep

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--keep", help="keep the sweeps' output folders here")
    args = p.parse_args(argv)
    for scenario in ("no", "expressions"):
        for seed, suffix in ((1, ""), (2, "-take2")):
            render_sequence(scenario, DATA / f"{scenario}{suffix}", seed=seed, progress=False)
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    spec = sweep_file(tmp, args.seeds)
    t = time.perf_counter()
    tracked = run_sweep(read_sweep(spec, out=tmp / "tracked"), workers=2, progress=False)
    print(f"tracking V1 and V2 (and their second takes) on 2 workers: {time.perf_counter() - t:.1f} s, "
          f"{tracked.computed['track']} track tasks")
    if not tracked.computed["track"]:          # tracked already (--keep): start the forkserver as tracking would
        with connect(None, 1, code_version()):
            pass
    wall, outs = {}, {}
    for workers in (1, 2):
        out = tmp / f"workers{workers}"
        fresh(out, tmp / "tracked")
        load = os.getloadavg()[0]
        cpu = cpu_seconds()
        t = time.perf_counter()
        outcome = run_sweep(read_sweep(spec, out=out), workers=workers, progress=False)
        wall[workers] = time.perf_counter() - t
        own, kids = (b - a for a, b in zip(cpu, cpu_seconds()))
        outs[workers] = outcome
        print(f"{workers} worker(s): {wall[workers]:.1f} s for {sum(outcome.computed.values())} tasks "
              f"({outcome.errors} error rows); CPU: this process {own:.1f} s, workers {kids:.1f} s "
              f"(load average before {load:.1f}, after {os.getloadavg()[0]:.1f})")
    assert outs[1].table.equals(outs[2].table), "the two sweeps' tables differ"
    speedup = wall[1] / wall[2]
    print(f"speed-up, 2 workers against 1: {speedup:.2f}x (target >= {TARGET_SPEEDUP}): "
          f"{'PASS' if speedup >= TARGET_SPEEDUP else 'MISS'}")
    cold = {}
    for workers in (1, 2):
        out = tmp / f"cold{workers}"
        fresh(out, tmp / "tracked")
        load = os.getloadavg()[0]
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "replicate.cli", "sweep", str(spec), "--out", str(out),
                        "--workers", str(workers), "--quiet"], check=True, capture_output=True)
        cold[workers] = time.perf_counter() - t
        print(f"cold, replicate sweep in a new process on {workers} worker(s): {cold[workers]:.1f} s "
              f"(load average before {load:.1f}, after {os.getloadavg()[0]:.1f})")
    print(f"cold speed-up, 2 workers against 1: {cold[1] / cold[2]:.2f}x")
    overhead = overhead_per_task()
    print(f"scheduler overhead per task (500 no-op tasks on 2 workers): {overhead * 1e3:.2f} ms")

    costs = task_seconds(tmp / "workers1")
    costs["track"] = task_seconds(tmp / "tracked")["track"]
    n_tasks = sum(outs[1].computed.values())
    total = sum(costs["track"].values()) + sum(costs["fit"]) + sum(costs["seed"]) + sum(costs["setting"])
    grid = total - sum(costs["track"].values())
    print(f"1 worker: {grid:.1f} s of task compute in {wall[1]:.1f} s wall "
          f"({(wall[1] - grid) / n_tasks * 1e3:.1f} ms a task beyond the compute, cluster start included)")
    mean = {k: sum(v) / len(v) for k, v in costs.items() if k != "track" and v}
    track = costs["track"].get("V2", max(costs["track"].values()))
    print("per-task costs (V1 and V2): track " + ", ".join(f"{k} {v:.1f} s" for k, v in costs["track"].items())
          + f"; fit {mean['fit']:.3f} s, seed {mean['seed']:.3f} s, setting {mean['setting']:.3f} s (means)")
    videos, settings, seeds = SCALE
    counts = {"track": videos, "fit": videos * settings, "seed": videos * settings * seeds,
              "setting": videos * settings}
    work = counts["track"] * track + sum(counts[k] * mean[k] for k in ("fit", "seed", "setting"))
    chain = track + mean["fit"] + mean["seed"] + mean["setting"]
    tasks = sum(counts.values())
    print(f"scaled: {videos} videos x {settings} settings x {seeds} seeds = {tasks} tasks, "
          f"{work / 3600:.1f} CPU hours at V2's costs (1069 frames; a video's track {track:.0f} s)")
    print(f"  bounds: the work over the cores; one video's chain ({chain:.0f} s); the scheduler's "
          f"{tasks} x {overhead * 1e3:.1f} ms = {tasks * overhead:.0f} s")
    for cores in CORES:
        est = max(work / cores, chain, tasks * overhead)
        print(f"  on {cores:3d} cores: about {est / 3600:.2f} h")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
