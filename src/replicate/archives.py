"""Trajectory archives: what `replicate track` and `replicate generate` write, and a run's
``trajectories.npz``, read back by one function (:func:`load_trajectory`).

- A trajectory archive (:func:`save_trajectory`) is a model archive (:mod:`replicate.io`) of
  kind ``TrackedTrajectory`` or ``GeneratedTrajectory``: ``Y`` ``(n_frames, d)``, its ``fps``,
  and whatever belongs to it (the AAM, the labels, ...).
- A run's ``trajectories.npz`` (:func:`save_run_trajectories`, written by every per-video run,
  :func:`replicate.run.run_video`) holds several: ``training``, the first seed of every generator
  of :data:`~replicate.generators.MODELS`, ``reference`` (the second take) when there is one,
  ``labels`` and ``starts`` of ours, and ``fps``.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from .aam import AAMFitter
from ._checks import check_fps
from .errors import InputError
from .generators import MODELS
from .io import read_archive, read_model, save_model, write_npz_atomic

__all__ = ["TRAJECTORY_KINDS", "RUN_TRAJECTORIES", "save_trajectory", "save_run_trajectories", "load_trajectory",
           "split_source", "load_tracked_fitter"]

#: The archive kinds of the trajectories that `replicate track` and `replicate generate` write.
TRAJECTORY_KINDS = ("TrackedTrajectory", "GeneratedTrajectory")
#: The trajectories a run's ``trajectories.npz`` may hold: the training one, every generator's,
#: and the second take's (``reference``, where the run had one).
RUN_TRAJECTORIES = ("training",) + MODELS + ("reference",)


def save_trajectory(path, kind: str, Y: np.ndarray, fps: float, arrays: dict | None = None,
                    meta: dict | None = None) -> Path:
    """Save a trajectory, with whatever belongs to it, as one archive (:func:`replicate.io.save_model`).

    Parameters
    ----------
    path : str or Path
    kind : str
        One of :data:`TRAJECTORY_KINDS`.
    Y : (n_frames, d) ndarray
    fps : float
    arrays, meta : dict, optional
        More arrays and JSON settings to keep in the same file (the AAM, the labels, ...).
    """
    return save_model(path, kind, {"Y": np.asarray(Y, float), **(arrays or {})}, {"fps": float(fps), **(meta or {})})


def save_run_trajectories(path, Y: np.ndarray, fps: float, generated: dict | None = None,
                          reference: np.ndarray | None = None) -> Path:
    """Write a run's ``trajectories.npz`` atomically.

    Parameters
    ----------
    path : str or Path
    Y : (n_frames, d) ndarray
        The training trajectory.
    fps : float
    generated : dict, optional
        One seed's trajectories (:func:`replicate.generators.generate`): every generator of
        :data:`MODELS` fitted, ``labels`` and ``starts``; None for a run tracked but not yet
        modelled (a sweep's track task).
    reference : (n_reference, d) ndarray, optional
        The second take.
    """
    arrays = dict(training=np.asarray(Y, float), fps=np.float64(fps))
    if generated is not None:
        arrays.update(labels=generated["labels"], starts=generated["starts"],
                      **{m: generated[m] for m in MODELS if m in generated})
    if reference is not None:
        arrays["reference"] = np.asarray(reference, float)
    write_npz_atomic(path, arrays)
    return Path(path)


def _run_trajectories(path) -> bool:
    """Whether ``path`` is a run's ``trajectories.npz`` (a plain npz with its arrays)."""
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return {"training.npy", "fps.npy"} <= names and "__kind__.npy" not in names


def load_trajectory(path, name: str | None = None, default: str = "training") -> tuple[np.ndarray, float]:
    """``(Y, fps)`` of a trajectory archive written by :func:`save_trajectory`, or of one of the
    trajectories in a run's ``trajectories.npz`` (:func:`save_run_trajectories`).

    Parameters
    ----------
    path : str or Path
    name : str, optional
        For a run's ``trajectories.npz``: which of :data:`RUN_TRAJECTORIES` (``default`` if None).
    default : str

    Raises
    ------
    InputError
        Naming the file, if it is not such an archive, ``name`` is not among its trajectories,
        ``Y`` is not a finite ``(n_frames, d)`` array, or ``fps`` is not a positive number.
    """
    if _run_trajectories(path):
        name = name or default
        with np.load(path, allow_pickle=False) as z:
            if name not in RUN_TRAJECTORIES or name not in z.files:
                held = [n for n in RUN_TRAJECTORIES if n in z.files]
                raise InputError(f"{path}: this run's trajectories are {', '.join(held)}; {name!r} is not one")
            Y, fps = z[name], z["fps"].item() if z["fps"].ndim == 0 else z["fps"].tolist()
    else:
        if name is not None:
            raise InputError(f"{path}: a trajectory archive holds one trajectory; ':{name}' names one in a "
                             "run's trajectories.npz")
        arrays, meta, _ = read_archive(path, TRAJECTORY_KINDS)
        Y, fps = arrays["Y"], meta["fps"]
    if Y.ndim != 2 or Y.shape[0] < 2 or Y.shape[1] < 1 or not np.issubdtype(Y.dtype, np.number) \
            or np.iscomplexobj(Y) or not np.isfinite(Y).all():
        raise InputError(f"{path}: damaged trajectory: Y of shape {Y.shape} and dtype {Y.dtype}; expected "
                         "a finite, real (n_frames >= 2, d >= 1) array")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)):
        raise InputError(f"{path}: damaged trajectory: fps is {fps!r}, not a number")
    try:
        fps = check_fps(fps, "fps")
    except InputError as err:
        raise InputError(f"{path}: damaged trajectory: {err}") from None
    return Y.astype(float), fps


def split_source(spec: str) -> tuple[str, str | None]:
    """``FILE`` or ``FILE:NAME`` (one trajectory of a run's ``trajectories.npz``) as ``(FILE, NAME or None)``.

    A colon names a trajectory only where the text before it is an existing file, so paths with
    colons of their own are read whole."""
    path, sep, name = str(spec).rpartition(":")
    return (path, name) if sep and name and Path(path).is_file() else (str(spec), None)


def load_tracked_fitter(path) -> AAMFitter:
    """The AAM that `replicate track` stored inside its trajectory archive (arrays prefixed ``aam.``)."""
    return read_model(path, "TrackedTrajectory", lambda arrays, meta: AAMFitter.from_arrays(
        {k[4:]: v for k, v in arrays.items() if k.startswith("aam.")}, meta["aam"]))
