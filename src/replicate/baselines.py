"""The generators our model is compared with: the AR(2) baseline (paper section 4) and the i.i.d. floor.

Both follow :class:`replicate.behaviour.BehaviourModel`'s interface, as hmmlearn's models do:
options in the constructor, ``fit(Y, fps, lengths=None)`` returning the fitted generator, and
``sample(n_frames, rng=None)`` returning ``(Y, states)``. Neither has hidden states, so
``states`` is all zeros; both are stable or not (:meth:`is_stable`), and an unstable one is
left out of the comparison (:func:`replicate.generators.fit_models`). A generator added to
:data:`replicate.generators.BASELINES` joins Table 1.
"""

from __future__ import annotations

import os

import numpy as np

from ._checks import RequiresFit, as_trajectory, check_fps, sequence_lengths
from .ar import AR2Process, fit_ar2
from .errors import InputError
from .io import read_model, save_model

__all__ = ["AR2", "GaussianIID"]

#: Where :class:`AR2` starts a generated trajectory.
STARTS = ("data", "mean")


class AR2(RequiresFit):
    """Campbell et al.'s second-order autoregressive process as a generator (paper section 4).

    ``fit`` is :func:`replicate.ar.fit_ar2` (the maximum-likelihood fit of equation 3); ``sample``
    runs the fitted :class:`replicate.ar.AR2Process`.

    Parameters
    ----------
    start : {"data", "mean"}, default "data"
        The first two generated frames: the first two training frames, as in the paper, or two
        copies of the mean.

    Attributes
    ----------
    process_ : AR2Process
        The fitted process.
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
        self.process_ = fit_ar2(Y, lengths)
        self.initial_ = (np.asarray(Y, float)[:2] if self.start == "data"
                         else np.tile(self.process_.mean, (2, 1)))
        return self

    def is_stable(self) -> bool:
        """Whether the fitted process has a stationary distribution (its simulation does not diverge)."""
        return self.process_.is_stable()

    def sample(self, n_frames: int, rng=None) -> tuple[np.ndarray, np.ndarray]:
        """``n_frames >= 2`` frames of equation 3 from :attr:`initial_`: ``(n_frames, d)`` and zero states ``(n_frames,)``."""
        Y = self.process_.simulate(n_frames, rng=rng, initial=self.initial_)
        return Y, np.zeros(len(Y), int)

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (:func:`replicate.io.save_model`); returns its path."""
        arrays, meta = self.process_.to_arrays()
        return save_model(path, "AR2", {**arrays, "initial": self.initial_},
                          {**meta, "start": self.start, "fps": self.fps_})

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AR2":
        """Load a generator written by :meth:`save`."""
        def rebuild(arrays, meta):
            model = cls(meta["start"])
            model.process_, model.initial_ = AR2Process.from_arrays(arrays, meta), arrays["initial"]
            model.fps_ = float(meta["fps"])
            return model
        return read_model(path, "AR2", rebuild)

    def __repr__(self) -> str:
        fitted = f", spectral_radius={self.process_.spectral_radius():.3f}" if hasattr(self, "process_") else ""
        return f"AR2(start={self.start!r}{fitted})"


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
