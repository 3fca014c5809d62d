"""Similarity alignment of point sets and generalised Procrustes analysis.

Points are ``(n_points, 2)`` arrays in (x, y) order. A similarity is kept as a ``(2, 3)`` matrix
``[[a, -b, tx], [b, a, ty]]``: scale ``hypot(a, b)``, rotation ``atan2(b, a)``. (The search calls
these a few times an iteration: the results are filled into ``np.empty``, since building them
with ``np.column_stack`` or ``np.c_`` costs more than the arithmetic.)
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["align_similarity", "apply_similarity", "compose_similarity", "invert_similarity",
           "similarity_params", "generalised_procrustes"]


def align_similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The similarity ``T`` minimising ``Σ ‖T(src_i) − dst_i‖²`` (no reflection).

    Parameters
    ----------
    src, dst : (n_points, 2) ndarray

    Returns
    -------
    (2, 3) ndarray
    """
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    s, d = src - ms, dst - md
    norm = (s ** 2).sum()
    if norm == 0:
        raise InputError("cannot align a shape whose points all coincide")
    a = (s * d).sum() / norm
    b = (s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0]).sum() / norm
    m = np.array([[a, -b], [b, a]])
    return np.column_stack((m, md - m @ ms))


def apply_similarity(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``T`` applied to ``points`` ``(..., 2)``."""
    out = points @ T[:, :2].T
    # the translation added a column at a time: broadcasting a (2,) row over (n, 2) runs numpy's
    # inner loop once per row, eight times slower (the tracker's hot path)
    out[..., 0] += T[0, 2]
    out[..., 1] += T[1, 2]
    return out


def compose_similarity(T1: np.ndarray, T2: np.ndarray) -> np.ndarray:
    """The similarity ``T1 ∘ T2`` (apply ``T2`` first)."""
    out = np.empty((2, 3))
    out[:, :2] = T1[:, :2] @ T2[:, :2]
    out[:, 2] = T1[:, :2] @ T2[:, 2] + T1[:, 2]
    return out


def invert_similarity(T: np.ndarray) -> np.ndarray:
    """The inverse of a similarity."""
    out = np.empty((2, 3))
    out[:, :2] = inv = np.linalg.inv(T[:, :2])
    out[:, 2] = -inv @ T[:, 2]
    return out


def similarity_params(T: np.ndarray) -> np.ndarray:
    """``(scale, rotation in degrees, tx, ty)`` of a similarity."""
    return np.array([np.hypot(T[0, 0], T[1, 0]), np.degrees(np.arctan2(T[1, 0], T[0, 0])), T[0, 2], T[1, 2]])


def generalised_procrustes(shapes: np.ndarray, tol: float = 1e-10, max_iter: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Align shapes to their mean by similarities, iterating until the mean settles.

    The mean is kept centred at the origin with unit root-mean-square distance of its points
    from the centre, and oriented like the first shape, so the result does not depend on the
    pose of the training shapes.

    Parameters
    ----------
    shapes : (n_shapes, n_points, 2) ndarray

    Returns
    -------
    mean : (n_points, 2) ndarray
    aligned : (n_shapes, n_points, 2) ndarray
        Each shape mapped onto the mean.

    References
    ----------
    Cootes, Edwards & Taylor, "Active appearance models" (ECCV 1998); book/method.md, "The appearance model".
    """
    shapes = np.asarray(shapes, float)

    def normalise(x):
        x = x - x.mean(axis=0)
        return x / np.sqrt((x ** 2).sum(axis=1).mean())

    mean = normalise(shapes[0])
    for _ in range(max_iter):
        aligned = np.stack([apply_similarity(align_similarity(s, mean), s) for s in shapes])
        new = aligned.mean(axis=0)
        new = normalise(apply_similarity(align_similarity(new, mean), new))
        done = np.abs(new - mean).max() < tol
        mean = new
        if done:
            break
    aligned = np.stack([apply_similarity(align_similarity(s, mean), s) for s in shapes])
    return mean, aligned
