"""The linear Gaussian model of one group of sub-trajectories (paper equation 2)."""

from __future__ import annotations

import numpy as np

from ..pca import PCA
from .._checks import RequiresFit, as_matrix
from ..errors import InputError

__all__ = ["GroupModel", "split_vector"]


class GroupModel(RequiresFit):
    """PCA of a group's ``[s; δ]`` vectors, with a Gaussian over the PCA parameters.

    A member is approximated as ``mean + Q b`` (equation 2 without its residual ``R``), and ``b``
    is Gaussian with the mean and the per-mode variance of the members' ``b``: diagonal, since
    the PCA decorrelates them. Sampling draws ``b`` and applies equation 2 (``R = 0``).

    Parameters
    ----------
    n_components : int or float or None
        Modes kept, as in :class:`replicate.pca.PCA`. Default 0.95: keep the fewest modes that
        explain 95 % of the group's variance, the usual choice for statistical models of
        appearance (and never more than ``n_members - 1`` modes); the left-over 5 % is the
        residual ``R``, which sampling omits.

    Attributes
    ----------
    pca_ : replicate.pca.PCA
    mean_ : (n_features,) ndarray
        Mean vector of the members.
    b_mean_ : (n_modes,) ndarray
        Mean of the members' parameters (0 up to rounding, since the PCA is centred).
    b_var_ : (n_modes,) ndarray
        Variance of the members' parameters, their mean square (``ddof=0``): a group of ``n``
        members draws with ``(n - 1) / n`` of the PCA's ``variances_``.
    start_residual_var_ : float
        Mean squared error, per coordinate, of the members' first points as the kept modes
        reproduce them: the noise ``σ²`` of conditioning on a start (:meth:`sample`).
    n_members_ : int

    Notes
    -----
    A singleton group (one member) has no variance to learn: it keeps no mode, and every
    sample is the member itself, unless it :meth:`borrow` s the modes of another group.

    References
    ----------
    Paper section 3.4.1, equation (2).
    """

    _fit_call = "fit(X)"

    def __init__(self, n_components: int | float | None = 0.95):
        self.n_components = n_components

    def fit(self, X, start_dims: int | None = None) -> "GroupModel":
        """Fit to the members' vectors ``X``, ``(n_members, n_features) ndarray``; returns self.

        ``start_dims`` (the piece's ``d``) says which leading coordinates are its first point, for
        the residual variance that conditioning on a start uses; None takes every coordinate."""
        X = as_matrix(X, "X", "n_members", "n_features", hint=" of [s; delta] vectors", unit="members")
        self.pca_ = PCA(self.n_components).fit(X)
        b = self.pca_.transform(X)
        self.b_mean_ = b.mean(axis=0)
        # the members' own (maximum-likelihood) variance, so that drawn pieces spread as the
        # members do: with the 2-20 members of the book's groups, ddof=1 spread V1's mode 5 and
        # cap13_edit2's first two 1.1-1.2 times as wide as the training data, and scored lower
        # held out on four of the five videos (the 20000-frame dialog's large groups: equal)
        self.b_var_ = b.var(axis=0) if len(X) > 1 else np.zeros(0)
        self.n_members_ = len(X)
        # what the kept modes miss of the first points, per coordinate; floored so that the
        # posterior is defined when the modes reproduce the members exactly
        d = X.shape[1] if start_dims is None else int(start_dims)
        err = (X - self.pca_.inverse_transform(b))[:, :d]
        floor = 1e-12 * max(self.pca_.total_variance_ / X.shape[1], np.finfo(float).tiny)
        self.start_residual_var_ = max(float(np.mean(err ** 2)), floor)
        self._gain = None
        return self

    @property
    def mean_(self) -> np.ndarray:
        """Mean vector of the members, ``(n_features,) ndarray``."""
        return self.pca_.mean_

    def sample(self, n: int | None = None, rng=None, start=None) -> np.ndarray:
        """Draw vectors from the group's Gaussian, or from it given the piece's first point.

        Parameters
        ----------
        n : int, optional
            Number of vectors; None draws one and drops the leading axis.
        rng : None, int or numpy.random.Generator
        start : (d,) ndarray, optional
            The first point ``s[0]`` the piece should have (the end of the previous piece).
            ``b`` is then drawn from its posterior given ``start = m_0 + A b + r``, where ``A``
            is the first point's rows of the modes and ``r`` the part of the first point the
            kept modes do not model (isotropic, with the members' residual variance
            :attr:`start_residual_var_`): mean ``μ + K (start - m_0 - A μ)`` and covariance
            ``Λ - K A Λ`` with ``K = Λ Aᵀ (A Λ Aᵀ + σ² I)⁻¹``. The piece then starts within
            about ``σ`` of ``start``; the caller closes what is left.

        Returns
        -------
        (n_features,) or (n, n_features) ndarray
            ``[s; δ]`` vectors, with δ still multiplied by the time weight; split them with
            :func:`split_vector`.

        References
        ----------
        Bishop, *Pattern Recognition and Machine Learning*, section 2.3.3 (Bayes' theorem for
        linear Gaussian models).
        """
        rng = np.random.default_rng(rng)
        m = 1 if n is None else int(n)
        if start is None or not len(self.b_var_):
            z = rng.standard_normal((m, len(self.b_var_)))
            v = self.pca_.inverse_transform(self.b_mean_ + z * np.sqrt(self.b_var_))
        else:
            mean, chol = self.conditional(start)
            v = self.pca_.inverse_transform(mean + rng.standard_normal((m, len(mean))) @ chol.T)
        return v[0] if n is None else v

    def borrow(self, other: "GroupModel") -> "GroupModel":
        """Vary this group's member(s) as ``other`` varies: take its modes and their variances.

        A group of one member has no variance to learn and would replay its member verbatim;
        drawn around its member with the modes of a similar group instead, it stays a model of
        behaviour rather than a copy of the recording. Returns self.
        """
        self.pca_.components_, self.pca_.variances_ = other.pca_.components_.copy(), other.pca_.variances_.copy()
        self.b_mean_, self.b_var_ = np.zeros(len(other.b_var_)), other.b_var_.copy()
        self.start_residual_var_ = other.start_residual_var_
        self._gain = None
        return self

    def conditional(self, start) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean ``(n_modes,)`` and Cholesky factor ``(n_modes, n_modes)`` of ``b`` given
        the first point ``start`` (see :meth:`sample`)."""
        start = np.asarray(start, float)
        d = len(start)
        if self._gain is None or self._gain[0].shape[1] != d:
            lam = np.diag(self.b_var_)
            A = self.pca_.components_[:, :d].T                                   # (d, n_modes)
            S = A @ lam @ A.T + self.start_residual_var_ * np.eye(d)
            K = np.linalg.solve(S, A @ lam).T                                    # (n_modes, d)
            cov = lam - K @ A @ lam
            cov = (cov + cov.T) / 2
            w, V = np.linalg.eigh(cov)
            self._gain = (K, A, V * np.sqrt(np.clip(w, 0, None)))
        K, A, chol = self._gain
        shift = K @ (start - self.pca_.mean_[:d] - A @ self.b_mean_)
        # a start unlike any member's would extrapolate the piece far beyond its group: keep
        # the posterior mean within the group's typical radius (sqrt(n_modes) standard
        # deviations); the caller closes the rest of the gap
        radius = np.linalg.norm(shift / np.sqrt(self.b_var_))
        limit = np.sqrt(len(shift))
        if radius > limit:
            shift *= limit / radius
        return self.b_mean_ + shift, chol

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The fitted model as named arrays; distinct prefixes put many groups in one npz."""
        nc = self.n_components
        return {**self.pca_.to_arrays(prefix + "pca_"),
                prefix + "b_mean": self.b_mean_, prefix + "b_var": self.b_var_,
                prefix + "n_members": np.array(self.n_members_),
                prefix + "start_residual_var": np.array(self.start_residual_var_),
                # None is stored as NaN; an int stays an int array, a fraction a float one
                prefix + "n_components": np.array(np.nan if nc is None else nc)}

    @classmethod
    def from_arrays(cls, arrays, prefix: str = "") -> "GroupModel":
        """Rebuild a fitted model from :meth:`to_arrays` output."""
        nc = np.asarray(arrays[prefix + "n_components"])
        if nc.dtype.kind == "f":
            model = cls(None if np.isnan(nc) else float(nc))
        else:
            model = cls(int(nc))
        model.pca_ = PCA.from_arrays(arrays, prefix + "pca_")
        model.b_mean_ = np.asarray(arrays[prefix + "b_mean"], float)
        model.b_var_ = np.asarray(arrays[prefix + "b_var"], float)
        model.n_members_ = int(arrays[prefix + "n_members"])
        model.start_residual_var_ = float(arrays[prefix + "start_residual_var"])
        model._gain = None
        return model


def split_vector(v, d: int, n_samples: int = 50, time_weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Split ``[s; δ]`` vectors back into points and timings.

    Parameters
    ----------
    v : (..., n_samples * d + n_samples) ndarray
        Vectors laid out as by :meth:`SubTrajectories.vectors`.
    d : int
        Number of parameters per point (>= 1).
    n_samples : int
    time_weight : float
        The weight the timings were multiplied by; it is divided out.

    Returns
    -------
    s : (..., n_samples, d) ndarray
    delta : (..., n_samples) ndarray
        Timings in seconds.

    References
    ----------
    Paper section 3.4.1, equation (2).
    """
    v = np.asarray(v, dtype=float)
    d, n_samples = int(d), int(n_samples)
    if d < 1 or n_samples < 2:
        raise InputError(f"d={d} must be at least 1 and n_samples={n_samples} at least 2")
    if not time_weight > 0:
        raise InputError(f"time_weight={time_weight} must be positive")
    if v.ndim == 0 or v.shape[-1] != n_samples * (d + 1):
        raise InputError(f"v has {v.shape[-1] if v.ndim else 0} values per vector; n_samples={n_samples} "
                         f"points of d={d} parameters and their timings need {n_samples * (d + 1)}")
    s = v[..., :n_samples * d].reshape(*v.shape[:-1], n_samples, d)
    return s, v[..., n_samples * d:] / time_weight
