"""Video textures on a trajectory: new behaviour by jumping between similar frames of the recording.

Schödl, Szeliski, Salesin & Essa (SIGGRAPH 2000) play a video and, at each frame ``i``, go on to
frame ``j`` with a probability that falls with how unlike frame ``i + 1`` frame ``j`` is, so a
jump looks like a continuation. Here the frames are the trajectory's appearance parameters, so
the result renders with the same AAM as our model's. What follows their paper, and what is ours:

- **Distance.** The squared distance of two frames, filtered over ``2 m`` frames around them
  with binomial weights (theirs: ``m = 2``, weights 1, 3, 3, 1), so that a jump also matches the
  motion: ``D'(i, j) = sum_k w_k |y_{i+k} - y_{j+k}|²`` (theirs filters the unsquared distance;
  the squared one is a Euclidean distance between stacked windows, which a k-d tree searches).
- **Pruning.** Each frame keeps its natural successor and at most :data:`N_CANDIDATES` jumps:
  the frames nearest to that successor, one per moment (a candidate within ``m`` frames of a
  nearer one, or of the successor, is left out: it would skip or repeat frames); of those it
  keeps the nearest, and any other whose cost is below ``σ``. Theirs keeps the local maxima of
  the transition probabilities above a threshold.
- **Future cost.** ``D''(i, j) = D'(i + 1, j) + α min_k D''(j, k)`` (their Q-learning, with
  ``p = 1`` on the squared distance), with ``α`` = :data:`ALPHA`, by value iteration on the
  pruned graph. The last frame of every sequence has no successor, so its cost is infinite, and
  frames nearing it jump away before they reach it: the walk never stalls.
- **Sampling.** ``P(i → j) ∝ exp(-D''(i, j) / σ)`` with ``σ`` the mean of ``D'(t, t + 1)``,
  one frame's motion (theirs: "a small multiple of the average distance").
"""

from __future__ import annotations

import os

import numpy as np

from ._checks import RequiresFit, as_trajectory, check_count, check_fps, position_in_sequence, sequence_lengths
from .behaviour.model import check_scale
from .errors import InputError
from .io import read_model, save_model

__all__ = ["VideoTextures", "window_features"]

#: Half the filter's window (their ``m``): the binomial weights span ``2 m`` frames.
WINDOW = 2
#: Jumps each frame keeps (besides its natural successor).
N_CANDIDATES = 8
#: The discount of the future cost: a dead end is felt some ``1 / (1 - α)`` = 200 frames ahead.
ALPHA = 0.995
#: The k-d tree's tolerance on the neighbours' distances.
QUERY_EPS = 1.0
#: Value-iteration sweeps at most (each carries the cost of a dead end one frame further back);
#: after 2000, ``α^2000 < 5e-5``.
MAX_SWEEPS = 2000


def window_features(Y: np.ndarray, lengths: np.ndarray, m: int = WINDOW) -> np.ndarray:
    """Each frame's window of ``2 m`` frames (``t - m .. t + m - 1``, repeated at its sequence's
    ends), weighted by the square roots of the binomial weights: ``(n_frames, 2 m d)``, whose
    squared Euclidean distances are the filtered squared frame distances ``D'``."""
    from scipy.special import comb

    weights = comb(2 * m - 1, np.arange(2 * m)) / 2 ** (2 * m - 1)
    starts = np.repeat(np.cumsum(lengths) - lengths, lengths)
    ends = starts + np.repeat(lengths, lengths) - 1
    t = np.arange(len(Y))
    return np.hstack([np.sqrt(w) * Y[np.clip(t + k, starts, ends)] for w, k in zip(weights, range(-m, m))])


class VideoTextures(RequiresFit):
    """Schödl et al.'s video textures on a trajectory of parameters, as a generator.

    Attributes
    ----------
    frames_ : (n_frames, d) ndarray
        The training trajectory, which every generated frame copies.
    next_ : (n_frames, 1 + N_CANDIDATES) int ndarray
        Each frame's candidates: its natural successor first (or itself, at a sequence's end,
        with probability 0), then its jumps (a left-out one with probability 0).
    probabilities_ : (n_frames, 1 + N_CANDIDATES) ndarray
        ``P(i → next_[i, k])``; rows sum to 1 (0 for a sequence's last frame, never reached).
    sigma_ : float
        The temperature, the mean filtered squared distance of consecutive frames.
    fps_ : float

    Examples
    --------
    >>> import numpy as np
    >>> from replicate.video_textures import VideoTextures
    >>> t = np.arange(500) / 25
    >>> Y = np.c_[np.sin(2 * t), np.cos(2 * t)]
    >>> X, source = VideoTextures().fit(Y, fps=25).sample(2000, rng=0)
    >>> X.shape, bool(np.array_equal(X, Y[source])), int(source.max()) < 499
    ((2000, 2), True, True)
    """

    _fit_call = "fit(Y, fps)"
    #: ``sample``'s states are the indices of the training frames it copies.
    copies_frames = True

    def fit(self, Y, fps: float, lengths=None) -> "VideoTextures":
        """Build the pruned transition graph of ``Y``, ``(n_frames, d)`` (several sequences
        concatenated, with ``lengths``: no jump is a sequence's own step to the next); returns self."""
        Y = as_trajectory(Y, min_frames=2)
        lengths = sequence_lengths(lengths, len(Y), min_length=2)
        self.fps_ = check_fps(fps)
        check_scale(Y)
        n = len(Y)
        if n < N_CANDIDATES + 4 * WINDOW + 2:
            raise InputError(f"Y has {n} frames; video textures need at least {N_CANDIDATES + 4 * WINDOW + 2} "
                             f"({N_CANDIDATES} jumps a frame, none within {WINDOW} frames of the successor)")
        last = position_in_sequence(lengths) == np.repeat(lengths, lengths) - 1
        successor = np.where(last, np.arange(n), np.arange(n) + 1)
        features = window_features(Y, lengths)
        jumps, cost = _jumps(features, successor)
        # the temperature: one frame's motion, so a jump that mismatches by as much as the
        # trajectory moves in a frame is e^-1 times as likely as following the recording; jumps
        # beyond it are visible and left out, but for each frame's nearest, the way out of a dead end
        motion = ((features[successor] - features) ** 2).sum(axis=1)[~last]
        self.sigma_ = float(motion.mean())
        cost[:, 1:][cost[:, 1:] > self.sigma_] = np.inf
        self.next_ = np.column_stack([successor, jumps])
        costs = np.column_stack([np.zeros(n), cost])
        total = costs + ALPHA * _cost_to_go(costs, self.next_, last)[self.next_]
        total[last] = np.inf
        self.probabilities_ = _probabilities(total, self.sigma_, last)
        self.frames_ = Y
        return self

    def settings(self) -> dict:
        """What the fit chose from the data: ``sigma`` (the temperature), ``window`` (frames each
        side of a compared frame) and ``jumps_per_frame`` (the mean number of jumps kept)."""
        kept = self.probabilities_[:, 1:] > 0
        return {"sigma": self.sigma_, "window": WINDOW, "jumps_per_frame": float(kept.sum(axis=1).mean())}

    def is_stable(self) -> bool:
        """Always True: every generated frame is a training frame."""
        return True

    def sample(self, n_frames: int, rng=None) -> tuple[np.ndarray, np.ndarray]:
        """A walk of ``n_frames`` from the first frame: ``(n_frames, d)`` copied frames and the
        frame each copies ``(n_frames,)`` (the generator's states)."""
        n_frames = check_count(n_frames, "n_frames")
        rng = np.random.default_rng(rng)
        cumulative = np.cumsum(self.probabilities_, axis=1)
        u = rng.random(n_frames)
        source = np.empty(n_frames, int)
        frame = 0
        for t in range(n_frames):
            source[t] = frame
            choice = min(int(np.searchsorted(cumulative[frame], u[t] * cumulative[frame, -1], side="right")),
                         self.next_.shape[1] - 1)
            frame = int(self.next_[frame, choice])
        return self.frames_[source], source

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (:func:`replicate.io.save_model`); returns its path."""
        return save_model(path, "VideoTextures", {"frames": self.frames_, "next": self.next_,
                                                  "probabilities": self.probabilities_},
                          {"sigma": self.sigma_, "fps": self.fps_})

    @classmethod
    def load(cls, path: str | os.PathLike) -> "VideoTextures":
        """Load a generator written by :meth:`save`."""
        def rebuild(arrays, meta):
            model = cls()
            model.frames_, model.next_, model.probabilities_ = arrays["frames"], arrays["next"], arrays["probabilities"]
            model.sigma_, model.fps_ = float(meta["sigma"]), float(meta["fps"])
            n = len(model.frames_)
            if model.next_.shape != model.probabilities_.shape or len(model.next_) != n or \
                    model.next_.min() < 0 or model.next_.max() >= n:
                raise InputError(f"{path}: its transition graph does not match its {n} frames")
            return model
        return read_model(path, "VideoTextures", rebuild)

    def __repr__(self) -> str:
        return "VideoTextures()"


def _jumps(features: np.ndarray, successor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's :data:`N_CANDIDATES` jumps, nearest first: the frames whose windows lie
    nearest to its successor's, one per moment, and their costs (filtered squared distances;
    inf where fewer moments were found), ``(n_frames, N_CANDIDATES)`` each."""
    k = min(len(features), 3 * N_CANDIDATES + 2 * WINDOW + 2)
    # approximate neighbours (within a factor 1 + QUERY_EPS of the exact distance): in the
    # dialog's 120 window dimensions an exact search took 12 s, this 2.5 s, its mean cost 0.1% above
    from scipy.spatial import cKDTree

    dist, idx = cKDTree(features).query(features[successor], k=k, eps=QUERY_EPS)
    order = np.argsort(dist, axis=1, kind="stable")
    dist, idx = np.take_along_axis(dist, order, 1), np.take_along_axis(idx, order, 1)
    # one jump per moment: a candidate within the window of a nearer one (or of the successor)
    # would skip or repeat frames of the same moment, speeding or slowing its motion
    close = np.abs(idx[:, :, None] - idx[:, None, :]) <= WINDOW          # (n, k, k)
    shadowed = np.tril(close, k=-1).any(axis=2) | (np.abs(idx - successor[:, None]) <= WINDOW)
    cost = np.where(shadowed, np.inf, dist ** 2)
    keep = np.argsort(cost, axis=1, kind="stable")[:, :N_CANDIDATES]
    return np.take_along_axis(idx, keep, 1), np.take_along_axis(cost, keep, 1)


def _cost_to_go(costs: np.ndarray, candidates: np.ndarray, last: np.ndarray) -> np.ndarray:
    """The future cost of each frame, ``min_k (cost(i, k) + α cost_to_go(k))`` over its
    candidates, by value iteration from 0, a sequence's last frame a dead end (inf): ``(n_frames,)``."""
    to_go = np.where(last, np.inf, 0.0)
    for _ in range(MAX_SWEEPS):
        new = np.where(last, np.inf, (costs + ALPHA * to_go[candidates]).min(axis=1))
        if np.array_equal(new, to_go):
            break
        to_go = new
    return to_go


def _probabilities(total: np.ndarray, sigma: float, last: np.ndarray) -> np.ndarray:
    """``exp(-total / sigma)`` normalised in each row, 0 where ``total`` is infinite (the rows of
    ``last``, a sequence's last frames, stay 0)."""
    finite = np.isfinite(total)
    low = np.where(finite, total, np.inf).min(axis=1, keepdims=True)
    low[~np.isfinite(low)] = 0.0
    weights = np.exp(-(np.where(finite, total, low) - low) / sigma) * finite
    sums = weights.sum(axis=1, keepdims=True)
    if (sums[~last] == 0).any():
        raise InputError("every way on from some frames leads to a sequence's end; pass longer sequences")
    return np.divide(weights, sums, out=np.zeros_like(weights), where=sums > 0)
