"""`replicate sweep`: the same numbers as evaluate run serially, and honest under faults.

Two short synthetic videos (120 frames of 160x120, an AAM from 8 annotated frames) and a file
that is no video, x 2 settings x 2 seeds, on local clusters of 2 single-threaded workers.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from replicate.errors import InputError
from replicate.evaluation import MEASURED, OVERLAPS
from replicate.generators import MODELS
from replicate.outputs import MARKER
from replicate.sweep import run_sweep
from replicate.sweepfile import read_sweep

# sweeps on a Dask cluster of local workers
pytestmark = pytest.mark.slow

pytest.importorskip("dask.distributed")

VIDEOS = {"A": 1, "B": 2}          # name: seed of the synthetic "no" video
SWEEP = """
seed = 0
n_seeds = 2
[[videos]]
name = "A"
video = "A/video.mp4"
annotations = "A-annotations"
[[videos]]
name = "B"
video = "B/video.mp4"
annotations = "B-annotations"
[[videos]]
name = "bad"
video = "bad.mp4"
annotations = "A-annotations"
[grid]
n_groups = ["auto", 3]
"""


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    from data_synth.generate import render_sequence

    root = tmp_path_factory.mktemp("sweep")
    for name, seed in VIDEOS.items():
        render_sequence("no", root / name, seed=seed, n_frames=120, size=(160, 120), progress=False)
        (root / f"{name}-annotations").mkdir()
        for p in sorted((root / name / "annotations").glob("*.pts"))[::5]:
            shutil.copy(p, root / f"{name}-annotations")
    (root / "bad.mp4").write_bytes(b"no face here, nor any frame\n" * 100)
    (root / "sweep.toml").write_text(SWEEP)
    return root


@pytest.fixture(scope="module")
def baseline(inputs):
    """The uninterrupted sweep on a 2-worker LocalCluster."""
    return run_sweep(read_sweep(inputs / "sweep.toml", out=inputs / "baseline"), workers=2, progress=False)


def tasks_done(out: Path) -> dict:
    """``{task folder: its marker's mtime}`` of the stored tasks."""
    return {p.parent: p.stat().st_mtime_ns for p in (out / "tasks").glob(f"*/*/{MARKER}")}


#: Every good video tracked and evaluated serially, printed as one JSON object keyed "NAME SETTING".
SERIAL = """
import json, sys
from pathlib import Path
from replicate import evaluation
from replicate.io import to_json
from replicate.tracking import track_video

root, results = Path(sys.argv[1]), {}
for name in sys.argv[2:]:
    run = track_video(root / name / "video.mp4", root / f"{name}-annotations")
    for n_groups, label in ((None, "n_groups=auto junction=smooth"), (3, "n_groups=3 junction=smooth")):
        results[f"{name} {label}"] = evaluation.evaluate(run.result.c, run.fps, n_seeds=2, seed=0, n_groups=n_groups)[0].data
print(to_json(results))
"""


def test_same_results_as_evaluate_run_serially(inputs, baseline):
    import dask

    # serially, in the environment Dask starts its workers in (one BLAS thread): OpenBLAS's last
    # bits depend on its thread count, so a process with more threads tracks differently
    env = {**os.environ, **{k: str(v) for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()}}
    serial = json.loads(subprocess.run([sys.executable, "-c", SERIAL, str(inputs), *VIDEOS], env=env,
                                       capture_output=True, text=True, check=True).stdout)
    results = {}
    for p in (baseline.out / "tasks" / "setting").glob(f"*/results.json"):
        r = json.loads(p.read_text())
        results[f"{r.pop('video')} {r.pop('setting')}"] = r
    assert len(results) == 4                          # the good videos x 2 settings; the bad one failed
    assert results.keys() == serial.keys()
    for place, swept in results.items():
        swept.pop("timings"), serial[place].pop("timings")
        assert json.dumps(swept) == json.dumps(serial[place])
        name, label = place.split(" ", 1)
        rows = baseline.table[(baseline.table.video == name) & (baseline.table.setting == label)]
        for side in ("training", "heldout"):
            for kind in ("position", "speed"):
                got = rows[(rows.generator == "ours") & (rows.measure == kind)].sort_values("seed")[side]
                assert got.tolist() == serial[place]["scores"][side]["ours"][kind]["mu_seeds"]


def test_table_is_tidy_and_written(baseline):
    table = baseline.table
    good = table[table.video != "bad"]
    # per video x setting x seed: every generator scored, its 2 overlaps and its seeded measures,
    # and ours' junction ratios with and without the residual
    assert (good.error == "").all()
    for _, rows in good.groupby(["video", "setting", "seed"]):
        scored = set(rows[rows.measure == "position"].generator)
        assert {"ours", "ours_no_residuals", "ar2", "textures", "iid"} <= scored <= set(MODELS)
        expected = ({(g, k) for g in scored for k in OVERLAPS} | {("ours", "jump_ratio"), ("ours_no_residuals", "jump_ratio")}
                    | {(g, m) for g in scored - {"ours_no_residuals"} for m in MEASURED})
        assert set(zip(rows.generator, rows.measure)) == expected and len(rows) == len(expected)
    assert not good.duplicated(["video", "setting", "seed", "generator", "measure"]).any()
    assert good.loc[good.measure.isin(["position", "speed"]), ["training", "heldout"]].notna().all().all()
    for stem in ("table", "summary"):
        assert pd.read_parquet(baseline.out / f"{stem}.parquet").shape == (table if stem == "table" else baseline.summary).shape
        assert (baseline.out / f"{stem}.csv").is_file()
    s = baseline.summary
    ours = s[(s.video == "A") & (s.generator == "ours") & (s.measure == "position")]
    assert (ours.seeds == 2).all() and ours.p_vs_ar2_heldout.notna().all()


def test_bad_video_gives_error_rows_and_the_others_complete(baseline):
    bad = baseline.table[baseline.table.video == "bad"]
    assert len(bad) == 2 * 2                          # one row per setting x seed
    assert bad.error.str.startswith("track: ").all() and bad.error.str.contains("bad.mp4").all()
    assert not bad.error.str.contains("\n").any()
    assert baseline.errors == 4
    assert baseline.computed["track"] == baseline.computed["baselines"] == 3 and baseline.computed["seed"] == 12


def test_killed_worker_table_complete_and_equal(inputs, baseline, tmp_path):
    from dask.distributed import Client, LocalCluster

    out = tmp_path / "killed"
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        killed = {}

        def kill_when_a_video_is_tracked():
            while not list((out / "tasks" / "track").glob(f"*/{MARKER}")):
                time.sleep(0.01)
            killed["settings done"] = len(list((out / "tasks" / "setting").glob(f"*/{MARKER}")))
            os.kill(pids[0], signal.SIGKILL)

        killer = threading.Thread(target=kill_when_a_video_is_tracked, daemon=True)
        killer.start()
        outcome = run_sweep(read_sweep(inputs / "sweep.toml", out=out), scheduler=cluster.scheduler_address,
                            progress=False)
        killer.join(timeout=5)
    assert killed and killed["settings done"] < 4       # the worker died mid-sweep
    pd.testing.assert_frame_equal(outcome.table, baseline.table)
    pd.testing.assert_frame_equal(outcome.summary, baseline.summary)


def test_interrupted_sweep_resumes_without_recomputing(inputs, baseline, tmp_path):
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "replicate.cli", "sweep", str(inputs / "sweep.toml"),
                             "--out", str(out), "--workers", "1", "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((out / "tasks" / "track").glob(f"*/{MARKER}")) and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGINT, err
    before = tasks_done(out)
    total = sum(baseline.computed.values()) - 10          # the 10 tasks of the bad video never store a result
    assert 0 < len(before) < total
    outcome = run_sweep(read_sweep(inputs / "sweep.toml", out=out), workers=2, progress=False)
    after = tasks_done(out)
    assert all(after[p] == t for p, t in before.items())   # what finished was not rewritten
    assert sum(outcome.reused.values()) == len(before)
    assert len(after) == total and sum(outcome.computed.values()) - 10 == total - len(before)
    pd.testing.assert_frame_equal(outcome.table, baseline.table)


def test_local_workers_start_with_the_package_imported():
    """Forked from a forkserver that imported the package, until its source changes: then spawned."""
    import sys as worker_sys
    from replicate.sweep import cluster, code_version

    def imported():
        return "replicate.evaluation" in worker_sys.modules

    code = code_version()
    with cluster.connect(None, 1, code) as client:
        assert list(client.run(imported).values()) == [True]
    with cluster.connect(None, 1, code + "-edited") as client:
        assert list(client.run(imported).values()) == [False]



def _malloc_environment() -> list:
    """The MALLOC_ variables of this process's environment when it was executed, which glibc read."""
    return [v for v in Path("/proc/self/environ").read_bytes().split(b"\0") if v.startswith(b"MALLOC_")]


@pytest.mark.skipif(not Path("/proc/self/environ").is_file(), reason="needs Linux's /proc")
def test_local_workers_keep_glibcs_adaptive_mmap_threshold():
    """Dask's MALLOC_TRIM_THRESHOLD_ is not set when the local workers start (Dask's own
    os.environ may still hold it, leaked by another cluster): it turns off glibc's adaptive mmap
    threshold, and the page faults of arrays mapped anew doubled a sweep's CPU."""
    from replicate.sweep import cluster, code_version

    with cluster.connect(None, 1, code_version()) as client:
        assert list(client.run(_malloc_environment).values()) == [[]]

def test_bad_sweep_files_are_refused_in_one_line(inputs, tmp_path):
    cases = {"[grid]\nwidth = [1]\n[[videos]]\nname='A'\nvideo='A/video.mp4'\nannotations='A-annotations'\n":
             "grid.width is not a parameter",
             "[[videos]]\nname='A'\nvideo='A/video.mp4'\n": "give annotations, auto_annotate = N",
             "[[videos]]\nname='A'\nvideo='missing.mp4'\nannotations='A-annotations'\n": "is not an existing file"}
    for i, (text, message) in enumerate(cases.items()):
        path = inputs / f"bad{i}.toml"
        path.write_text(text)
        with pytest.raises(InputError, match=message):
            read_sweep(path, out=tmp_path / "out")
    proc = subprocess.run([sys.executable, "-m", "replicate.cli", "sweep", str(inputs / "bad0.toml"),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "grid.width" in proc.stderr
