"""Tracking a face through a video with an appearance model (paper §3.2).

Frame 0 starts from its annotation; each later frame starts from the previous result. After each
fit the grey-level error against the model decides failure, by a threshold learned from the
training residuals; on failure a global search tries several starts over position, scale and
rotation and keeps the best.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from .._checks import check_fitted
from ..procrustes import compose_similarity, similarity_params
from .fitter import AAMFitter, FitResult
from ..errors import InputError

__all__ = ["AAMTracker", "TrackResult"]


@dataclass
class TrackResult:
    """Per-frame results of tracking a video.

    Attributes
    ----------
    c : (n_frames, n_params) ndarray
        The appearance trajectory ``Y``.
    T : (n_frames, 2, 3) ndarray
        Similarity (model frame to image) per frame.
    shapes : (n_frames, n_points, 2) ndarray
        Tracked landmarks, (x, y) pixels.
    errors : (n_frames,) ndarray
        Final grey-level error per frame.
    global_search : (n_frames,) bool ndarray
        Whether a global search ran for the frame (its first fit failed).
    lost : (n_frames,) bool ndarray
        Whether the frame's final error is still above the failure threshold.
    n_iterations : (n_frames,) int ndarray
    gain, offset : (n_frames,) ndarray
        Texture normalisation per frame.
    """

    c: np.ndarray
    T: np.ndarray
    shapes: np.ndarray
    errors: np.ndarray
    global_search: np.ndarray
    lost: np.ndarray
    n_iterations: np.ndarray
    gain: np.ndarray
    offset: np.ndarray

    @classmethod
    def concatenate(cls, parts: list["TrackResult"]) -> "TrackResult":
        """Frames of several results in order, as one result."""
        return cls(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__})

    def reversed(self) -> "TrackResult":
        """The frames in reverse order."""
        return TrackResult(**{f: getattr(self, f)[::-1] for f in self.__dataclass_fields__})

    @property
    def pose(self) -> np.ndarray:
        """``(n_frames, 4)``: scale, rotation (degrees), tx, ty of each frame's similarity."""
        return np.stack([similarity_params(T) for T in self.T])


class AAMTracker:
    """Run an :class:`AAMFitter` frame after frame, with failure detection and global search.

    Parameters
    ----------
    fitter : AAMFitter
        A trained fitter.
    threshold : float, optional
        Error above which a fit has failed. By default it is learned from the training
        residuals: the geometric mean of the 95th percentile of the training frames' errors at
        their annotations and the median error of the same frames with the face misplaced by
        5% of its width (:attr:`AAMFitter.displaced_errors_`), halfway between a good fit and
        a failed one on a log scale.
    shifts : sequence of float
        Offsets of the global search starts, as fractions of the face width, in x and in y.
    scales : sequence of float
        Relative scales of the starts.
    rotations : sequence of float
        Rotations of the starts, in degrees.
    coarse_iterations : int
        Iterations from each start before the best few are refined.
    detector : bool
        Also start from the faces that OpenCV's frontal-face cascade finds in the frame, so that
        a face lost far from its last position (beyond the shifts) can be found again (faces
        narrower than :data:`MIN_FACE` of the last fit's are not looked for).

    Examples
    --------
    A star of 8 points, a little deformed in every frame, drifting right; the model is built
    from every other frame.

    >>> import cv2
    >>> import numpy as np
    >>> from replicate.aam import AAM, AAMFitter, AAMTracker
    >>> rng = np.random.default_rng(1)
    >>> star = np.array([[0, -12], [4, -4], [12, 0], [4, 4], [0, 12], [-4, 4], [-12, 0], [-4, -4]], float)
    >>> path = np.c_[30 + np.arange(10), 30 + 2 * np.sin(np.arange(10) / 3)]
    >>> shapes = np.array([star * (1 + 0.1 * rng.standard_normal((8, 1))) + p for p in path])
    >>> frames = [cv2.GaussianBlur(cv2.fillPoly(np.full((60, 70), 30, np.uint8), [s.round().astype(np.int32)],
    ...                                         220), (5, 5), 2) for s in shapes]
    >>> fitter = AAMFitter(AAM(n_pixels=300).fit(frames[::2], shapes[::2])).train(frames[::2], shapes[::2])
    >>> result = AAMTracker(fitter, detector=False).track(frames, shapes[0], progress=False)
    >>> result.c.shape, bool(np.abs(result.shapes - shapes).max() < 3)
    ((10, 4), True)
    """

    #: The cascade looks for faces at least this share of the width of the face it is to find
    #: again (its box's, 0.78 of it the landmarks'): most of its work is in its smallest windows
    #: (at 720x576, with a face 250 pixels wide, 100 ms of CPU a frame for every size, 20 ms from 125 up),
    #: and a face half as wide is another face or none. On the real and synthetic clips every
    #: global search found the same faces with this bound as without it.
    MIN_FACE = 0.5
    #: A frame's first search runs on a window around the last fit's landmarks, this share of
    #: their box's larger side beyond it on every side: preparing the whole frame (grey, blur)
    #: costs more than the search. A search that samples outside it runs again on the whole
    #: frame, with the same result as if it had been there from the start (at 0.1, 114 of the
    #: synthetic expressions clip's 1069 frames did; at 0.15 none of it, the real clips' or V1's).
    WINDOW_MARGIN = 0.15

    def __init__(self, fitter: AAMFitter, threshold: float | None = None,
                 shifts=(-0.3, -0.15, 0.0, 0.15, 0.3), scales=(0.9, 1.0, 1.1), rotations=(-12.0, 0.0, 12.0),
                 coarse_iterations: int = 3, detector: bool = True):
        check_fitted(fitter, "update_", "train(images, shapes)")
        self.fitter = fitter
        self.threshold = threshold if threshold is not None else float(np.sqrt(
            np.percentile(fitter.training_errors_, 95) * np.median(fitter.displaced_errors_)))
        self.shifts, self.scales, self.rotations = shifts, scales, rotations
        self.coarse_iterations = coarse_iterations
        self.detector = detector
        self._cascade = None

    def _starts(self, T: np.ndarray) -> list[np.ndarray]:
        """Similarities around ``T``: every shift at the same scale and angle, and every scale and
        rotation at the same position (turned about the face centre)."""
        model = self.fitter.model
        width = np.ptp(model.mean_shape_[:, 0]) * np.hypot(T[0, 0], T[1, 0])
        starts = []
        for dx in self.shifts:
            for dy in self.shifts:
                start = T.copy()
                start[:, 2] += (dx * width, dy * width)
                starts.append(start)
        for s in self.scales:
            for a in np.radians(self.rotations):
                if s != 1.0 or a != 0.0:
                    turn = np.array([[s * np.cos(a), -s * np.sin(a), 0], [s * np.sin(a), s * np.cos(a), 0]])
                    starts.append(compose_similarity(T, turn))
        return starts

    def _detected_starts(self, grey: np.ndarray, T: np.ndarray) -> list[np.ndarray]:
        """Similarities placing the mean shape on the (at most two) largest detected faces at
        least :data:`MIN_FACE` times as wide as the face placed by ``T``."""
        import cv2

        if self._cascade is None:
            self._cascade = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")
        if self._cascade.empty():
            return []
        mean = self.fitter.model.mean_shape_
        lo, hi = mean.min(axis=0), mean.max(axis=0)
        smallest = int(self.MIN_FACE * (hi[0] - lo[0]) * np.hypot(T[0, 0], T[1, 0]) / 0.78)
        faces = self._cascade.detectMultiScale(np.clip(grey, 0, 255).astype(np.uint8), 1.1, 4,
                                               minSize=(smallest, smallest))
        starts = []
        for x, y, w, h in sorted(faces, key=lambda b: -b[2] * b[3])[:2]:
            # the cascade's box spans the brows to the chin: landmarks fill about its middle
            # 78% across and its lower 70%
            for k in (0.9, 1.0, 1.1):
                s = k * 0.78 * w / (hi[0] - lo[0])
                centre = np.array([x + 0.5 * w, y + 0.62 * h])
                starts.append(np.c_[s * np.eye(2), centre - s * (lo + hi) / 2])
        return starts

    def global_search(self, grey: np.ndarray, c: np.ndarray, T: np.ndarray, keep: int = 3) -> FitResult:
        """Best fit over starts around ``T`` and on detected faces (from the appearance ``c``): a
        few iterations from each, then full searches from the ``keep`` best."""
        f = self.fitter
        starts = self._starts(T) + (self._detected_starts(grey, T) if self.detector else [])
        coarse = sorted((f.search(grey, c, T0, self.coarse_iterations) for T0 in starts),
                        key=lambda r: r.error)
        return min((f.search(grey, r.c, r.T) for r in coarse[:keep]), key=lambda r: r.error)

    def track(self, frames: Iterable[np.ndarray], first_shape: np.ndarray, n_frames: int | None = None,
              progress: bool = True) -> TrackResult:
        """Track a face through ``frames``.

        Parameters
        ----------
        frames : iterable of (height, width[, 3]) ndarray
            The video, from its first frame (e.g. a :class:`replicate.video.VideoReader`).
        first_shape : (n_points, 2) ndarray
            The landmarks of the first frame (its annotation), (x, y) pixels.
        n_frames : int, optional
            Length, for the progress bar.
        progress : bool
            Show a progress bar.

        Returns
        -------
        TrackResult
        """
        from tqdm import tqdm

        out: dict[str, list] = {k: [] for k in ("c", "T", "shapes", "errors", "global_search",
                                                "lost", "n_iterations", "gain", "offset")}
        # the bar closes (ends its line) however the loop ends, a signal included
        with tqdm(frames, total=n_frames, desc="tracking", unit="frame", disable=not progress) as bar:
            for i, frame in enumerate(bar):
                self._track_frame(i, frame, first_shape, out)
        if not out["c"]:
            raise InputError("the video has no frames to track")
        return TrackResult(**{k: np.array(v) for k, v in out.items()})

    def track_from(self, reader, start: int, start_shape: np.ndarray, progress: bool = True) -> TrackResult:
        """Track every frame of a video from an annotated frame that need not be its first.

        Frames ``start`` to the end are tracked forwards from ``start_shape``; the frames before
        ``start``, if any, backwards from the first tracked frame's fit, and put back in order.

        Parameters
        ----------
        reader : VideoReader
            The video (its length, and random access for the frames before ``start``).
        start : int
            The annotated frame tracking starts from.
        start_shape : (n_points, 2) ndarray
            Its landmarks, (x, y) pixels.
        progress : bool
            Show a progress bar (for the forward pass).

        Returns
        -------
        TrackResult
            One row per frame of the video, frame 0 first.
        """
        result = self.track(itertools.islice(reader, start, None), start_shape, n_frames=len(reader) - start,
                            progress=progress)
        if start > 0:
            before = self.track(reader.read(range(start - 1, -1, -1)), result.shapes[0], progress=False)
            result = TrackResult.concatenate([before.reversed(), result])
        return result

    def _window(self, shape: np.ndarray, size: tuple[int, int]) -> tuple[int, int, int, int] | None:
        """The box ``(x0, y0, x1, y1)`` of a frame of ``size`` ``(width, height)`` around the
        landmarks ``shape`` ``(n_points, 2)`` with :data:`WINDOW_MARGIN`; None if it is empty."""
        lo, hi = shape.min(axis=0), shape.max(axis=0)
        pad = self.WINDOW_MARGIN * (hi - lo).max() + 2        # + 2: the bilinear samples' neighbours
        x0, y0 = np.maximum(np.floor(lo - pad), 0).astype(int)
        x1, y1 = np.minimum(np.ceil(hi + pad), size).astype(int)
        return (int(x0), int(y0), int(x1), int(y1)) if x1 > x0 and y1 > y0 else None

    def _track_frame(self, i: int, frame: np.ndarray, first_shape: np.ndarray, out: dict) -> None:
        """Fit frame ``i`` from the previous result in ``out`` (frame 0 from ``first_shape``),
        searching globally when the fit fails, and append to ``out``."""
        model, f = self.fitter.model, self.fitter
        grey = result = None
        if i == 0:
            grey = model.prepare(frame)
            enc = model.encode(grey, first_shape, prepared=True)
            c, T = enc["c"], enc["T"]
        else:
            c, T = out["c"][-1], out["T"][-1]
            box = self._window(out["shapes"][-1], (frame.shape[1], frame.shape[0]))
            if box is not None:
                result = f.search(model.prepare_window(frame, box), c, T, origin=box[:2])
        if result is None:
            grey = model.prepare(frame) if grey is None else grey
            result = f.search(grey, c, T)
        searched = result.error > self.threshold
        if searched:
            grey = model.prepare(frame) if grey is None else grey
            best = self.global_search(grey, c, T)
            if best.error < result.error:
                result = best
        for key, value in (("c", result.c), ("T", result.T), ("shapes", result.shape), ("errors", result.error),
                           ("global_search", searched), ("lost", result.error > self.threshold),
                           ("n_iterations", result.n_iterations),
                           ("gain", result.gain), ("offset", result.offset)):
            out[key].append(value)
