"""The reduced Table 1 run shared by tests/test_table1.py and `make expected`, and its recorded table.

The book runs the paper's sizes (317, 1069 and 20000 frames); the test runs V1 and V2 at full
length and the dialog at 3000 frames, so that CI stays within minutes.

The recorded table (``tests/expected/table1.json``, one for every machine) holds, for every cell
of every video (:func:`replicate.findings.cells`), the mean over seeds, its standard error and
the number of seeds, and the cell's ``spread``: its standard deviation over an ensemble of runs
whose inputs differ in their last bits, which is what another machine changes. The tracker and
the segmentation amplify last-bit differences (an AMD EPYC and an Intel Xeon parted by up to 0.05
in the dialog's overlaps), and cells no seed moves (the training's own junction ratio, the data's
spread) move only that way. The ensemble (:data:`ENSEMBLE`):

- the whole run (rendering, tracking, fitting, scoring) with numpy's and OpenBLAS's pre-AVX2
  code paths, and again with two BLAS threads: the arithmetic of other CPUs;
- the tracked trajectories plus Gaussian noise of 1e-6 of each dimension's standard deviation,
  three draws, evaluated again: what moves with the segmentation alone.

It also holds every claim's verdict (:func:`replicate.findings.findings`) on the reference run.

    python tests/table_run.py [--workdir DIR]     # (make expected) record tests/expected/table1.json
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXPECTED = ROOT / "tests" / "expected" / "table1.json"
VIDEOS = (("no", "V1", None), ("expressions", "V2", None), ("dialog", "V3", 3000))
#: Ensemble members that rerun everything: name, environment. The first two are x86-64 only
#: (elsewhere the variables change nothing, and the members repeat the reference run).
ENSEMBLE = (("pre-AVX2 numpy and OpenBLAS", {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
                                              "OPENBLAS_CORETYPE": "Nehalem"}),
            ("two BLAS threads", {"OPENBLAS_NUM_THREADS": "2"}))
#: Draws of the trajectory-noise members, and the noise's size against each dimension's spread.
NOISE_DRAWS, NOISE = 3, 1e-6


def _execute(scenario: str, label: str, workdir: Path) -> None:
    """Run the per-video template on one rendered video and its second take."""
    import papermill as pm

    data = workdir / "data"
    pm.execute_notebook(str(ROOT / "src" / "replicate" / "templates" / "behaviour_video.ipynb"), str(workdir / f"video_{scenario}.ipynb"),
                        cwd=str(workdir), kernel_name="python3", progress_bar=False,
                        extra_arguments=["--IPKernelApp.log_level=CRITICAL"], parameters=dict(
                            video=str(data / scenario / "video.mp4"), annotations=str(data / scenario / "annotations"),
                            name=scenario, label=label, reference_video=str(data / f"{scenario}-take2" / "video.mp4"),
                            reference_annotations=str(data / f"{scenario}-take2" / "annotations"),
                            render_seconds=4.0, results_dir=str(workdir / "results"), static_dir=str(workdir / "static")))


def run(workdir: Path) -> dict:
    """Render the data, run the per-video template for each video, and return the results.

    The three notebooks run two at a time, longest first, each in its own kernel: their numbers
    are those of one after another.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from data_synth.generate import render_sequence
    from replicate.processes import start_method

    workdir = Path(workdir)
    for scenario, _, frames in VIDEOS:
        render_sequence(scenario, workdir / "data" / scenario, seed=1, n_frames=frames, progress=False)
        render_sequence(scenario, workdir / "data" / f"{scenario}-take2", seed=2, n_frames=frames, progress=False)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context(start_method())) as pool:
        for done in [pool.submit(_execute, s, label, workdir) for s, label, _ in VIDEOS[::-1]]:
            done.result()
    return {s: json.loads((workdir / "results" / f"{s}.json").read_text()) for s, _, _ in VIDEOS}


def table(results: dict) -> dict:
    """Every video's cells: ``{video: {cell: Estimate}}`` (:func:`replicate.findings.cells`)."""
    from replicate.findings import cells

    return {s: cells(r) for s, r in results.items()}


def verdicts(results: dict) -> dict:
    """Every video's verdicts: ``{video: {claim: Finding}}`` (:func:`replicate.findings.findings`)."""
    from replicate.findings import findings

    return {s: findings(r) for s, r in results.items()}


def noise_member(workdir: Path, draw: int) -> dict:
    """The reference run's trajectories plus noise (``NOISE`` of each dimension's spread, draw
    ``draw``), evaluated as the template does: the results of every video."""
    import numpy as np

    from replicate.evaluation import evaluate

    out = {}
    for s, _, _ in VIDEOS:
        r = json.loads((workdir / "results" / f"{s}.json").read_text())
        with np.load(workdir / "results" / f"{s}-trajectories.npz") as z:
            Y, take2 = z["training"], z["take2"]
        rng = np.random.default_rng([draw, len(Y)])
        jitter = lambda X: X + NOISE * X.std(axis=0) * rng.standard_normal(X.shape)
        p = r["params"]
        out[s], _, _ = evaluate(jitter(Y), r["fps"], reference=jitter(take2), n_seeds=p["n_seeds"], seed=p["seed"],
                                pairs=p["pairs"], junction=p["junction"])
    return out


def record(workdir: Path) -> dict:
    """Run the reference and every ensemble member in ``workdir``; the recorded table's content."""
    import numpy as np

    workdir = Path(workdir)
    members = {"reference": run(workdir / "reference")}
    for i, (name, env) in enumerate(ENSEMBLE):
        sub = workdir / f"member{i}"
        print(f"[expected] ensemble: {name}", file=sys.stderr)
        subprocess.run([sys.executable, __file__, "--member", str(sub)], check=True, env={**os.environ, **env})
        members[name] = {s: json.loads((sub / "results" / f"{s}.json").read_text()) for s, _, _ in VIDEOS}
    for draw in range(NOISE_DRAWS):
        print(f"[expected] ensemble: trajectory noise, draw {draw}", file=sys.stderr)
        members[f"trajectory noise {draw}"] = noise_member(workdir / "reference", draw)
    tables = {name: table(r) for name, r in members.items()}
    ref = tables["reference"]
    cells = {s: {c: {"mean": e.mean, "se": e.se, "n": e.n,
                     "spread": float(np.std([t[s][c].mean for t in tables.values() if c in t[s]], ddof=1))}
                 for c, e in ref[s].items()} for s in ref}
    found = {s: {k: f.to_dict() for k, f in v.items()} for s, v in verdicts(members["reference"]).items()}
    ensemble = {name: {s: {k: f.verdict for k, f in v.items()} for s, v in verdicts(r).items()}
                for name, r in members.items() if name != "reference"}
    return {"cells": cells, "verdicts": found, "ensemble_verdicts": ensemble,
            "ensemble": [name for name in members if name != "reference"]}


if __name__ == "__main__":
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description="Record tests/expected/table1.json (make expected).")
    ap.add_argument("--workdir", help="keep the runs here (default: a temporary folder)")
    ap.add_argument("--member", help=argparse.SUPPRESS)      # one ensemble member's run, into this folder
    args = ap.parse_args()
    if args.member:
        run(Path(args.member))
        sys.exit(0)
    from replicate.io import write_text_atomic

    with tempfile.TemporaryDirectory() as tmp:
        content = record(Path(args.workdir or tmp))
    write_text_atomic(EXPECTED, json.dumps(content, indent=1, sort_keys=True) + "\n")
    print(f"wrote {EXPECTED}", file=sys.stderr)
