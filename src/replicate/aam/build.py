"""Building a trained appearance model from a video and its sparse annotations."""

from __future__ import annotations

import numpy as np

from ..landmarks import annotation_files, read_annotation_folder
from ..video import VideoReader
from .capacity import DEFAULTS, CapacityResult, select_capacity
from .fitter import AAMFitter
from .model import AAM, TrainingFrames
from ..errors import InputError

__all__ = ["build_from_annotations", "build_model"]


def build_from_annotations(video, annotations, index_base: int = 0, capacity: str = "auto",
                           progress: bool = False, **model_params) -> tuple[AAMFitter, np.ndarray, np.ndarray]:
    """Build an AAM from the annotated frames of a video and train its fitter.

    Parameters
    ----------
    video : str or Path
        The video file.
    annotations : str or Path
        A folder of ``.pts`` files named by frame index (``000123.pts``).
    index_base : int
        The number that names the first frame in the file names (0, or 1 for 1-based datasets).
    capacity : {"auto", "default"}
        ``"auto"`` chooses the kept variances and the texture samples by validation on the
        annotated frames (:func:`replicate.aam.capacity.select_capacity`); ``"default"`` keeps
        the AAM's defaults. Any capacity setting in ``model_params`` overrides both (no
        validation is run).
    progress : bool
        A progress bar over the validation.
    **model_params
        Passed to :class:`AAM` (``shape_variance``, ``n_pixels``, ``smoothing``, ...).

    Returns
    -------
    fitter : AAMFitter
        Trained, with its model as ``fitter.model``; ``fitter.model.capacity_`` says how its
        capacity was chosen (:meth:`CapacityResult.to_dict`, with ``how``: ``"validated"``,
        ``"default"`` or ``"explicit"``).
    frames : (n_annotated,) int ndarray
        The annotated frame indices.
    shapes : (n_annotated, n_points, 2) ndarray
        Their landmarks.

    Raises
    ------
    ValueError
        Naming the file at fault: differing point counts, NaN, points outside the frame, frame
        indices past the end of the video, or fewer than 2 annotated frames.
    """
    files = annotation_files(annotations, index_base)
    frames, shapes = read_annotation_folder(annotations, index_base)
    reader = VideoReader(video)
    if frames[-1] >= len(reader):
        raise InputError(f"{files[int(frames[-1])]}: names frame {frames[-1]}, but {video} has "
                         f"{len(reader)} frames; remove it or fix its name")
    images = reader.read(frames)
    names = [str(files[int(i)]) for i in frames]
    return build_model(images, shapes, names, capacity, progress, **model_params), frames, shapes


def build_model(images, shapes, names=None, capacity: str = "auto", progress: bool = False,
                **model_params) -> AAMFitter:
    """Build an AAM from annotated frames, its capacity chosen as ``capacity`` says, and train its
    fitter; the arguments are those of :func:`build_from_annotations`, with the frames
    ``images`` and their landmarks ``shapes`` ``(n_images, n_points, 2)`` already read."""
    if capacity not in ("auto", "default"):
        raise InputError(f"capacity={capacity!r} must be 'auto' (validated on the annotated frames) or 'default'")
    explicit = {k: model_params[k] for k in DEFAULTS if k in model_params}
    # the frames' checks, alignment and grey levels, once for the models built on all of them
    frames = TrainingFrames(images, shapes, names, AAM(**model_params).smoothing)
    model = None
    if explicit:
        chosen, how = CapacityResult({**DEFAULTS, **explicit}, note="set explicitly"), "explicit"
    elif capacity == "auto":
        # the model's checks of the frames and their files, on every frame, before validation;
        # the model built is the one kept when the defaults win
        checked = AAM(**model_params).fit_frames(frames)
        chosen = select_capacity(images, shapes, names, progress=progress)
        how = "validated" if chosen.note is None else "default"
        model = checked if chosen.settings == DEFAULTS else None
    else:
        chosen, how = CapacityResult(dict(DEFAULTS), note="capacity='default'"), "default"
    if model is None:
        model = AAM(**{**model_params, **chosen.settings}).fit_frames(frames)
    model.capacity_ = {"how": how, **chosen.to_dict()}
    return AAMFitter(model).train(frames.grey, frames.shapes, prepared=True)
