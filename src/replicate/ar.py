"""The baseline: Campbell et al.'s second-order autoregressive process (paper section 4).

:class:`AR2Process` is the process (its coefficients, simulation, stability, stationary moments);
:func:`fit_ar2` is its estimator: maximum likelihood (the paper's), or Yule-Walker, whose fit is
stable on any data. The split follows statsmodels' ``VARProcess`` and ``VAR``.
"""

from __future__ import annotations

import os

import numpy as np

from ._checks import as_trajectory, position_in_sequence, sequence_lengths
from .errors import InputError
from .io import read_model, save_model

__all__ = ["AR2Process", "fit_ar2"]

_KIND = "AR2Process"


def _symmetric_sqrt(C: np.ndarray) -> np.ndarray:
    """Symmetric square root of a covariance, clipping the tiny negative eigenvalues of round-off."""
    evals, evecs = np.linalg.eigh((C + C.T) / 2)
    return (evecs * np.sqrt(np.clip(evals, 0, None))) @ evecs.T


class AR2Process:
    """A second-order vector autoregressive process (paper equation 3).

    ``y_k - mean = A2 (y_{k-2} - mean) + A1 (y_{k-1} - mean) + B0 w_k``, with ``w_k ~ N(0, I)``.

    Parameters
    ----------
    mean : (d,) ndarray
    A1, A2 : (d, d) ndarray
        Coefficients of lag 1 and lag 2.
    B0 : (d, d) ndarray
        Noise gain; the innovation covariance is ``B0 @ B0.T``.
    residual_cov : (d, d) ndarray, optional
        The fit's residual covariance ``C`` (maximum likelihood, divided by the number of
        transitions); set by :func:`fit_ar2`, None for a hand-built process.
    n_frames, n_transitions : int, optional
        Frames and transitions (frames with two predecessors in the same sequence) the fit used.

    References
    ----------
    Bettinger & Cootes (FG 2004), section 4, equation 3; Campbell et al. (2001).
    """

    def __init__(self, mean, A1, A2, B0, *, residual_cov=None, n_frames: int | None = None,
                 n_transitions: int | None = None):
        mean = np.asarray(mean, dtype=float)
        if mean.ndim != 1 or len(mean) == 0:
            raise InputError(f"mean must be a non-empty (d,) vector, got shape {mean.shape}")
        d = len(mean)
        mats = {"A1": A1, "A2": A2, "B0": B0}
        if residual_cov is not None:
            mats["residual_cov"] = residual_cov
        for key, value in mats.items():
            value = np.asarray(value, dtype=float)
            if value.shape != (d, d):
                raise InputError(f"{key} must have shape ({d}, {d}) to match mean, got {value.shape}")
            mats[key] = value
        for key, value in {"mean": mean, **mats}.items():
            if not np.isfinite(value).all():
                raise InputError(f"{key} contains NaN or infinity")
        self.mean, self.A1, self.A2, self.B0 = mean, mats["A1"], mats["A2"], mats["B0"]
        self.residual_cov = mats.get("residual_cov")
        # plain ints, so that save() can write them to JSON
        self.n_frames = None if n_frames is None else int(n_frames)
        self.n_transitions = None if n_transitions is None else int(n_transitions)

    @property
    def dim(self) -> int:
        """Number of dimensions ``d``."""
        return len(self.mean)

    def companion(self) -> np.ndarray:
        """The ``(2d, 2d)`` companion matrix ``[[A1, A2], [I, 0]]`` of the state ``[x_k; x_{k-1}]``."""
        d = self.dim
        return np.block([[self.A1, self.A2], [np.eye(d), np.zeros((d, d))]])

    def spectral_radius(self) -> float:
        """Largest modulus of the companion matrix's eigenvalues."""
        return float(np.abs(np.linalg.eigvals(self.companion())).max())

    def is_stable(self) -> bool:
        """True if the spectral radius is below 1, so the process has a stationary distribution."""
        return self.spectral_radius() < 1

    def simulate(self, n: int, rng=None, initial=None) -> np.ndarray:
        """Generate ``n`` frames of equation 3.

        Parameters
        ----------
        n : int
            Number of frames returned, the two initial ones included; at least 2.
        rng : None, int or numpy.random.Generator
            Seed or generator for ``np.random.default_rng``.
        initial : (2, d) ndarray, optional
            The first two frames. The paper starts "from the first two training points"
            (pass ``Y[:2]``); the default is two copies of the mean.

        Returns
        -------
        (n, d) ndarray
            The trajectory; rows 0 and 1 are ``initial``. An unstable process diverges (see
            :meth:`is_stable`).

        References
        ----------
        Bettinger & Cootes (FG 2004), section 4, equation 3 and Figure 5.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise InputError(f"n={n!r}: simulate needs an integer of at least 2 frames "
                             f"(the two initial frames are part of the output)")
        d = self.dim
        if initial is None:
            initial = np.tile(self.mean, (2, 1))
        initial = np.asarray(initial, dtype=float)
        if initial.shape != (2, d) or not np.isfinite(initial).all():
            raise InputError(f"initial must be a finite (2, {d}) array of the first two frames, "
                             f"got shape {initial.shape}")
        rng = np.random.default_rng(rng)
        x = np.empty((n, d))
        x[:2] = initial - self.mean
        x[2:] = rng.standard_normal((n - 2, d)) @ self.B0.T
        # [x_{k-2}, x_{k-1}] flattened times G gives A2 x_{k-2} + A1 x_{k-1}: one mat-vec per step
        G = np.vstack([self.A2.T, self.A1.T])
        flat = x.reshape(-1)
        for k in range(2, n):
            x[k] += flat[(k - 2) * d:k * d] @ G
        return x + self.mean

    def stationary_covariance(self) -> np.ndarray:
        """The ``(d, d)`` covariance of ``y_k`` under the stationary distribution.

        Solves the discrete Lyapunov equation ``P = F P F^T + Q`` of the companion form, with
        ``Q = blockdiag(B0 B0^T, 0)``, and returns the top-left block of ``P``.

        Raises
        ------
        ValueError
            If the process is unstable, so no stationary distribution exists.
        """
        if not self.is_stable():
            raise InputError(f"the process is unstable (spectral radius {self.spectral_radius():.4g} "
                             f">= 1); it has no stationary covariance")
        d = self.dim
        Q = np.zeros((2 * d, 2 * d))
        Q[:d, :d] = self.B0 @ self.B0.T
        import scipy.linalg

        P = scipy.linalg.solve_discrete_lyapunov(self.companion(), Q)
        return (P[:d, :d] + P[:d, :d].T) / 2

    def to_arrays(self) -> tuple[dict, dict]:
        """The process as ``(arrays, meta)``: its matrices, and its fit's counts as JSON."""
        arrays = {"mean": self.mean, "A1": self.A1, "A2": self.A2, "B0": self.B0}
        if self.residual_cov is not None:
            arrays["residual_cov"] = self.residual_cov
        return arrays, {"n_frames": self.n_frames, "n_transitions": self.n_transitions}

    @classmethod
    def from_arrays(cls, arrays: dict, meta: dict) -> "AR2Process":
        """The process of :meth:`to_arrays`' ``(arrays, meta)``."""
        return cls(arrays["mean"], arrays["A1"], arrays["A2"], arrays["B0"], residual_cov=arrays.get("residual_cov"),
                   n_frames=meta.get("n_frames"), n_transitions=meta.get("n_transitions"))

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (see :func:`replicate.io.save_model`); returns its path."""
        return save_model(path, _KIND, *self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AR2Process":
        """Load a process written by :meth:`save`."""
        return read_model(path, _KIND, cls.from_arrays)

    def __repr__(self) -> str:
        return f"AR2Process(d={self.dim}, spectral_radius={self.spectral_radius():.4f})"


#: The estimators of :func:`fit_ar2`.
METHODS = ("ml", "yule-walker")


def fit_ar2(Y, lengths=None, method: str = "ml") -> AR2Process:
    """Fit a second-order autoregressive process (paper equation 3) by maximum likelihood or Yule-Walker.

    The data are centred on their sample mean ``x = y - mean``.

    - ``"ml"`` (the paper's): with the lag moment sums ``R_ij = sum_k x_{k-i} x_{k-j}^T`` over every
      frame ``k`` that has two predecessors in its own sequence, ``[A2 A1]`` solves the normal
      equations ``[A2 A1] [[R22, R21], [R12, R11]] = [R02 R01]``; ``C`` is the residual covariance
      (the sum of squared one-step residuals divided by the number of transitions, the
      maximum-likelihood estimate). This is ordinary least squares of ``x_k`` on
      ``[x_{k-2}, x_{k-1}]``, as in statsmodels' ``VAR(x).fit(2, trend="n")``.
    - ``"yule-walker"``: the same equations with the biased autocovariances
      ``G_h = sum x_{t+h} x_t^T / n_frames`` (summed within each sequence) in place of the moment
      sums, ``[A1 A2] [[G0, G1], [G1^T, G0]] = [G1 G2]`` and ``C = G0 - A1 G1^T - A2 G2^T``. Its
      block Toeplitz matrix is positive definite, so the fit is stable on any data, where least
      squares can fit a slow drift with a root just outside the unit circle (a short real clip).

    ``B0 = C^{1/2}``, the symmetric square root.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
        The trajectory, or several trajectories concatenated (see ``lengths``).
    lengths : sequence of int, optional
        Lengths of the concatenated sequences, as in hmmlearn; no transition crosses a join. Each
        sequence needs at least 3 frames. The mean is taken over all frames.
    method : {"ml", "yule-walker"}

    Returns
    -------
    AR2Process
        With ``residual_cov`` (``C``), ``n_frames`` and ``n_transitions`` set.

    Raises
    ------
    ValueError
        For NaN or infinity, ``d = 0``, inconsistent ``lengths``, fewer than ``2d + 1`` transitions
        (``2d + 3`` frames in a single sequence: the ``2d`` regressors need a non-singular moment
        matrix and one residual degree of freedom), a constant dimension, collinear dimensions, or
        an unknown ``method``.

    References
    ----------
    Bettinger & Cootes (FG 2004), section 4, equation 3; Reynard et al. (1996); Blake & Isard,
    *Active Contours* (1998), chapter 11; Lütkepohl, *New Introduction to Multiple Time Series
    Analysis* (2005), section 3.3.4 (Yule-Walker).
    """
    if method not in METHODS:
        raise InputError(f"method={method!r} must be one of {METHODS}")
    Y = as_trajectory(Y, "Y", min_frames=1)
    n, d = Y.shape
    lengths = sequence_lengths(lengths, n, "lengths", min_length=3)
    k = np.flatnonzero(position_in_sequence(lengths) >= 2)
    if len(k) < 2 * d + 1:
        raise InputError(f"Y has {n} frames in {len(lengths)} sequence(s), i.e. {len(k)} transitions; "
                         f"an AR(2) fit in d={d} dimensions needs at least 2*d + 1 = {2 * d + 1} "
                         f"transitions (2*d + 3 = {2 * d + 3} frames in one sequence); "
                         f"use a longer trajectory or fewer dimensions")
    constant = np.flatnonzero(np.ptp(Y, axis=0) == 0)
    if len(constant):
        raise InputError(f"Y is constant in dimension(s) {constant.tolist()}, which makes the AR(2) "
                         f"moment matrix singular; drop those columns")
    mean = Y.mean(axis=0)
    x = Y - mean
    if method == "yule-walker":
        A1, A2, C = _yule_walker(x, position_in_sequence(lengths))
    else:
        A1, A2, C = _least_squares(x, k)
    C = (C + C.T) / 2
    return AR2Process(mean, A1, A2, _symmetric_sqrt(C), residual_cov=C, n_frames=n, n_transitions=len(k))


def _solve_moments(G: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The coefficients ``(d, 2d)``: the transpose of ``G^{-1} rhs`` for the symmetric moment matrix
    ``G`` ``(2d, 2d)`` and ``rhs`` ``(2d, d)``, refusing a singular ``G`` (judged on its correlation
    scaling, so the check is unit-free)."""
    import scipy.linalg

    scale = np.sqrt(np.diag(G))
    if np.linalg.eigvalsh(G / np.outer(scale, scale))[0] < 1e-10:
        raise InputError("the AR(2) moment matrix of Y is singular: some dimensions (or their lags) "
                         "are collinear; reduce Y to independent dimensions, e.g. with PCA")
    return scipy.linalg.solve(G, rhs, assume_a="pos").T


def _least_squares(x: np.ndarray, k: np.ndarray):
    """``A1, A2, C`` of the maximum-likelihood fit to the centred ``x``, ``(n, d)``, predicting frames ``k``."""
    d = x.shape[1]
    target, Z = x[k], np.hstack([x[k - 2], x[k - 1]])      # regressors in the order [A2 A1]
    coef = _solve_moments(Z.T @ Z, Z.T @ target)            # [[R22, R21], [R12, R11]]; (d, 2d) = [A2 A1]
    resid = target - Z @ coef.T
    return coef[:, d:], coef[:, :d], resid.T @ resid / len(k)


def _yule_walker(x: np.ndarray, position: np.ndarray):
    """``A1, A2, C`` of the Yule-Walker fit to the centred ``x``, ``(n, d)``, whose frames sit at
    ``position`` in their own sequences (lags never cross a join)."""
    n, d = x.shape
    G = []
    for h in range(3):
        within = position[h:] >= h                         # frames t + h in the same sequence as t
        G.append(x[h:][within].T @ x[:n - h][within] / n)
    G0, G1, G2 = G
    M = np.block([[G0, G1], [G1.T, G0]])                   # the covariance of [x_{t-1}; x_{t-2}]
    coef = _solve_moments(M, np.hstack([G1, G2]).T)         # (d, 2d) = [A1 A2]
    A1, A2 = coef[:, :d], coef[:, d:]
    return A1, A2, G0 - A1 @ G1.T - A2 @ G2.T
