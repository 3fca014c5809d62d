"""Segmentation of a trajectory into sub-trajectories at high-density nodes.

The modes of the trajectory's point density are found by sample mean shift in its
nearest-neighbour form; every visit of the trajectory to a mode's basin gives one node, its frame
nearest the mode, and consecutive nodes bound the sub-trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._checks import as_trajectory
from ..errors import InputError
from ..measures import spread

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

__all__ = ["Segmentation", "mean_shift_modes", "find_nodes", "segment", "default_n_neighbours",
           "default_every"]

_TOL, _MAX_ITER, _MERGE_FRACTION = 1e-6, 200, 1.0    # defaults of mean_shift_modes

# a query of `chunk` points for n neighbours of d values holds chunk * n * d numbers: ~32 MB
_CHUNK_VALUES = 4_000_000


def _scale(Y: np.ndarray) -> float:
    """RMS distance of the points to their centroid (1 for a constant trajectory)."""
    return spread(Y) or 1.0


def _knn_mean(tree: cKDTree, Y: np.ndarray, x: np.ndarray, n: int) -> np.ndarray:
    """Mean of the ``n`` trajectory points nearest each row of ``x``, in memory-bounded chunks."""
    chunk = max(1, _CHUNK_VALUES // (n * Y.shape[1]))
    out = np.empty_like(x)
    for lo in range(0, len(x), chunk):
        _, idx = tree.query(x[lo:lo + chunk], k=n)
        out[lo:lo + chunk] = Y[idx.reshape(-1, n)].mean(axis=1)
    return out


def _shift(tree: cKDTree, Y: np.ndarray, x: np.ndarray, n: int, step_tol: float,
           max_iter: int) -> np.ndarray:
    """Run mean shift from every row of ``x`` at once; converged rows drop out."""
    active = np.arange(len(x))
    for _ in range(max_iter):
        new = _knn_mean(tree, Y, x[active], n)
        moved = np.linalg.norm(new - x[active], axis=1)
        x[active] = new
        active = active[moved >= step_tol]
        if not len(active):
            break
    return x


def _peaks(tree: cKDTree, Y: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's density rank and peak on the graph of ``n`` nearest neighbours.

    Rank 0 is the densest frame: the smallest distance to its ``n``-th nearest frame, ties
    broken by frame index. A frame's parent is the densest frame of its window (itself at a
    peak); following parents to the end leads to the frame's peak.
    """
    chunk = max(1, _CHUNK_VALUES // n)
    radius = np.empty(len(Y))
    window = np.empty((len(Y), n), np.int32)
    for lo in range(0, len(Y), chunk):
        d, idx = tree.query(Y[lo:lo + chunk], k=n)
        radius[lo:lo + chunk] = d.reshape(-1, n)[:, -1]
        window[lo:lo + chunk] = idx.reshape(-1, n)
    rank = np.empty(len(Y), int)
    rank[np.lexsort((np.arange(len(Y)), radius))] = np.arange(len(Y))
    peak = window[np.arange(len(Y)), rank[window].argmin(axis=1)]
    while True:                                # pointer jumping: rank falls along every path
        up = peak[peak]
        if np.array_equal(up, peak):
            return rank, peak
        peak = up


def _modes_and_basins(Y, n_neighbours, every, tol, max_iter, merge_fraction):
    """The work of :func:`mean_shift_modes`, also returning each frame's basin."""
    Y = as_trajectory(Y)
    n, every = int(n_neighbours), int(every)
    if not 1 <= n <= len(Y):
        raise InputError(f"n_neighbours={n_neighbours} must lie in [1, {len(Y)}] (the number of frames)")
    if every < 1:
        raise InputError(f"every={every} must be at least 1 (1 starts mean shift from every frame)")
    if not tol > 0 or int(max_iter) < 1 or not merge_fraction >= 0:
        raise InputError(f"tol={tol} must be positive, max_iter={max_iter} at least 1 and "
                         f"merge_fraction={merge_fraction} non-negative")
    from scipy.spatial import cKDTree

    tree = cKDTree(Y)
    step_tol, max_iter = tol * _scale(Y), int(max_iter)
    x = _shift(tree, Y, Y[::every].copy(), n, step_tol, max_iter)
    rank, peak = _peaks(tree, Y, n)
    _, window = tree.query(x, k=n)
    window = window.reshape(len(x), n)
    peaks = np.unique(peak[window[np.arange(len(x)), rank[window].argmin(axis=1)]])
    modes = _shift(tree, Y, Y[peaks].copy(), n, step_tol, max_iter)
    dist, _ = tree.query(modes, k=n)
    radius = dist.reshape(len(modes), n)[:, -1]
    # densest first: each unclaimed mode claims the unclaimed ones within its merge radius
    order = np.argsort(radius, kind="stable")
    modes, radius, peaks = modes[order], radius[order], peaks[order]
    mode_tree = cKDTree(modes)
    claim = np.full(len(modes), -1)
    keep = []
    for i in range(len(modes)):
        if claim[i] < 0:
            near = np.asarray(mode_tree.query_ball_point(modes[i], merge_fraction * radius[i]), int)
            claim[near[claim[near] < 0]] = len(keep)
            keep.append(i)
    peak_mode = np.full(len(Y), -1)
    peak_mode[peaks] = claim
    return modes[keep], radius[keep], peak_mode[peak]


def mean_shift_modes(Y, n_neighbours: int, every: int, tol: float = _TOL, max_iter: int = _MAX_ITER,
                     *, merge_fraction: float = _MERGE_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """Modes of the trajectory's point density by nearest-neighbour sample mean shift.

    From every ``every``-th trajectory point, the estimate is moved repeatedly to the mean of its
    ``n_neighbours`` nearest trajectory points (a flat kernel whose radius adapts to the local
    density) until it moves less than ``tol`` times the data scale. All starts move together,
    one k-d tree query per iteration; converged ones drop out.

    A flat kernel stops wherever its window's mean is its centre. On a trajectory this happens
    all along the sparse stretches between dense regions, where the window's set of points stops
    changing long before a density maximum is reached, and several times within one dense
    region. So each converged estimate is credited to the peak its window leads to: from the
    densest frame of its window (the smallest distance to its ``n``-th nearest frame), step to
    the densest frame of that frame's window, until a frame is the densest of its own window.
    Two such peak frames never lie in each other's windows. Estimates that reach the same peak
    are one mode, re-estimated by mean shift started at the peak frame; a mode closer than
    ``merge_fraction`` times a denser mode's radius is then merged into it.

    Parameters
    ----------
    Y : (n_frames, n_params) ndarray
        The trajectory.
    n_neighbours : int
        ``n``, the number of nearest points averaged (1 <= n <= n_frames).
    every : int
        ``m``: start from frames 0, m, 2m, ...
    tol : float
        Convergence threshold, relative to the RMS distance of the points to their centroid.
    max_iter : int
        Iteration cap; estimates still moving then (the flat kernel can, rarely, alternate
        between two neighbour sets) are kept where they are.
    merge_fraction : float
        Default 1: a kernel of radius r cannot resolve two maxima closer than r.

    Returns
    -------
    modes : (n_modes, n_params) ndarray
        By decreasing density (increasing radius). Each is a converged mean-shift estimate.
    radii : (n_modes,) ndarray
        Distance from each mode to its ``n_neighbours``-th nearest trajectory point: the kernel
        radius at convergence.

    References
    ----------
    Paper section 3.3; Comaniciu & Meer's sample mean shift.
    """
    modes, radii, _ = _modes_and_basins(Y, n_neighbours, every, tol, max_iter, merge_fraction)
    return modes, radii


def find_nodes(Y, modes, radii, *, basin=None, min_run: int = 3,
               min_gap: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Nodes: one per visit of the trajectory to a mode's basin.

    Each frame is in one mode's basin or in none. A *visit* is a run of consecutive frames in
    one basin, cleaned of jitter at the basin's edge: a stretch of runs (in a basin or in none)
    each shorter than ``min_run`` frames joins the runs on both sides if they are visits to the
    same mode, and is no visit otherwise. The visit's node is its frame nearest the mode (among
    its frames in the basin). Of two consecutive nodes fewer than ``min_gap`` frames apart, only the one
    nearer its mode (relative to the mode's radius) is kept, so every piece spans at least
    ``min_gap`` frame intervals (``min_gap + 1`` frames).

    Parameters
    ----------
    Y : (n_frames, n_params) ndarray
    modes : (n_modes, n_params) ndarray
    radii : (n_modes,) ndarray
        Kernel radius of each mode (from :func:`mean_shift_modes`).
    basin : (n_frames,) int ndarray, optional
        The mode whose basin holds each frame (-1 for none), as :func:`segment` finds it: the
        mode reached by climbing the density. If None, a frame is in a mode's basin when it lies
        within the mode's radius, and within several radii, in the one of smallest distance /
        radius. That disc holds only the mode's ``n`` nearest frames, so a trajectory wandering
        in a dense region larger than the disc leaves and re-enters it often.
    min_run : int
        Runs shorter than this, in frames, are jitter (>= 1; 1 keeps every run).
    min_gap : int
        Minimum number of frames from one node to the next (>= 1).

    Returns
    -------
    nodes : (n_nodes,) int ndarray
        Frame indices, strictly increasing. Frames before the first and after the last node
        belong to no sub-trajectory.
    node_modes : (n_nodes,) int ndarray
        Index into ``modes`` of the mode each node visits.

    References
    ----------
    Paper section 3.3 ("the trajectory points nearest to each local maxima are the nodes"),
    read as one node per visit to a mode (an open point of the paper; book/method.md, "Cutting the trajectory").
    """
    Y = as_trajectory(Y)
    modes = np.asarray(modes, dtype=float)
    radii = np.asarray(radii, dtype=float)
    if modes.ndim != 2 or modes.shape[1] != Y.shape[1] or len(modes) == 0:
        raise InputError(f"modes must be a non-empty (n_modes, {Y.shape[1]}) array, got shape {modes.shape}")
    if radii.shape != (len(modes),) or not (np.isfinite(radii).all() and (radii >= 0).all()):
        raise InputError(f"radii must be {len(modes)} finite non-negative numbers, one per mode")
    if int(min_run) < 1 or int(min_gap) < 1:
        raise InputError(f"min_run={min_run} and min_gap={min_gap} must be at least 1 frame")
    # a zero radius (a mode on repeated identical frames) still owns the frames at the mode
    r = np.maximum(radii, 1e-12 * _scale(Y))
    if basin is None:
        from scipy.spatial import cKDTree

        balls = cKDTree(Y).query_ball_point(modes, r)
        frames = np.concatenate([np.asarray(b, int) for b in balls])
        owner_of = np.repeat(np.arange(len(modes)), [len(b) for b in balls])
        rel = np.linalg.norm(Y[frames] - modes[owner_of], axis=1) / r[owner_of]
        order = np.lexsort((rel, frames))
        frames, owner_of = frames[order], owner_of[order]
        first = np.r_[True, frames[1:] != frames[:-1]]
        owner = np.full(len(Y), -1)
        owner[frames[first]] = owner_of[first]
    else:
        owner = np.asarray(basin)
        if owner.shape != (len(Y),) or owner.dtype.kind not in "iu" or not (
                (owner >= -1) & (owner < len(modes))).all():
            raise InputError(f"basin must hold {len(Y)} integers in [-1, {len(modes)}), one per frame")
    # jitter: a stretch of runs shorter than min_run joins the visits on both sides if they are
    # to the same mode, and no visit otherwise
    start = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    length = np.diff(np.r_[start, len(owner)])
    value = owner[start]
    long = length >= min_run
    index = np.arange(len(value))
    before = np.maximum.accumulate(np.where(long, index, -1))
    after = np.minimum.accumulate(np.where(long, index, len(value))[::-1])[::-1]
    inner = ~long & (before >= 0) & (after < len(value))
    joined = np.full(len(value), -1)
    joined[inner] = np.where(value[before[inner]] == value[after[inner]], value[before[inner]], -1)
    visit = np.repeat(np.where(long, value, joined), length)
    run = np.cumsum(np.r_[True, visit[1:] != visit[:-1]])
    cand = np.flatnonzero((visit >= 0) & (owner == visit))
    if not len(cand):
        return np.zeros(0, int), np.zeros(0, int)
    score = np.linalg.norm(Y[cand] - modes[visit[cand]], axis=1) / r[visit[cand]]
    order = np.lexsort((score, run[cand]))            # per visit, the frame nearest the mode first
    cand, score = cand[order], score[order]
    first = np.r_[True, run[cand][1:] != run[cand][:-1]]
    nodes, score = cand[first], score[first]
    # sequential by nature: whether a node survives depends on the survivor before it
    keep = [0]
    for i in range(1, len(nodes)):
        if nodes[i] - nodes[keep[-1]] >= min_gap:
            keep.append(i)
        elif score[i] < score[keep[-1]]:
            keep[-1] = i
    nodes = nodes[keep]
    return nodes, visit[nodes]


@dataclass(frozen=True, eq=False)
class Segmentation:
    """The result of :func:`segment`.

    Attributes
    ----------
    modes : (n_modes, n_params) ndarray
    radii : (n_modes,) ndarray
    nodes : (n_nodes,) int ndarray
        Strictly increasing frame indices.
    node_modes : (n_nodes,) int ndarray
    basin : (n_frames,) int ndarray
        The mode whose basin holds each frame (-1 for none).
    n_neighbours, every : int
        The ``n`` and ``m`` used.
    min_run, min_gap : int
        The visit rules used (see :func:`find_nodes`).
    """

    modes: np.ndarray
    radii: np.ndarray
    nodes: np.ndarray
    node_modes: np.ndarray
    basin: np.ndarray
    n_neighbours: int
    every: int
    min_run: int = 3
    min_gap: int = 2

    def pieces(self) -> np.ndarray:
        """``(n_pieces, 2)`` int ndarray of inclusive (start, end) frames, node to next node."""
        return np.column_stack([self.nodes[:-1], self.nodes[1:]])


#: The smallest default ``n`` (:func:`default_n_neighbours`), and the factor :func:`segment` lowers
#: the default by where it finds fewer than 2 nodes.
MIN_NEIGHBOURS, NEIGHBOURS_STEP = 10, 0.8


def default_n_neighbours(n_frames: int) -> int:
    """``max(10, round(sqrt(n_frames)))``, capped at ``n_frames``; see :func:`segment`."""
    return int(min(n_frames, max(MIN_NEIGHBOURS, round(np.sqrt(n_frames)))))


def default_every(n_neighbours: int) -> int:
    """``max(1, floor(sqrt(n_neighbours)))``; see :func:`segment`."""
    return int(max(1, np.floor(np.sqrt(n_neighbours))))


def segment(Y, n_neighbours: int | None = None, every: int | None = None, *,
            min_run: int = 3, min_gap: int = 2) -> Segmentation:
    """Split a trajectory at the nodes where it visits its density modes.

    Modes come from :func:`mean_shift_modes`; each frame's basin is the mode its density climb
    reaches (frames climbing to a peak no start reached are in none); the nodes come from
    :func:`find_nodes` with those basins.

    Parameters
    ----------
    Y : (n_frames, n_params) ndarray
        At least ``min_gap + 1`` frames (3 by default), room for two nodes.
    n_neighbours : int, optional
        ``n``. Default ``max(10, round(sqrt(n_frames)))`` (capped at ``n_frames``): the paper
        gives none. The window must reach beyond one pass of the trajectory, whose consecutive
        frames are close, to measure where passes *accumulate*, and stay smaller than a dense
        region, or it drags the mode out of it. ``sqrt(N)`` is the classic consistent choice
        for nearest-neighbour density estimates (``n`` grows while ``n / N`` shrinks) and gives
        18, 33 and 141 for the paper's 317, 1069 and 20000 frames. Larger ``n`` gives fewer
        modes and longer pieces. It does not depend on the number of parameters ``d``: the
        points lie along a curve whose passes, not the ambient dimension, set the local density.
        Where the default finds fewer than 2 nodes (a trajectory that stays in one dense region,
        such as a long calm stretch, and spreads thinly elsewhere: the stress video tracked with
        other arithmetic), it is lowered by :data:`NEIGHBOURS_STEP` at a time, down to
        :data:`MIN_NEIGHBOURS`, until it finds 2; the :class:`Segmentation` records the ``n``
        used. A given ``n_neighbours`` is used as it is.
    every : int, optional
        ``m``. Default ``max(1, floor(sqrt(n)))``: a start lies in every stretch of ``m``
        frames, far fewer than the ``n`` frames around a mode, so no mode is missed
        ("negligible effect", paper section 3.3), while the number of starts grows only as
        ``N**0.75``.
    min_run : int
        Default 3: a visit to a basin, or an absence from it, of fewer than 3 frames (0.12 s at
        25 fps) is jitter at its edge (see :func:`find_nodes`).
    min_gap : int
        Default 2: a piece has at least 3 frames (see :func:`find_nodes`).

    Returns
    -------
    Segmentation

    Raises
    ------
    ValueError
        If ``Y`` is too short, not finite, or fewer than 2 nodes are found.

    References
    ----------
    Paper section 3.3.
    """
    Y = as_trajectory(Y, min_frames=max(int(min_gap), 1) + 1)
    n = default_n_neighbours(len(Y)) if n_neighbours is None else int(n_neighbours)
    while True:
        m = default_every(n) if every is None else int(every)
        modes, radii, basin = _modes_and_basins(Y, n, m, _TOL, _MAX_ITER, _MERGE_FRACTION)
        nodes, node_modes = find_nodes(Y, modes, radii, basin=basin, min_run=min_run, min_gap=min_gap)
        if len(nodes) >= 2 or n_neighbours is not None or n <= MIN_NEIGHBOURS:
            break
        n = max(MIN_NEIGHBOURS, int(NEIGHBOURS_STEP * n))
    if len(nodes) < 2:
        raise InputError(f"segmentation found {len(nodes)} node(s) in {len(Y)} frames with "
                         f"n_neighbours={n}; at least 2 are needed: lower n_neighbours (more, "
                         "smaller modes) or pass a longer trajectory that revisits its modes")
    return Segmentation(modes, radii, nodes, node_modes, basin, n, m, int(min_run), int(min_gap))
