"""The active appearance model: shape, texture and combined PCA, synthesis and encoding.

Shapes are ``(n_points, 2)`` arrays in (x, y) pixel order. The *model frame* is the mean shape
scaled so that the face covers about ``n_pixels`` pixels of the *reference frame*, the image in
which textures live; a similarity ``T`` (a ``(2, 3)`` matrix, see :mod:`replicate.procrustes`)
places a model-frame shape in an image.

References
----------
Cootes, Edwards & Taylor, "Active appearance models", ECCV 1998; Bettinger & Cootes, FG 2004,
§3.1 and equation (1); book/method.md, "The appearance model".
"""

from __future__ import annotations

import cv2
import numpy as np

from .._checks import RequiresFit
from ..errors import InputError
from ..io import read_model, save_model
from ..mesh import signed_areas, triangulate, warp_mesh
from ..pca import PCA
from ..procrustes import align_similarity, apply_similarity, generalised_procrustes
from .warp import ReferenceFrame, normalise, to_grey, to_grey_window

__all__ = ["AAM", "TrainingFrames"]

#: Pixels the feathering blur of :meth:`AAM.synthesise_colour` reaches beyond the face's mesh
#: (sigma 1: OpenCV's float kernel has radius 4), with one to spare.
_FEATHER_REACH = 5


def _validate(images, shapes, names):
    shapes = np.asarray(shapes, dtype=float)
    n = len(images)
    names = list(names) if names is not None else [f"training image {i}" for i in range(n)]
    if n < 2:
        raise InputError(f"an appearance model needs at least 2 annotated frames, got {n}; "
                         "annotate more frames (about 100 spread over the video is typical)")
    if shapes.ndim != 3 or shapes.shape[0] != n or shapes.shape[2] != 2:
        raise InputError(f"shapes of shape {shapes.shape}: expected ({n}, n_points, 2), one per image")
    if shapes.shape[1] < 3:
        raise InputError(f"{shapes.shape[1]} points per shape: at least 3 are needed for a mesh")
    size = images[0].shape[:2]
    for name, im, pts in zip(names, images, shapes):
        if im.shape[:2] != size:
            raise InputError(f"{name}: frame of size {im.shape[1]}x{im.shape[0]}, but the first is "
                             f"{size[1]}x{size[0]}; every training frame must have the same size")
        if im.shape[2:] != images[0].shape[2:]:
            kind = lambda a: f"{a.shape[2]}-channel colour" if a.ndim == 3 else "grey"
            raise InputError(f"{name}: a {kind(im)} frame, but the first is {kind(images[0])}; the "
                             "training frames must all be colour (BGR) or all grey")
        if not np.isfinite(pts).all():
            raise InputError(f"{name}: its annotation has NaN or infinite coordinates")
        if np.ptp(pts, axis=0).min() < 1:
            raise InputError(f"{name}: its annotated points all lie on one point or line; a face spans an area")
        # a face at the frame's edge may have a few points just outside it (sampling repeats
        # the border); points far outside are a wrong annotation
        margin = 0.05 * np.array([size[1], size[0]])
        if (pts < -margin).any() or (pts > np.array([size[1] - 1, size[0] - 1]) + margin).any():
            raise InputError(f"{name}: annotated points lie outside the {size[1]}x{size[0]} frame; "
                             "check the annotation's coordinates (x, y in pixels)")
    return shapes, names


class _Scaled:
    """What :class:`TrainingFrames` computes for one ``n_pixels``."""

    def __init__(self, frames: "TrainingFrames", n_pixels: int):
        # scale the unit mean so that the face covers about n_pixels reference pixels
        area = 0.5 * np.abs(signed_areas(frames.mean, frames.triangles)).sum()
        k = np.sqrt(n_pixels / area)
        self.mean_shape = frames.mean * k
        self.frame = ReferenceFrame(self.mean_shape, frames.triangles)
        self.aligned = (frames.aligned * k).reshape(len(frames.shapes), -1)
        self.shape_pca = PCA(None).fit(self.aligned)
        self.sampled = [self.frame.sample_normalised(g, s) for g, s in zip(frames.grey, frames.shapes)]
        # a blank frame, or an annotation off the face, samples one grey level: no texture to model
        flat = [name for name, (_, gain, _) in zip(frames.names, self.sampled) if gain < 0.5]
        if flat:
            raise InputError(f"{flat[0]}: the annotated face region is flat (a single grey level) in "
                             f"{len(flat)} of {len(frames.names)} annotated frames; the frames are blank or the "
                             "annotations do not lie on the face in this video")
        self.textures = np.stack([t for t, _, _ in self.sampled])
        self.texture_pca = PCA(None).fit(self.textures)


class TrainingFrames:
    """Annotated frames prepared once for building appearance models of any capacity on them.

    Validated like :meth:`AAM.fit`'s input; holds their Procrustes alignment, triangulation and
    grey frames, and per ``n_pixels`` (computed when first asked for) the reference frame, the
    sampled textures and the shape and texture decompositions with every mode. A model of any
    kept variance is then a truncation of these (:meth:`replicate.pca.PCA.truncated`), the same
    as one fitted alone: :func:`replicate.aam.capacity.select_capacity` builds a dozen on the same
    frames.

    Parameters
    ----------
    images : sequence of (height, width[, 3]) uint8 ndarray
    shapes : (n_images, n_points, 2) array_like
        Their landmarks, (x, y) pixels.
    names : sequence of str, optional
        As in :meth:`AAM.fit`.
    smoothing : float
        The models' ``smoothing`` (the grey frames are blurred by it).

    Attributes
    ----------
    grey : list of (height, width) float32 ndarray
        The frames as :meth:`AAM.prepare` returns them.
    """

    def __init__(self, images, shapes, names=None, smoothing: float = 1.0):
        self.shapes, self.names = _validate(images, shapes, names)
        self.images = images
        self.smoothing = smoothing
        self.mean, self.aligned = generalised_procrustes(self.shapes)
        self.triangles = triangulate(self.mean)
        self.grey = [to_grey(im, smoothing) for im in images]
        self._scaled: dict[int, _Scaled] = {}

    def scaled(self, n_pixels: int) -> _Scaled:
        """The pieces of the models of ``n_pixels`` texture samples."""
        if n_pixels not in self._scaled:
            self._scaled[n_pixels] = _Scaled(self, n_pixels)
        return self._scaled[n_pixels]


def _check_arrays(arrays) -> None:
    """What a fitted model's arrays satisfy (:meth:`AAM.from_arrays`; its three PCAs check
    their own in :meth:`PCA.from_arrays`); an :class:`InputError` names the first that does not."""
    for key, value in arrays.items():
        if value.dtype.kind in "fc" and not np.isfinite(value).all():
            raise InputError(f"{key} must be finite")
    shape, triangles = arrays["mean_shape"], arrays["triangles"]
    if shape.ndim != 2 or shape.shape[1] != 2 or len(shape) < 3:
        raise InputError(f"mean_shape must be (n_points >= 3, 2) points, not of shape {shape.shape}")
    if triangles.dtype.kind not in "iu" or triangles.ndim != 2 or triangles.shape[1] != 3 \
            or triangles.min(initial=0) < 0 or triangles.max(initial=0) >= len(shape):
        raise InputError(f"triangles must be (n, 3) indices of the {len(shape)} points")


class AAM(RequiresFit):
    """A combined shape and texture appearance model.

    Parameters
    ----------
    shape_variance, texture_variance, combined_variance : float
        Fraction of variance kept by each PCA.
    n_pixels : int
        Approximate number of texture samples (pixels of the reference frame inside the face).
    smoothing : float
        Standard deviation, in pixels, of the Gaussian blur applied to grey frames before
        sampling; it widens the fitter's basin of convergence.

    Attributes
    ----------
    mean_shape_ : (n_points, 2) ndarray
        The model-frame mean shape, centred at the origin.
    triangles_ : (n_triangles, 3) int ndarray
    shape_pca_, texture_pca_, combined_pca_ : PCA
    shape_weight_ : float
        ``r`` with ``r² = Σλ_g / Σλ_s``, weighting shape against texture in the combined model.
    frame_ : ReferenceFrame
        The reference frame and its sampling pattern.
    training_params_ : (n_images, n_params) ndarray
        The appearance parameters ``c`` of the training frames.
    colour_mean_ : (n_samples, 3) ndarray
    colour_A_ : (n_params, n_samples, 3) ndarray
        The colour texture (BGR) as a linear function of ``c``, regressed on the training frames
        (:meth:`colour_texture`, :meth:`synthesise_colour`).
    capacity_ : dict
        Set by :func:`replicate.aam.build_from_annotations`: how the capacity was chosen, with
        the validation curve (:class:`replicate.aam.capacity.CapacityResult`).

    Examples
    --------
    Eight grey frames of a blob outlined by 8 points; a real face has 68 (the iBUG points).

    >>> import cv2
    >>> import numpy as np
    >>> from replicate.aam import AAM
    >>> rng = np.random.default_rng(0)
    >>> angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    >>> shapes = np.array([np.c_[40 + (18 + 3 * rng.random(8)) * np.cos(angles),
    ...                          30 + (18 + 3 * rng.random(8)) * np.sin(angles)] for _ in range(8)])
    >>> shade = 0.5 + np.arange(80) / 160                        # a left-to-right gradient
    >>> images = [(cv2.fillPoly(np.full((60, 80), 40, np.uint8), [s.round().astype(np.int32)], 255)
    ...            * shade).astype(np.uint8) for s in shapes]
    >>> model = AAM(n_pixels=400).fit(images, shapes)
    >>> model.n_params, model.mean_shape_.shape
    (7, (8, 2))
    >>> coded = model.encode(images[0], shapes[0])               # parameters c and similarity T
    >>> bool(np.abs(model.shape(coded["c"], coded["T"]) - shapes[0]).max() < 0.5)
    True
    """

    _fit_call = "fit(images, shapes)"
    _fitted_private = ("_shape0", "_shapeA", "_tex0", "_texA", "_pos0", "_posA_flat", "_posA_xy", "_pos_rows")

    def __init__(self, shape_variance: float = 0.98, texture_variance: float = 0.98,
                 combined_variance: float = 0.98, n_pixels: int = 3000, smoothing: float = 1.0):
        self.shape_variance = shape_variance
        self.texture_variance = texture_variance
        self.combined_variance = combined_variance
        self.n_pixels = n_pixels
        self.smoothing = smoothing

    # --- building ---------------------------------------------------------------------------
    def fit(self, images, shapes, names=None) -> "AAM":
        """Build the model from annotated frames.

        Parameters
        ----------
        images : sequence of (height, width[, 3]) uint8 ndarray
            Training frames, all of one size (BGR or grey).
        shapes : (n_images, n_points, 2) array_like
            Their landmarks, (x, y) pixels.
        names : sequence of str, optional
            Names of the frames (e.g. their .pts files), used in error messages.

        Returns
        -------
        self
        """
        return self.fit_frames(TrainingFrames(images, shapes, names, self.smoothing))

    def fit_frames(self, frames: "TrainingFrames", colour: bool = True) -> "AAM":
        """Build the model from annotated frames prepared once (:class:`TrainingFrames`): the
        same model as :meth:`fit` on them, with what does not depend on the capacity computed once
        for every model built on the same frames.

        Parameters
        ----------
        frames : TrainingFrames
            Prepared with this model's ``smoothing``.
        colour : bool
            Also regress the colour texture (:meth:`synthesise_colour`, :meth:`save`); a model
            only searched with (capacity validation) does without.

        Returns
        -------
        self
        """
        if frames.smoothing != self.smoothing:
            raise InputError(f"frames prepared with smoothing={frames.smoothing} for a model with "
                             f"smoothing={self.smoothing}; prepare them with the model's")
        scaled = frames.scaled(self.n_pixels)
        self.mean_shape_ = scaled.mean_shape
        self.triangles_ = frames.triangles
        self.frame_ = scaled.frame
        self.shape_pca_ = scaled.shape_pca.truncated(self.shape_variance)
        self.texture_pca_ = scaled.texture_pca.truncated(self.texture_variance)
        b_s = self.shape_pca_.transform(scaled.aligned)
        b_g = self.texture_pca_.transform(scaled.textures)
        total_s = self.shape_pca_.total_variance_
        self.shape_weight_ = float(np.sqrt(self.texture_pca_.total_variance_ / total_s)) if total_s > 0 else 1.0
        self.combined_pca_ = PCA(self.combined_variance).fit(np.c_[self.shape_weight_ * b_s, b_g])
        self.training_params_ = self.combined_pca_.transform(np.c_[self.shape_weight_ * b_s, b_g])
        self._precompute()
        if colour:
            self.colour_mean_, self.colour_A_ = self._colour_model(frames.images, frames.shapes, scaled.sampled)
        return self

    def _colour_model(self, images, shapes, sampled) -> tuple[np.ndarray, np.ndarray]:
        """The colour texture as a linear function of ``c``: ``(n_samples, 3)`` BGR at ``c = 0``
        and ``(n_params, n_samples, 3)``, both in units of each frame's grey normalisation.

        The search runs on grey levels; the colours are regressed on the training frames'
        parameters by least squares, so that the same ``c`` renders in colour."""
        colour = []
        for image, pts, (_, gain, offset) in zip(images, shapes, sampled):
            bgr = image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=-1)
            pos = self.frame_.positions(pts).astype(np.float32)
            values = cv2.remap(bgr.astype(np.float32), pos[None, :, 0], pos[None, :, 1], cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)[0]
            colour.append(((values - offset) / max(gain, 1e-6)).ravel())
        colour = np.asarray(colour)
        c = self.training_params_
        c_mean, colour_mean = c.mean(axis=0), colour.mean(axis=0)
        A = np.linalg.lstsq(c - c_mean, colour - colour_mean, rcond=None)[0] if len(c) > 1 and c.shape[1] \
            else np.zeros((c.shape[1], colour.shape[1]))
        return (colour_mean - c_mean @ A).reshape(-1, 3), A.reshape(c.shape[1], -1, 3)

    @property
    def n_params(self) -> int:
        """Number of appearance parameters ``c``."""
        return self.combined_pca_.n_components_

    @property
    def param_std_(self) -> np.ndarray:
        """Standard deviation of each appearance parameter over the training set, ``(n_params,)``."""
        return np.sqrt(self.combined_pca_.variances_)

    def prepare(self, image: np.ndarray) -> np.ndarray:
        """A frame as the model samples it: grey float32, blurred by ``smoothing``."""
        return to_grey(image, self.smoothing)

    def prepare_window(self, image: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
        """The window ``box = (x0, y0, x1, y1)`` of :meth:`prepare`'s frame, the same values
        from the pixels around it only (:func:`replicate.aam.warp.to_grey_window`):
        ``(y1 - y0, x1 - x0)`` float32."""
        return to_grey_window(image, box, self.smoothing)

    # --- the model's equations ----------------------------------------------------------------
    def _precompute(self) -> None:
        """Compose the three PCAs into direct linear maps from ``c``: the fitter's hot path."""
        comps, mean_b = self.combined_pca_.components_, self.combined_pca_.mean_
        n_s, r = self.shape_pca_.n_components_, self.shape_weight_
        ps, pg = self.shape_pca_.components_, self.texture_pca_.components_
        self._shape0 = self.shape_pca_.mean_ + (mean_b[:n_s] / r) @ ps          # (2 n_points,)
        self._shapeA = (comps[:, :n_s] / r) @ ps                                # (n_params, 2 n_points)
        self._tex0 = self.texture_pca_.mean_ + mean_b[n_s:] @ pg               # (n_samples,)
        self._texA = comps[:, n_s:] @ pg                                        # (n_params, n_samples)
        w = self.frame_.weight_matrix()                                          # (n_samples, n_points)
        self._pos0 = w @ self._shape0.reshape(-1, 2)
        # (n_params, n_samples * 2): each parameter's sample displacements, flat so that the
        # search's hot path takes one plain dot (np.tensordot's per-call overhead is not free)
        self._posA_flat = np.matmul(w, self._shapeA.reshape(len(comps), -1, 2)).reshape(len(comps), -1)
        # (2, n_params, n_samples): the same, x and y apart (:meth:`stepped_textures`)
        self._posA_xy = self._posA_flat.reshape(len(comps), -1, 2).transpose(2, 0, 1).copy()
        # (n_params + 1, 2 n_samples): the positions at c = 0, then each parameter's displacements,
        # interleaved (x, y): one product with [1, c] (:meth:`sample_map`)
        self._pos_rows = np.vstack([self._pos0.reshape(1, -1), self._posA_flat])

    #: Rows of :meth:`stepped_textures` sampled at once: their intermediates stay in the cache and
    #: in memory already mapped (237 rows of 3099 samples: 36 ms at once, 21 ms in blocks of 32).
    _BLOCK_ROWS = 32

    def sample_map(self, c: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Image positions of the texture samples for parameters ``c`` ``(n_params,)`` placed by
        ``T`` ``(2, 3)``, as ``cv2.remap``'s two-channel float32 map ``(1, n_samples, 2)`` of
        (x, y), computed in float64."""
        u = np.empty(len(c) + 1)
        u[0] = 1.0
        u[1:] = c
        # one row: remap works a row at a time, and a column of maps costs it three times more
        local = np.dot(u, self._pos_rows).reshape(1, -1, 2)
        return cv2.transform(local, T).astype(np.float32)

    def sample_maps(self, c: np.ndarray, Ts: np.ndarray) -> np.ndarray:
        """Image positions of the texture samples for parameters ``c`` placed by each of several
        similarities.

        Parameters
        ----------
        c : (n_params,) ndarray
        Ts : (n, 2, 3) ndarray

        Returns
        -------
        (2, n, n_samples) ndarray
            The x positions, then the y positions (:meth:`sample_textures`).
        """
        x, y = (np.dot(np.asarray(c).reshape(1, -1), self._posA_flat).reshape(-1, 2) + self._pos0).T
        maps = np.empty((2, len(Ts), len(x)))
        for m, row in zip(maps, Ts[:, :, :, None].transpose(1, 0, 2, 3)):   # (n, 3, 1) per output axis
            np.multiply(x, row[:, 0], out=m)
            m += y * row[:, 1]
            m += row[:, 2]
        return maps

    def stepped_textures(self, grey: np.ndarray, maps: np.ndarray, T: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """Normalised image textures with one appearance parameter at a time moved by a step.

        The sample positions are linear in ``c``: moving ``c[k]`` by ``step`` moves them by
        ``step`` times parameter ``k``'s displacements, turned and scaled by ``T``; a row costs a
        multiply-add, not a product with every parameter.

        Parameters
        ----------
        grey : (height, width) float32 ndarray
            The frame as :meth:`prepare` returns it.
        maps : (2, n_samples) ndarray
            The positions at the parameters stepped from (a row of :meth:`sample_maps`).
        T : (2, 3) ndarray
            The similarity that placed them.
        steps : (n_params, n_steps) ndarray
            The steps of each parameter.

        Returns
        -------
        (n_params, n_steps, n_samples) ndarray
            The textures as :meth:`sample_textures` gives them.
        """
        n_c, n_steps = steps.shape
        n_s = self.frame_.n_samples
        moves = np.dot(T[:, :2], self._posA_xy.reshape(2, -1)).reshape(2, n_c, n_s)
        out = np.empty((n_c, n_steps, n_s))
        per = max(1, self._BLOCK_ROWS // n_steps)                           # parameters a block
        for k in range(0, n_c, per):
            block = slice(k, k + per)
            stepped = moves[:, block, None, :] * steps[None, block, :, None]  # (2, per, n_steps, n_samples)
            # the float32 maps remap takes, added into directly
            at = np.add(stepped, maps[:, None, None, :], dtype=np.float64, out=np.empty(stepped.shape, np.float32))
            out[block] = self.sample_textures(grey, at.reshape(2, -1, n_s)).reshape(-1, n_steps, n_s)
        return out

    @staticmethod
    def sample_textures(grey: np.ndarray, maps: np.ndarray) -> np.ndarray:
        """The textures ``(n, n_samples)`` of ``grey`` (as :meth:`prepare` returns it) at ``maps``
        ``(2, n, n_samples)`` (:meth:`sample_maps`), each normalised to zero mean and unit variance."""
        return normalise(cv2.remap(grey, maps[0].astype(np.float32, copy=False), maps[1].astype(np.float32, copy=False),
                                   cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE))[0]

    def model_shape(self, c: np.ndarray) -> np.ndarray:
        """Model-frame shape(s) of appearance parameters ``c`` ``(..., n_params)``: ``(..., n_points, 2)``."""
        c = np.asarray(c, float)
        return (self._shape0 + c @ self._shapeA).reshape(*c.shape[:-1], -1, 2)

    def texture(self, c: np.ndarray) -> np.ndarray:
        """Normalised shape-free texture(s) of ``c`` ``(..., n_params)``: ``(..., n_samples)``."""
        return self._tex0 + np.asarray(c, float) @ self._texA

    def shape(self, c: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Image shape of parameters ``c`` ``(n_params,)`` placed by similarity ``T``: ``(n_points, 2)``."""
        return apply_similarity(T, self.model_shape(c))

    # --- encoding and synthesis --------------------------------------------------------------
    def encode(self, image: np.ndarray, points: np.ndarray, prepared: bool = False) -> dict:
        """Appearance parameters of a frame whose landmarks are known (projection, no search).

        Parameters
        ----------
        image : (height, width[, 3]) ndarray
            The frame (or, with ``prepared=True``, the output of :meth:`prepare`).
        points : (n_points, 2) ndarray
            Its landmarks, (x, y) pixels.

        Returns
        -------
        dict
            ``c`` ``(n_params,)``, ``T`` ``(2, 3)`` (model frame to image), ``gain`` and
            ``offset`` (the frame's texture is ``gain * g + offset``).
        """
        points = np.asarray(points, float)
        grey = image if prepared else self.prepare(image)
        T = align_similarity(self.mean_shape_, points)
        inv = align_similarity(points, self.mean_shape_)
        x = apply_similarity(inv, points).reshape(-1)
        g, gain, offset = self.frame_.sample_normalised(grey, points)
        b = np.r_[self.shape_weight_ * self.shape_pca_.transform(x), self.texture_pca_.transform(g)]
        return {"c": self.combined_pca_.transform(b), "T": T, "gain": gain, "offset": offset}

    def colour_texture(self, c: np.ndarray) -> np.ndarray:
        """Colour texture ``(n_samples, 3)`` (BGR, in normalised grey units) of ``c`` ``(n_params,)``."""
        return self.colour_mean_ + np.tensordot(np.asarray(c, float), self.colour_A_, axes=1)

    def synthesise_colour(self, c: np.ndarray, T: np.ndarray, background: np.ndarray,
                          gain: float = 40.0, offset: float = 128.0) -> np.ndarray:
        """Render the face of parameters ``c`` placed by ``T`` in colour over ``background``.

        Parameters
        ----------
        c : (n_params,) ndarray
        T : (2, 3) ndarray
        background : (height, width, 3) uint8 ndarray
            The scene (:func:`replicate.scene.background_plate`); its size is the frame's.
        gain, offset : float
            As in :meth:`synthesise` (the frame's grey normalisation).

        Returns
        -------
        (height, width, 3) uint8 ndarray
            The face's edge is feathered over about a pixel into the background.
        """
        tex = gain * self.colour_texture(c) + offset
        ref = np.dstack([self.frame_.to_image(tex[:, k], extend=True) for k in range(3)])
        h, w = background.shape[:2]
        dst = self.shape(c, T)
        # only the face's box changes (alpha is 0 outside the mesh), with room for the feather's
        # blur: within it the pixels are those of the whole frame's warp and blur
        x0, y0 = np.clip(np.floor(dst.min(axis=0)).astype(int) - _FEATHER_REACH, 0, (w, h))
        x1, y1 = np.clip(np.ceil(dst.max(axis=0)).astype(int) + _FEATHER_REACH + 1, 0, (w, h))
        out = background.copy()
        if x1 > x0 and y1 > y0:
            face, mask = warp_mesh(ref, self.frame_.points, dst, self.triangles_, (y1 - y0, x1 - x0),
                                   origin=(x0, y0))
            alpha = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.0)[..., None] * mask[..., None]
            box = background[y0:y1, x0:x1].astype(np.float32) * (1 - alpha) + face * alpha
            out[y0:y1, x0:x1] = np.clip(np.round(box), 0, 255).astype(np.uint8)
        return out

    def synthesise(self, c: np.ndarray, T: np.ndarray, size: tuple[int, int],
                   background: np.ndarray | float = 0.0, gain: float = 40.0, offset: float = 128.0) -> np.ndarray:
        """Render the face of parameters ``c`` placed by ``T`` into a grey frame.

        Parameters
        ----------
        c : (n_params,) ndarray
        T : (2, 3) ndarray
            Similarity from the model frame to the image.
        size : (int, int)
            Frame ``(width, height)``.
        background : float or (height, width) ndarray
            What lies outside the face.
        gain, offset : float
            Grey levels of the texture: ``gain * g + offset`` (the model texture is normalised).

        Returns
        -------
        (height, width) uint8 ndarray
        """
        ref = self.frame_.to_image(gain * self.texture(c) + offset, extend=True)
        dst = self.shape(c, T)
        w, h = size
        face, mask = warp_mesh(ref, self.frame_.points, dst, self.triangles_, (h, w))
        out = np.broadcast_to(np.asarray(background, np.float32), (h, w)).copy()
        out[mask] = face[mask]
        return np.clip(np.round(out), 0, 255).astype(np.uint8)

    # --- persistence ---------------------------------------------------------------------------
    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        """The fitted model as named arrays and JSON-safe settings."""
        arrays = {"mean_shape": self.mean_shape_, "triangles": self.triangles_,
                  "training_params": self.training_params_, "colour_mean": self.colour_mean_,
                  "colour_A": self.colour_A_,
                  **self.shape_pca_.to_arrays("shape_"), **self.texture_pca_.to_arrays("texture_"),
                  **self.combined_pca_.to_arrays("combined_")}
        meta = {"shape_variance": self.shape_variance, "texture_variance": self.texture_variance,
                "combined_variance": self.combined_variance, "n_pixels": self.n_pixels,
                "smoothing": self.smoothing, "shape_weight": self.shape_weight_,
                "capacity": getattr(self, "capacity_", None)}
        return arrays, meta

    @classmethod
    def from_arrays(cls, arrays, meta) -> "AAM":
        """Rebuild a model from :meth:`to_arrays` output, refusing arrays no fitted model has."""
        _check_arrays(arrays)
        model = cls(**{k: meta[k] for k in ("shape_variance", "texture_variance", "combined_variance",
                                             "n_pixels", "smoothing")})
        model.mean_shape_ = arrays["mean_shape"]
        model.triangles_ = arrays["triangles"].astype(np.int64)
        model.training_params_ = arrays["training_params"]
        model.colour_mean_, model.colour_A_ = arrays["colour_mean"], arrays["colour_A"]
        model.shape_pca_ = PCA.from_arrays(arrays, "shape_")
        model.texture_pca_ = PCA.from_arrays(arrays, "texture_")
        model.combined_pca_ = PCA.from_arrays(arrays, "combined_")
        model.shape_weight_ = meta["shape_weight"]
        if meta.get("capacity") is not None:
            model.capacity_ = meta["capacity"]
        model.frame_ = ReferenceFrame(model.mean_shape_, model.triangles_)
        model._precompute()
        return model

    def save(self, path) -> "Path":
        """Save as one ``path.npz`` archive (no pickle; see :func:`replicate.io.save_model`)."""
        return save_model(path, "AAM", *self.to_arrays())

    @classmethod
    def load(cls, path) -> "AAM":
        """Load a model written by :meth:`save`."""
        return read_model(path, "AAM", cls.from_arrays)
