"""The reference frame of an appearance model and fast texture sampling through a mesh.

Each pixel of the reference frame that lies inside the mean shape's mesh is written once as a
barycentric combination of its triangle's three vertices. The sampling positions for any shape
are then that fixed linear map of the shape's points, and one ``cv2.remap`` samples the frame:
no per-frame triangle search.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..mesh import rasterise

__all__ = ["ReferenceFrame", "to_grey", "to_grey_window", "sample_at", "normalise"]

_MARGIN = 2  # reference-frame pixels around the mean shape


def to_grey(image: np.ndarray, smoothing: float = 0.0) -> np.ndarray:
    """A BGR or grey frame as float32 grey levels, optionally Gaussian-blurred (sigma in pixels)."""
    image = np.asarray(image)
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    grey = grey.astype(np.float32)
    return cv2.GaussianBlur(grey, (0, 0), smoothing) if smoothing > 0 else grey


#: Column alignment of the windows of :func:`to_grey_window`: OpenCV's vectorised row filter
#: then treats every column as it does in the whole frame (16 float32 lanes: AVX-512's width).
_WINDOW_ALIGN = 16


def to_grey_window(image: np.ndarray, box: tuple[int, int, int, int], smoothing: float = 0.0) -> np.ndarray:
    """The window ``box = (x0, y0, x1, y1)`` of ``to_grey(image, smoothing)``, computed from
    the pixels around it only.

    The blur reads the window's neighbours up to its kernel's radius (OpenCV's: ``4 sigma``
    rounded, at most ``ceil(4 sigma) + 1``), and the columns read start and end on multiples of
    :data:`_WINDOW_ALIGN` or at the frame's edge, so that the values equal the whole frame's bit
    for bit.

    Parameters
    ----------
    image : (height, width[, 3]) ndarray
    box : (int, int, int, int)
        ``x0, y0, x1, y1``, within the frame: pixels ``x0 <= x < x1``, ``y0 <= y < y1``.
    smoothing : float
        As in :func:`to_grey`.

    Returns
    -------
    (y1 - y0, x1 - x0) float32 ndarray
        A view (rows strided) into the blurred neighbourhood.
    """
    x0, y0, x1, y1 = box
    h, w = image.shape[:2]
    reach = int(np.ceil(4 * smoothing)) + 1 if smoothing > 0 else 0
    ex0 = max((x0 - reach) // _WINDOW_ALIGN * _WINDOW_ALIGN, 0)
    ex1 = min(-(-(x1 + reach) // _WINDOW_ALIGN) * _WINDOW_ALIGN, w)
    ey0, ey1 = max(y0 - reach, 0), min(y1 + reach, h)
    grey = to_grey(image[ey0:ey1, ex0:ex1], smoothing)
    return grey[y0 - ey0:y1 - ey0, x0 - ex0:x1 - ex0]


def sample_at(grey: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Bilinear samples ``(n,)`` of a grey image at ``positions`` ``(n, 2)`` (x, y); the border
    value is repeated outside the image."""
    # one two-channel map: the same samples as separate x and y maps, without copying them out
    return cv2.remap(grey, positions.astype(np.float32)[None], None, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)[0]


def normalise(g: np.ndarray) -> tuple[np.ndarray, float | np.ndarray, float | np.ndarray]:
    """Samples ``g`` ``(..., n_samples)``, each row to zero mean and unit variance.

    Returns
    -------
    (..., n_samples) float64 ndarray
        ``(g - offset) / gain``.
    gain, offset : float, or (...) ndarray for several rows
        Each row's standard deviation and mean.
    """
    g = g.astype(np.float64)
    # np.mean's and np.std's own steps, the deviations computed once (the search's hot path)
    offset = g.sum(axis=-1, keepdims=True) / g.shape[-1]
    g -= offset
    gain = np.sqrt(np.square(g).sum(axis=-1, keepdims=True) / g.shape[-1])
    g /= np.maximum(gain, 1e-6)
    return g, gain[..., 0][()], offset[..., 0][()]


class ReferenceFrame:
    """The texture frame of a model: which pixels are sampled, and how, for any shape.

    Parameters
    ----------
    mean_shape : (n_points, 2) ndarray
        Model-frame mean shape (centred near the origin).
    triangles : (n_triangles, 3) int ndarray

    Attributes
    ----------
    points : (n_points, 2) ndarray
        The mean shape in reference-frame pixels.
    size : (int, int)
        ``(width, height)`` of the reference frame.
    mask : (height, width) bool ndarray
        Pixels that carry a texture sample.
    vertices : (n_samples, 3) int ndarray
        The triangle vertices of each sample.
    weights : (n_samples, 3) float ndarray
        Its barycentric weights.
    """

    def __init__(self, mean_shape: np.ndarray, triangles: np.ndarray):
        self.offset = -mean_shape.min(axis=0) + _MARGIN
        self.points = mean_shape + self.offset
        w, h = np.ceil(self.points.max(axis=0) + _MARGIN).astype(int) + 1
        self.size = (int(w), int(h))
        ids = rasterise(self.points, triangles, (h, w))
        self.mask = ids < len(triangles)
        ys, xs = np.nonzero(self.mask)
        t = ids[ys, xs]
        self.vertices = triangles[t]
        a, b, c = (self.points[self.vertices[:, k]] for k in range(3))
        e1, e2, p = b - a, c - a, np.c_[xs, ys] - a
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        u = (p[:, 0] * e2[:, 1] - p[:, 1] * e2[:, 0]) / det
        v = (e1[:, 0] * p[:, 1] - e1[:, 1] * p[:, 0]) / det
        self.weights = np.c_[1 - u - v, u, v]

    @property
    def n_samples(self) -> int:
        """Number of texture samples."""
        return len(self.weights)

    def positions(self, shape: np.ndarray) -> np.ndarray:
        """Image positions of the samples for a shape ``(n_points, 2)``: ``(n_samples, 2)``."""
        return np.einsum("sk,skd->sd", self.weights, np.asarray(shape, float)[self.vertices])

    def weight_matrix(self) -> np.ndarray:
        """The sampling map as a dense ``(n_samples, n_points)`` matrix: positions = W @ shape."""
        w = np.zeros((self.n_samples, len(self.points)))
        np.add.at(w, (np.arange(self.n_samples)[:, None], self.vertices), self.weights)
        return w

    def sample(self, grey: np.ndarray, shape: np.ndarray) -> np.ndarray:
        """Grey levels ``(n_samples,)`` of ``grey`` at the samples placed on ``shape`` ``(n_points, 2)``."""
        return sample_at(grey, self.positions(shape))

    def sample_normalised(self, grey: np.ndarray, shape: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Samples normalised to zero mean and unit variance, and the ``gain`` and ``offset`` undone."""
        return normalise(self.sample(grey, shape))

    def to_image(self, values: np.ndarray, fill: float = 0.0, extend: bool = False) -> np.ndarray:
        """Samples ``(n_samples,)`` laid out as a ``(height, width)`` float32 reference image.

        With ``extend``, the two pixels around the face take the mean of their inside
        neighbours instead of ``fill``, so that interpolating at the face's edge (as a warp
        does) does not blend in the fill value.
        """
        img = np.full(self.mask.shape, fill, np.float32)
        img[self.mask] = values
        if extend:
            inside = self.mask.astype(np.float32)
            num, den = cv2.blur(img * inside, (5, 5)), cv2.blur(inside, (5, 5))
            ring = ~self.mask & (den > 0)
            img[ring] = num[ring] / den[ring]
        return img
