"""The sweep's tasks, run on the workers: each reads its stored result or computes and stores it.

A task that fails (a video without a face, a trajectory too short) returns :class:`Failed`, with
its one-line error, to the tasks after it instead of stopping the sweep, and stores nothing: a
rerun tries it again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..archives import load_trajectory, save_run_trajectories, split_source
from ..errors import one_line
from ..evaluation import assemble, fit, fit_baselines, run_seed
from ..io import write_json, write_npz_atomic
from ..outputs import output_folder
from ..sweepfile import VideoEntry
from . import store
from .plan import Task

__all__ = ["Failed", "track_task", "baselines_task", "fit_task", "seed_task", "setting_task"]


@dataclass(frozen=True)
class Failed:
    """A task's failure carried as its result to the tasks after it: the stage that failed and its one-line message."""

    stage: str
    message: str


def _stage(root, task: Task, compute, load, inputs):
    """Read the task's stored result, or compute it and store it; a failure becomes :class:`Failed`."""
    path = store.folder(root, task.stage, task.key)
    if store.done(root, task.stage, task.key):
        return load(path)
    failed = next((x for x in inputs if isinstance(x, Failed)), None)
    if failed is not None:
        return failed
    try:
        with output_folder(path, "sweep") as tmp:
            result = compute(tmp, *inputs)
    except Exception as err:          # a bad input of this task; the other tasks go on
        return Failed(task.stage, one_line(err))
    return result


def track_task(root, task: Task, entry: VideoEntry):
    """Track the video (or read the trajectory), with its second take; store ``trajectories.npz``
    (:func:`~replicate.archives.save_run_trajectories`) and ``track.json``."""
    def compute(tmp: Path):
        t = time.perf_counter()
        report = None
        if entry.trajectory:
            Y, fps = load_trajectory(*split_source(entry.trajectory))
            reference = None if entry.reference is None else load_trajectory(*split_source(entry.reference))[0]
        else:
            from ..tracking import track_take, track_video

            annotations = entry.annotations
            if annotations is None:
                from ..annotate import annotate_video

                annotations = tmp / "annotations"
                annotate_video(entry.video, annotations, count=entry.auto_annotate, progress=False)
            tracked = track_video(entry.video, annotations, index_base=entry.index_base)
            Y, fps, reference, report = tracked.result.c, tracked.fps, None, tracked.report()
            if entry.reference_video:
                reference = track_take(tracked, entry.reference_video, entry.reference_annotations,
                                       index_base=entry.index_base).c
        if entry.frames is not None:
            Y = Y[:entry.frames]
        save_run_trajectories(tmp / "trajectories.npz", Y, fps, reference=reference)
        write_json(tmp / "track.json", {"video": entry.name, "source": entry.trajectory or entry.video,
                                         "fps": float(fps), "frames": len(Y), "d": Y.shape[1],
                                         "reference_frames": None if reference is None else len(reference),
                                         "tracking": report, "seconds": time.perf_counter() - t})
        return {"Y": Y, "reference": reference, "fps": float(fps)}
    return _stage(root, task, compute, store.load_track, ())


def baselines_task(root, task: Task, track, train_share: float):
    """Fit every baseline, once for all settings (:func:`replicate.evaluation.fit_baselines`);
    store them (``.npz``) and ``baselines.json``."""
    def compute(tmp: Path, track):
        models, split = fit_baselines(track["Y"], track["fps"], reference=track["reference"], train_share=train_share)
        store.save_models(tmp, "", models)
        if split is not None:
            store.save_models(tmp, "split-", split)
        write_json(tmp / "baselines.json", {"split": split is not None, "left_out": {
            "models": models.left_out, "split": split.left_out if split is not None else {}}})
        return models, split
    return _stage(root, task, compute, store.load_baselines, (track,))


def fit_task(root, task: Task, track, baselines, params: dict, train_share: float):
    """Fit our model for one setting beside the ``baselines`` (:func:`baselines_task`); store it
    (``.npz``, no pickle) and ``fit.json``, which names the baselines task (its models stay there)."""
    def compute(tmp: Path, track, baselines):
        fitted = fit(track["Y"], track["fps"], reference=track["reference"], train_share=train_share,
                     baselines=baselines, **params)
        store.save_models(tmp, "", {"ours": fitted.models["ours"]})
        if fitted.split is not None:
            store.save_models(tmp, "split-", {"ours": fitted.split["ours"]})
        write_json(tmp / "fit.json", {"params": params, "split": fitted.split is not None, "baselines": task.baselines,
                                       "n_train": fitted.n_train, "seconds": fitted.seconds})
        return fitted
    return _stage(root, task, compute, store.load_fit, (track, baselines))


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
                                          "scores": store.overlaps_to_json(record["scores"]),
                                          "measures": record["measures"], "drawn": record["drawn"].tolist(),
                                          "seconds": record["seconds"]}, indent=None)
        return record
    return _stage(root, task, compute, store.load_seed, (track, fitted))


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
    return _stage(root, task, compute, lambda path: {"video": task.video, "setting": task.setting},
                  (track, fitted, *records))
