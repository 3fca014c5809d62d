"""The evaluation measure: Bhattacharyya overlap of pairwise 2-D histograms (paper section 5.1).

For every pair of dimensions, the reference and the generated points are binned on the same
grid (Scott's-rule widths from the reference) and the overlap ``B = sum sqrt(p q)`` of the two
normalised histograms is taken; ``mu`` and ``sigma`` summarise ``B`` over the pairs. The same is
done for speeds ``y_k - y_{k-1}``; together these are one row of the paper's Table 1.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ._checks import as_trajectory, position_in_sequence, sequence_lengths
from .errors import InputError

__all__ = ["Overlap", "scott_bin_widths", "bin_edges", "bhattacharyya", "overlap", "speed",
           "compare", "paired_test"]


def scott_bin_widths(reference) -> np.ndarray:
    """Scott's-rule bin width of each dimension, ``h_j = 3.5 sigma_j N^{-1/3}``.

    Parameters
    ----------
    reference : (n_points, d) ndarray
        The original data; at least 2 points.

    Returns
    -------
    (d,) ndarray
        Widths; ``sigma_j`` is the sample standard deviation (``ddof=1``) of dimension ``j`` and
        ``N = n_points``. (numpy's ``"scott"`` rule uses ``(24 sqrt(pi))^{1/3} ~ 3.49`` and
        ``ddof=0``, which differs by well under 1 %.)

    Raises
    ------
    ValueError
        If a dimension is constant, so its width would be 0.

    References
    ----------
    Bettinger & Cootes (FG 2004), section 5.1; Scott (1979), "On optimal and data-based
    histograms", Biometrika 66(3).
    """
    X = as_trajectory(reference, "reference", min_frames=2)
    constant = np.flatnonzero(np.ptp(X, axis=0) == 0)
    if len(constant):
        raise InputError(f"reference is constant in dimension(s) {constant.tolist()}, so Scott's "
                         f"bin width is 0; drop those columns")
    return 3.5 * X.std(axis=0, ddof=1) * len(X) ** (-1 / 3)


def bin_edges(reference) -> list[np.ndarray]:
    """The in-range bin edges of each dimension, from the reference alone.

    Dimension ``j`` has edges ``min_j + h_j * [0, 1, ..., n_j]``: anchored at the reference
    minimum, of Scott's width ``h_j`` (:func:`scott_bin_widths`), and with the fewest bins
    ``n_j >= 1`` that cover the reference maximum. Bins are half-open ``[a, b)`` except the last,
    which is closed, as in ``np.histogram``. :func:`overlap` adds one overflow bin on each side,
    which catches every point below the first edge or above the last.

    Parameters
    ----------
    reference : (n_points, d) ndarray

    Returns
    -------
    list of d (n_j + 1,) ndarray

    References
    ----------
    Bettinger & Cootes (FG 2004), section 5.1.
    """
    X = as_trajectory(reference, "reference", min_frames=2)
    h = scott_bin_widths(X)
    lo, hi = X.min(axis=0), X.max(axis=0)
    n = np.maximum(1, np.ceil((hi - lo) / h)).astype(int)
    edges = [lo[j] + h[j] * np.arange(n[j] + 1) for j in range(X.shape[1])]
    # round-off can leave the last edge a hair below the maximum: add a bin rather than lose it
    return [e if e[-1] >= top else np.append(e, e[-1] + w) for e, top, w in zip(edges, hi, h)]


def bhattacharyya(p, q) -> float:
    """Bhattacharyya coefficient ``sum sqrt(p q)`` of two histograms that each sum to 1.

    Parameters
    ----------
    p, q : ndarray
        Non-negative histograms of the same shape (any number of dimensions), each normalised
        to sum 1.

    Returns
    -------
    float
        In [0, 1]: 1 for identical histograms, 0 for disjoint supports.

    References
    ----------
    Bettinger & Cootes (FG 2004), section 5.1, equation 4.
    """
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    if p.shape != q.shape:
        raise InputError(f"p and q must have the same shape, got {p.shape} and {q.shape}")
    for name, h in (("p", p), ("q", q)):
        if not np.isfinite(h).all() or (h < 0).any():
            raise InputError(f"{name} must be finite and non-negative")
        if abs(h.sum() - 1) > 1e-6:
            raise InputError(f"{name} sums to {h.sum():.6g}, not 1; normalise it with {name} / {name}.sum()")
    return min(float(np.sqrt(p * q).sum()), 1.0)   # Cauchy-Schwarz bound, up to round-off


@dataclass(frozen=True, eq=False)
class Overlap:
    """Pairwise histogram overlaps and their summary, one cell of Table 1.

    Attributes
    ----------
    mu : float
        Mean overlap over the pairs.
    sigma : float
        Standard error of ``mu``: the standard deviation over pairs (``ddof=1``) divided by
        ``sqrt(n_pairs)``; 0 for a single pair.
    per_pair : (n_pairs,) ndarray
        Bhattacharyya overlap of each pair's 2-D histograms.
    pairs : (n_pairs, 2) ndarray
        The dimension pairs ``(i, j)``, in the order of ``per_pair``.

    References
    ----------
    Bettinger & Cootes (FG 2004), section 5.1 and Table 1.
    """

    mu: float
    sigma: float
    per_pair: np.ndarray = field(repr=False)
    pairs: np.ndarray = field(repr=False)

    @classmethod
    def from_pairs(cls, per_pair, pairs) -> "Overlap":
        """Summarise ``(n_pairs,)`` overlaps of the ``(n_pairs, 2)`` dimension pairs."""
        per_pair = np.array(per_pair, dtype=float)
        pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        if len(per_pair) == 0 or per_pair.shape != (len(pairs),):
            raise InputError(f"per_pair must be a non-empty (n_pairs,) vector matching pairs "
                             f"{pairs.shape}, got shape {per_pair.shape}")
        n = len(per_pair)
        sigma = float(per_pair.std(ddof=1) / np.sqrt(n)) if n > 1 else 0.0
        per_pair.setflags(write=False)
        pairs.setflags(write=False)
        return cls(float(per_pair.mean()), sigma, per_pair, pairs)

    def __str__(self) -> str:
        return f"{self.mu:.3f} ± {self.sigma:.3f}"


def _pair_indices(d: int, pairs: str) -> tuple[np.ndarray, np.ndarray]:
    if pairs == "upper":
        if d < 2:
            raise InputError(f"pairs='upper' needs d >= 2 dimensions, got d={d}; "
                             f"use pairs='all' for the 1-D overlap")
        return np.triu_indices(d, k=1)
    if pairs == "all":
        return np.divmod(np.arange(d * d), d)
    raise InputError(f"pairs={pairs!r}: use 'upper' (i < j, the FG paper) or 'all' "
                     f"(every ordered pair with the diagonal, the thesis)")


def _codes(X: np.ndarray, edges: list[np.ndarray]) -> np.ndarray:
    """``(n_points, d)`` bin index per dimension: 0 underflow, 1..n_j in range, n_j + 1 overflow.

    The edges are equally spaced, so the bin is guessed by arithmetic and then moved to the one
    whose edges hold the point: the bins of ``searchsorted(edges, x, side="right")``, exactly
    (a search per dimension took a third of the counting on the 20000-frame dialog)."""
    n_edges = np.array([len(e) for e in edges])
    padded = np.full((len(edges), n_edges.max() + 2), np.inf)     # -inf, the edges, +inf
    padded[:, 0] = -np.inf
    for j, e in enumerate(edges):
        padded[j, 1:len(e) + 1] = e
    first, width = padded[:, 1], padded[:, 2] - padded[:, 1]
    codes = (np.floor(np.clip((X - first) / width, -1, n_edges - 1)) + 1).astype(np.int64)
    flat, row = padded.ravel(), np.arange(len(edges)) * padded.shape[1]
    while True:                    # round-off puts a guess at most a bin off
        below, above = X < flat[row + codes], X >= flat[row + codes + 1]
        if not (below.any() or above.any()):
            break
        codes += above.astype(np.int64) - below
    last = padded[np.arange(len(edges)), n_edges]
    closed = X == last                              # the last in-range bin is closed
    codes[closed] = np.broadcast_to(n_edges - 1, X.shape)[closed]
    return codes


#: How many reference sets :func:`_reference` keeps: a per-video run scores dozens of generated
#: trajectories against the same few references (training and held-out, positions and speeds).
KEPT_REFERENCES = 8
#: The most (point, pair) cells and grid cells :func:`_overlap` counts at once (its memory bound).
CHUNK_CELLS = 2 ** 22
_references: OrderedDict = OrderedDict()
#: How many results :func:`compare` keeps: the settings of a sweep (:mod:`replicate.sweep`) fit
#: the same baselines to the same trajectory, so each seed's AR(2) and i.i.d. trajectories, and
#: the second take and the replay, are scored again, identically, in every setting.
KEPT_SCORES = 256
_scores: OrderedDict = OrderedDict()


def _digest(X: np.ndarray) -> tuple:
    """What identifies an array's content: its shape, dtype and the SHA-256 of its bytes."""
    return X.shape, X.dtype.str, hashlib.sha256(np.ascontiguousarray(X).tobytes()).hexdigest()


def _kept(cache: OrderedDict, key, limit: int, compute):
    """``cache[key]``, computed by ``compute()`` when absent; the cache keeps its ``limit``
    most recently used entries."""
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    cache[key] = value = compute()
    while len(cache) > limit:
        cache.popitem(last=False)
    return value


def _reference(R: np.ndarray, pairs: str, digest: tuple | None = None) -> tuple:
    """The grid of the reference ``R`` and its occupied cells, computed once per reference
    (``digest``: ``R``'s :func:`_digest`, when the caller has it): ``(I, J, edges, n_bins,
    offset, cells, counts, pair of each cell)``."""
    def compute():
        I, J = _pair_indices(R.shape[1], pairs)
        edges = bin_edges(R)
        n_bins = np.array([len(e) + 1 for e in edges])        # n_j in range + 2 overflow
        size = n_bins[I] * n_bins[J]
        offset = np.cumsum(size) - size
        grid = (I, J, edges, n_bins, offset)
        cells, counts = np.unique(_cells(R, *grid), return_counts=True)
        return (*grid, cells, counts, np.searchsorted(offset, cells, side="right") - 1)

    return _kept(_references, (digest or _digest(R), pairs), KEPT_REFERENCES, compute)


def _cells(X: np.ndarray, I, J, edges, n_bins, offset) -> np.ndarray:
    """One integer per (point, pair): the pair's flat 2-D bin, offset so pairs never collide."""
    c = _codes(X, edges)
    return c[:, I] * n_bins[J] + c[:, J] + offset


def _overlap(R: np.ndarray, G: np.ndarray, pairs: str, digest: tuple | None = None) -> Overlap:
    d = R.shape[1]
    if G.shape[1] != d:
        raise InputError(f"generated has d={G.shape[1]} dimensions but reference has d={d}; "
                         f"both must describe the same parameters")
    I, J, edges, n_bins, offset, ref_keys, ref_counts, ref_pair = _reference(R, pairs, digest)
    # only cells the reference occupies contribute to sum sqrt(p q): the generated points are
    # counted there, by a dense count over a run of pairs' grids at a time (a sort of every
    # (point, pair) cell took half of V3's evaluation); the counts are divided by all points, so
    # generated points in cells the reference leaves empty, the overflow bins included, lower
    # the overlap
    codes = np.ascontiguousarray(_codes(G, edges).T)   # (d, n_points): a dimension's row is contiguous
    size = n_bins[I] * n_bins[J]
    gen_counts = np.zeros(len(ref_keys), np.int64)
    # a run of pairs sharing their first dimension i (I is sorted) at a time, at most
    # CHUNK_CELLS (point, pair) cells: the first code is then a row broadcast, not a gather
    first = np.flatnonzero(np.r_[True, I[1:] != I[:-1], True])
    step = max(1, CHUNK_CELLS // len(G))
    for a, b in zip(first[:-1], first[1:]):
        for lo in range(a, b, step):
            hi = min(lo + step, b)
            j, base = J[lo:hi], offset[lo]
            cells = np.multiply.outer(n_bins[j], codes[I[lo]])
            cells += codes[j]
            cells += (offset[lo:hi] - base)[:, None]
            dense = np.bincount(cells.ravel(), minlength=int(offset[hi - 1] + size[hi - 1] - base))
            kept = slice(*np.searchsorted(ref_pair, [lo, hi]))
            gen_counts[kept] = dense[ref_keys[kept] - base]
    weights = np.sqrt(ref_counts / len(R) * (gen_counts / len(G)))
    per_pair = np.bincount(ref_pair, weights=weights, minlength=len(I))
    return Overlap.from_pairs(np.minimum(per_pair, 1.0), np.column_stack([I, J]))


def overlap(reference, generated, pairs: str = "upper") -> Overlap:
    """Bhattacharyya overlap of the pairwise 2-D histograms of two point sets.

    For each pair of dimensions ``(i, j)``, both sets are binned on the same grid, each
    histogram is normalised to sum 1 over all of its points, and ``B = sum sqrt(p q)``.

    The grid comes from the reference alone (the paper does not say how bins are placed): in
    each dimension, Scott's width anchored at the reference minimum, covering the reference
    range (:func:`bin_edges`), plus one overflow bin on each side. Generated points outside the
    reference range are therefore counted, not dropped: they land in cells where the reference
    has no mass and lower ``B`` accordingly. Finer bins out there would give the same ``B``, for
    the same reason, and the overflow bins keep the grid small however far a generator strays
    (an unstable AR process reaching 1e30 included).

    Parameters
    ----------
    reference : (n_points, d) ndarray
        The original data, at least 2 points; it fixes the bins.
    generated : (n_generated, d) ndarray
        The data to score, at least 2 points.
    pairs : {"upper", "all"}
        ``"upper"``: the ``d (d - 1) / 2`` pairs ``i < j`` (the FG paper's "each pair").
        ``"all"``: all ``d^2`` ordered pairs, the diagonal included (the thesis); a diagonal pair
        ``(i, i)`` gives the 1-D overlap of dimension ``i``.

    Returns
    -------
    Overlap

    References
    ----------
    Bettinger & Cootes (FG 2004), section 5.1, equation 4; Bettinger, PhD thesis (2004).
    """
    R = as_trajectory(reference, "reference", min_frames=2)
    G = as_trajectory(generated, "generated", min_frames=2)
    return _overlap(R, G, pairs)


def speed(Y, lengths=None) -> np.ndarray:
    """Frame-to-frame differences ``y_k - y_{k-1}`` within each sequence.

    Parameters
    ----------
    Y : (n_frames, d) ndarray
        A trajectory, or several concatenated.
    lengths : sequence of int, optional
        Lengths of the concatenated sequences; no difference spans a join.

    Returns
    -------
    (n_frames - n_sequences, d) ndarray

    References
    ----------
    Bettinger & Cootes (FG 2004), section 5.1.
    """
    Y = as_trajectory(Y, "Y", min_frames=1)
    lengths = sequence_lengths(lengths, len(Y), "lengths")
    k = np.flatnonzero(position_in_sequence(lengths) >= 1)
    return Y[k] - Y[k - 1]


def compare(reference, generated, pairs: str = "upper", lengths=None,
            generated_lengths=None) -> dict[str, Overlap]:
    """Score generated behaviour against the original: one Table 1 column for one video.

    Parameters
    ----------
    reference : (n_frames, d) ndarray
        The original trajectory (or concatenated trajectories, see ``lengths``).
    generated : (n_generated, d) ndarray
        A generated trajectory (or several, see ``generated_lengths``).
    pairs : {"upper", "all"}
        See :func:`overlap`.
    lengths, generated_lengths : sequence of int, optional
        Sequence lengths of ``reference`` and ``generated``, for the speeds.

    Returns
    -------
    dict
        ``"position"``: :func:`overlap` of the points; ``"speed"``: :func:`overlap` of the speeds
        (:func:`speed`), with bins from the reference's speeds by the same rule. The last
        :data:`KEPT_SCORES` results are kept, keyed by the content of the arrays: the same
        trajectories scored again get the same (read-only) overlaps without a recount.

    References
    ----------
    Bettinger & Cootes (FG 2004), sections 5.1 and 5.2, Table 1.

    Examples
    --------
    >>> import numpy as np
    >>> from replicate.compare import compare
    >>> rng = np.random.default_rng(0)
    >>> walk = np.cumsum(rng.standard_normal((1000, 3)), axis=0)
    >>> scores = compare(walk[:500], walk[500:])
    >>> sorted(scores), scores["position"].per_pair.shape             # the 3 pairs of 3 dimensions
    (['position', 'speed'], (3,))
    >>> same = compare(walk, walk)
    >>> round(same["position"].mu, 9), round(same["speed"].mu, 9)      # identical histograms
    (1.0, 1.0)
    """
    R = as_trajectory(reference, "reference", min_frames=2)
    G = as_trajectory(generated, "generated", min_frames=2)
    digest = _digest(R)

    def compute():
        speeds = [speed(X, n) for X, n in ((R, lengths), (G, generated_lengths))]
        for v, X, name in zip(speeds, (R, G), ("reference", "generated")):
            if len(v) < 2:
                raise InputError(f"{name} has {len(X)} frames; its speed histogram needs at least 2 speeds, "
                                 "so 3 frames in one sequence")
        return {"position": _overlap(R, G, pairs, digest), "speed": _overlap(*speeds, pairs)}

    key = (digest, _digest(G), pairs, None if lengths is None else tuple(np.ravel(lengths).tolist()),
           None if generated_lengths is None else tuple(np.ravel(generated_lengths).tolist()))
    return dict(_kept(_scores, key, KEPT_SCORES, compute))


def paired_test(a: Overlap, b: Overlap) -> tuple[float, float]:
    """One-sided paired Wilcoxon signed-rank test that ``a``'s overlaps exceed ``b``'s.

    The per-pair overlaps of two generators scored against the same reference are paired by
    dimension pair, and ``scipy.stats.wilcoxon(a.per_pair, b.per_pair, alternative="greater")``
    tests whether ``a`` is better; a small p-value marks ``a`` "significantly better" (bold in
    Table 1). Pairs sharing a dimension are not independent, so read the p-value as a guide.
    Pairs with equal overlaps are dropped (scipy's default ``zero_method="wilcox"``); if all
    are equal there is no evidence, and the result is ``(0.0, 1.0)``.

    Parameters
    ----------
    a, b : Overlap
        Scores over the same dimension pairs.

    Returns
    -------
    statistic : float
        Sum of the ranks of the positive differences.
    p_value : float

    References
    ----------
    Bettinger & Cootes (FG 2004), section 5.2, Table 1; Wilcoxon (1945).
    """
    if a.pairs.shape != b.pairs.shape or not np.array_equal(a.pairs, b.pairs):
        raise InputError("a and b must score the same dimension pairs (same d and the same 'pairs' option)")
    if np.array_equal(a.per_pair, b.per_pair):
        return 0.0, 1.0
    import scipy.stats       # here: importing it takes longer than most commands that never test

    result = scipy.stats.wilcoxon(a.per_pair, b.per_pair, alternative="greater")
    return float(result.statistic), float(result.pvalue)
