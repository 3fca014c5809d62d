"""Sub-trajectories as fixed-length vectors: arc-length resampling with timings, and back to frames."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_trajectory
from ..errors import InputError

__all__ = ["SubTrajectories", "resample_piece", "extract_subtrajectories", "piece_to_frames"]

# dense evaluation of the spline for arc length: per frame interval, and per resampled point
_DENSE_PER_FRAME = 16
_DENSE_PER_SAMPLE = 10


def _check_n_samples(n_samples) -> int:
    if int(n_samples) < 2:
        raise InputError(f"n_samples={n_samples} must be at least 2 (a piece has a first and a last point)")
    return int(n_samples)


def resample_piece(points, times, n_samples: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Resample one piece at points equally spaced in arc length, with their timings.

    The piece is interpolated over time by a cubic spline (scipy's not-a-knot
    :class:`~scipy.interpolate.CubicSpline`, which is already the lower-order interpolant for
    short pieces: a line through 2 points, a parabola through 3). The spline is evaluated
    densely, its cumulative arc length inverted at ``n_samples`` equally spaced lengths, and the
    time of each resampled point found by linear interpolation of time against arc length along
    the dense curve.

    Parameters
    ----------
    points : (n_points, n_params) ndarray
        The piece's frames, ``n_points >= 2``.
    times : (n_points,) ndarray
        Their times in seconds, strictly increasing.
    n_samples : int
        Number of resampled points (the thesis uses 50).

    Returns
    -------
    s : (n_samples, n_params) ndarray
        ``s[0]`` and ``s[-1]`` are the piece's first and last points.
    delta : (n_samples,) ndarray
        Time from the first point to each resampled point: non-decreasing, ``delta[0] = 0``,
        ``delta[-1] = times[-1] - times[0]``. A piece that does not move (zero arc length) is
        resampled equally in time; stationary stretches inside a moving piece are crossed at a
        uniform pace.

    References
    ----------
    Paper section 3.4.1; book/method.md, "Sub-trajectories and their groups".
    """
    points = as_trajectory(points, "points", min_frames=2)
    n_samples = _check_n_samples(n_samples)
    times = np.asarray(times, dtype=float)
    if times.shape != (len(points),) or not np.isfinite(times).all() or (np.diff(times) <= 0).any():
        raise InputError(f"times must be {len(points)} finite, strictly increasing values, one per point")
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(times, points, axis=0)
    u = np.linspace(times[0], times[-1], max(_DENSE_PER_FRAME * (len(points) - 1),
                                              _DENSE_PER_SAMPLE * n_samples) + 1)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(spline(u), axis=0), axis=1))]
    if arc[-1] <= 1e-12 * np.abs(points).max():
        t = np.linspace(times[0], times[-1], n_samples)
    else:
        # a tiny time ramp makes the key strictly increasing, so np.interp can invert it
        key = arc + 1e-9 * arc[-1] * (u - u[0]) / (u[-1] - u[0])
        t = np.interp(np.linspace(0.0, key[-1], n_samples), key, u)
    s = spline(t)
    s[0], s[-1] = points[0], points[-1]
    delta = t - times[0]
    delta[0], delta[-1] = 0.0, times[-1] - times[0]
    return s, delta


@dataclass(frozen=True, eq=False)
class SubTrajectories:
    """The sub-trajectories of one trajectory, resampled to a common length.

    Attributes
    ----------
    s : (n_pieces, n_samples, n_params) ndarray
        Resampled points, equally spaced in arc length.
    delta : (n_pieces, n_samples) ndarray
        Timings in seconds from each piece's first point.
    pieces : (n_pieces, 2) int ndarray
        Inclusive (start, end) frames of each piece in the trajectory.
    fps : float
        Frame rate of the trajectory.
    """

    s: np.ndarray
    delta: np.ndarray
    pieces: np.ndarray
    fps: float

    def vectors(self, time_weight: float = 1.0) -> np.ndarray:
        """The ``[s; δ]`` vector of each piece.

        Parameters
        ----------
        time_weight : float
            Multiplies δ (seconds) to balance it against the parameter units. Default 1: the
            paper concatenates the raw values and mentions no weight (an open point). Grouping
            ignores δ; the weight only matters to the group PCA, where a small weight lets a
            variance-fraction ``n_components`` drop the timing modes.

        Returns
        -------
        (n_pieces, n_samples * n_params + n_samples) ndarray
            Each row is the points flattened point by point (``s[0], s[1], ...``), then the
            weighted timings; :func:`replicate.behaviour.groups.split_vector` inverts it.

        References
        ----------
        Paper section 3.4.1, equation (2).
        """
        if not time_weight > 0:
            raise InputError(f"time_weight={time_weight} must be positive")
        return np.concatenate([self.s.reshape(len(self.s), -1), time_weight * self.delta], axis=1)


def extract_subtrajectories(Y, pieces, fps: float, n_samples: int = 50) -> SubTrajectories:
    """Resample every piece of a trajectory with :func:`resample_piece`.

    Parameters
    ----------
    Y : (n_frames, n_params) ndarray
    pieces : (n_pieces, 2) int ndarray
        Inclusive (start, end) frames with ``start < end``, e.g. ``Segmentation.pieces()``.
    fps : float
        Frames per second: frame ``k`` of a piece is at ``k / fps`` seconds.
    n_samples : int

    Returns
    -------
    SubTrajectories

    References
    ----------
    Paper section 3.4.1.
    """
    Y = as_trajectory(Y)
    n_samples = _check_n_samples(n_samples)
    pieces = np.asarray(pieces)
    if pieces.ndim != 2 or pieces.shape[1] != 2 or len(pieces) == 0 or pieces.dtype.kind not in "iu":
        raise InputError(f"pieces must be a non-empty (n_pieces, 2) integer array, got {pieces.dtype} "
                         f"{pieces.shape}")
    if (pieces[:, 0] < 0).any() or (pieces[:, 1] >= len(Y)).any() or (pieces[:, 1] <= pieces[:, 0]).any():
        raise InputError(f"pieces must satisfy 0 <= start < end < {len(Y)} (the number of frames)")
    if not fps > 0:
        raise InputError(f"fps={fps} must be positive")
    s = np.empty((len(pieces), n_samples, Y.shape[1]))
    delta = np.empty((len(pieces), n_samples))
    for k, (a, b) in enumerate(pieces):
        s[k], delta[k] = resample_piece(Y[a:b + 1], np.arange(b - a + 1) / fps, n_samples)
    return SubTrajectories(s, delta, pieces.astype(int), float(fps))


def piece_to_frames(s, delta, fps: float, min_step: float = 0.0) -> np.ndarray:
    """Turn a resampled (possibly generated) piece back into frames.

    δ is first made monotone: shifted to start at 0, then replaced by its running maximum.
    With ``min_step > 0``, each time step ``δ[i+1] - δ[i]`` is instead raised to at least
    ``min_step`` times the mean step of the running maximum, and the steps are then scaled to
    end where the running maximum does: a drawn δ that runs backwards in places (a Gaussian
    draw of timings knows no order) then still passes every point at its own time, rather than
    crossing the flat stretch of a running maximum, whose points merge into one, in no time.
    Resampled points whose δ lie within a thousandth of a frame of the previous one are
    merged (their mean point, at their mean time), since a spline cannot pass through two points
    at one time; the first and the last merged points are the piece's own ``s[0]`` and ``s[-1]``,
    at 0 and at ``δ[-1]``. A shape-preserving cubic spline (PCHIP) of ``s`` over δ is then
    evaluated at frame times. A sampled δ often puts knots close in time but apart in ``s``,
    where an interpolating C² cubic spline overshoots wildly (about 1.5% of sampled pieces went
    beyond twice their own range, one by over 200 times); PCHIP, a piecewise cubic Hermite
    interpolant, stays within the range of neighbouring knots in every dimension, at the price
    of being exact only to about 1e-3 of the range on smooth measured pieces. The
    duration is rounded to a whole number of frames, at least 1, and the frame times stretched
    by the rounding (at most half a frame over the piece), so the first and last frames are
    exactly ``s[0]`` and ``s[-1]``: consecutive pieces share their junction frame, which the
    generator drops from one of them.

    Parameters
    ----------
    s : (n_samples, n_params) ndarray
    delta : (n_samples,) ndarray
        Timings in seconds (not weighted).
    fps : float
    min_step : float
        The smallest time step, as a fraction of the piece's mean step, in [0, 1); 0 (the
        default) makes δ monotone by its running maximum alone.

    Returns
    -------
    (n_frames, n_params) ndarray
        ``n_frames = max(1, round(δ[-1] * fps)) + 1 >= 2`` after δ is made monotone.

    References
    ----------
    Paper section 3.4.1 ("re-sampled using cubic splines, and timing information δ");
    book/method.md, "Sub-trajectories and their groups".
    """
    s = as_trajectory(s, "s", min_frames=2)
    delta = np.asarray(delta, dtype=float)
    if delta.shape != (len(s),) or not np.isfinite(delta).all():
        raise InputError(f"delta must be {len(s)} finite timings, one per point of s")
    if not fps > 0:
        raise InputError(f"fps={fps} must be positive")
    if not 0 <= min_step < 1:
        raise InputError(f"min_step={min_step} must lie in [0, 1) (a fraction of the mean time step)")
    delta = delta - delta[0]
    end = delta.max()
    if min_step > 0 and end > 0:
        steps = np.maximum(np.diff(delta), min_step * end / (len(delta) - 1))
        delta = np.r_[0.0, np.cumsum(steps) * (end / steps.sum())]
    else:
        delta = np.maximum.accumulate(delta)
    group = np.cumsum(np.r_[True, np.diff(delta) > 1e-3 / fps]) - 1
    count = np.bincount(group)
    if len(count) == 1:
        return np.stack([s[0], s[-1]])
    knot_t = np.bincount(group, delta) / count
    knot_s = np.zeros((len(count), s.shape[1]))
    np.add.at(knot_s, group, s)
    knot_s /= count[:, None]
    knot_t[0], knot_t[-1] = 0.0, delta[-1]
    knot_s[0], knot_s[-1] = s[0], s[-1]
    n_intervals = max(1, int(round(delta[-1] * fps)))
    from scipy.interpolate import PchipInterpolator

    frames = PchipInterpolator(knot_t, knot_s, axis=0)(np.arange(n_intervals + 1) * (delta[-1] / n_intervals))
    frames[0], frames[-1] = s[0], s[-1]
    return frames
