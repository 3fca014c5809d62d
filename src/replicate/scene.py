"""The video's scene around the face: a background plate, and the head's pose as behaviour.

The paper renders generated behaviour as a face at one pose on a flat background. To put it in
the original's scene, :func:`background_plate` builds the video's background without the face,
and :class:`PoseCoordinates` turns the tracked similarities into extra trajectory dimensions
(relative to the mean pose, in the units of the appearance parameters) so that a behaviour
model can generate the head's motion together with its appearance.
"""

from __future__ import annotations

import cv2
import numpy as np

from ._checks import RequiresFit
from .errors import InputError
from .procrustes import similarity_params

__all__ = ["background_plate", "PoseCoordinates", "similarity_from_params", "PLATE_FRAMES", "PLATE_SPAN"]

#: Frames (evenly spread) whose per-pixel median is the plate.
PLATE_FRAMES = 25
#: The plate's frames are spread over at most the video's first this many (a minute at 25 fps),
#: which show its background as well as the whole does: the frames are decoded in order (H.264
#: seeking is not frame-exact everywhere), and spread over the whole 20000-frame dialog they
#: cost 6.4 CPU s, against 0.9 over its first 1500 (its render stage: 36 CPU s).
PLATE_SPAN = 1500
#: The face region filled in is each sampled frame's landmark hull, widened by this share of
#: the face's width (the face's edge moves a little between the frames sampled).
FACE_MARGIN = 0.06


def similarity_from_params(params: np.ndarray) -> np.ndarray:
    """``(..., 2, 3)`` similarities from ``(..., 4)`` (scale, rotation in degrees, tx, ty): the
    inverse of :func:`replicate.procrustes.similarity_params`."""
    p = np.asarray(params, float)
    s, a = p[..., 0], np.radians(p[..., 1])
    c, n = s * np.cos(a), s * np.sin(a)
    return np.stack([np.stack([c, -n, p[..., 2]], -1), np.stack([n, c, p[..., 3]], -1)], -2)


def background_plate(frames, shapes: np.ndarray) -> np.ndarray:
    """The scene without the face: the per-pixel median of ``frames``, with the region the face
    covers in any of them filled from its surroundings (``cv2.inpaint``, Telea's method).

    Parameters
    ----------
    frames : sequence of (height, width[, 3]) uint8 ndarray
        A few frames spread over the video's first :data:`PLATE_SPAN` (:data:`PLATE_FRAMES` is plenty).
    shapes : (n_frames, n_points, 2) ndarray
        The face's landmarks in each (tracked or annotated).

    Returns
    -------
    (height, width[, 3]) uint8 ndarray
    """
    shapes = np.asarray(shapes, float)
    if len(frames) == 0 or len(frames) != len(shapes):
        raise InputError(f"background_plate needs one landmark set per frame, got {len(frames)} frames "
                         f"and {len(shapes)} shapes")
    stack = np.stack(frames)
    median = np.median(stack, axis=0).astype(np.uint8)
    mask = np.zeros(stack.shape[1:3], np.uint8)
    for pts in shapes:
        hull = cv2.convexHull(pts.astype(np.float32)).astype(np.int32)
        cv2.fillConvexPoly(mask, hull, 255)
        width = max(np.ptp(pts[:, 0]), 1.0)
    grow = int(np.ceil(FACE_MARGIN * width))
    mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1)))
    return cv2.inpaint(median, mask, max(3, grow // 2), cv2.INPAINT_TELEA)


class PoseCoordinates(RequiresFit):
    """The head's pose as trajectory dimensions, and back.

    Each similarity becomes ``(log scale, rotation, tx, ty)`` relative to the training mean,
    translation in units of the mean scale (so in model-frame units, whatever the video's size),
    and each of the four is then scaled to the RMS standard deviation of the appearance
    parameters, so that a behaviour model weighs the head's motion like an average appearance
    mode (grouping and mean shift use Euclidean distances).

    Attributes
    ----------
    mean_ : (4,) ndarray
        Mean (log scale, rotation in degrees, tx, ty) of the training poses.
    scale_ : (4,) ndarray
        What the relative coordinates are multiplied by.
    unit_ : float
        The training poses' mean scale, the unit of the translations.
    """

    _fit_call = "fit(T, Y)"

    def fit(self, T: np.ndarray, Y: np.ndarray) -> "PoseCoordinates":
        """Fit to tracked similarities ``T`` ``(n, 2, 3)`` and the appearance trajectory ``Y`` ``(n, d)``."""
        self.unit_ = float(np.mean([similarity_params(t)[0] for t in np.asarray(T, float)]))
        p = self._raw(T)
        self.mean_ = p.mean(axis=0)
        std = p.std(axis=0)
        moves = std > 1e-9 * (np.abs(self.mean_) + 1)          # a still coordinate stays at its mean
        target = float(np.sqrt(np.mean(np.asarray(Y, float).std(axis=0) ** 2)))
        self.scale_ = np.where(moves, target / np.where(moves, std, 1), 0.0)
        return self

    def _raw(self, T: np.ndarray) -> np.ndarray:
        p = np.stack([similarity_params(t) for t in np.asarray(T, float)])
        return np.c_[np.log(p[:, 0]), p[:, 1], p[:, 2:] / self.unit_]

    def transform(self, T: np.ndarray) -> np.ndarray:
        """``(n, 4)`` pose coordinates of similarities ``(n, 2, 3)``."""
        return (self._raw(T) - self.mean_) * self.scale_

    def inverse_transform(self, P: np.ndarray) -> np.ndarray:
        """Similarities ``(n, 2, 3)`` of pose coordinates ``(n, 4)``."""
        safe = np.where(self.scale_ > 0, self.scale_, 1.0)
        raw = np.asarray(P, float) / safe + self.mean_
        raw[:, self.scale_ == 0] = self.mean_[self.scale_ == 0]
        return similarity_from_params(np.c_[np.exp(raw[:, 0]), raw[:, 1], raw[:, 2:] * self.unit_])
