"""Building a trained appearance model from a video and its sparse annotations."""

from __future__ import annotations

import numpy as np

from ..landmarks import annotation_files, read_annotation_folder
from ..video import VideoReader
from .fitter import AAMFitter
from .model import AAM
from ..errors import InputError

__all__ = ["build_from_annotations"]


def build_from_annotations(video, annotations, index_base: int = 0,
                           **model_params) -> tuple[AAMFitter, np.ndarray, np.ndarray]:
    """Build an AAM from the annotated frames of a video and train its fitter.

    Parameters
    ----------
    video : str or Path
        The video file.
    annotations : str or Path
        A folder of ``.pts`` files named by frame index (``000123.pts``).
    index_base : int
        The number that names the first frame in the file names (0, or 1 for 1-based datasets).
    **model_params
        Passed to :class:`AAM` (``shape_variance``, ``n_pixels``, ...).

    Returns
    -------
    fitter : AAMFitter
        Trained, with its model as ``fitter.model``.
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
    model = AAM(**model_params).fit(images, shapes, names=names)
    return AAMFitter(model).train(images, shapes), frames, shapes
