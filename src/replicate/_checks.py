"""Input checks shared by the estimators and measures: arrays, trajectories, sequence lengths, fits.

Each raises :class:`~replicate.errors.InputError` naming the argument at fault and the way out,
except :func:`check_fitted`, which raises :class:`~replicate.errors.NotFittedError`.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError, NotFittedError


def as_matrix(X, name: str, rows: str = "n_rows", cols: str = "n_features", min_rows: int = 1,
              hint: str = "", unit: str = "rows") -> np.ndarray:
    """``X`` as a finite float ``(rows, cols)`` array with at least one column and ``min_rows`` rows.

    Parameters
    ----------
    X : array_like
    name : str
        The argument's name, for messages.
    rows, cols : str
        What the axes count, for messages.
    min_rows : int
    hint : str
        Appended to the shape message (how to get the right shape).
    unit : str
        What a row is, for messages ("frames", "members").

    Returns
    -------
    (n, m) float ndarray
    """
    if np.iscomplexobj(X):
        raise InputError(f"{name} is complex-valued; pass real numbers")
    try:
        X = np.asarray(X, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers, got {type(X).__name__} of {np.asarray(X).dtype}") from None
    if X.ndim != 2:
        raise InputError(f"{name} must be a 2-D ({rows}, {cols}) array, got shape {X.shape}{hint}")
    if X.shape[1] < 1:
        raise InputError(f"{name} has {cols}=0 columns; it needs at least 1 column")
    if len(X) < min_rows:
        raise InputError(f"{name} has {len(X)} {unit}; at least {min_rows} are needed")
    if not np.isfinite(X).all():
        raise InputError(f"{name} contains NaN or infinity; drop or interpolate those rows first")
    return X


def as_trajectory(Y, name: str = "Y", min_frames: int = 1) -> np.ndarray:
    """``Y`` as a finite float ``(n_frames, d)`` trajectory with ``d >= 1`` and ``min_frames`` frames."""
    return as_matrix(Y, name, "n_frames", "d", min_frames,
                     f"; pass one row of parameters per frame (a single dimension as {name}[:, None])", "frames")


#: The frame rates accepted (frames per second): beyond them frame times under- or overflow.
FPS_RANGE = (1e-3, 1e6)


def check_fps(fps, name: str = "fps") -> float:
    """``fps`` as a finite float within :data:`FPS_RANGE`; ``name`` says where it came from."""
    low, high = FPS_RANGE
    if isinstance(fps, bool) or not (np.isscalar(fps) and np.isreal(fps) and np.isfinite(fps) and low <= fps <= high):
        raise InputError(f"{name}={fps!r} must be a number of frames per second from {low:g} to {high:g} "
                         "(25 in the paper)")
    return float(fps)


def check_count(value, name: str, low: int = 1) -> int:
    """``value`` as an int, refused (naming ``name``) unless it is a whole number of at least ``low``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not float(value).is_integer() or value < low:
        raise InputError(f"{name}={value!r} must be a whole number of at least {low}")
    return int(value)


def sequence_lengths(lengths, n: int, name: str = "lengths", min_length: int = 1) -> np.ndarray:
    """Validated ``(n_sequences,)`` int array of sequence lengths summing to ``n`` (``[n]`` if None)."""
    if lengths is None:
        return np.array([n])
    arr = np.asarray(lengths)
    if arr.ndim != 1 or len(arr) == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"{name} must be a non-empty 1-D sequence of integers, got {lengths!r}")
    if (arr < min_length).any():
        raise InputError(f"{name} has sequences shorter than {min_length} frames "
                         f"(shortest: {arr.min()}); drop or merge them")
    if arr.sum() != n:
        raise InputError(f"{name} sums to {arr.sum()} but the data have {n} rows; "
                         f"the lengths of the concatenated sequences must add up to the row count")
    return arr.astype(np.int64)


def position_in_sequence(lengths: np.ndarray) -> np.ndarray:
    """``(n,)`` index of each row within its own sequence."""
    starts = np.cumsum(lengths) - lengths
    return np.arange(lengths.sum()) - np.repeat(starts, lengths)


def check_fitted(estimator, attribute: str, method: str = "fit") -> None:
    """Raise :class:`NotFittedError` if ``estimator`` lacks ``attribute``, naming ``method`` to call first."""
    if not hasattr(estimator, attribute):
        raise NotFittedError(f"this {type(estimator).__name__} is not fitted yet: call {method} first")


class RequiresFit:
    """Mixin for estimators: reading a fitted attribute (a name ending in one ``_``, or one of the
    class's ``_fitted_private`` names) before fitting set it raises :class:`NotFittedError`,
    naming the class's ``_fit_call`` to make first."""

    _fit_call = "fit"
    _fitted_private: tuple[str, ...] = ()

    def __getattr__(self, name: str):
        # only reached when the normal lookup fails, or when a property raised AttributeError:
        # then raise that property's own error again (a NotFittedError, from what it read)
        if isinstance(getattr(type(self), name, None), property):
            return object.__getattribute__(self, name)
        if (name.endswith("_") and not name.endswith("__")) or name in type(self)._fitted_private:
            raise NotFittedError(f"this {type(self).__name__} is not fitted yet (it has no {name}): "
                                 f"call {self._fit_call} first")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
