"""One small PCA model, used by the shape, texture, combined and sub-trajectory group models."""

from __future__ import annotations

import numpy as np

from ._checks import RequiresFit, check_fitted
from .errors import InputError

__all__ = ["PCA"]


class PCA(RequiresFit):
    """Principal component analysis by SVD of the centred data.

    Parameters
    ----------
    n_components : int or float or None
        An int keeps that many modes; a float in (0, 1] keeps the fewest modes whose variance
        reaches that fraction of the total; None keeps every mode of non-zero variance.

    Attributes
    ----------
    mean_ : (n_features,) ndarray
    components_ : (n_components, n_features) ndarray
        Orthonormal modes, one per row, by decreasing variance.
    variances_ : (n_components,) ndarray
        Variance of the data along each mode (``ddof=1``; 0 for a single sample).
    total_variance_ : float
        Sum of the variances of every mode, kept or not.

    Notes
    -----
    ``fit`` never modifies its input. Modes have a deterministic sign: the largest-magnitude
    entry of each is positive.
    """

    _fit_call = "fit(X)"

    def __init__(self, n_components: int | float | None = None):
        self.n_components = n_components

    def fit(self, X: np.ndarray) -> "PCA":
        """Fit to ``X``, ``(n_samples, n_features)``; returns self."""
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or len(X) == 0:
            raise InputError(f"PCA needs a non-empty 2-D array of samples, got shape {X.shape}")
        if not np.isfinite(X).all():
            raise InputError("PCA input contains NaN or infinity")
        self.mean_ = X.mean(axis=0)
        centred = X - self.mean_
        if len(X) > 1:
            # the Gram matrix route is much cheaper when samples are fewer than features
            if len(X) < X.shape[1]:
                gram = centred @ centred.T
                evals, evecs = np.linalg.eigh(gram)
                order = np.argsort(evals)[::-1]
                evals, evecs = np.clip(evals[order], 0, None), evecs[:, order]
                keep = evals > evals[0] * 1e-12 if evals[0] > 0 else np.zeros(len(evals), bool)
                comps = (evecs[:, keep].T @ centred) / np.sqrt(evals[keep])[:, None]
                var = evals[keep] / (len(X) - 1)
            else:
                _, s, vt = np.linalg.svd(centred, full_matrices=False)
                keep = s > s[0] * 1e-9 if s[0] > 0 else np.zeros(len(s), bool)
                comps, var = vt[keep], s[keep] ** 2 / (len(X) - 1)
        else:
            comps, var = np.zeros((0, X.shape[1])), np.zeros(0)
        self.total_variance_ = float(var.sum())
        k = self._count(var)
        comps, var = comps[:k], var[:k]
        flip = np.sign(comps[np.arange(k), np.abs(comps).argmax(axis=1)]) if k else np.ones(0)
        self.components_ = comps * flip[:, None]
        self.variances_ = var
        return self

    def _count(self, var: np.ndarray) -> int:
        n = self.n_components
        if n is None:
            return len(var)
        if isinstance(n, (float, np.floating)):
            if not 0 < n <= 1:
                raise InputError(f"n_components={n}: a variance fraction must lie in (0, 1]")
            if self.total_variance_ == 0:
                return 0
            frac = np.cumsum(var) / self.total_variance_
            return int(min(np.searchsorted(frac, n - 1e-12) + 1, len(var)))
        if int(n) < 0:
            raise InputError(f"n_components={n} must not be negative")
        return min(int(n), len(var))

    def truncated(self, n_components: int | float) -> "PCA":
        """What ``PCA(n_components).fit`` gives on the data this model was fitted to, from this
        model fitted with every mode (``n_components=None``): the same modes, the first few.

        One decomposition then serves many settings (:mod:`replicate.aam.capacity` tries several
        kept variances on the same frames).

        Parameters
        ----------
        n_components : int or float
            As in the constructor.

        Returns
        -------
        PCA
            A new model; this one is unchanged.
        """
        check_fitted(self, "components_", self._fit_call)
        if self.n_components is not None:
            raise InputError(f"truncated() needs a PCA fitted with every mode (n_components=None), "
                             f"not n_components={self.n_components}")
        out = PCA(n_components)
        out.mean_, out.total_variance_ = self.mean_, self.total_variance_
        k = out._count(self.variances_)
        out.components_, out.variances_ = self.components_[:k].copy(), self.variances_[:k].copy()
        return out

    @property
    def n_components_(self) -> int:
        """Number of modes kept."""
        return len(self.variances_)

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Parameters of ``X`` (``(..., n_features)``): ``(X - mean) @ components.T``."""
        return (np.asarray(X, float) - self.mean_) @ self.components_.T

    def inverse_transform(self, b: np.ndarray) -> np.ndarray:
        """Reconstruction ``mean + b @ components`` of parameters ``b`` (``(..., n_components)``)."""
        return self.mean_ + np.asarray(b, float) @ self.components_

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The fitted model as named arrays, for ``np.savez``."""
        return {prefix + "mean": self.mean_, prefix + "components": self.components_,
                prefix + "variances": self.variances_,
                prefix + "total_variance": np.array(self.total_variance_)}

    @classmethod
    def from_arrays(cls, arrays, prefix: str = "") -> "PCA":
        """Rebuild a fitted model from :meth:`to_arrays` output, refusing arrays that no fit gives
        (an :class:`InputError` names the entry, ``prefix`` included)."""
        pca = cls(n_components=None)
        mean, comps, var = (np.asarray(arrays[prefix + k], float) for k in ("mean", "components", "variances"))
        total = float(arrays[prefix + "total_variance"])
        for key, value in (("mean", mean), ("components", comps), ("variances", var), ("total_variance", total)):
            if not np.isfinite(value).all():
                raise InputError(f"{prefix}{key} must be finite")
        if mean.ndim != 1 or comps.ndim != 2 or comps.shape[1] != len(mean):
            raise InputError(f"{prefix}components must have shape (n, {len(mean)}) to match {prefix}mean, "
                             f"not {comps.shape}")
        if not np.allclose(np.linalg.norm(comps, axis=1), 1, atol=1e-6):
            raise InputError(f"{prefix}components must be unit vectors (one is zero or scaled)")
        if var.shape != (len(comps),) or (var < 0).any() or total < 0:
            raise InputError(f"{prefix}variances must be at least 0, one per component ({len(comps)}), "
                             f"as must {prefix}total_variance")
        pca.mean_, pca.components_, pca.variances_, pca.total_variance_ = mean, comps, var, total
        return pca
