"""The reduced Table 1 run shared by tests/test_table1.py and `make expected`, and its recorded table.

The book runs the paper's sizes (317, 1069 and 20000 frames) and the stress row's 3000; the test
runs V1, V2 and the stress row at full length and the dialog at 3000 frames, so that CI stays
within minutes.

The recorded table (``tests/expected/table1.json``, one for every machine) holds, for every cell
of every video (:func:`replicate.findings.cells`), the mean over seeds, its standard error and
the number of seeds, and the cell's ``spread``: its standard deviation over an ensemble of runs
whose arithmetic differs in its last bits, which is what another machine changes. The tracker and
the segmentation amplify last-bit differences (an AMD EPYC and an Intel Xeon parted by up to 0.05
in the dialog's overlaps), and cells no seed moves (the training's own junction ratio, the data's
spread) move only that way. The ensemble (:data:`ENSEMBLE`):

- the whole run (rendering, tracking, fitting, scoring) with other code paths of numpy, OpenBLAS
  and OpenCV (pre-AVX2 ones, alone and together), and with two BLAS threads:
  the arithmetic of other CPUs. numpy's and OpenCV's change the rendered videos' pixels here,
  as another machine's rendering may, and OpenBLAS's change little; three more whole runs move
  the annotations by 1e-3 px (the last digit their files keep), which changes the AAM, and so
  every tracked frame, in its last bits;
- the tracked trajectories plus Gaussian noise of 1e-6 of each dimension's standard deviation,
  three draws, evaluated again: what moves with the segmentation alone.

The recorded spread is that of the whole runs (and the reference): another machine tracks to
another trajectory, and noise added after tracking leaves the data's own cells as they were. Each
member is also checked against a table whose spread it took no part in, as a new machine would be
(``ensemble_check``).

It also holds every claim's verdict (:func:`replicate.findings.findings`) on the reference run,
with its margin's spread over the same runs and the verdict across machines, which adds that
spread to the margin's error (:func:`replicate.findings.across_machines`) and is inconclusive
where any run of the ensemble on its own says the opposite, and every member's own verdicts
(``ensemble_verdicts``).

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
VIDEOS = (("no", "V1", None), ("expressions", "V2", None), ("dialog", "V3", 3000), ("stress", "S", None))
#: Ensemble members that rerun everything: name, environment. The first two are x86-64 only
#: (elsewhere the variables change nothing, and the members repeat the reference run).
_NO_AVX2_NUMPY = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
#: The variable naming a member's draw of annotation noise (read by this script's member runs only).
ANNOTATION_DRAW = "TABLE_RUN_ANNOTATION_DRAW"
#: The annotation noise's standard deviation, in pixels: the last digit the .pts files keep.
ANNOTATION_NOISE = 1e-3
ENSEMBLE = (("pre-AVX2 numpy and OpenBLAS", {"NPY_DISABLE_CPU_FEATURES": _NO_AVX2_NUMPY, "OPENBLAS_CORETYPE": "Nehalem"}),
            ("two BLAS threads", {"OPENBLAS_NUM_THREADS": "2"}),
            ("numpy without AVX2", {"NPY_DISABLE_CPU_FEATURES": _NO_AVX2_NUMPY}),
            ("OpenBLAS's Sandy Bridge kernels", {"OPENBLAS_CORETYPE": "Sandybridge"}),
            ("OpenCV without AVX2 and FMA", {"OPENCV_CPU_DISABLE": "AVX2,FMA3"}),
            *((f"annotations moved by 1e-3 px, draw {k}", {ANNOTATION_DRAW: str(k)}) for k in range(3)),
            ("OpenCV on SSE4 only", {"OPENCV_CPU_DISABLE": "AVX,AVX2,FMA3,FP16,AVX_VNNI"}),
            ("numpy and OpenCV without AVX2", {"NPY_DISABLE_CPU_FEATURES": _NO_AVX2_NUMPY, "OPENCV_CPU_DISABLE": "AVX2,FMA3"}))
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


def jitter_annotations(folder: Path, draw: int) -> None:
    """Move every annotated point in ``folder`` by Gaussian noise of :data:`ANNOTATION_NOISE`
    pixels (draw ``draw``), written back at the files' precision: an input that differs in its
    last digits, so that the AAM, and every frame tracked with it, differs in its last bits."""
    import zlib

    import numpy as np

    from replicate.landmarks import read_pts, write_pts

    take = zlib.crc32(folder.parent.name.encode())         # the take's folder name: another draw per take
    for path in sorted(folder.glob("*.pts")):
        rng = np.random.default_rng([draw, take, int(path.stem)])
        points = read_pts(path)
        write_pts(path, points + ANNOTATION_NOISE * rng.standard_normal(points.shape))


def run(workdir: Path, annotation_draw: int | None = None) -> dict:
    """Render the data, run the per-video template for each video, and return the results.

    The three notebooks run two at a time, longest first, each in its own kernel: their numbers
    are those of one after another. ``annotation_draw`` moves the annotations first
    (:func:`jitter_annotations`).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from data_synth.generate import render_sequence
    from replicate.processes import start_method

    workdir = Path(workdir)
    for scenario, _, frames in VIDEOS:
        render_sequence(scenario, workdir / "data" / scenario, seed=1, n_frames=frames, progress=False)
        render_sequence(scenario, workdir / "data" / f"{scenario}-take2", seed=2, n_frames=frames, progress=False)
        if annotation_draw is not None:
            for take in (scenario, f"{scenario}-take2"):
                jitter_annotations(workdir / "data" / take / "annotations", annotation_draw)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context(start_method())) as pool:
        for done in [pool.submit(_execute, s, label, workdir) for s, label, _ in VIDEOS[::-1]]:
            done.result()
    return load(workdir)


def load(workdir: Path) -> dict:
    """Every video's :class:`~replicate.results.Evaluation`, from the runs saved under ``workdir/results``."""
    from replicate.results import Evaluation

    return {s: Evaluation.from_json(Path(workdir) / "results" / s / "results.json") for s, _, _ in VIDEOS}


def table(results: dict) -> dict:
    """Every video's cells: ``{video: {cell: Estimate}}`` (:meth:`replicate.results.Evaluation.cells`)."""
    return {s: r.cells() for s, r in results.items()}


def verdicts(results: dict) -> dict:
    """Every video's verdicts: ``{video: {claim: Finding}}`` (:meth:`replicate.results.Evaluation.findings`)."""
    return {s: r.findings() for s, r in results.items()}


def noise_member(workdir: Path, draw: int) -> dict:
    """The reference run's trajectories plus noise (``NOISE`` of each dimension's spread, draw
    ``draw``), evaluated as the template does: the results of every video."""
    import numpy as np

    from replicate.evaluation import evaluate
    from replicate.run import load_run

    out = {}
    for s, _, _ in VIDEOS:
        saved = load_run(workdir / "results" / s)
        Y, take2 = saved.trajectories["training"], saved.trajectories["reference"]
        rng = np.random.default_rng([draw, len(Y)])
        jitter = lambda X: X + NOISE * X.std(axis=0) * rng.standard_normal(X.shape)
        p = saved.evaluation.params
        out[s], _, _ = evaluate(jitter(Y), saved.fps, reference=jitter(take2), n_seeds=p["n_seeds"], seed=p["seed"],
                                pairs=p["pairs"], junction=p["junction"])
    return out


def _claim(workdir: Path) -> None:
    """Stamp ``workdir`` with the code that records into it, or refuse it if it holds runs of
    other code: a resumed record must not mix them with this code's."""
    from replicate.hashing import file_digest, json_key, sources_digest
    from replicate.io import write_text_atomic

    code = json_key(sources=sources_digest(ROOT / "src" / "replicate"), script=file_digest(__file__),
                    templates=[file_digest(p) for p in sorted((ROOT / "src" / "replicate" / "templates").iterdir())])
    stamp = workdir / "code.txt"
    if stamp.is_file() and stamp.read_text().strip() == code:
        return
    if stamp.is_file() or (workdir.is_dir() and any(workdir.iterdir())):
        sys.exit(f"{workdir} holds runs of other code (or of none stamped): remove it, or pass an empty --workdir")
    workdir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(stamp, code + "\n")


def record(workdir: Path) -> dict:
    """Run the reference and every ensemble member in ``workdir``; the recorded table's content."""
    import numpy as np

    from replicate.findings import Z_TOLERANCE, across_machines, deviations

    workdir = Path(workdir)
    _claim(workdir)
    done = lambda sub: all((sub / "results" / s / "results.json").is_file() for s, _, _ in VIDEOS)
    # a member whose results are in the folder already is read, so that an interrupted record resumes
    members = {"reference": load(workdir / "reference") if done(workdir / "reference") else run(workdir / "reference")}
    for i, (name, env) in enumerate(ENSEMBLE):
        sub = workdir / f"member{i}"
        print(f"[expected] ensemble: {name}", file=sys.stderr)
        if not done(sub):
            subprocess.run([sys.executable, __file__, "--member", str(sub)], check=True, env={**os.environ, **env})
        members[name] = load(sub)
    for draw in range(NOISE_DRAWS):
        sub = workdir / f"noise{draw}"
        print(f"[expected] ensemble: trajectory noise, draw {draw}", file=sys.stderr)
        if not done(sub):
            for s, r in noise_member(workdir / "reference", draw).items():
                (sub / "results" / s).mkdir(parents=True, exist_ok=True)
                r.to_json(sub / "results" / s / "results.json")
        members[f"trajectory noise {draw}"] = load(sub)
    tables = {name: table(r) for name, r in members.items()}
    ref = tables["reference"]
    machines = ["reference"] + [name for name, _ in ENSEMBLE]

    def recorded(names):
        return {s: {c: {"mean": e.mean, "se": e.se, "n": e.n,
                        "spread": float(np.std([tables[m][s][c].mean for m in names], ddof=1))}
                    for c, e in ref[s].items()} for s in ref}

    # the spread is the whole runs': another machine tracks to another trajectory, which the
    # noise added after tracking does not reproduce (it leaves the data's own cells as they were)
    cells = recorded(machines)
    # each member checked as a new machine would be, against a table whose spread it took no part in
    check = {}
    for name in tables:
        if name != "reference":
            held = recorded([m for m in machines if m != name])
            devs = [(s, d) for s in ref for d in deviations(held[s], tables[name][s])]
            s, worst = max(devs, key=lambda sd: sd[1].z)
            check[name] = {"largest_z": worst.z, "cell": f"{s} {worst.cell}",
                           "failing": [f"{s} {d.cell}" for s, d in devs if not d.ok]}
            print(f"[expected] {name}: largest deviation {worst.z:.2f} standard errors ({s} {worst.cell}), "
                  f"{len(check[name]['failing'])} cells beyond {Z_TOLERANCE}", file=sys.stderr)
    found = {name: verdicts(members[name]) for name in machines}
    opposite = {"holds": "fails", "fails": "holds", "inconclusive": None}
    claims = {}
    for s, per_claim in found["reference"].items():
        claims[s] = {}
        for k, f in per_claim.items():
            spread = float(np.std([found[m][s][k].margin for m in machines if k in found[m][s]], ddof=1))
            robust = across_machines(f, spread)
            # conclusive only where no run of the ensemble, on its own, says the opposite
            if any(found[m][s][k].verdict == opposite[robust] for m in machines if k in found[m][s]):
                robust = "inconclusive"
            claims[s][k] = {**f.to_dict(), "spread": spread, "across_machines": robust}
    ensemble = {name: {s: {k: f.verdict for k, f in v.items()} for s, v in verdicts(members[name]).items()}
                for name in members if name != "reference"}
    return {"cells": cells, "verdicts": claims, "ensemble_verdicts": ensemble, "ensemble_check": check,
            "ensemble": [name for name in members if name != "reference"]}


if __name__ == "__main__":
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description="Record tests/expected/table1.json (make expected).")
    ap.add_argument("--workdir", help="keep the runs here (default: a temporary folder)")
    ap.add_argument("--member", help=argparse.SUPPRESS)      # one ensemble member's run, into this folder
    args = ap.parse_args()
    if args.member:
        draw = os.environ.get(ANNOTATION_DRAW)
        run(Path(args.member), None if draw is None else int(draw))
        sys.exit(0)
    from replicate.io import write_text_atomic

    with tempfile.TemporaryDirectory() as tmp:
        content = record(Path(args.workdir or tmp))
    write_text_atomic(EXPECTED, json.dumps(content, indent=1, sort_keys=True) + "\n")
    print(f"wrote {EXPECTED}", file=sys.stderr)
