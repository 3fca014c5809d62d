"""Segmentation of a trajectory into sub-trajectories at high-density nodes.

The modes of the trajectory's point density are found by sample mean shift in its
nearest-neighbour form; every pass of the trajectory through a mode's basin gives one node, and
consecutive nodes bound the sub-trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Segmentation", "mean_shift_modes", "find_nodes", "segment", "default_n_neighbours",
           "default_every"]

# Y[idx] holds chunk * n_neighbours * d numbers; this keeps it to ~32 MB
_CHUNK_VALUES = 4_000_000


def _check_trajectory(Y, name: str = "Y", min_frames: int = 1) -> np.ndarray:
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] == 0:
        raise ValueError(f"{name} must be an (n_frames, n_params) array with n_params >= 1, "
                         f"got shape {Y.shape}; pass one row of appearance parameters per frame")
    if len(Y) < min_frames:
        raise ValueError(f"{name} has {len(Y)} frames; at least {min_frames} are needed; "
                         "pass a longer trajectory")
    if not np.isfinite(Y).all():
        raise ValueError(f"{name} contains NaN or infinity; drop or interpolate the bad frames first")
    return Y


def _scale(Y: np.ndarray) -> float:
    """RMS distance of the points to their centroid (1 for a constant trajectory)."""
    s = float(np.sqrt(((Y - Y.mean(axis=0)) ** 2).sum(axis=1).mean()))
    return s if s > 0 else 1.0


def _knn_mean(tree: cKDTree, Y: np.ndarray, x: np.ndarray, n: int) -> np.ndarray:
    """Mean of the ``n`` trajectory points nearest each row of ``x``, in memory-bounded chunks."""
    chunk = max(1, _CHUNK_VALUES // (n * Y.shape[1]))
    out = np.empty_like(x)
    for lo in range(0, len(x), chunk):
        _, idx = tree.query(x[lo:lo + chunk], k=n)
        out[lo:lo + chunk] = Y[idx.reshape(-1, n)].mean(axis=1)
    return out


def mean_shift_modes(Y, n_neighbours: int, every: int, tol: float = 1e-6, max_iter: int = 200,
                     *, merge_fraction: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Modes of the trajectory's point density by nearest-neighbour sample mean shift.

    From every ``every``-th trajectory point, the estimate is moved repeatedly to the mean of its
    ``n_neighbours`` nearest trajectory points (a flat kernel whose radius adapts to the local
    density) until it moves less than ``tol`` times the data scale. All starts move together,
    one k-d tree query per iteration; converged ones drop out.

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
        A converged estimate closer than ``merge_fraction`` times a denser one's kernel radius
        joins that denser one's mode. Default 1: a flat window stops wherever the mean of its
        points is its centre, so sampling noise leaves many such fixed points around one
        density peak, and a kernel of radius r cannot resolve two maxima closer than r.

    Returns
    -------
    modes : (n_modes, n_params) ndarray
        By decreasing density (increasing radius). Each is a converged estimate (the densest of
        those merged into it), not an average of them, so it is a fixed point of mean shift.
    radii : (n_modes,) ndarray
        Distance from each mode to its ``n_neighbours``-th nearest trajectory point: the kernel
        radius at convergence.

    References
    ----------
    Paper section 3.3; Comaniciu & Meer's sample mean shift.
    """
    Y = _check_trajectory(Y)
    n, every = int(n_neighbours), int(every)
    if not 1 <= n <= len(Y):
        raise ValueError(f"n_neighbours={n_neighbours} must lie in [1, {len(Y)}] (the number of frames)")
    if every < 1:
        raise ValueError(f"every={every} must be at least 1 (1 starts mean shift from every frame)")
    if not tol > 0 or int(max_iter) < 1 or not merge_fraction >= 0:
        raise ValueError(f"tol={tol} must be positive, max_iter={max_iter} at least 1 and "
                         f"merge_fraction={merge_fraction} non-negative")
    tree = cKDTree(Y)
    step_tol = tol * _scale(Y)
    x = Y[::every].copy()
    active = np.arange(len(x))
    for _ in range(int(max_iter)):
        new = _knn_mean(tree, Y, x[active], n)
        moved = np.linalg.norm(new - x[active], axis=1)
        x[active] = new
        active = active[moved >= step_tol]
        if not len(active):
            break
    dist, _ = tree.query(x, k=n)
    radius = dist.reshape(len(x), n)[:, -1]
    # densest first: each unclaimed estimate becomes a mode and claims the unclaimed ones nearby
    est_tree = cKDTree(x)
    claimed = np.zeros(len(x), bool)
    keep = []
    for i in np.argsort(radius, kind="stable"):
        if claimed[i]:
            continue
        near = np.asarray(est_tree.query_ball_point(x[i], merge_fraction * radius[i]), int)
        claimed[near] = True
        keep.append(i)
    return x[keep], radius[keep]


def find_nodes(Y, modes, radii, *, bridge: int = 3,
               min_gap: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Nodes: one per visit of the trajectory to a mode's basin.

    A frame belongs to a mode's basin if it lies within the mode's radius; a frame within several
    radii belongs to the mode with the smallest distance / radius. A *visit* is a maximal run of
    consecutive frames belonging to the same mode, where runs of one mode separated by at most
    ``bridge`` frames belonging to no mode count as one visit: a trajectory jittering across the
    edge of a window would otherwise give a node at every crossing. The visit's node is its frame
    nearest the mode. Of two consecutive nodes fewer than ``min_gap`` frames apart (visits of
    adjacent basins that only touch), only the one nearer its mode relative to its radius is
    kept, so every piece spans at least ``min_gap`` frame intervals (``min_gap + 1`` frames).

    Parameters
    ----------
    Y : (n_frames, n_params) ndarray
    modes : (n_modes, n_params) ndarray
    radii : (n_modes,) ndarray
        Basin radius of each mode (from :func:`mean_shift_modes`).
    bridge : int
        Longest excursion out of a basin, in frames, that does not end the visit (>= 0; 0 ends
        a visit at every exit).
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
    read as one node per pass through a mode (METHOD section 3, open point).
    """
    Y = _check_trajectory(Y)
    modes = np.asarray(modes, dtype=float)
    radii = np.asarray(radii, dtype=float)
    if modes.ndim != 2 or modes.shape[1] != Y.shape[1] or len(modes) == 0:
        raise ValueError(f"modes must be a non-empty (n_modes, {Y.shape[1]}) array, got shape {modes.shape}")
    if radii.shape != (len(modes),) or not (np.isfinite(radii).all() and (radii >= 0).all()):
        raise ValueError(f"radii must be {len(modes)} finite non-negative numbers, one per mode")
    if int(bridge) < 0 or int(min_gap) < 1:
        raise ValueError(f"bridge={bridge} must be at least 0 and min_gap={min_gap} at least 1 frame")
    # a zero radius (a mode on repeated identical frames) still owns the frames at the mode
    r = np.maximum(radii, 1e-12 * _scale(Y))
    balls = cKDTree(Y).query_ball_point(modes, r)
    frames = np.concatenate([np.asarray(b, int) for b in balls])
    owner_of = np.repeat(np.arange(len(modes)), [len(b) for b in balls])
    rel = np.linalg.norm(Y[frames] - modes[owner_of], axis=1) / r[owner_of]
    order = np.lexsort((rel, frames))
    frames, owner_of, rel = frames[order], owner_of[order], rel[order]
    first = np.r_[True, frames[1:] != frames[:-1]]
    owner = np.full(len(Y), -1)
    score = np.full(len(Y), np.inf)            # distance / radius to the owner; inf if unowned
    owner[frames[first]] = owner_of[first]
    score[frames[first]] = rel[first]
    # bridge short unowned gaps between two runs of the same mode (run-length encoding)
    start = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    length = np.diff(np.r_[start, len(owner)])
    value = owner[start]
    gap = np.zeros(len(start), bool)
    gap[1:-1] = (value[1:-1] < 0) & (value[:-2] == value[2:]) & (length[1:-1] <= bridge)
    value[gap] = value[np.flatnonzero(gap) - 1]
    visit_owner = np.repeat(value, length)
    run = np.cumsum(np.r_[True, visit_owner[1:] != visit_owner[:-1]])
    owned = np.flatnonzero(visit_owner >= 0)
    if not len(owned):
        return np.zeros(0, int), np.zeros(0, int)
    owned = owned[np.lexsort((score[owned], run[owned]))]      # per run, the frame nearest the mode first
    nodes = owned[np.r_[True, run[owned][1:] != run[owned][:-1]]]
    # sequential by nature: whether a node survives depends on the survivor before it
    keep = [0]
    for i in range(1, len(nodes)):
        if nodes[i] - nodes[keep[-1]] >= min_gap:
            keep.append(i)
        elif score[nodes[i]] < score[nodes[keep[-1]]]:
            keep[-1] = i
    nodes = nodes[keep]
    return nodes, owner[nodes]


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
    n_neighbours : int
        The ``n`` used.
    every : int
        The ``m`` used.
    bridge, min_gap : int
        The visit rules used (see :func:`find_nodes`).
    """

    modes: np.ndarray
    radii: np.ndarray
    nodes: np.ndarray
    node_modes: np.ndarray
    n_neighbours: int
    every: int
    bridge: int = 3
    min_gap: int = 2

    def pieces(self) -> np.ndarray:
        """``(n_pieces, 2)`` int ndarray of inclusive (start, end) frames, node to next node."""
        return np.column_stack([self.nodes[:-1], self.nodes[1:]])


def default_n_neighbours(n_frames: int) -> int:
    """``max(10, round(sqrt(n_frames)))``, capped at ``n_frames``; see :func:`segment`."""
    return int(min(n_frames, max(10, round(np.sqrt(n_frames)))))


def default_every(n_neighbours: int) -> int:
    """``max(1, floor(sqrt(n_neighbours)))``; see :func:`segment`."""
    return int(max(1, np.floor(np.sqrt(n_neighbours))))


def segment(Y, n_neighbours: int | None = None, every: int | None = None, *,
            bridge: int = 3, min_gap: int = 2) -> Segmentation:
    """Split a trajectory at the nodes where it passes its density modes.

    Parameters
    ----------
    Y : (n_frames, n_params) ndarray
        At least ``min_gap + 1`` frames (3 by default), room for two nodes.
    n_neighbours : int, optional
        ``n``. Default ``max(10, round(sqrt(n_frames)))`` (capped at ``n_frames``): the paper
        gives none. Consecutive frames are close, so a kernel of ``n`` points must reach beyond
        one pass of the trajectory to measure where passes *accumulate*; ``sqrt(N)`` is the
        classic consistent choice for k-nearest-neighbour density estimates (k grows, k/N
        shrinks) and gives 18, 33 and 141 points for the paper's 317, 1069 and 20000 frames.
        It does not depend on the number of parameters ``d``: the points lie along a curve
        whose passes, not the ambient dimension, set the local density.
    every : int, optional
        ``m``. Default ``max(1, floor(sqrt(n)))``: a start lies in every stretch of ``m``
        frames, far fewer than the ``n`` points of a mode's window, so no mode is missed
        ("negligible effect", paper section 3.3), while the number of starts grows only as
        ``N**0.75``.
    bridge : int
        Default 3: an excursion out of a basin lasting at most 3 frames (0.12 s at 25 fps) is
        jitter at the window's edge, not a new visit (see :func:`find_nodes`).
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
    Y = _check_trajectory(Y, min_frames=max(int(min_gap), 1) + 1)
    n = default_n_neighbours(len(Y)) if n_neighbours is None else int(n_neighbours)
    m = default_every(n) if every is None else int(every)
    modes, radii = mean_shift_modes(Y, n, m)
    nodes, node_modes = find_nodes(Y, modes, radii, bridge=bridge, min_gap=min_gap)
    if len(nodes) < 2:
        raise ValueError(f"segmentation found {len(nodes)} node(s) in {len(Y)} frames with "
                         f"n_neighbours={n}; at least 2 are needed: lower n_neighbours (more, "
                         "smaller modes) or pass a longer trajectory that revisits its modes")
    return Segmentation(modes, radii, nodes, node_modes, n, m, int(bridge), int(min_gap))
