"""The sweep's tables, read from the stored tasks: the tidy table (one row per video × setting ×
seed × generator × measure) and the summary over seeds."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..evaluation import MEASURED, OVERLAPS
from ..generators import MODELS
from ..io import write_bytes_atomic, write_text_atomic
from ..results import Evaluation
from ..sweepfile import AUTO, Sweep
from . import store
from .plan import label

__all__ = ["TABLE_COLUMNS", "SUMMARY_COLUMNS", "tables", "write_table"]

#: The per-seed measures of :func:`replicate.evaluation.run_seed`, by their keys' prefixes: ``MEASURE_GENERATOR``.
_MEASURES = ("jump_ratio", *MEASURED)


def _measure_of(key: str) -> tuple[str, str]:
    """``(generator, measure)`` of a per-seed measure's key (``jitter_ar2``: AR(2)'s jitter)."""
    measure = next(m for m in _MEASURES if key.startswith(m + "_"))
    generator = key[len(measure) + 1:]
    return ("ours_no_residuals" if generator == "no_residuals" else generator), measure


#: The tidy table's columns before the grid's parameters are spliced in after ``setting``.
TABLE_COLUMNS = ("video", "setting", "K", "n", "m", "seed", "generator", "measure", "training", "heldout",
                 "error", "task")
SUMMARY_COLUMNS = ("video", "setting", "K", "n", "m", "generator", "measure", "seeds", "training_mean",
                   "training_spread", "heldout_mean", "heldout_spread", "p_vs_ar2_training", "p_vs_ar2_heldout",
                   "error")
_SIDES = ("training", "heldout")


def _seed_values(record: dict) -> dict:
    """``{(generator, measure): {"training", "heldout"}}`` of one seed's record (NaN where a side has none)."""
    values = {}
    for m in MODELS:
        for kind in OVERLAPS:
            value = {side: record["scores"][side].get(m, {}).get(kind, {}).get("mu", np.nan) for side in _SIDES}
            if not (np.isnan(value["training"]) and np.isnan(value["heldout"])):
                values[(m, kind)] = value
    for name, value in record["measures"].items():
        values[_measure_of(name)] = {"training": float(value), "heldout": np.nan}
    return values


def _summary_row(head: dict, results: Evaluation | None, key: tuple, values: list, error: str) -> dict:
    """One generator's measure over the seeds: mean, spread and (ours' overlaps) the paired test."""
    m, measure = key
    p = {side: np.nan for side in _SIDES}
    if results is not None and m == "ours" and measure in OVERLAPS:
        for side in _SIDES:
            score = results.score(side, m, measure)
            p[side] = np.nan if score is None or score.p_vs_ar2 is None else float(score.p_vs_ar2)
    stats = {f"{side}_{stat}": f(np.array([x[side] for x in values], float))
             for side in _SIDES for stat, f in (("mean", _mean), ("spread", _spread))}
    return {**head, "generator": m, "measure": measure, "seeds": len(values), **stats,
            "p_vs_ar2_training": p["training"], "p_vs_ar2_heldout": p["heldout"], "error": error}


def _references(head: dict, results: Evaluation) -> list:
    """The data-only rows: the second take against the training video, the replay held out."""
    return [{**head, "generator": ref, "measure": kind, "seeds": 1, f"{side}_mean": results.score(side, ref, kind).mu,
             f"{side}_spread": 0.0, "error": ""}
            for side, ref in (("training", "take2"), ("heldout", "replay")) for kind in OVERLAPS
            if results.score(side, ref, kind) is not None]


def _cell(sweep: Sweep, out: Path, tasks: dict, failures: dict, v, setting: dict) -> tuple[list, list]:
    """The table's and the summary's rows of one video × setting."""
    name = label(setting)
    setting_task = tasks[("setting", v.name, name, None)]
    results = Evaluation.from_json(store.folder(out, "setting", setting_task.key) / "results.json") \
        if store.done(out, "setting", setting_task.key) else None
    resolved = {"K": np.nan, "n": np.nan, "m": np.nan} if results is None else {
        "K": results.params["n_groups"], "n": results.params["n_neighbours"], "m": results.params["every"]}
    head = {"video": v.name, "setting": name, **{k: AUTO if setting[k] is None else str(setting[k])
                                                  for k in sweep.grid}, **resolved}
    rows, by_measure, errors = [], {}, []
    for s in range(sweep.seed, sweep.seed + sweep.n_seeds):
        t = tasks[("seed", v.name, name, s)]
        if not store.done(out, "seed", t.key):
            message = next((failures[d] for d in [("seed", t.key), *t.deps[::-1]] if d in failures), "not run")
            errors.append(message)
            rows.append({**head, "seed": s, "generator": "", "measure": "", "training": np.nan, "heldout": np.nan,
                         "error": message, "task": t.key})
            continue
        for key, value in _seed_values(store.read_json(store.folder(out, "seed", t.key) / "record.json")).items():
            rows.append({**head, "seed": s, "generator": key[0], "measure": key[1], **value, "error": "",
                         "task": t.key})
            by_measure.setdefault(key, []).append(value)
    error = "" if results is not None else failures.get(("setting", setting_task.key),
                                                         errors[-1] if errors else "not run")
    summary = [_summary_row(head, results, key, values, error) for key, values in by_measure.items()]
    if results is not None:
        summary += _references(head, results)
    elif not by_measure:
        summary.append({**head, "generator": "", "measure": "", "seeds": 0, "error": error})
    return rows, summary


def tables(sweep: Sweep, tasks: dict, out: Path, failures: dict):
    """The tidy table and the summary, read from the stored tasks (fresh or reused alike).

    Parameters
    ----------
    sweep : Sweep
    tasks : dict
        :func:`~replicate.sweep.plan.plan`'s tasks.
    out : Path
        The sweep's output folder.
    failures : dict
        ``{(stage, key): message}`` of the tasks that stored no result.

    Returns
    -------
    table, summary : pandas.DataFrame
        With the columns of :data:`TABLE_COLUMNS` and :data:`SUMMARY_COLUMNS`, the grid's
        parameters after ``setting``.
    """
    import pandas as pd

    by_place = {(t.stage, t.video, t.setting, t.seed): t for t in tasks.values()}
    rows, summary = [], []
    for v in sweep.videos:
        for setting in sweep.settings:
            cell_rows, cell_summary = _cell(sweep, out, by_place, failures, v, setting)
            rows += cell_rows
            summary += cell_summary
    grid = list(sweep.grid)
    columns = list(TABLE_COLUMNS[:2]) + grid + list(TABLE_COLUMNS[2:])
    sum_columns = list(SUMMARY_COLUMNS[:2]) + grid + list(SUMMARY_COLUMNS[2:])
    return pd.DataFrame(rows, columns=columns), pd.DataFrame(summary, columns=sum_columns)


def _mean(x: np.ndarray) -> float:
    x = x[~np.isnan(x)]
    return float(np.mean(x)) if len(x) else np.nan


def _spread(x: np.ndarray) -> float:
    x = x[~np.isnan(x)]
    return float(np.std(x, ddof=1)) if len(x) > 1 else (0.0 if len(x) else np.nan)


def write_table(stem: Path, frame) -> None:
    """``stem.csv`` and ``stem.parquet`` (pyarrow), each written atomically."""
    write_text_atomic(stem.with_suffix(".csv"), frame.to_csv(index=False))
    buf = io.BytesIO()
    frame.to_parquet(buf, engine="pyarrow", index=False)
    write_bytes_atomic(stem.with_suffix(".parquet"), buf.getvalue())
