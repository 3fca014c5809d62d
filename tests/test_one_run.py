"""One per-video run, whichever door it comes in by: `replicate run`, the per-video template
(through `replicate report`), `replicate.run_video` and a one-video sweep give equal evaluations,
and every file they write reads back with the library's own readers."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from data_synth.generate import render_sequence
from replicate.archives import RUN_TRAJECTORIES, load_trajectory
from replicate.results import RUN_KEYS, Evaluation

pytestmark = pytest.mark.slow

SEEDS = 3
SWEEP = """
out = "sweep"
seed = 0
n_seeds = {seeds}

[[videos]]
name = "no"
video = "no/video.mp4"
annotations = "no/annotations"
reference_video = "no-take2/video.mp4"
reference_annotations = "no-take2/annotations"

[grid]
n_groups = ["auto"]
junction = ["smooth"]
"""


def _worker_environment() -> dict:
    """The environment Dask starts its workers in (one BLAS thread): OpenBLAS's last bits depend
    on its thread count, so the command's processes must run with the same to be comparable."""
    import dask
    import distributed  # noqa: F401  (it registers the configuration read here)

    return {**os.environ, **{k: str(v) for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()}}


API = """
import replicate
replicate.run_video("no/video.mp4", "no/annotations", reference=("no-take2/video.mp4", "no-take2/annotations"),
                    n_seeds={seeds}, render_seconds=None, out="api")
"""


def replicate(*args):
    r = subprocess.run([sys.executable, "-m", "replicate.cli", *map(str, args), "--quiet"], capture_output=True,
                       text=True, env=_worker_environment())
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """V1 and its second take, run by the three paths with the same settings and seeds."""
    from replicate.sweep import run_sweep
    from replicate.sweepfile import read_sweep

    root = tmp_path_factory.mktemp("one-run")
    render_sequence("no", root / "no", seed=1, progress=False)
    render_sequence("no", root / "no-take2", seed=2, progress=False)
    video = ["no/video.mp4", "--annotations", "no/annotations", "--reference-video", "no-take2/video.mp4",
             "--reference-annotations", "no-take2/annotations", "--seeds", SEEDS, "--seconds", "1"]
    cwd = os.getcwd()
    os.chdir(root)
    try:
        replicate("run", *video, "--out", "run")
        replicate("report", *video, "--out", "report")
        subprocess.run([sys.executable, "-c", API.format(seeds=SEEDS)], check=True, env=_worker_environment())
        (root / "sweep.toml").write_text(SWEEP.format(seeds=SEEDS))
        swept = run_sweep(read_sweep(root / "sweep.toml"), workers=1, progress=False)
    finally:
        os.chdir(cwd)
    assert swept.errors == 0
    (setting,) = (root / "sweep" / "tasks" / "setting").iterdir()
    (track,) = (root / "sweep" / "tasks" / "track").iterdir()
    return {"root": root, "run": root / "run", "api": root / "api", "report": root / "report" / "results" / "video",
            "sweep": setting, "track": track}


def test_the_three_paths_give_equal_evaluations(runs):
    run, report, api, sweep = (Evaluation.from_json(runs[p] / "results.json") for p in ("run", "report", "api", "sweep"))
    assert run == report == api == sweep
    # equal in what they found, not vacuously: the held-out side is the second take, every seed scored
    assert run.heldout["kind"] == "second take"
    assert all(run.score(side, "ours", kind).n == SEEDS for side in ("training", "heldout")
               for kind in ("position", "speed"))
    # where they came from differs, and stays out of the comparison
    assert run.tracking is not None and sweep.setting == "n_groups=auto junction=smooth" and report.name == "video"
    assert run.data["scores"] == sweep.data["scores"]


def test_every_results_file_round_trips(runs, tmp_path):
    for path in ("run", "report", "api", "sweep"):
        ev = Evaluation.from_json(runs[path] / "results.json")
        ev.to_json(tmp_path / f"{path}.json")
        again = Evaluation.from_json(tmp_path / f"{path}.json")
        assert again == ev and again.data == ev.data


def test_equality_sees_every_finding_but_not_the_run(runs):
    ev = Evaluation.from_json(runs["run"] / "results.json")
    assert ev.with_run(**{k: "elsewhere" for k in RUN_KEYS}) == ev
    for key in ("scores", "claims", "params", "segmentation", "findings"):
        data = json.loads(json.dumps(ev.data))
        data[key] = {**data[key], "changed": 1}
        assert Evaluation(data) != ev, key


def test_every_archive_reads_with_load_trajectory(runs, tmp_path):
    from replicate.behaviour import BehaviourModel

    root = runs["root"]
    written = {"run": runs["run"] / "trajectories.npz", "report": runs["report"] / "trajectories.npz",
               "sweep": runs["track"] / "trajectories.npz"}
    training = {}
    for path, archive in written.items():
        with np.load(archive, allow_pickle=False) as z:
            names = [n for n in RUN_TRAJECTORIES if n in z.files]
        expected = ["training", "reference"] if path == "sweep" else list(RUN_TRAJECTORIES)
        assert names == expected, path
        for name in names:
            Y, fps = load_trajectory(archive, name)
            assert Y.ndim == 2 and fps == 25, (path, name)
        training[path] = load_trajectory(archive)[0]
    assert np.array_equal(training["run"], training["report"]) and np.array_equal(training["run"], training["sweep"])
    assert np.array_equal(load_trajectory(written["run"], "reference")[0],
                          load_trajectory(written["sweep"], "reference")[0])
    # the pieces: `replicate track` and `replicate generate` (from the run's own model)
    replicate("track", root / "no/video.mp4", "--annotations", root / "no/annotations", "--out", tmp_path / "track.npz")
    replicate("generate", runs["run"] / "ours.npz", "--frames", 50, "--out", tmp_path / "gen.npz")
    Y, _ = load_trajectory(tmp_path / "track.npz")
    assert np.array_equal(Y, training["run"])
    assert load_trajectory(tmp_path / "gen.npz")[0].shape == (50, BehaviourModel.load(runs["run"] / "ours.npz").d_)


def test_the_readme_headline_is_computed_from_results(runs, tmp_path):
    """`make readme`: the table between the README's markers and the picture come from the results files."""
    import importlib.util
    import shutil
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("headline", Path(__file__).resolve().parents[1] / "docs" / "headline.py")
    headline = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(headline)
    (tmp_path / "results" / "no").mkdir(parents=True)
    shutil.copy(runs["run"] / "results.json", tmp_path / "results" / "no" / "results.json")
    readme = tmp_path / "README.md"
    readme.write_text(f"before\n{headline.BEGIN}\nstale\n{headline.END}\nafter\n")
    args = ["--results", tmp_path / "results", "--readme", readme, "--figure", tmp_path / "h.png"]
    assert headline.main([str(a) for a in args]) == 0
    text = readme.read_text()
    ev = Evaluation.from_json(runs["run"] / "results.json")
    ours = ev.score("heldout", "ours", "position")
    assert "stale" not in text and text.startswith("before\n") and text.endswith("after\n")
    assert f"| {ev.label} `no` | {ev.frames} | {ours.mean:.3f}" in text
    assert (tmp_path / "h.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert headline.main(["--results", str(tmp_path / "none"), "--readme", str(readme)]) == 2
