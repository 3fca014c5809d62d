"""Sweeps over videos × settings × seeds on Dask distributed: resumable, one tidy table at the end.

The task graph follows the pipeline::

    track(video) ──▶ baselines(video) ──▶ fit(video, setting) ──▶ seed(video, setting, s) ──┐
                                                 └───────────────────────────────────────────┴──▶ setting(video, setting)

Each video is tracked once and its trajectory is reused by every setting; the baselines, which
no setting changes, are fitted once per video; our model is fitted once per video and setting
(settings differing only in ``junction`` share the fit); each seed is generated and
scored once (:func:`replicate.evaluation.run_seed`); the setting task assembles the seeds into the
``results.json`` of :func:`replicate.evaluation.evaluate` (:func:`replicate.evaluation.assemble`),
so a sweep's numbers are those of ``evaluate`` run serially, bit for bit. The trajectories and
the fitted models travel between workers as task results; the client reads only the small JSON.

Every task writes its result, whole, to ``OUT/tasks/STAGE/KEY/`` (built under a temporary name
and renamed in, :func:`replicate.outputs.output_folder`), where ``KEY`` is a hash of its inputs:
the content of the video and annotation files (of a trajectory, its frames), the settings, the seed and
:func:`~replicate.sweep.plan.code_version`. A task whose folder exists is read, not recomputed; so a sweep that was
interrupted, or whose worker was killed, resumes where it stopped, and a retried task rewrites
the same folder (same key, same content), so no row is lost or doubled. A task that fails (a
video without a face, a trajectory too short) carries its one-line error to the tasks after it
instead of stopping the sweep, and is not stored: a rerun tries it again.

Workers must see ``OUT`` and the inputs at the same paths (a shared file system on a cluster).

The package's modules: :mod:`~replicate.sweep.plan` (the graph and its keys),
:mod:`~replicate.sweep.store` (the task folders), :mod:`~replicate.sweep.tasks` (what the workers
run), :mod:`~replicate.sweep.cluster` (the Dask cluster) and :mod:`~replicate.sweep.tables`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError, one_line
from ..io import remove_stale_temporaries, write_json, write_text_atomic
from ..outputs import MARKER, prepare_output
from ..sweepfile import Sweep
from . import store
from .cluster import connect, dashboard as dashboard_of
from .plan import STAGES, Task, code_version, label, plan
from .tables import SUMMARY_COLUMNS, TABLE_COLUMNS, tables, write_table
from .tasks import Failed, baselines_task, fit_task, seed_task, setting_task, track_task

__all__ = ["run_sweep", "code_version", "plan", "Task", "Failed", "SweepOutcome", "STAGES", "TABLE_COLUMNS",
           "SUMMARY_COLUMNS"]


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
    todo = {tk for tk, t in tasks.items() if not store.done(out, t.stage, t.key)}
    for stage, key in todo:
        remove_stale_temporaries(store.folder(out, stage, key))
    computed = {s: sum(1 for st, _ in todo if st == s) for s in STAGES}
    reused = {s: sum(1 for st, _ in tasks if st == s) - computed[s] for s in STAGES}
    log(f"{len(tasks)} tasks: {sum(computed.values())} to compute, {sum(reused.values())} stored already")
    entries = {v.name: v for v in sweep.videos}
    settings = {label(s): s for s in sweep.settings}
    root = str(out)
    futures = {}
    dashboard = None
    if todo:
        with connect(scheduler, workers, code) as client:
            dashboard = dashboard_of(client)
            if dashboard:
                log(f"Dask dashboard: {dashboard}")
            needed = _needed(tasks, todo)
            for tk in (tk for tk in tasks if tk in needed):
                futures[tk] = _submit(client, root, tasks[tk], [futures[d] for d in tasks[tk].deps], sweep,
                                      entries, settings)
            # each future is let go once it is done, so the cluster frees its result as soon as the
            # tasks reading it have run
            place = {f.key: tk for tk, f in futures.items()}
            pending, futures, failures = as_completed(list(futures.values())), None, {}
            with tqdm(total=len(place), desc="sweep", unit="task", disable=not progress) as bar:
                for fut in pending:
                    tk = place[fut.key]
                    if not store.done(out, *tk):
                        failures[tk] = _failure(tk, fut)
                    bar.update()
    else:
        failures = {}
    table, summary = tables(sweep, tasks, out, failures)
    write_table(out / "table", table)
    write_table(out / "summary", summary)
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
            needed.update(tasks[tk].deps)
    return needed


def _submit(client, root: str, t: Task, deps: list, sweep: Sweep, entries: dict, settings: dict):
    """Submit one task, reading the futures ``deps`` of the tasks before it."""
    name = f"{t.stage}-{t.key}"
    if t.stage == "track":
        return client.submit(track_task, root, t, entries[t.video], key=name)
    if t.stage == "baselines":
        return client.submit(baselines_task, root, t, *deps, sweep.train_share, key=name)
    setting = settings[t.setting]
    if t.stage == "fit":
        params = {k: x for k, x in setting.items() if k != "junction"}
        return client.submit(fit_task, root, t, *deps, params, sweep.train_share, key=name)
    if t.stage == "seed":
        return client.submit(seed_task, root, t, *deps, sweep.pairs, setting["junction"], key=name)
    return client.submit(setting_task, root, t, *deps, seed=sweep.seed, pairs=sweep.pairs,
                         junction=setting["junction"], key=name)


def _failure(tk: tuple, fut) -> str:
    """The one-line message of a finished task that stored no result: its :class:`Failed`, or
    what Dask raised (a worker lost too often, ...)."""
    try:
        result = fut.result()
    except Exception as err:
        return f"{tk[0]}: {one_line(err)}"
    return f"{result.stage}: {result.message}" if isinstance(result, Failed) else f"{tk[0]}: no stored result"


