"""The clustering of sub-trajectories: agglomerative, by the variance of each candidate union."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix
from ..errors import InputError

__all__ = ["GroupingResult", "group_subtrajectories"]

# rows of union variances computed at once when the cached minima are set up
_ROW_CHUNK = 512


@dataclass(frozen=True, eq=False)
class GroupingResult:
    """The result of :func:`group_subtrajectories`.

    Attributes
    ----------
    labels : (n_subtrajectories,) int ndarray
        Group of each sub-trajectory, in ``[0, n_groups)``, numbered in order of first appearance
        (sub-trajectory 0 is in group 0, the next new group met is 1, ...), so with pieces in time
        order the labels read as the sequence the trajectory visits.
    merges : (n_subtrajectories - n_groups, 3) ndarray
        One row ``(a, b, variance)`` per merge, in merge order, as in scipy's linkage matrix:
        ids ``0 .. P-1`` are the sub-trajectories, and merge ``t`` creates group id ``P + t``;
        ``a < b`` are the ids merged, ``variance`` the total variance of their union.
    variances : (n_groups,) ndarray
        Total variance of each final group, indexed by label (0 for a singleton).
    """

    labels: np.ndarray
    merges: np.ndarray
    variances: np.ndarray

    @property
    def n_groups(self) -> int:
        """Number of groups."""
        return len(self.variances)


class _Groups:
    """Per-group sufficient statistics; a merged group lives on in the slot of its lower index.

    With the data centred, group ``i`` has ``n[i]`` members, sum vector ``S_i``, sum of squared
    norms ``q[i]``, and ``G[i, j] = S_i . S_j``. The union of ``i`` and ``j`` has total variance
    ``(q_i + q_j) / (n_i + n_j) - (G_ii + 2 G_ij + G_jj) / (n_i + n_j)**2``.
    """

    def __init__(self, X: np.ndarray):
        self.n = np.ones(len(X))
        self.q = np.einsum("ij,ij->i", X, X)
        self.G = X @ X.T
        self.g = self.q.copy()                 # diagonal of G
        self.active = np.ones(len(X), bool)

    def union_variance(self, rows: np.ndarray) -> np.ndarray:
        """``(len(rows), P)`` variances of each row's union with every group; inf where invalid."""
        n = self.n[rows, None] + self.n
        v = (self.q[rows, None] + self.q) / n - (self.g[rows, None] + 2 * self.G[rows] + self.g) / n ** 2
        v[:, ~self.active] = np.inf
        v[np.arange(len(rows)), rows] = np.inf
        return v

    def merge(self, a: int, b: int) -> None:
        """Merge group ``b`` into group ``a``."""
        G = self.G
        self.g[a] = G[a, a] + 2 * G[a, b] + G[b, b]
        G[a] += G[b]
        G[:, a] = G[a]
        G[a, a] = self.g[a]
        self.n[a] += self.n[b]
        self.q[a] += self.q[b]
        self.active[b] = False

    def variance(self, i: np.ndarray) -> np.ndarray:
        """Total variance of groups ``i`` (clipped at 0 against rounding)."""
        return np.maximum(self.q[i] / self.n[i] - self.g[i] / self.n[i] ** 2, 0.0)


def group_subtrajectories(X, n_groups: int | None = None, *,
                          max_variance: float | None = None) -> GroupingResult:
    """Group sub-trajectories by repeatedly merging the pair whose union varies least.

    Start with one group per sub-trajectory. At each step, merge the two groups whose union has
    the lowest total variance (mean squared distance of its members to its centroid), until
    ``n_groups`` remain or, with ``max_variance``, until the lowest union variance would exceed
    it (the thesis' threshold). Given both, the first reached stops.

    Each group keeps sufficient statistics (count, sum, sum of squared norms, and the dot
    products of the sums, updated additively on a merge), so a pair's union variance costs O(1).
    Each group also caches its best partner; after a merge only the merged group's and the
    groups whose best partner was one of the pair are searched again, so the whole run costs
    about O(P^2) time and one (P, P) matrix of memory (32 MB for P = 2000). The data are centred
    on their mean first, since the variance formula subtracts two large numbers otherwise.

    Parameters
    ----------
    X : (n_subtrajectories, n_features) ndarray
        One vector per sub-trajectory: the resampled points ``s`` flattened, *without* timings
        (paper section 3.4.2: "the timings are not taken into account for the grouping").
    n_groups : int, optional
        ``K``, in ``[1, n_subtrajectories]``.
    max_variance : float, optional
        Stop before a merge whose union variance exceeds this.

    Returns
    -------
    GroupingResult

    Raises
    ------
    ValueError
        If ``X`` is not a finite 2-D array, neither stopping rule is given, or ``n_groups`` is
        not in ``[1, n_subtrajectories]``.

    References
    ----------
    Paper section 3.4.2; book/method.md, "Sub-trajectories and their groups".
    """
    X = as_matrix(X, "X", "n_subtrajectories", "n_features", unit="sub-trajectories")
    P = len(X)
    if n_groups is None and max_variance is None:
        raise InputError("give n_groups (the number of groups K) or max_variance (a stopping threshold)")
    if n_groups is not None and not 1 <= int(n_groups) <= P:
        raise InputError(f"n_groups={n_groups} must lie in [1, {P}] (the number of sub-trajectories); "
                         "lower it or segment a longer trajectory")
    if max_variance is not None and not max_variance >= 0:
        raise InputError(f"max_variance={max_variance} must be a non-negative number")
    K = 1 if n_groups is None else int(n_groups)
    limit = np.inf if max_variance is None else float(max_variance)

    groups = _Groups(X - X.mean(axis=0))
    best = np.empty(P, int)
    best_v = np.empty(P)
    for lo in range(0, P, _ROW_CHUNK):
        rows = np.arange(lo, min(lo + _ROW_CHUNK, P))
        v = groups.union_variance(rows)
        best[rows] = v.argmin(axis=1)
        best_v[rows] = v[np.arange(len(rows)), best[rows]]

    node_id = np.arange(P)                     # scipy-style id of the group in each slot
    member_slot = np.arange(P)                 # slot of each sub-trajectory's group
    merges = []
    while len(merges) < P - K:
        i = int(best_v.argmin())
        if best_v[i] > limit:
            break
        a, b = sorted((i, int(best[i])))
        merges.append((*sorted((node_id[a], node_id[b])), best_v[i]))
        groups.merge(a, b)
        node_id[a] = P + len(merges) - 1
        member_slot[member_slot == b] = a
        best_v[b] = np.inf
        stale = np.flatnonzero(groups.active & ((best == a) | (best == b)))
        v_a = groups.union_variance(np.array([a]))[0]
        # groups whose best partner survives only need to compare it with the new union
        closer = v_a < best_v
        best[closer], best_v[closer] = a, v_a[closer]
        stale = np.union1d(stale, a)
        v = groups.union_variance(stale)
        best[stale] = v.argmin(axis=1)
        best_v[stale] = v[np.arange(len(stale)), best[stale]]

    slots, first = np.unique(member_slot, return_index=True)
    slots = slots[np.argsort(first)]           # number groups by first appearance
    relabel = np.empty(P, int)
    relabel[slots] = np.arange(len(slots))
    return GroupingResult(relabel[member_slot], np.array(merges, float).reshape(-1, 3),
                          groups.variance(slots))
