"""Sweeps over videos × settings × seeds on Dask distributed: resumable, one tidy table at the end.

The task graph follows the pipeline::

    track(video) ──▶ fit(video, setting) ──▶ seed(video, setting, s) ──┐
                          └───────────────────────────────────────────┴──▶ setting(video, setting)

Each video is tracked once and its trajectory is reused by every setting; each setting is fitted
once per video (settings differing only in ``junction`` share the fit); each seed is generated and
scored once (:func:`replicate.evaluation.run_seed`); the setting task assembles the seeds into the
``results.json`` of :func:`replicate.evaluation.evaluate` (:func:`replicate.evaluation.assemble`),
so a sweep's numbers are those of ``evaluate`` run serially, bit for bit. The trajectories and
the fitted models travel between workers as task results; the client reads only the small JSON.

Every task writes its result, whole, to ``OUT/tasks/STAGE/KEY/`` (built under a temporary name
and renamed in, :func:`replicate.outputs.output_folder`), where ``KEY`` is a hash of its inputs:
the content of the video and annotation files (of a trajectory, its frames), the settings, the seed and
:func:`code_version`. A task whose folder exists is read, not recomputed; so a sweep that was
interrupted, or whose worker was killed, resumes where it stopped, and a retried task rewrites
the same folder (same key, same content), so no row is lost or doubled. A task that fails (a
video without a face, a trajectory too short) carries its one-line error to the tasks after it
instead of stopping the sweep, and is not stored: a rerun tries it again.

Workers must see ``OUT`` and the inputs at the same paths (a shared file system on a cluster).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .compare import Overlap
from .errors import InputError
from .evaluation import OVERLAPS, Fitted, assemble, fit, run_seed
from .hashing import file_digest, folder_digest, json_key, sources_digest
from .io import remove_stale_temporaries, write_bytes_atomic, write_json, write_npz_atomic, write_text_atomic
from .outputs import MARKER, output_folder, prepare_output
from .generators import MODELS
from .results import Evaluation
from .sweepfile import AUTO, Sweep, VideoEntry

__all__ = ["run_sweep", "code_version", "plan", "Task", "Failed", "SweepOutcome", "STAGES", "TABLE_COLUMNS",
           "SUMMARY_COLUMNS"]

#: The stages of the graph, in the order they run.
STAGES = ("track", "fit", "seed", "setting")
#: The per-seed claim measures of :func:`replicate.evaluation.run_seed`: ``(generator, measure)``.
CLAIMS = {"jump_ratio_ours": ("ours", "jump_ratio"), "jump_ratio_no_residuals": ("ours_no_residuals", "jump_ratio"),
          "jitter_ours": ("ours", "jitter"), "jitter_ar2": ("ar2", "jitter"),
          "swings_ours": ("ours", "swings"), "swings_ar2": ("ar2", "swings"),
          "memorisation_ours": ("ours", "memorisation"), "memorisation_ar2": ("ar2", "memorisation")}
#: The tidy table's columns before the grid's parameters are spliced in after ``setting``.
TABLE_COLUMNS = ("video", "setting", "K", "n", "m", "seed", "generator", "measure", "training", "heldout",
                 "error", "task")
SUMMARY_COLUMNS = ("video", "setting", "K", "n", "m", "generator", "measure", "seeds", "training_mean",
                   "training_spread", "heldout_mean", "heldout_spread", "p_vs_ar2_training", "p_vs_ar2_heldout",
                   "error")
#: The modules whose source makes up :func:`code_version` (the whole package).
_PACKAGE = Path(__file__).resolve().parent


def code_version() -> str:
    """The version of the code in every task key: ``VERSION+HASH``, the package version and the
    first 12 hex digits of :func:`~replicate.hashing.sources_digest` of the whole package. Any
    change to the package's source makes a new version: stored results of another version are
    not reused (conservative: a change to the command line's messages recomputes too)."""
    return f"{__version__}+{sources_digest(_PACKAGE)[:12]}"


def _trajectory_digest(spec: str | None) -> str | None:
    """The digest of a trajectory's content (``FILE`` or ``FILE:NAME``): its frames and frame
    rate, so that the same trajectory saved again keeps its key; the file's bytes where it does
    not load (its track task then reports why). None for None."""
    if spec is None:
        return None
    from .archives import load_trajectory

    try:
        Y, fps = load_trajectory(*_split_source(spec))
    except InputError:
        return file_digest(_split_source(spec)[0])
    return hashlib.sha256(repr((Y.shape, fps)).encode() + np.ascontiguousarray(Y).tobytes()).hexdigest()


def _key(**parts) -> str:
    return json_key(**parts)[:24]


def _label(setting: dict) -> str:
    """``"n_groups=4 junction=smooth"``: a setting's parameters, "auto" for those left to the data."""
    return " ".join(f"{k}={AUTO if v is None else v}" for k, v in setting.items())


@dataclass(frozen=True)
class Task:
    """One node of the graph: its ``stage``, ``key`` (its folder's name), the ``deps`` it reads
    (keys of the stages before), and where in the sweep it belongs."""

    stage: str
    key: str
    deps: tuple
    video: str
    setting: str | None = None
    seed: int | None = None


@dataclass(frozen=True)
class Failed:
    """A task's failure carried as its result to the tasks after it: the stage that failed and its one-line message."""

    stage: str
    message: str


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text if isinstance(err, InputError) and text else f"{type(err).__name__}: {text}".rstrip(": ")


def plan(sweep: Sweep, code: str | None = None) -> dict:
    """Every task of a sweep, keyed by their inputs.

    Returns
    -------
    dict
        ``{(stage, key): Task}`` in the order the stages run; tasks with the same key (settings
        sharing a fit) appear once.
    """
    code = code or code_version()
    tasks: dict = {}
    for v in sweep.videos:
        if v.trajectory:
            source = {"trajectory": _trajectory_digest(v.trajectory), "reference": _trajectory_digest(v.reference)}
        else:
            source = {"video": file_digest(v.video),
                      "annotations": None if v.annotations is None else folder_digest(v.annotations),
                      "auto_annotate": v.auto_annotate, "index_base": v.index_base,
                      "reference_video": None if v.reference_video is None else file_digest(v.reference_video),
                      "reference_annotations": None if v.reference_annotations is None
                      else folder_digest(v.reference_annotations)}
        tk = _key(stage="track", code=code, frames=v.frames, **source)
        tasks[("track", tk)] = Task("track", tk, (), v.name)
        for setting in sweep.settings:
            params = {k: x for k, x in setting.items() if k != "junction"}
            label = _label(setting)
            fk = _key(stage="fit", code=code, track=tk, params=params, train_share=sweep.train_share)
            tasks.setdefault(("fit", fk), Task("fit", fk, (tk,), v.name, label))
            run = dict(code=code, fit=fk, pairs=sweep.pairs, junction=setting["junction"])
            seeds = []
            for s in range(sweep.seed, sweep.seed + sweep.n_seeds):
                sk = _key(stage="seed", seed=s, **run)
                tasks[("seed", sk)] = Task("seed", sk, (tk, fk), v.name, label, s)
                seeds.append(sk)
            stk = _key(stage="setting", seed=sweep.seed, n_seeds=sweep.n_seeds, **run)
            tasks[("setting", stk)] = Task("setting", stk, (tk, fk, *seeds), v.name, label)
    return tasks


# --- the store: one folder per finished task ------------------------------------------------------

def _folder(root, stage: str, key: str) -> Path:
    return Path(root) / "tasks" / stage / key


def _done(root, stage: str, key: str) -> bool:
    return (_folder(root, stage, key) / MARKER).is_file()


def _read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def _overlaps_to_json(scores: dict) -> dict:
    return {side: {m: {k: {"mu": o.mu, "sigma": o.sigma, "per_pair": o.per_pair.tolist(), "pairs": o.pairs.tolist()}
                       for k, o in by_kind.items()} for m, by_kind in models.items()} for side, models in scores.items()}


def _overlaps_from_json(scores: dict) -> dict:
    return {side: {m: {k: Overlap.from_pairs(o["per_pair"], o["pairs"]) for k, o in by_kind.items()}
                   for m, by_kind in models.items()} for side, models in scores.items()}


def _load_track(folder: Path) -> dict:
    with np.load(folder / "trajectory.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = _read_json(folder / "track.json")
    return {"Y": arrays["Y"], "reference": arrays.get("reference"), "fps": meta["fps"]}


def _save_models(folder: Path, prefix: str, models: dict) -> None:
    for name, model in models.items():
        model.save(folder / f"{prefix}{name}")


def _load_models(folder: Path, prefix: str) -> dict:
    from .behaviour import BehaviourModel
    from .generators import BASELINES

    models = {"ours": BehaviourModel.load(folder / f"{prefix}ours.npz")}
    return {**models, **{name: cls.load(folder / f"{prefix}{name}.npz") for name, cls in BASELINES.items()
                         if (folder / f"{prefix}{name}.npz").is_file()}}


def _load_fit(folder: Path) -> Fitted:
    meta = _read_json(folder / "fit.json")
    return Fitted(_load_models(folder, ""), _load_models(folder, "split-") if meta["split"] else None,
                  meta["n_train"], meta["seconds"])


def _load_seed(folder: Path) -> dict:
    record = _read_json(folder / "record.json")
    with np.load(folder / "modes.npz", allow_pickle=False) as z:
        modes = {m: z[m] for m in MODELS if m in z.files}
    return {"seed": record["seed"], "scores": _overlaps_from_json(record["scores"]), "measures": record["measures"],
            "modes": modes, "drawn": np.asarray(record["drawn"], int), "seconds": record["seconds"]}


# --- the tasks (run on the workers) ---------------------------------------------------------------

def _stage(root, task: Task, compute, load, inputs):
    """Read the task's stored result, or compute it and store it; a failure becomes :class:`Failed`."""
    folder = _folder(root, task.stage, task.key)
    if _done(root, task.stage, task.key):
        return load(folder)
    failed = next((x for x in inputs if isinstance(x, Failed)), None)
    if failed is not None:
        return failed
    try:
        with output_folder(folder, "sweep") as tmp:
            result = compute(tmp, *inputs)
    except Exception as err:          # a bad input of this task; the other tasks go on
        return Failed(task.stage, _one_line(err))
    return result


def track_task(root, task: Task, entry: VideoEntry):
    """Track the video (or read the trajectory), with its second take; store ``trajectory.npz`` and ``track.json``."""
    def compute(tmp: Path):
        t = time.perf_counter()
        report = None
        if entry.trajectory:
            from .archives import load_trajectory

            Y, fps = load_trajectory(*_split_source(entry.trajectory))
            reference = None if entry.reference is None else load_trajectory(*_split_source(entry.reference))[0]
        else:
            from .tracking import track_take, track_video

            annotations = entry.annotations
            if annotations is None:
                from .annotate import DlibAnnotator, annotate_video

                annotations = tmp / "annotations"
                annotate_video(entry.video, annotations, count=entry.auto_annotate, progress=False,
                               annotator=DlibAnnotator())
            tracked = track_video(entry.video, annotations, index_base=entry.index_base)
            Y, fps, reference, report = tracked.result.c, tracked.fps, None, tracked.report()
            if entry.reference_video:
                reference = track_take(tracked, entry.reference_video, entry.reference_annotations,
                                       index_base=entry.index_base).c
        if entry.frames is not None:
            Y = Y[:entry.frames]
        arrays = {"Y": Y} if reference is None else {"Y": Y, "reference": reference}
        write_npz_atomic(tmp / "trajectory.npz", arrays)
        write_json(tmp / "track.json", {"video": entry.name, "source": entry.trajectory or entry.video,
                                         "fps": float(fps), "frames": len(Y), "d": Y.shape[1],
                                         "reference_frames": None if reference is None else len(reference),
                                         "tracking": report, "seconds": time.perf_counter() - t})
        return {"Y": Y, "reference": reference, "fps": float(fps)}
    return _stage(root, task, compute, _load_track, ())


def _split_source(spec: str) -> tuple[str, str | None]:
    path, sep, name = spec.rpartition(":")
    return (path, name) if sep and name and Path(path).is_file() else (spec, None)


def fit_task(root, task: Task, track, params: dict, train_share: float):
    """Fit every generator for one setting; store the models (``.npz``, no pickle) and ``fit.json``."""
    def compute(tmp: Path, track):
        fitted = fit(track["Y"], track["fps"], reference=track["reference"], train_share=train_share, **params)
        _save_models(tmp, "", fitted.models)
        if fitted.split is not None:
            _save_models(tmp, "split-", fitted.split)
        write_json(tmp / "fit.json", {"params": params, "split": fitted.split is not None,
                                       "n_train": fitted.n_train, "seconds": fitted.seconds})
        return fitted
    return _stage(root, task, compute, _load_fit, (track,))


def seed_task(root, task: Task, track, fitted, pairs: str, junction: str):
    """Generate and score one seed; store ``record.json`` (overlaps, measures, groups drawn) and ``modes.npz``."""
    def compute(tmp: Path, track, fitted):
        t = time.perf_counter()
        record, _ = run_seed(fitted, track["Y"], track["fps"], task.seed, reference=track["reference"],
                             pairs=pairs, junction=junction)
        record["seconds"] = time.perf_counter() - t
        write_npz_atomic(tmp / "modes.npz", record["modes"])
        # on one line: the indenting encoder took ~7% of a seed task (thousands of per-pair overlaps)
        write_json(tmp / "record.json", {"video": task.video, "setting": task.setting, "seed": task.seed,
                                          "scores": _overlaps_to_json(record["scores"]),
                                          "measures": record["measures"], "drawn": record["drawn"].tolist(),
                                          "seconds": record["seconds"]}, indent=None)
        return record
    return _stage(root, task, compute, _load_seed, (track, fitted))


def setting_task(root, task: Task, track, fitted, *records, seed: int, pairs: str, junction: str):
    """Assemble the seeds into the ``results.json`` of :func:`replicate.evaluation.evaluate`; store it."""
    def compute(tmp: Path, track, fitted, *records):
        t = time.perf_counter()
        results = assemble(fitted, track["Y"], track["fps"], list(records), reference=track["reference"],
                           seed=seed, pairs=pairs, junction=junction)
        timings = {"fit": fitted.seconds,
                   "generate_and_score": sum(r["seconds"] for r in records) + time.perf_counter() - t}
        # on one line, as the seeds' records: the indenting encoder took ~1 s of the sweep's CPU
        results.with_run(video=task.video, setting=task.setting, timings=timings).to_json(tmp / "results.json",
                                                                                           indent=None)
        return {"video": task.video, "setting": task.setting}
    return _stage(root, task, compute, lambda folder: {"video": task.video, "setting": task.setting},
                  (track, fitted, *records))


# --- the run -------------------------------------------------------------------------------------

@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : Path
    computed : dict
        ``{stage: n}``: tasks run this time (their folders did not exist).
    reused : dict
        ``{stage: n}``: tasks whose stored results were read.
    errors : int
        Table rows with an error.
    table, summary : pandas.DataFrame
    dashboard : str or None
    """

    out: Path
    computed: dict
    reused: dict
    errors: int
    table: object
    summary: object
    dashboard: str | None


#: What the local cluster's forkserver imports once, so that every worker process it forks starts
#: with the task functions and their libraries loaded (a spawned worker imports them anew): with
#: the SciPy modules the tasks import on first use (about 1 s of CPU in each worker otherwise).
_PRELOAD = ["distributed", __name__, "scipy.signal", "scipy.stats"]
#: The :func:`code_version` that this process's forkserver imported, once it is set up.
_forkserver_code: str | None = None


def _start_method(code: str) -> str:
    """How the local cluster starts its workers: ``"forkserver"``, or ``"spawn"`` when the package's
    source has changed since this process's forkserver imported it (its workers would run the old
    code under the new code's task keys)."""
    global _forkserver_code
    from distributed.utils import get_mp_context

    if _forkserver_code is None:
        import dask

        with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
            get_mp_context()          # Dask sets its forkserver preload the first time; ours replaces it
        multiprocessing.get_context("forkserver").set_forkserver_preload(_PRELOAD)
        _forkserver_code = code
    return "forkserver" if code == _forkserver_code else "spawn"


@contextmanager
def _connect(scheduler: str | None, workers: int | None, code: str):
    """A client of the scheduler at ``scheduler``, or of a new ``LocalCluster`` closed on exit.

    The local workers are forked from a forkserver that has imported the package
    (:func:`_start_method`), not spawned: each spawned worker starts Python and imports Dask,
    NumPy, SciPy and the package anew, seconds of CPU before its first task, paid by every
    cluster and taken from the other workers' cores. The forkserver is single-threaded, so
    forking it is safe; it outlives the cluster and serves the next sweep of the same process.
    """
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    # the settings must hold while the cluster lives: a nanny restarting a killed worker reads them.
    # Dask's default MALLOC_TRIM_THRESHOLD_ of 64 KiB also turns off glibc's adaptive mmap
    # threshold, so every NumPy array above 128 KiB is mapped, page-faulted and unmapped anew:
    # it doubled the sweep's CPU (most of it system time)
    with dask.config.set({"distributed.worker.multiprocessing-method": _start_method(code),
                          "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}), \
            LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                         dashboard_address=":0") as cluster, Client(cluster) as client:
        yield client


def _dashboard(client) -> str | None:
    try:
        return client.dashboard_link if "dashboard" in client.scheduler_info().get("services", {}) else None
    except Exception:                       # a scheduler too old to say: no address to print
        return None


def run_sweep(sweep: Sweep, out=None, *, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, log=None) -> SweepOutcome:
    """Run a sweep on Dask distributed and write its tables.

    Parameters
    ----------
    sweep : Sweep
        From :func:`replicate.sweepfile.read_sweep`.
    out : str or Path, optional
        The output folder (default ``sweep.out``): new, empty, or an earlier sweep's, whose
        finished tasks are reused.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default: a ``LocalCluster``
        of ``workers`` single-threaded worker processes, forked from a forkserver that has
        imported the package.
    workers : int, optional
        For the local cluster; default the machine's cores.
    progress : bool
        A progress bar on standard error.
    log : callable, optional
        Receives notes (the dashboard's address, what is reused).

    Returns
    -------
    SweepOutcome

    Writes ``OUT/table.csv`` and ``table.parquet`` (one row per video × setting × seed ×
    generator × measure), ``summary.csv`` and ``summary.parquet`` (per video × setting ×
    generator × measure: mean and spread over the seeds), ``sweep.json`` (the sweep, the code
    version, the tasks computed and reused) and the per-task folders under ``OUT/tasks/``.
    """
    from dask.distributed import as_completed
    from tqdm import tqdm

    log = log or (lambda text: None)
    out = out if out is not None else sweep.out
    if out is None:
        raise InputError("the sweep names no output folder: add out = \"FOLDER\" to the file or pass --out")
    inputs = [p for v in sweep.videos for p in (v.video, v.annotations, v.reference_video, v.reference_annotations)
              if p]
    out = prepare_output(out, "sweep", inputs)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / MARKER).is_file():
        write_text_atomic(out / MARKER, json.dumps({"command": "sweep"}))
    code = code_version()
    tasks = plan(sweep, code)
    todo = {tk for tk, t in tasks.items() if not _done(out, t.stage, t.key)}
    for stage, key in todo:
        remove_stale_temporaries(_folder(out, stage, key))
    computed = {s: sum(1 for st, _ in todo if st == s) for s in STAGES}
    reused = {s: sum(1 for st, _ in tasks if st == s) - computed[s] for s in STAGES}
    log(f"{len(tasks)} tasks: {sum(computed.values())} to compute, {sum(reused.values())} stored already")
    entries = {v.name: v for v in sweep.videos}
    settings = {_label(s): s for s in sweep.settings}
    root = str(out)
    futures = {}
    dashboard = None
    if todo:
        with _connect(scheduler, workers, code) as client:
            dashboard = _dashboard(client)
            if dashboard:
                log(f"Dask dashboard: {dashboard}")
            needed = _needed(tasks, todo)
            for tk in (tk for tk in tasks if tk in needed):
                t = tasks[tk]
                deps = [futures[(stage, k)] for stage, k in zip(STAGES, t.deps)] if t.stage != "setting" else \
                    [futures[("track", t.deps[0])], futures[("fit", t.deps[1])]] + \
                    [futures[("seed", k)] for k in t.deps[2:]]
                setting = settings.get(t.setting)
                name = f"{t.stage}-{t.key}"
                if t.stage == "track":
                    futures[tk] = client.submit(track_task, root, t, entries[t.video], key=name)
                elif t.stage == "fit":
                    params = {k: x for k, x in setting.items() if k != "junction"}
                    futures[tk] = client.submit(fit_task, root, t, *deps, params, sweep.train_share, key=name)
                elif t.stage == "seed":
                    futures[tk] = client.submit(seed_task, root, t, *deps, sweep.pairs, setting["junction"], key=name)
                else:
                    futures[tk] = client.submit(setting_task, root, t, *deps, seed=sweep.seed, pairs=sweep.pairs,
                                                junction=setting["junction"], key=name)
            # each future is let go once it is done, so the cluster frees its result as soon as the
            # tasks reading it have run
            place = {f.key: tk for tk, f in futures.items()}
            pending, futures, failures = as_completed(list(futures.values())), None, {}
            with tqdm(total=len(place), desc="sweep", unit="task", disable=not progress) as bar:
                for fut in pending:
                    tk = place[fut.key]
                    if not _done(out, *tk):
                        failures[tk] = _failure(tk, fut)
                    bar.update()
    else:
        failures = {}
    table, summary = _tables(sweep, tasks, out, failures)
    _write_table(out / "table", table)
    _write_table(out / "summary", summary)
    errors = int(table["error"].astype(bool).sum())
    write_json(out / "sweep.json", {
        "code_version": code, "seed": sweep.seed, "n_seeds": sweep.n_seeds, "pairs": sweep.pairs,
        "train_share": sweep.train_share, "grid": sweep.grid,
        "videos": [{k: v for k, v in vars(e).items() if v is not None} for e in sweep.videos],
        "tasks": {s: computed[s] + reused[s] for s in STAGES}, "computed": computed, "reused": reused,
        "error_rows": errors})
    return SweepOutcome(out, computed, reused, errors, table, summary, dashboard)


def _needed(tasks: dict, todo: set) -> set:
    """The tasks to submit: those to compute, and the stored ones they read."""
    needed = set(todo)
    for tk in reversed(list(tasks)):          # stages run in order, so dependants come later
        if tk in needed:
            t = tasks[tk]
            stages = STAGES[:len(t.deps)] if t.stage != "setting" else ("track", "fit") + ("seed",) * (len(t.deps) - 2)
            needed.update(zip(stages, t.deps))
    return needed


def _failure(tk: tuple, fut) -> str:
    """The one-line message of a finished task that stored no result: its :class:`Failed`, or
    what Dask raised (a worker lost too often, ...)."""
    try:
        result = fut.result()
    except Exception as err:
        return f"{tk[0]}: {_one_line(err)}"
    return f"{result.stage}: {result.message}" if isinstance(result, Failed) else f"{tk[0]}: no stored result"


def _tables(sweep: Sweep, tasks: dict, out: Path, failures: dict):
    """The tidy table and the summary, read from the stored tasks (fresh or reused alike)."""
    import pandas as pd

    grid_keys = [k for k in sweep.grid]
    rows, summary = [], []
    by_place = {(t.stage, t.video, t.setting, t.seed): t for t in tasks.values()}
    for v in sweep.videos:
        for setting in sweep.settings:
            label = _label(setting)
            params = {k: AUTO if setting[k] is None else str(setting[k]) for k in grid_keys}
            st = by_place[("setting", v.name, label, None)]
            results = Evaluation.from_json(_folder(out, "setting", st.key) / "results.json") \
                if _done(out, "setting", st.key) else None
            resolved = {"K": np.nan, "n": np.nan, "m": np.nan} if results is None else {
                "K": results.params["n_groups"], "n": results.params["n_neighbours"], "m": results.params["every"]}
            head = {"video": v.name, "setting": label, **params, **resolved}
            seed_values = {}
            for s in range(sweep.seed, sweep.seed + sweep.n_seeds):
                t = by_place[("seed", v.name, label, s)]
                if not _done(out, "seed", t.key):
                    message = next((failures[d] for d in [("seed", t.key), ("fit", t.deps[1]), ("track", t.deps[0])]
                                    if d in failures), "not run")
                    rows.append({**head, "seed": s, "generator": "", "measure": "", "training": np.nan,
                                 "heldout": np.nan, "error": message, "task": t.key})
                    continue
                record = _read_json(_folder(out, "seed", t.key) / "record.json")
                for m in MODELS:
                    for kind in OVERLAPS:
                        value = {side: record["scores"][side].get(m, {}).get(kind, {}).get("mu", np.nan)
                                 for side in ("training", "heldout")}
                        if np.isnan(value["training"]) and np.isnan(value["heldout"]):
                            continue
                        rows.append({**head, "seed": s, "generator": m, "measure": kind, **value, "error": "",
                                     "task": t.key})
                        seed_values.setdefault((m, kind), []).append(value)
                for name, (m, measure) in CLAIMS.items():
                    value = {"training": float(record["measures"][name]), "heldout": np.nan}
                    rows.append({**head, "seed": s, "generator": m, "measure": measure, **value, "error": "",
                                 "task": t.key})
                    seed_values.setdefault((m, measure), []).append(value)
            error = "" if results is not None else failures.get(("setting", st.key), next(
                (r["error"] for r in rows[::-1] if r["video"] == v.name and r["setting"] == label and r["error"]),
                "not run"))
            for (m, measure), values in seed_values.items():
                scored = {side: results.score(side, m, measure) if results is not None and m == "ours"
                          and measure in OVERLAPS else None for side in ("training", "heldout")}
                p = {side: None if s is None else s.p_vs_ar2 for side, s in scored.items()}
                summary.append({**head, "generator": m, "measure": measure, "seeds": len(values),
                                **{f"{side}_{stat}": f(np.array([x[side] for x in values], float))
                                   for side in ("training", "heldout") for stat, f in (("mean", _mean), ("spread", _spread))},
                                "p_vs_ar2_training": _none_nan(p["training"]), "p_vs_ar2_heldout": _none_nan(p["heldout"]),
                                "error": error})
            if results is not None:
                for side, ref in (("training", "take2"), ("heldout", "replay")):
                    for kind in OVERLAPS:
                        if results.score(side, ref, kind) is not None:
                            mu = results.score(side, ref, kind).mu
                            summary.append({**head, "generator": ref, "measure": kind, "seeds": 1,
                                            f"{side}_mean": mu, f"{side}_spread": 0.0, "error": ""})
            elif not seed_values:
                summary.append({**head, "generator": "", "measure": "", "seeds": 0, "error": error})
    columns = list(TABLE_COLUMNS[:2]) + grid_keys + list(TABLE_COLUMNS[2:])
    sum_columns = list(SUMMARY_COLUMNS[:2]) + grid_keys + list(SUMMARY_COLUMNS[2:])
    return pd.DataFrame(rows, columns=columns), pd.DataFrame(summary, columns=sum_columns)


def _mean(x: np.ndarray) -> float:
    x = x[~np.isnan(x)]
    return float(np.mean(x)) if len(x) else np.nan


def _spread(x: np.ndarray) -> float:
    x = x[~np.isnan(x)]
    return float(np.std(x, ddof=1)) if len(x) > 1 else (0.0 if len(x) else np.nan)


def _none_nan(p) -> float:
    return np.nan if p is None else float(p)


def _write_table(stem: Path, frame) -> None:
    """``stem.csv`` and ``stem.parquet`` (pyarrow), each written atomically."""
    import io

    write_text_atomic(stem.with_suffix(".csv"), frame.to_csv(index=False))
    buf = io.BytesIO()
    frame.to_parquet(buf, engine="pyarrow", index=False)
    write_bytes_atomic(stem.with_suffix(".parquet"), buf.getvalue())
