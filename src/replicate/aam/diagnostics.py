"""Judging an appearance model: landmark errors, trajectories from known landmarks, basins.

Shapes are ``(n_points, 2)`` arrays in (x, y) pixels; errors are normalised by the inter-ocular
distance (outer eye corners) for the iBUG 68-point layout, and by the diagonal of the shape's
bounding box otherwise.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from ..landmarks import inter_ocular
from ..procrustes import compose_similarity
from .fitter import AAMFitter
from .model import AAM
from ..errors import InputError

__all__ = ["landmark_errors", "longest_run", "encode_video", "mode_correlations", "convergence_basin"]


def landmark_errors(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Mean point-to-point error of each frame, as a fraction of the face's size.

    Parameters
    ----------
    predicted, truth : (n_frames, n_points, 2) ndarray

    Returns
    -------
    (n_frames,) ndarray
        Divided by the inter-ocular distance of ``truth`` for 68 points, else by the diagonal
        of its bounding box.
    """
    predicted, truth = np.asarray(predicted, float), np.asarray(truth, float)
    if predicted.shape != truth.shape:
        raise InputError(f"predicted {predicted.shape} and true {truth.shape} shapes differ")
    err = np.linalg.norm(predicted - truth, axis=-1).mean(axis=-1)
    scale = inter_ocular(truth) if truth.shape[-2] == 68 else np.linalg.norm(np.ptp(truth, axis=-2), axis=-1)
    return err / scale


def longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of consecutive true values."""
    flags = np.r_[False, np.asarray(flags, bool), False].astype(np.int8)
    edges = np.flatnonzero(np.diff(flags))
    return int((edges[1::2] - edges[::2]).max()) if len(edges) else 0


def encode_video(model: AAM, frames: Iterable[np.ndarray], shapes: np.ndarray, progress: bool = True) -> dict:
    """Appearance parameters of every frame from its known landmarks (no search).

    This separates behaviour modelling from tracking error: with ground-truth or hand-tracked
    landmarks for every frame, the trajectory is the projection of each frame onto the model.

    Parameters
    ----------
    model : AAM
    frames : iterable of (height, width[, 3]) ndarray
    shapes : (n_frames, n_points, 2) ndarray
        Landmarks of every frame.
    progress : bool

    Returns
    -------
    dict
        ``c`` ``(n_frames, n_params)``, ``T`` ``(n_frames, 2, 3)``.
    """
    from tqdm import tqdm

    shapes = np.asarray(shapes, float)
    cs, Ts = [], []
    for frame, pts in zip(tqdm(frames, total=len(shapes), desc="encoding", unit="frame", disable=not progress), shapes):
        enc = model.encode(frame, pts)
        cs.append(enc["c"])
        Ts.append(enc["T"])
    if len(cs) != len(shapes):
        raise InputError(f"{len(shapes)} shapes but only {len(cs)} frames")
    return {"c": np.array(cs), "T": np.array(Ts)}


def mode_correlations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson correlation of each column of two trajectories ``(n_frames, n_params)``."""
    a = np.asarray(a, float) - np.mean(a, axis=0)
    b = np.asarray(b, float) - np.mean(b, axis=0)
    return (a * b).sum(axis=0) / np.sqrt((a ** 2).sum(axis=0) * (b ** 2).sum(axis=0))


def convergence_basin(fitter: AAMFitter, images, shapes, translations=(0, .05, .1, .15, .2, .25, .3),
                      rotations=(0, 5, 10, 15, 20, 25, 30), scales=(1.0, 0.9, 0.8, 0.7, 1.1, 1.2, 1.3),
                      success: float = 0.05, rng=None) -> dict:
    """Success rate of a single search against the size of the initial displacement.

    Each frame's known parameters are displaced along one axis at a time (translation in a
    random direction as a fraction of the face width, rotation of random sign in degrees, or
    scale) and searched from the mean face; a search succeeds when its landmark error is below
    ``success`` (a fraction of the inter-ocular distance).

    Parameters
    ----------
    fitter : AAMFitter
    images : sequence of (height, width[, 3]) ndarray
        Test frames (preferably not used to build the model).
    shapes : (n_images, n_points, 2) ndarray
        Their true landmarks.
    translations, rotations, scales : sequence of float
    success : float
    rng : None, int or numpy.random.Generator

    Returns
    -------
    dict
        For each of ``"translation"``, ``"rotation"``, ``"scale"``: ``(values, rates)`` arrays.
    """
    rng = np.random.default_rng(rng)
    model = fitter.model
    shapes = np.asarray(shapes, float)
    prepared = [model.prepare(im) for im in images]
    encoded = [model.encode(g, s, prepared=True) for g, s in zip(prepared, shapes)]
    zero = np.zeros(model.n_params)
    out = {}
    for axis, values in (("translation", translations), ("rotation", rotations), ("scale", scales)):
        rates = []
        for v in values:
            ok = 0
            for g, s, enc in zip(prepared, shapes, encoded):
                T = enc["T"].copy()
                centre = s.mean(axis=0)
                if axis == "translation":
                    angle = rng.uniform(0, 2 * np.pi)
                    T[:, 2] += v * np.ptp(s[:, 0]) * np.array([np.cos(angle), np.sin(angle)])
                else:
                    a = np.radians(v * rng.choice([-1, 1])) if axis == "rotation" else 0.0
                    k = v if axis == "scale" else 1.0
                    M = k * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
                    about = np.c_[M, centre - M @ centre]      # about the face centre
                    T = compose_similarity(about, T)
                fit = fitter.search(g, zero, T)
                ok += landmark_errors(fit.shape[None], s[None])[0] < success
            rates.append(ok / len(prepared))
        out[axis] = (np.asarray(values, float), np.array(rates))
    return out
