"""The tracker judged on annotated frames its model was not built from, at two capacities."""

from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from ..landmarks import read_annotation_folder
from ..video import VideoReader
from .build import build_model
from .capacity import shape_floor
from .diagnostics import landmark_errors
from .tracker import AAMTracker

__all__ = ["accuracy_between_annotations", "CAPACITIES"]

#: The capacities compared: the AAM's defaults and the one validated on the training frames.
CAPACITIES = ("default", "auto")


def accuracy_between_annotations(video, annotations, every: int = 10, index_base: int = 0,
                                 progress: bool = False) -> dict:
    """Build on the annotated frames that are multiples of ``every``, track every frame, and
    judge the tracker on the other annotated frames (those in between).

    On real footage the annotations are dlib's, themselves an estimate: the errors are a
    disagreement between two trackers, not an error against truth. The shape model's floor (the
    held-out landmarks projected onto its modes) tells how much of it the model cannot represent.

    Parameters
    ----------
    video : str or Path
    annotations : str or Path
        ``.pts`` files named by frame index; frame 0 must be among them (tracking starts there).
    every : int
        Frames that are multiples of it build the model; the other annotated frames test it.
    index_base : int
    progress : bool

    Returns
    -------
    dict
        ``frames``, ``train_frames``, ``test_frames``; for each of :data:`CAPACITIES` a dict of
        ``mean``, ``p95``, ``max`` (test-frame errors, fractions of the inter-ocular distance),
        ``floor_mean``, ``n_params``, ``global_searches``, ``fps`` and ``capacity`` (the
        model's ``capacity_``).
    """
    frames, shapes = read_annotation_folder(annotations, index_base)
    train = frames % every == 0
    if frames[0] != 0 or train.sum() < 2 or (~train).sum() < 1:
        raise InputError(f"{annotations}: needs frame 0, at least 2 annotated frames that are multiples of "
                         f"every={every} to build from and at least 1 other to test on; found "
                         f"{int(train.sum())} and {int((~train).sum())} (frame 0 {'present' if frames[0] == 0 else 'missing'})")
    reader = VideoReader(video)
    images = reader.read(frames[train])
    out = {"frames": len(reader), "train_frames": int(train.sum()), "test_frames": int((~train).sum())}
    for capacity in CAPACITIES:
        fitter = build_model(images, shapes[train], capacity=capacity, progress=progress)
        t = time.perf_counter()
        tracked = AAMTracker(fitter).track(reader, shapes[0], progress=progress)
        seconds = time.perf_counter() - t
        err = landmark_errors(tracked.shapes[frames[~train]], shapes[~train])
        out[capacity] = {"mean": float(err.mean()), "p95": float(np.percentile(err, 95)), "max": float(err.max()),
                         "floor_mean": float(shape_floor(fitter.model, shapes[~train]).mean()),
                         "n_params": fitter.model.n_params, "global_searches": int(tracked.global_search.sum()),
                         "fps": len(tracked.c) / seconds, "capacity": fitter.model.capacity_}
    return out
