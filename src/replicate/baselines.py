"""The generators our model is compared with: the AR(2) baseline (paper section 4), the i.i.d.
floor, and a vector autoregression whose order an information criterion chooses.

Each follows :class:`replicate.behaviour.BehaviourModel`'s interface, as hmmlearn's models do:
options in the constructor, ``fit(Y, fps, lengths=None)`` returning the fitted generator, and
``sample(n_frames, rng=None)`` returning ``(Y, states)``. None has hidden states, so
``states`` is all zeros; each is stable or not (:meth:`is_stable`), and an unstable one is
left out of the comparison (:func:`replicate.generators.fit_models`); ``settings()`` is what the
fit chose from the data. A generator added to :data:`replicate.generators.BASELINES` joins
Table 1.
"""

from __future__ import annotations

import os

import numpy as np

from ._checks import RequiresFit, as_trajectory, check_count, check_fps, sequence_lengths
from .ar import AR2Process, fit_ar2
from .behaviour.model import check_scale
from .errors import InputError
from .io import read_model, save_model

__all__ = ["AR2", "GaussianIID", "VAR", "default_max_order", "estimator_note"]

#: Where :class:`AR2` starts a generated trajectory.
STARTS = ("data", "mean")


class AR2(RequiresFit):
    """Campbell et al.'s second-order autoregressive process as a generator (paper section 4).

    ``fit`` is :func:`replicate.ar.fit_ar2`: the maximum-likelihood fit of equation 3, or, where
    that fit is unstable (a slow drift over a short clip can put a root just outside the unit
    circle, and its simulation would diverge), the Yule-Walker fit, which is stable on any data;
    ``sample`` runs the fitted :class:`replicate.ar.AR2Process`.

    Parameters
    ----------
    start : {"data", "mean"}, default "data"
        The first two generated frames: the first two training frames, as in the paper, or two
        copies of the mean.

    Attributes
    ----------
    process_ : AR2Process
        The fitted process.
    estimator_ : {"ml", "yule-walker"}
        The fit that gave it.
    ml_spectral_radius_ : float
        The maximum-likelihood fit's spectral radius (at least 1 where it was replaced).
    initial_ : (2, d) ndarray
        The first two frames of every generated trajectory.
    fps_ : float

    References
    ----------
    Bettinger & Cootes (FG 2004), section 4, equation 3; Campbell et al. (2001).

    Examples
    --------
    >>> import numpy as np
    >>> from replicate.baselines import AR2
    >>> t = np.arange(200) / 25
    >>> Y = np.c_[np.sin(t), np.cos(1.3 * t)] + 0.01 * np.random.default_rng(0).standard_normal((200, 2))
    >>> ar = AR2().fit(Y, fps=25)
    >>> ar.is_stable()
    True
    >>> generated, states = ar.sample(50, rng=1)
    >>> generated.shape, np.allclose(generated[:2], Y[:2]), int(states.max())
    ((50, 2), True, 0)
    """

    _fit_call = "fit(Y, fps)"

    def __init__(self, start: str = "data"):
        self.start = start

    def fit(self, Y, fps: float, lengths=None) -> "AR2":
        """Fit equation 3 to ``Y``, ``(n_frames, d)`` (several sequences concatenated, with ``lengths``); returns self."""
        if self.start not in STARTS:
            raise InputError(f"start={self.start!r} must be one of {STARTS}")
        self.fps_ = check_fps(fps)
        self.process_, self.estimator_ = fit_ar2(Y, lengths), "ml"
        self.ml_spectral_radius_ = float(self.process_.spectral_radius())
        if not self.process_.is_stable():
            self.process_, self.estimator_ = fit_ar2(Y, lengths, method="yule-walker"), "yule-walker"
        self.initial_ = (np.asarray(Y, float)[:2] if self.start == "data"
                         else np.tile(self.process_.mean, (2, 1)))
        return self

    def is_stable(self) -> bool:
        """Whether the fitted process has a stationary distribution (its simulation does not diverge)."""
        return self.process_.is_stable()

    def settings(self) -> dict:
        """What the fit found: ``spectral_radius`` (under 1 where the process is stable), the
        ``estimator`` that gave it, and the maximum-likelihood fit's ``ml_spectral_radius``."""
        return {"spectral_radius": float(self.process_.spectral_radius()), "estimator": self.estimator_,
                "ml_spectral_radius": self.ml_spectral_radius_}

    def sample(self, n_frames: int, rng=None) -> tuple[np.ndarray, np.ndarray]:
        """``n_frames >= 2`` frames of equation 3 from :attr:`initial_`: ``(n_frames, d)`` and zero states ``(n_frames,)``."""
        Y = self.process_.simulate(n_frames, rng=rng, initial=self.initial_)
        return Y, np.zeros(len(Y), int)

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (:func:`replicate.io.save_model`); returns its path."""
        arrays, meta = self.process_.to_arrays()
        return save_model(path, "AR2", {**arrays, "initial": self.initial_},
                          {**meta, "start": self.start, "fps": self.fps_, "estimator": self.estimator_,
                           "ml_spectral_radius": self.ml_spectral_radius_})

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AR2":
        """Load a generator written by :meth:`save`."""
        def rebuild(arrays, meta):
            model = cls(meta["start"])
            model.process_, model.initial_ = AR2Process.from_arrays(arrays, meta), arrays["initial"]
            model.fps_ = float(meta["fps"])
            model.estimator_, model.ml_spectral_radius_ = meta["estimator"], float(meta["ml_spectral_radius"])
            return model
        return read_model(path, "AR2", rebuild)

    def __repr__(self) -> str:
        fitted = (f", spectral_radius={self.process_.spectral_radius():.3f}"
                  + (f", yule-walker (ml: {self.ml_spectral_radius_:.3f})" if self.estimator_ != "ml" else "")
                  if hasattr(self, "process_") else "")
        return f"AR2(start={self.start!r}{fitted})"


def estimator_note(settings: dict) -> str:
    """What an :class:`AR2` fit's ``settings()`` (as ``results.json`` keeps them) say of its
    estimator: nothing for the paper's maximum-likelihood fit, else why it is Yule-Walker's."""
    if settings["estimator"] == "ml":
        return ""
    return f"Yule-Walker: the maximum-likelihood fit's spectral radius {settings['ml_spectral_radius']:.3f} is unstable"


class GaussianIID(RequiresFit):
    """The floor: independent frames from a Gaussian fitted to the trajectory (no dynamics).

    Attributes
    ----------
    mean_ : (d,) ndarray
    cov_ : (d, d) ndarray
        Sample covariance (``ddof=1``).
    fps_ : float

    Examples
    --------
    >>> import numpy as np
    >>> from replicate.baselines import GaussianIID
    >>> Y = np.random.default_rng(0).standard_normal((100, 3))
    >>> generated, states = GaussianIID().fit(Y, fps=25).sample(40, rng=1)
    >>> generated.shape, states.shape
    ((40, 3), (40,))
    """

    _fit_call = "fit(Y, fps)"

    def fit(self, Y, fps: float, lengths=None) -> "GaussianIID":
        """Fit the mean and covariance of ``Y``, ``(n_frames, d)`` with at least 2 frames; returns self.

        ``lengths`` (of concatenated sequences) is checked but changes nothing: frames are independent."""
        Y = as_trajectory(Y, min_frames=2)
        sequence_lengths(lengths, len(Y))
        self.fps_ = check_fps(fps)
        self.mean_ = Y.mean(axis=0)
        self.cov_ = np.atleast_2d(np.cov(Y, rowvar=False))
        return self

    def is_stable(self) -> bool:
        """Always True: independent draws cannot diverge."""
        return True

    def settings(self) -> dict:
        """Nothing is chosen from the data but the mean and covariance: ``{}``."""
        return {}

    def sample(self, n_frames: int, rng=None) -> tuple[np.ndarray, np.ndarray]:
        """``(n_frames, d)`` independent draws, and zero states ``(n_frames,)``."""
        Y = np.random.default_rng(rng).multivariate_normal(self.mean_, self.cov_, size=n_frames)
        return Y, np.zeros(len(Y), int)

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (:func:`replicate.io.save_model`); returns its path."""
        return save_model(path, "GaussianIID", {"mean": self.mean_, "cov": self.cov_}, {"fps": self.fps_})

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GaussianIID":
        """Load a generator written by :meth:`save`."""
        def rebuild(arrays, meta):
            model = cls()
            model.mean_, model.cov_, model.fps_ = arrays["mean"], arrays["cov"], float(meta["fps"])
            return model
        return read_model(path, "GaussianIID", rebuild)

    def __repr__(self) -> str:
        return "GaussianIID()"


#: The criteria :class:`VAR` chooses its order by (statsmodels' ``select_order``).
CRITERIA = ("aic", "bic", "hqic", "fpe")
#: The most lags :class:`VAR` tries by default, for the cost: ``select_order`` fits every order up
#: to the cap, order ``p`` by least squares on ``p d`` regressors. On the 20000-frame dialog
#: (d = 30) orders up to Schwert's 45 took 500 s, and AIC chose 10; up to 10 they take 12 s.
MAX_ORDER = 10


def default_max_order(n_frames: int, d: int) -> int:
    """The largest order :class:`VAR` tries: the least of statsmodels' own default,
    ``12 (n / 100)^(1/4)`` (Schwert's rule), :data:`MAX_ORDER`, and the order that leaves twice
    as many transitions as coefficients in each equation (``n - p >= 2 (p d + 1)``: beyond it the
    criteria reward fitting noise); at least 1."""
    schwert = int(12 * (n_frames / 100) ** 0.25)
    room = (n_frames - 2) // (2 * d + 1)
    return max(1, min(schwert, MAX_ORDER, room))


class VAR(RequiresFit):
    """A vector autoregression of the order an information criterion chooses, as a generator.

    ``fit`` is statsmodels' ``VAR(Y).select_order`` up to ``max_order`` lags, then
    ``VAR(Y).fit`` at the chosen order with a constant; ``sample`` runs the fitted process from
    the first ``order_`` training frames, as :class:`AR2` starts from the first two. The AR(2)
    is the paper's baseline; this is the best linear model of the data's dynamics a criterion
    finds, the comparison a reader of the paper would ask for.

    Parameters
    ----------
    max_order : int, optional
        The largest order tried (default :func:`default_max_order`).
    criterion : {"aic", "bic", "hqic", "fpe"}, default "aic"

    Attributes
    ----------
    order_ : int
        The chosen order ``p`` (at least 1).
    max_order_ : int
    orders_ : dict
        The order each criterion chose.
    coefs_ : (p, d, d) ndarray
        ``y_t = intercept + sum_i coefs_[i - 1] y_{t-i} + u_t``.
    intercept_ : (d,) ndarray
    sigma_u_ : (d, d) ndarray
        Covariance of the innovations ``u_t``.
    initial_ : (p, d) ndarray
        The first frames of every generated trajectory.
    fps_ : float

    Examples
    --------
    >>> import numpy as np
    >>> from replicate.baselines import VAR
    >>> t = np.arange(400) / 25
    >>> Y = np.c_[np.sin(t), np.cos(1.3 * t)] + 0.01 * np.random.default_rng(0).standard_normal((400, 2))
    >>> var = VAR().fit(Y, fps=25)
    >>> var.is_stable(), var.coefs_.shape == (var.order_, 2, 2)
    (True, True)
    >>> generated, states = var.sample(50, rng=1)
    >>> generated.shape, np.allclose(generated[:var.order_], Y[:var.order_])
    ((50, 2), True)
    """

    _fit_call = "fit(Y, fps)"

    def __init__(self, max_order: int | None = None, criterion: str = "aic"):
        self.max_order = max_order
        self.criterion = criterion

    def fit(self, Y, fps: float, lengths=None) -> "VAR":
        """Choose the order and fit it to ``Y``, ``(n_frames, d)``; returns self.

        statsmodels' VAR takes one sequence: of several concatenated (``lengths``), the longest
        is fitted, rather than one whose join the process would learn as a step."""
        from statsmodels.tsa.api import VAR as StatsmodelsVAR

        Y = as_trajectory(Y, min_frames=1)
        if Y.shape[1] < 2:
            raise InputError("VAR needs at least 2 parameters (statsmodels' VAR); for one, use AR2")
        lengths = sequence_lengths(lengths, len(Y))
        longest = int(np.argmax(lengths))
        start = int(lengths[:longest].sum())
        Y = Y[start:start + lengths[longest]]
        n, d = Y.shape
        self.fps_ = check_fps(fps)
        if self.criterion not in CRITERIA:
            raise InputError(f"criterion={self.criterion!r} must be one of {CRITERIA}")
        cap = default_max_order(n, d) if self.max_order is None else check_count(self.max_order, "max_order")
        if n - cap < 2 * (cap * d + 1):
            raise InputError(f"Y has {n} frames; a VAR of order up to {cap} in d={d} dimensions needs "
                             f"at least {cap + 2 * (cap * d + 1)}; use a longer trajectory or a lower max_order")
        check_scale(Y)
        constant = np.flatnonzero(np.ptp(Y, axis=0) == 0)
        if len(constant):
            raise InputError(f"Y is constant in dimension(s) {constant.tolist()}; drop those columns")
        model = StatsmodelsVAR(Y)
        self.max_order_ = int(cap)
        self.orders_ = {k: int(v) for k, v in model.select_order(self.max_order_, trend="c").selected_orders.items()}
        self.order_ = max(1, self.orders_[self.criterion])
        fitted = model.fit(self.order_, trend="c")
        self.coefs_, self.intercept_, self.sigma_u_ = (np.asarray(fitted.coefs), np.asarray(fitted.intercept),
                                                       np.asarray(fitted.sigma_u))
        self.initial_ = Y[:self.order_].copy()
        self.n_frames_ = n
        return self

    def settings(self) -> dict:
        """What the fit chose from the data: ``order``, ``max_order`` (the cap), ``orders`` (every
        criterion's choice) and ``frames`` (those fitted)."""
        return {"order": self.order_, "max_order": self.max_order_, "orders": self.orders_, "frames": self.n_frames_}

    def _process(self):
        from statsmodels.tsa.vector_ar.var_model import VARProcess

        return VARProcess(self.coefs_, self.intercept_[:, None], self.sigma_u_)

    def is_stable(self) -> bool:
        """Whether the fitted process has a stationary distribution (its simulation does not
        diverge): statsmodels' test of its companion matrix's eigenvalues."""
        return bool(self._process().is_stable())

    def sample(self, n_frames: int, rng=None) -> tuple[np.ndarray, np.ndarray]:
        """``n_frames > order_`` frames from :attr:`initial_` (statsmodels' ``simulate_var``):
        ``(n_frames, d)`` and zero states ``(n_frames,)``."""
        n_frames = check_count(n_frames, "n_frames", self.order_ + 1)
        Y = self._process().simulate_var(steps=n_frames, offset=np.tile(self.intercept_, (n_frames, 1)),
                                         rng=np.random.default_rng(rng), initial_values=self.initial_)
        return Y, np.zeros(len(Y), int)

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (:func:`replicate.io.save_model`); returns its path."""
        arrays = {"coefs": self.coefs_, "intercept": self.intercept_, "sigma_u": self.sigma_u_, "initial": self.initial_}
        meta = {"max_order": self.max_order, "criterion": self.criterion, "order": self.order_,
                "max_order_chosen": self.max_order_, "orders": self.orders_, "frames": self.n_frames_, "fps": self.fps_}
        return save_model(path, "VAR", arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "VAR":
        """Load a generator written by :meth:`save`."""
        def rebuild(arrays, meta):
            model = cls(meta["max_order"], meta["criterion"])
            model.coefs_, model.intercept_, model.sigma_u_ = arrays["coefs"], arrays["intercept"], arrays["sigma_u"]
            model.initial_, model.order_, model.max_order_ = arrays["initial"], int(meta["order"]), int(meta["max_order_chosen"])
            model.orders_, model.n_frames_, model.fps_ = dict(meta["orders"]), int(meta["frames"]), float(meta["fps"])
            if model.coefs_.shape != (model.order_, len(model.intercept_), len(model.intercept_)):
                raise InputError(f"{path}: coefs of shape {model.coefs_.shape} do not match order {model.order_}")
            return model
        return read_model(path, "VAR", rebuild)

    def __repr__(self) -> str:
        fitted = f", order_={self.order_}" if hasattr(self, "order_") else ""
        return f"VAR(criterion={self.criterion!r}{fitted})"
