"""The model of facial behaviour: learning (paper sections 3.3-3.5) and generation (section 3.6)."""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from ..errors import InputError
from ..io import read_model, save_model
from .groups import GroupModel, split_vector
from .grouping import GroupingResult, group_subtrajectories
from .segmentation import Segmentation, segment
from .subtrajectory import extract_subtrajectories, piece_to_frames
from .vlmm import VLMM

__all__ = ["BehaviourModel"]

_KIND = "BehaviourModel"


def _check_input(Y, fps, lengths) -> tuple[np.ndarray, float, np.ndarray]:
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] == 0:
        raise InputError(f"Y must be an (n_frames, n_params) array with n_params >= 1, got shape "
                         f"{Y.shape}; pass one row of appearance parameters per frame")
    if not np.isfinite(Y).all():
        raise InputError("Y contains NaN or infinity; drop or interpolate the bad frames first")
    if not (np.isscalar(fps) and np.isfinite(fps) and fps > 0):
        raise InputError(f"fps={fps!r} must be a positive number of frames per second (25 in the paper)")
    if lengths is None:
        lengths = np.array([len(Y)])
    lengths = np.asarray(lengths)
    if lengths.ndim != 1 or len(lengths) == 0 or not np.issubdtype(lengths.dtype, np.integer) \
            or (lengths < 1).any() or lengths.sum() != len(Y):
        raise InputError(f"lengths must be positive integers summing to the {len(Y)} frames of Y, "
                         f"got {np.asarray(lengths).tolist()}")
    return Y, float(fps), lengths.astype(int)


def _plain(settings: dict) -> dict:
    """``settings`` with numpy scalars turned into the Python values JSON can hold."""
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in settings.items()}


class BehaviourModel:
    """Bettinger & Cootes' model of behaviour: sub-trajectory groups sequenced by a VLMM.

    ``fit`` segments the trajectory at the nodes where it passes its density modes, resamples
    each node-to-node piece as a ``[s; δ]`` vector, groups the pieces by the variance of their
    points, models each group by PCA with Gaussian parameters, and learns the sequence of
    group labels with a variable length Markov model. ``sample`` runs this backwards.

    Parameters
    ----------
    n_groups : int, default 12
        ``K``, the number of sub-trajectory groups (the VLMM's alphabet). The paper gives no
        value; 12 leaves each group of a 20000-frame video (about a thousand pieces) enough
        members for its PCA while keeping the VLMM's alphabet small for its counts. Must not
        exceed the number of pieces found.
    n_neighbours, every : int, optional
        Mean shift's ``n`` and ``m``; defaults as in :func:`replicate.behaviour.segmentation.segment`.
    n_samples : int, default 50
        Points per resampled piece (the thesis' 50).
    time_weight : float, default 1.0
        Multiplies the timings (seconds) in the group vectors; see
        :meth:`replicate.behaviour.subtrajectory.SubTrajectories.vectors`.
    group_components : int or float, default 0.95
        Modes kept by each group's PCA (see :class:`replicate.behaviour.groups.GroupModel`).
    max_depth, p_min, epsilon, divergence, gamma_min :
        The VLMM's ``L``, ``P_min``, ``ε``, ``D`` and ``γ_min``; defaults and their reasons in
        :class:`replicate.behaviour.vlmm.VLMM` (4, 0.01, 0.01, "matusita", 0).

    Attributes
    ----------
    segmentation_ : Segmentation
        Modes and nodes of the training trajectory.
    pieces_ : (n_pieces, 2) int ndarray
        Inclusive (start, end) frames of the pieces used: node to next node, without those that
        straddle a boundary between the sequences given by ``lengths``.
    labels_ : (n_pieces,) int ndarray
        Group of each piece, in ``[0, n_groups)``.
    label_lengths_ : (n_runs,) int ndarray
        Lengths of the runs of consecutive pieces (no gap between one's end and the next's
        start), the label sequences the VLMM learned from.
    grouping_ : GroupingResult
    groups_ : list of GroupModel
        One per group, fitted on its members' ``[s; δ]`` vectors.
    vlmm_ : VLMM
    fps_ : float
    d_ : int
        Number of parameters per frame.

    References
    ----------
    F. Bettinger and T. F. Cootes, "A model of facial behaviour", FG 2004, sections 3.3-3.6.
    D. Ron, Y. Singer and N. Tishby, "The power of amnesia", Machine Learning 25, 1996.
    """

    def __init__(self, n_groups: int = 12, n_neighbours: int | None = None, every: int | None = None,
                 n_samples: int = 50, time_weight: float = 1.0, group_components: int | float = 0.95,
                 max_depth: int = 4, p_min: float = 0.01, epsilon: float = 0.01,
                 divergence: str = "matusita", gamma_min: float = 0.0):
        self.n_groups = n_groups
        self.n_neighbours = n_neighbours
        self.every = every
        self.n_samples = n_samples
        self.time_weight = time_weight
        self.group_components = group_components
        self.max_depth = max_depth
        self.p_min = p_min
        self.epsilon = epsilon
        self.divergence = divergence
        self.gamma_min = gamma_min

    def get_params(self) -> dict:
        """The constructor's settings, as a dict."""
        return {k: getattr(self, k) for k in (
            "n_groups", "n_neighbours", "every", "n_samples", "time_weight", "group_components",
            "max_depth", "p_min", "epsilon", "divergence", "gamma_min")}

    def fit(self, Y, fps: float, lengths=None) -> "BehaviourModel":
        """Learn the model from a trajectory.

        Parameters
        ----------
        Y : (n_frames, n_params) ndarray
            Appearance parameters, one row per frame; several sequences concatenated if
            ``lengths`` is given.
        fps : float
            Frames per second.
        lengths : (n_sequences,) int ndarray, optional
            Frames in each sequence; no piece and no VLMM context crosses a boundary.

        Returns
        -------
        self

        Raises
        ------
        ValueError
            For NaN in ``Y``, no parameters, ``fps <= 0``, too few frames, or more groups than
            pieces.
        """
        Y, fps, lengths = _check_input(Y, fps, lengths)
        K = int(self.n_groups)
        if K < 1:
            raise InputError(f"n_groups={self.n_groups} must be at least 1")
        # K pieces need K + 1 nodes on distinct frames
        if len(Y) < K + 1:
            raise InputError(f"Y has {len(Y)} frames; at least n_groups + 1 = {K + 1} are needed "
                             "(one more node than pieces); pass a longer trajectory or lower n_groups")
        seg = segment(Y, self.n_neighbours, self.every)
        seq = np.repeat(np.arange(len(lengths)), lengths)
        pieces = seg.pieces()
        pieces = pieces[seq[pieces[:, 0]] == seq[pieces[:, 1]]]
        if len(pieces) < K:
            raise InputError(f"n_groups={K} exceeds the {len(pieces)} sub-trajectories found in "
                             f"{len(Y)} frames; lower n_groups to at most {len(pieces)}, lower "
                             "n_neighbours (more nodes), or pass a longer trajectory")
        sub = extract_subtrajectories(Y, pieces, fps, self.n_samples)
        grouping = group_subtrajectories(sub.s.reshape(len(pieces), -1), K)
        vectors = sub.vectors(self.time_weight)
        groups = [GroupModel(self.group_components).fit(vectors[grouping.labels == k]) for k in range(K)]
        # a run of labels ends where the next piece does not start at this one's end node
        breaks = np.flatnonzero(pieces[1:, 0] != pieces[:-1, 1]) + 1
        label_lengths = np.diff(np.r_[0, breaks, len(pieces)])
        vlmm = VLMM(self.max_depth, self.p_min, self.epsilon, self.divergence,
                    self.gamma_min).fit(grouping.labels, label_lengths, n_labels=K)
        self.segmentation_, self.pieces_, self.grouping_ = seg, pieces, grouping
        self.labels_, self.label_lengths_ = grouping.labels, label_lengths
        self.groups_, self.vlmm_ = groups, vlmm
        self.fps_, self.d_ = fps, Y.shape[1]
        return self

    def sample(self, n_frames: int, rng=None, residuals: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Generate a new trajectory.

        Each step draws a group label from the VLMM given the labels so far (the first from its
        root), draws a ``[s; δ]`` vector from that group, and resamples it at frame times. With
        ``residuals``, the linear residual model adds ``w_i·e`` to frame ``i`` of the new piece,
        where ``e`` is the previous piece's last point minus the new piece's first point and
        ``w_i`` falls linearly in time from 1 at the first frame to 0 at the last: the piece
        starts where the previous one ended and keeps its own end. Consecutive pieces share
        their junction frame; the previous piece's copy is dropped, so without residuals the
        trajectory jumps there (the paper's Figure 4(b)).

        Parameters
        ----------
        n_frames : int
            Length of the trajectory.
        rng : None, int or numpy.random.Generator
        residuals : bool
            Apply the linear residual model.

        Returns
        -------
        Y : (n_frames, n_params) ndarray
        labels : (n_frames,) int ndarray
            Group of the piece each frame belongs to.

        References
        ----------
        Bettinger & Cootes (2004), section 3.6; METHOD section 7.
        """
        if int(n_frames) != n_frames or n_frames < 0:
            raise InputError(f"n_frames={n_frames} must be a non-negative integer")
        rng = np.random.default_rng(rng)
        n_frames, d = int(n_frames), self.d_
        frames, labels, history = [], [], []
        total, end = 0, None
        while total < n_frames:
            k = self.vlmm_.next_label(history, rng)
            history.append(k)
            s, delta = split_vector(self.groups_[k].sample(rng=rng), d, self.n_samples, self.time_weight)
            piece = piece_to_frames(s, delta, self.fps_)
            if residuals and end is not None:
                piece = piece + np.linspace(1.0, 0.0, len(piece))[:, None] * (end - piece[0])
            end = piece[-1]
            frames.append(piece[:-1])
            labels.append(np.full(len(piece) - 1, k))
            total += len(piece) - 1
        if not frames:
            return np.zeros((0, d)), np.zeros(0, int)
        return np.concatenate(frames)[:n_frames], np.concatenate(labels)[:n_frames]

    def save(self, path: str | os.PathLike):
        """Save as one ``path.npz`` archive (segmentation, labels and every group's arrays, with the
        settings, frame rate and VLMM as its JSON entry) through :func:`replicate.io.save_model`;
        returns its path."""
        # the Segmentation's array fields go to the npz, its settings to the JSON
        seg = {f.name: getattr(self.segmentation_, f.name) for f in dataclasses.fields(self.segmentation_)}
        arrays = {f"seg_{k}": v for k, v in seg.items() if isinstance(v, np.ndarray)}
        arrays.update(pieces=self.pieces_, labels=self.labels_, label_lengths=self.label_lengths_,
                      merges=self.grouping_.merges, group_variances=self.grouping_.variances)
        for k, g in enumerate(self.groups_):
            arrays.update(g.to_arrays(f"group{k}_"))
        meta = {"params": _plain(self.get_params()), "fps": self.fps_, "d": self.d_,
                "segmentation": _plain({k: v for k, v in seg.items() if not isinstance(v, np.ndarray)}),
                "vlmm": self.vlmm_.to_dict()}
        return save_model(path, _KIND, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BehaviourModel":
        """Load a model written by :meth:`save`."""
        return read_model(path, _KIND, cls._from_arrays)

    @classmethod
    def _from_arrays(cls, arrays: dict, meta: dict) -> "BehaviourModel":
        model = cls(**meta["params"])
        model.segmentation_ = Segmentation(**{k[4:]: v for k, v in arrays.items() if k.startswith("seg_")},
                                           **meta["segmentation"])
        model.pieces_, model.labels_ = arrays["pieces"], arrays["labels"]
        model.label_lengths_ = arrays["label_lengths"]
        model.grouping_ = GroupingResult(arrays["labels"], arrays["merges"], arrays["group_variances"])
        model.groups_ = [GroupModel.from_arrays(arrays, f"group{k}_") for k in range(len(model.grouping_.variances))]
        model.vlmm_ = VLMM.from_dict(meta["vlmm"])
        model.fps_, model.d_ = float(meta["fps"]), int(meta["d"])
        return model
