"""Fitting an appearance model to one image: Cootes' search with a learned linear update.

The search varies ``p = [c, t]``: the appearance parameters and a small similarity ``t =
(da, db, dx, dy)`` applied in the model frame, ``D(t) = [[1 + da, -db, dx], [db, 1 + da, dy]]``.
The residual ``r(p)`` is the normalised texture sampled from the image under the current shape
minus the model's texture. Its derivative, estimated numerically by displacing the training
frames from their known parameters and averaged over the training set, gives the update
``δp = R r`` with ``R = J⁺``. Each iteration tries the steps 1, 0.5 and 0.25 of ``δp`` and keeps
the first that lowers the error.

References
----------
Cootes, Edwards & Taylor, "Active appearance models", ECCV 1998 (and IEEE PAMI 2001);
book/method.md, "The appearance model".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .._checks import RequiresFit, check_fitted
from ..io import read_model, save_model
from ..procrustes import compose_similarity
from .model import AAM

__all__ = ["AAMFitter", "FitResult"]

_KIND = "AAMFitter"


def _weighted(steps: np.ndarray, textures: np.ndarray, base: np.ndarray) -> np.ndarray:
    """``Σ_j steps[k, j] (textures[k, j] - base)`` for each ``k``: ``(n, n_samples)`` from steps
    ``(n, n_steps)``, textures ``(n, n_steps, n_samples)`` and ``base`` ``(n_samples,)``."""
    return np.matmul(steps[:, None, :], textures)[:, 0] - steps.sum(axis=1)[:, None] * base


def _similarity_step(t: np.ndarray) -> np.ndarray:
    da, db, dx, dy = t
    return np.array([[1 + da, -db, dx], [db, 1 + da, dy]])


@dataclass
class FitResult:
    """The outcome of one search, with its per-iteration history.

    Attributes
    ----------
    c : (n_params,) ndarray
        Appearance parameters.
    T : (2, 3) ndarray
        Similarity from the model frame to the image.
    shape : (n_points, 2) ndarray
        The fitted landmarks, (x, y) pixels.
    error : float
        Mean squared difference between the normalised image texture and the model's.
    gain, offset : float
        Photometric normalisation of the image texture (``image ≈ gain * g + offset``).
    n_iterations : int
        Iterations run.
    history_error : (n_iterations + 1,) ndarray
        The error before the first iteration and after each.
    history_c : (n_iterations + 1, n_params) ndarray
    history_T : (n_iterations + 1, 2, 3) ndarray
    """

    c: np.ndarray
    T: np.ndarray
    shape: np.ndarray
    error: float
    gain: float
    offset: float
    n_iterations: int
    history_error: np.ndarray = field(repr=False)
    history_c: np.ndarray = field(repr=False)
    history_T: np.ndarray = field(repr=False)


class AAMFitter(RequiresFit):
    """Cootes' AAM search for one model.

    Parameters
    ----------
    model : AAM
        A built model.
    max_iterations : int
        Iterations per search.
    tol : float
        Stop when an iteration lowers the error by less than this fraction.
    clamp : float
        Appearance parameters are kept within ``±clamp`` standard deviations.

    Attributes
    ----------
    update_ : (n_params + 4, n_samples) ndarray
        The learned update matrix ``R``.
    training_errors_ : (n_images,) ndarray
        The error of each training frame at its annotated parameters.
    displaced_errors_ : (4 n_images,) ndarray
        The error of each training frame with its face misplaced by ``FAIL_SHIFT`` of its width
        (left, right, up, down): what a failed fit looks like.
    """

    #: Displacements used to estimate the derivatives: multiples of each appearance parameter's
    #: standard deviation, and of the similarity's (scale/rotation, model-frame pixels); as many
    #: for every parameter.
    C_STEPS = (-0.5, -0.25, 0.25, 0.5)
    T_STEPS = ((-0.05, -0.02, 0.02, 0.05), (-0.05, -0.02, 0.02, 0.05), (-3, -1, 1, 3), (-3, -1, 1, 3))
    #: Misplacement, as a fraction of the face width, that counts as a failed fit.
    FAIL_SHIFT = 0.05

    _fit_call = "train(images, shapes)"

    def __init__(self, model: AAM, max_iterations: int = 30, tol: float = 1e-4, clamp: float = 3.0):
        self.model = model
        self.max_iterations = max_iterations
        self.tol = tol
        self.clamp = clamp

    # --- residuals -----------------------------------------------------------------------------
    def residual(self, grey: np.ndarray, c: np.ndarray, T: np.ndarray,
                 origin: tuple[int, int] | None = None) -> tuple[np.ndarray, float, float]:
        """Normalised image texture minus model texture at ``(c, T)``; also gain and offset.

        Parameters
        ----------
        grey : (height, width) float32 ndarray
            The frame as ``model.prepare`` returns it, or a window of it
            (``model.prepare_window``).
        c : (n_params,) ndarray
        T : (2, 3) ndarray
            Model frame to the frame's pixels.
        origin : (int, int), optional
            The frame pixel ``(x, y)`` of the window's top-left one. Samples outside a window
            are NaN (the frame's own border is repeated).

        Returns
        -------
        r : (n_samples,) float64 ndarray
        gain, offset : float
        """
        r, _, gain, offset = self._residual(grey, c, T, self._shift(origin))
        return r, gain, offset

    def _shift(self, origin: tuple[int, int] | None) -> np.ndarray | None:
        """A window's origin as :meth:`_residual` takes it: ``(x, y)`` float32 repeated for every
        sample, ``(2 n_samples,)``; None for the whole frame."""
        return None if origin is None else np.tile(np.asarray(origin, np.float32), self.model.frame_.n_samples)

    def _residual(self, grey: np.ndarray, c: np.ndarray, T: np.ndarray,
                  shift: np.ndarray | None) -> tuple[np.ndarray, float, float, float]:
        """:meth:`residual` ``r`` ``(n_samples,)``, its mean square, gain and offset, the window's
        origin given as ``shift`` ``(2 n_samples,)`` float32: ``(x, y)`` repeated (None: the whole frame)."""
        m = self.model
        pos = m.sample_map(c, T)
        if shift is None:
            g = cv2.remap(grey, pos, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        else:
            flat = pos.reshape(-1)
            np.subtract(flat, shift, out=flat)           # exact: whole pixels off a float32
            g = cv2.remap(grey, pos, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                          borderValue=np.nan)
        # the mean and deviation in one call (sums in double), then float64
        mean, std = cv2.meanStdDev(g)
        offset, gain = float(mean[0, 0]), float(std[0, 0])
        scale = 1.0 / max(gain, 1e-6)
        r = np.multiply(g.reshape(-1), scale, dtype=np.float64)
        r -= offset * scale
        r -= m.texture(c)
        return r, float(np.dot(r, r)) / r.size, gain, offset

    # --- learning the update ---------------------------------------------------------------------
    def train(self, images, shapes, prepared: bool = False) -> "AAMFitter":
        """Estimate the update matrix from the annotated training frames.

        Parameters
        ----------
        images : sequence of (height, width[, 3]) ndarray
        shapes : (n_images, n_points, 2) array_like
            Their landmarks, (x, y) pixels.
        prepared : bool
            The images are already grey as ``model.prepare`` returns them
            (:attr:`replicate.aam.TrainingFrames.grey`).

        Returns
        -------
        self
        """
        m = self.model
        n_c = m.n_params
        # each parameter's displacements (one row each): multiples of the appearance parameters'
        # standard deviations, then the similarity's
        size = np.vstack([np.outer(m.param_std_, self.C_STEPS), self.T_STEPS])
        n_steps = size.shape[1]
        pose = np.zeros((4 * n_steps, 4))
        pose[np.arange(4 * n_steps), np.repeat(np.arange(4), n_steps)] = size[n_c:].ravel()
        num = np.zeros((n_c + 4, m.frame_.n_samples))
        errors, displaced = [], []
        for image, pts in zip(images, shapes):
            grey = image if prepared else m.prepare(image)
            enc = m.encode(grey, pts, prepared=True)
            c0, T0 = enc["c"], enc["T"]
            # at c0: the annotated pose, each pose step, and four failed fits
            width = np.ptp(np.asarray(pts)[:, 0])
            failed = [T0 + np.c_[np.zeros((2, 2)), np.multiply(shift, self.FAIL_SHIFT * width)]
                      for shift in ((1, 0), (-1, 0), (0, 1), (0, -1))]
            Ts = np.stack([T0, *(compose_similarity(T0, _similarity_step(t)) for t in pose), *failed])
            maps = m.sample_maps(c0, Ts)
            g = m.sample_textures(grey, maps)
            r = g[[0, -4, -3, -2, -1]] - m.texture(c0)
            errors.append(float(np.mean(r[0] ** 2)))
            displaced += list(np.mean(r[1:] ** 2, axis=1))
            # least-squares slope of the image texture against each parameter's displacement
            # (the model's texture is linear in c: its slope is taken off after the loop)
            num[:n_c] += _weighted(size[:n_c], m.stepped_textures(grey, maps[:, 0], T0, size[:n_c]), g[0])
            num[n_c:] += _weighted(size[n_c:], g[1:-4].reshape(4, n_steps, -1), g[0])
        den = (size ** 2).sum(axis=1) * len(errors)
        self.jacobian_ = np.divide(num.T, den, order="C")
        self.jacobian_[:, :n_c] -= m._texA.T
        self.update_ = np.linalg.pinv(self.jacobian_)
        self.training_errors_ = np.array(errors)
        self.displaced_errors_ = np.array(displaced)
        return self

    # --- searching -------------------------------------------------------------------------------
    def _apply(self, c: np.ndarray, T: np.ndarray, delta: np.ndarray, k: float, bound: np.ndarray):
        """Undo the displacement ``k * delta`` predicted from a residual, the appearance
        parameters kept within ``±bound``."""
        n_c = len(c)
        # np.clip's values, without its dispatch (a search calls this several times an iteration)
        c_new = np.minimum(np.maximum(c - k * delta[:n_c], -bound), bound)
        # T ∘ D(k t)⁻¹ in closed form, on Python floats (numpy's 2x2 inverse costs more than a
        # search's sampling): D's [[a, -b], [b, a]] inverts to [[a, b], [-b, a]] / (a² + b²)
        da, db, dx, dy = (k * float(v) for v in delta[n_c:])
        q = 1.0 / ((1.0 + da) ** 2 + db * db)
        ia, ib = (1.0 + da) * q, db * q
        ix, iy = -(ia * dx + ib * dy), ib * dx - ia * dy
        (t00, t01, t02), (t10, t11, t12) = T.tolist()
        T_new = np.array([[t00 * ia - t01 * ib, t00 * ib + t01 * ia, t00 * ix + t01 * iy + t02],
                          [t10 * ia - t11 * ib, t10 * ib + t11 * ia, t10 * ix + t11 * iy + t12]])
        return c_new, T_new

    def search(self, grey: np.ndarray, c0: np.ndarray, T0: np.ndarray, max_iterations: int | None = None,
               origin: tuple[int, int] | None = None) -> FitResult | None:
        """Search from ``(c0, T0)``.

        Parameters
        ----------
        grey : (height, width) float32 ndarray
            The frame as returned by ``model.prepare``, or a window of it
            (``model.prepare_window``).
        c0 : (n_params,) ndarray
            Starting appearance parameters.
        T0 : (2, 3) ndarray
            Starting similarity, model frame to image.
        max_iterations : int, optional
            Overrides the fitter's setting (the global search uses short runs).
        origin : (int, int), optional
            For a window: the frame pixel ``(x, y)`` of its top-left one.

        Returns
        -------
        FitResult or None
            None if the search sampled outside the window: it needs more of the frame. Within
            the window the result is the whole frame's bit for bit.
        """
        check_fitted(self, "update_", "train(images, shapes)")
        iters = self.max_iterations if max_iterations is None else max_iterations
        c, T = np.asarray(c0, float), np.asarray(T0, float)
        bound = self.clamp * self.model.param_std_
        shift = self._shift(origin)
        r, err, gain, offset = self._residual(grey, c, T, shift)
        if err != err:
            return None
        hist_e, hist_c, hist_T = [err], [c], [T]
        for _ in range(iters):
            delta = self.update_ @ r
            for k in (1.0, 0.5, 0.25):
                c_new, T_new = self._apply(c, T, delta, k, bound)
                r_new, err_new, g_new, o_new = self._residual(grey, c_new, T_new, shift)
                if err_new < err:
                    break
                if err_new != err_new:                  # NaN: a sample outside the window
                    return None
            else:
                break                                   # no step lowers the error: converged
            improvement = (err - err_new) / max(err, 1e-12)
            c, T, r, err, gain, offset = c_new, T_new, r_new, err_new, g_new, o_new
            hist_e.append(err)
            hist_c.append(c)
            hist_T.append(T)
            if improvement < self.tol:
                break
        return FitResult(c=c, T=T, shape=self.model.shape(c, T), error=err, gain=gain, offset=offset,
                         n_iterations=len(hist_e) - 1, history_error=np.array(hist_e),
                         history_c=np.array(hist_c), history_T=np.array(hist_T))

    # --- persistence ---------------------------------------------------------------------------
    def to_arrays(self) -> tuple[dict, dict]:
        """The model and the learned update as ``(arrays, meta)`` (see :func:`replicate.io.save_model`)."""
        arrays, meta = self.model.to_arrays()
        arrays.update(update=self.update_, jacobian=self.jacobian_, training_errors=self.training_errors_,
                      displaced_errors=self.displaced_errors_)
        meta.update(max_iterations=self.max_iterations, tol=self.tol, clamp=self.clamp)
        return arrays, meta

    @classmethod
    def from_arrays(cls, arrays: dict, meta: dict) -> "AAMFitter":
        """Rebuild a trained fitter from :meth:`to_arrays` output."""
        fitter = cls(AAM.from_arrays(arrays, meta), meta["max_iterations"], meta["tol"], meta["clamp"])
        fitter.update_, fitter.jacobian_ = arrays["update"], arrays["jacobian"]
        fitter.training_errors_, fitter.displaced_errors_ = arrays["training_errors"], arrays["displaced_errors"]
        return fitter

    def save(self, path) -> Path:
        """Save the model and the learned update together as one ``path.npz`` archive."""
        return save_model(path, _KIND, *self.to_arrays())

    @classmethod
    def load(cls, path) -> "AAMFitter":
        """Load a trained fitter (and its model) written by :meth:`save`."""
        return read_model(path, _KIND, cls.from_arrays)
