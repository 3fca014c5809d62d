"""The linear Gaussian model of one group of sub-trajectories (paper equation 2)."""

from __future__ import annotations

import numpy as np

from ..pca import PCA
from .._checks import RequiresFit, as_matrix
from ..errors import InputError

__all__ = ["GroupModel", "DENSITIES", "duration_bandwidth", "split_vector"]


#: Densities a group can draw its parameters ``b`` from (see :class:`GroupModel`).
DENSITIES = ("gaussian", "frames", "kernel")


def duration_bandwidth(durations: np.ndarray) -> float:
    """Silverman's rule-of-thumb bandwidth of ``(n,)`` durations, ``0.9 min(s, IQR / 1.34) n^(-1/5)``
    (the standard deviation alone where the interquartile range is 0): the robust form, since a
    group's durations are skewed by its few long pieces, which would widen ``s`` alone."""
    durations = np.asarray(durations, float)
    s = durations.std(ddof=1) if len(durations) > 1 else 0.0
    iqr = np.subtract(*np.percentile(durations, [75, 25]))
    return float(0.9 * (min(s, iqr / 1.34) if iqr > 0 else s) * len(durations) ** -0.2)


def _posterior(lam: np.ndarray, A: np.ndarray, noise: float) -> tuple[np.ndarray, np.ndarray]:
    """Gain ``K`` ``(n_modes, n_obs)`` and a square root ``(n_modes, n_modes)`` of the posterior
    covariance of ``b ~ N(μ, Λ)``, ``Λ`` ``(n_modes, n_modes)``, observed as ``A b + r``,
    ``r ~ N(0, noise I)``, ``A`` ``(n_obs, n_modes)``: ``K = Λ Aᵀ (A Λ Aᵀ + σ² I)⁻¹`` and
    ``Λ - K A Λ`` (Bishop 2006, section 2.3.3)."""
    S = A @ lam @ A.T + noise * np.eye(len(A))
    K = np.linalg.solve(S, A @ lam).T
    cov = lam - K @ A @ lam
    w, V = np.linalg.eigh((cov + cov.T) / 2)
    return K, V * np.sqrt(np.clip(w, 0, None))


class GroupModel(RequiresFit):
    """PCA of a group's ``[s; δ]`` vectors, with a density over the PCA parameters.

    A member is approximated as ``mean + Q b`` (equation 2 without its residual ``R``). The
    paper's ``b`` is Gaussian, with the mean and the per-mode variance of the members' ``b``:
    diagonal, since the PCA decorrelates them. Sampling draws ``b`` and applies equation 2
    (``R = 0``).

    Parameters
    ----------
    n_components : int or float or None
        Modes kept, as in :class:`replicate.pca.PCA`. Default 0.95: keep the fewest modes that
        explain 95 % of the group's variance, the usual choice for statistical models of
        appearance (and never more than ``n_members - 1`` modes); the left-over 5 % is the
        residual ``R``, which sampling omits.
    density : {"gaussian", "frames", "kernel"}, default "gaussian"
        What ``b`` is drawn from. ``"gaussian"`` is the paper's: the diagonal Gaussian of the
        members' mean and variance. ``"frames"`` is the Gaussian of the members' *frames*: a
        piece's share of the frames grows with its duration, and in a group of short glances
        and one long look-away the look-away's frames carry most of the group's spread, which
        the paper's Gaussian, weighing every member once, spreads over short and long draws
        alike. Here each member is weighed by its duration ``D_i`` (its last timing): the mean
        ``μ_f`` and covariance ``C_f`` of ``b`` are the weighted ones, and a draw takes its
        duration from the members, ``D = D_i + h z`` for a member ``i`` drawn at random
        (Silverman's rule-of-thumb bandwidth ``h``, reflected at the shortest member), and
        ``b`` from that Gaussian given that the piece ends at ``D``. The durations then come as
        among the members, and the generated frames have the members' frames' mean and
        covariance in ``b``, up to the bandwidth (without it, ``D = D_i`` would put a long
        member's draws on the member itself, whose weight dominates the regression on
        duration). ``"kernel"`` is a Gaussian kernel density on the members with its variance
        corrected (Silverman 1986, section 6.4.1): pick a member ``b_i`` at random and draw
        ``μ + (b_i - μ + h σ z) / sqrt(1 + h²)``, ``z`` standard normal, with Scott's
        bandwidth ``h = n^(-1/(q + 4))`` for ``n`` members and ``q`` modes; it has the members'
        mean and per-mode variance, and keeps the shape of their distribution (its third
        moments shrink by ``(1 + h²)^(-3/2)``, a Gaussian's are 0).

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
    b_members_ : (n_kernels, n_modes) ndarray
        The members' parameters, the kernel density's centres; none (0 rows) for a group
        that draws from another density (or has a single member, or after :meth:`borrow`).
    bandwidth_ : float
        The kernel density's ``h`` (0 without kernels).
    durations_ : (n_durations,) ndarray
        The members' last timings (times the time weight), which ``density="frames"`` draws
        from; none for the other densities, a single member, or after :meth:`borrow`.
    frame_mean_ : (n_modes,) ndarray
        ``μ_f``, the duration-weighted mean of the members' ``b`` (``density="frames"``; none
        where :attr:`durations_` is none).
    frame_cov_ : (n_modes, n_modes) ndarray
        ``C_f``, their duration-weighted covariance (none likewise).
    duration_residual_var_ : float
        Mean squared error of the members' last timings as the kept modes reproduce them.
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
    Paper section 3.4.1, equation (2). B. W. Silverman, *Density Estimation for Statistics and
    Data Analysis*, Chapman & Hall 1986, sections 3.4.2 (the rule-of-thumb bandwidth, equation
    3.31), 4.3.2 (Scott's rule) and 6.4.1 (the smoothed bootstrap with variance correction).
    """

    _fit_call = "fit(X)"

    def __init__(self, n_components: int | float | None = 0.95, density: str = "gaussian"):
        self.n_components = n_components
        self.density = density

    def fit(self, X, start_dims: int | None = None) -> "GroupModel":
        """Fit to the members' vectors ``X``, ``(n_members, n_features) ndarray``; returns self.

        ``start_dims`` (the piece's ``d``) says which leading coordinates are its first point, for
        the residual variance that conditioning on a start uses; None takes every coordinate."""
        X = as_matrix(X, "X", "n_members", "n_features", hint=" of [s; delta] vectors", unit="members")
        if self.density not in DENSITIES:
            raise InputError(f"density={self.density!r} must be one of {DENSITIES}")
        self.pca_ = PCA(self.n_components).fit(X)
        b = self.pca_.transform(X)
        self.b_mean_ = b.mean(axis=0)
        # the members' own (maximum-likelihood) variance, so that drawn pieces spread as the
        # members do: with the 2-20 members of the book's groups, ddof=1 spread V1's mode 5 and
        # cap13_edit2's first two 1.1-1.2 times as wide as the training data, and scored lower
        # held out on four of the five videos (the 20000-frame dialog's large groups: equal)
        self.b_var_ = b.var(axis=0) if len(X) > 1 else np.zeros(0)
        self.n_members_ = len(X)
        kernels = self.density == "kernel" and len(X) > 1 and len(self.b_var_)
        self.b_members_ = b if kernels else np.zeros((0, len(self.b_var_)))
        self.bandwidth_ = float(len(X) ** (-1 / (len(self.b_var_) + 4))) if kernels else 0.0
        self.durations_, self.frame_mean_, self.frame_cov_ = np.zeros(0), np.zeros(0), np.zeros((0, 0))
        if self.density == "frames" and len(X) > 1 and len(self.b_var_):
            if not (X[:, -1] > 0).all():
                raise InputError("density='frames' weighs each member by its duration, the last value of "
                                 "its vector, which must be positive")
            w = X[:, -1] / X[:, -1].sum()
            self.durations_, self.frame_mean_ = X[:, -1].copy(), w @ b
            dev = b - self.frame_mean_
            self.frame_cov_ = dev.T @ (dev * w[:, None])
        # what the kept modes miss of the first points, per coordinate, and of the last timing;
        # floored so that the posteriors are defined when the modes reproduce the members exactly
        d = X.shape[1] if start_dims is None else int(start_dims)
        err = X - self.pca_.inverse_transform(b)
        floor = 1e-12 * max(self.pca_.total_variance_ / X.shape[1], np.finfo(float).tiny)
        self.start_residual_var_ = max(float(np.mean(err[:, :d] ** 2)), floor)
        self.duration_residual_var_ = max(float(np.mean(err[:, -1] ** 2)), floor)
        self._gain = self._duration_gain = None
        return self

    @property
    def mean_(self) -> np.ndarray:
        """Mean vector of the members, ``(n_features,) ndarray``."""
        return self.pca_.mean_

    def sample(self, n: int | None = None, rng=None, start=None) -> np.ndarray:
        """Draw vectors from the group's density, or from its Gaussian given the piece's first point.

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
            :attr:`start_residual_var_`), ``b`` taken as the members' Gaussian whatever the
            ``density``: mean ``μ + K (start - m_0 - A μ)``
            and covariance ``Λ - K A Λ`` with ``K = Λ Aᵀ (A Λ Aᵀ + σ² I)⁻¹``. The piece then starts within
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
        if start is None and len(self.durations_):
            # the gain, the root and the bandwidth are the same for every draw (one per piece)
            if self._duration_gain is None:
                self._duration_gain = (*_posterior(self.frame_cov_, self.pca_.components_[:, -1:].T,
                                                   self.duration_residual_var_), duration_bandwidth(self.durations_))
            K, root, h = self._duration_gain
            D, low = self.durations_, self.durations_.min()
            end = low + np.abs(D[rng.integers(len(D), size=m)] + h * rng.standard_normal(m) - low)
            shift = (end - self.pca_.mean_[-1] - self.pca_.components_[:, -1] @ self.frame_mean_)[:, None] * K.T
            v = self.pca_.inverse_transform(self.frame_mean_ + shift + rng.standard_normal((m, len(self.b_var_))) @ root.T)
        elif start is None or not len(self.b_var_):
            z = rng.standard_normal((m, len(self.b_var_))) * np.sqrt(self.b_var_)
            if len(self.b_members_):
                h = self.bandwidth_
                centre = self.b_members_[rng.integers(len(self.b_members_), size=m)] - self.b_mean_
                z = (centre + h * z) / np.sqrt(1 + h * h)
            v = self.pca_.inverse_transform(self.b_mean_ + z)
        else:
            mean, chol = self.conditional(start)
            v = self.pca_.inverse_transform(mean + rng.standard_normal((m, len(mean))) @ chol.T)
        return v[0] if n is None else v

    def borrow(self, other: "GroupModel") -> "GroupModel":
        """Vary this group's member(s) as ``other`` varies: take its modes and their variances.

        A group of one member has no variance to learn and would replay its member verbatim;
        drawn around its member with the modes of a similar group instead, it stays a model of
        behaviour rather than a copy of the recording. It draws from the Gaussian of those
        variances (one kernel would be narrower than the group it borrows from). Returns self.
        """
        self.pca_.components_, self.pca_.variances_ = other.pca_.components_.copy(), other.pca_.variances_.copy()
        self.b_mean_, self.b_var_ = np.zeros(len(other.b_var_)), other.b_var_.copy()
        self.b_members_, self.bandwidth_ = np.zeros((0, len(self.b_var_))), 0.0
        self.durations_, self.frame_mean_, self.frame_cov_ = np.zeros(0), np.zeros(0), np.zeros((0, 0))
        self.start_residual_var_ = other.start_residual_var_
        self.duration_residual_var_ = other.duration_residual_var_
        self._gain = self._duration_gain = None
        return self

    def conditional(self, start) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean ``(n_modes,)`` and a square root ``(n_modes, n_modes)`` of the covariance of ``b`` given
        the first point ``start`` (see :meth:`sample`)."""
        start = np.asarray(start, float)
        d = len(start)
        if self._gain is None or self._gain[0].shape[1] != d:
            A = self.pca_.components_[:, :d].T                                   # (d, n_modes)
            self._gain = (*_posterior(np.diag(self.b_var_), A, self.start_residual_var_), A)
        K, chol, A = self._gain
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
                prefix + "b_members": self.b_members_, prefix + "bandwidth": np.array(self.bandwidth_),
                prefix + "durations": self.durations_, prefix + "frame_mean": self.frame_mean_,
                prefix + "frame_cov": self.frame_cov_,
                prefix + "duration_residual_var": np.array(self.duration_residual_var_),
                prefix + "density": np.array(self.density),
                prefix + "n_members": np.array(self.n_members_),
                prefix + "start_residual_var": np.array(self.start_residual_var_),
                # None is stored as NaN; an int stays an int array, a fraction a float one
                prefix + "n_components": np.array(np.nan if nc is None else nc)}

    @classmethod
    def from_arrays(cls, arrays, prefix: str = "") -> "GroupModel":
        """Rebuild a fitted model from :meth:`to_arrays` output."""
        nc = np.asarray(arrays[prefix + "n_components"])
        density = str(arrays[prefix + "density"])
        if nc.dtype.kind == "f":
            model = cls(None if np.isnan(nc) else float(nc), density)
        else:
            model = cls(int(nc), density)
        model.pca_ = PCA.from_arrays(arrays, prefix + "pca_")
        model.b_mean_ = np.asarray(arrays[prefix + "b_mean"], float)
        model.b_var_ = np.asarray(arrays[prefix + "b_var"], float)
        model.b_members_ = np.asarray(arrays[prefix + "b_members"], float)
        model.bandwidth_ = float(arrays[prefix + "bandwidth"])
        model.n_members_ = int(arrays[prefix + "n_members"])
        model.start_residual_var_ = float(arrays[prefix + "start_residual_var"])
        model.durations_ = np.asarray(arrays[prefix + "durations"], float)
        model.frame_mean_ = np.asarray(arrays[prefix + "frame_mean"], float)
        model.frame_cov_ = np.asarray(arrays[prefix + "frame_cov"], float)
        model.duration_residual_var_ = float(arrays[prefix + "duration_residual_var"])
        model._gain = model._duration_gain = None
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
