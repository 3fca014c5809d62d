"""The variable length Markov model over sub-trajectory group labels (paper section 3.5).

A probabilistic suffix tree (PST) after Ron, Singer & Tishby (1996): each node is a context (a
short history of labels, oldest first) with the distribution of the label that follows it. The
next label is drawn from the deepest node that is a suffix of the history (section 3.6).
"""

from __future__ import annotations

from bisect import bisect_right
from collections import deque

import numpy as np

from .._checks import RequiresFit, sequence_lengths
from ..errors import InputError

__all__ = ["VLMM"]

_DIVERGENCES = ("matusita", "kl")


def _divergence(p: np.ndarray, q: np.ndarray, kind: str) -> float:
    """``D(p || q)``; ``q > 0`` wherever ``p > 0`` because a child's counts are its parent's subset."""
    if kind == "kl":
        m = p > 0
        return float(np.sum(p[m] * np.log(p[m] / q[m])))
    return float(2.0 - 2.0 * np.sum(np.sqrt(p * q)))


def _check_labels(labels, lengths, n_labels) -> tuple[np.ndarray, np.ndarray, int]:
    """Validate a concatenated label array and its ``lengths``; return them with ``n_labels``."""
    x = np.asarray(labels)
    if x.ndim != 1 or x.size == 0:
        raise InputError(f"labels: need a non-empty 1-D array of group labels, got shape {x.shape}")
    if not (np.issubdtype(x.dtype, np.integer) or (np.issubdtype(x.dtype, np.floating)
                                                   and np.all(np.isfinite(x)) and np.all(x == np.round(x)))):
        raise InputError(f"labels: must be integers, got dtype {x.dtype}")
    x = x.astype(np.int64)
    if x.min() < 0:
        raise InputError(f"labels: must be >= 0 (got {x.min()}); relabel groups as 0..K-1")
    lengths = sequence_lengths(lengths, len(x))
    top = int(x.max()) + 1
    if n_labels is None:
        n_labels = top
    elif int(n_labels) < top:
        raise InputError(f"n_labels={n_labels}: must be at least max(labels)+1={top}")
    return x, lengths, int(n_labels)


def _reaching_counts(x: np.ndarray, offset: np.ndarray, kept: set, K: int) -> dict:
    """For each context of ``kept``, the counts of the labels whose longest kept context it is.

    These are the histories a generator sends to that node: a context's full counts also hold
    the occurrences that a kept longer context predicts, and a generator using them counts those
    occurrences twice, so that its long-run label frequencies drift from the data's.
    """
    reach = {c: np.zeros(K, np.int64) for c in kept}
    found = np.zeros(len(x), bool)
    for k in range(max(map(len, kept)), 0, -1):
        for t in np.flatnonzero(~found & (offset >= k)).tolist():
            c = tuple(x[t - k:t].tolist())
            if c in reach:
                reach[c][x[t]] += 1
                found[t] = True
    np.add.at(reach[()], x[~found], 1)
    return reach


class VLMM(RequiresFit):
    """Variable length Markov model: a probabilistic suffix tree over integer labels.

    Parameters
    ----------
    max_depth : int, default 4
        ``L``, the longest context kept. 0 gives a memoryless (0-order) model.
    p_min : float, default 0.01
        ``P_min``: a context is a candidate only if its empirical probability (occurrences followed
        by a label, over the total number of labels) is at least this. At 1 %, each kept
        distribution rests on at least ``0.01·n`` counts.
    epsilon : float, default 0.01
        ``ε``: a candidate ``σs`` is kept if ``P(σs)·D(P(·|σs) ‖ P(·|s)) > ε``. The test is
        weighted by ``P(σs)``, so its sampling noise does not shrink with the context's count but
        with the total: for a context that predicts exactly like its parent the statistic is
        about ``(n_labels − 1)/(4n)`` (Matusita) or ``(n_labels − 1)/(2n)`` (KL) on ``n`` labels.
        The default sits above the largest such value seen on a thousand memoryless labels over
        a dozen groups (about 0.009; a 20000-frame video gives one to two thousand labels), and
        still keeps a context seen 5 % of the time whose distribution differs from its parent's
        by a Matusita distance of 0.2.
    divergence : {"matusita", "kl"}, default "matusita"
        ``D``: the Matusita distance ``2 − 2Σ√(pq)`` (the thesis' choice) or the KL divergence.
    gamma_min : float, default 0.0
        Smoothing: every stored distribution becomes ``(1 − n_labels·γ) p + γ``; must be at most
        ``1/n_labels``. 0 keeps the maximum-likelihood estimates.
    unseen : float, default 1e-3
        Mass given to each label that a context's distribution gives probability 0, before
        renormalising (section 3.6: "sequences not encoded in the tree have small probabilities,
        approximated by a uniform distribution"). 0 keeps impossible labels impossible.
    keep_depth : int, default 0
        Contexts up to this length are kept whenever they were seen, whatever ``P_min`` and
        ``ε`` say. With 1 the tree always holds the whole first-order chain: pruning some of its
        one-label contexts makes those labels fall back on the root's frequencies, and the
        chain's long-run label frequencies then drift from the data's (on a 1337-frame real clip
        one group went from 3.2 % of the pieces to 0.5 % of the generated ones).

    Attributes
    ----------
    n_labels_ : int
        Size of the label alphabet.
    n_samples_fit_ : int
        Number of labels the model was fitted on.
    contexts_ : dict of tuple of int to (n_labels,) ndarray
        The tree: each context, oldest label first, maps to the (smoothed) distribution of the
        next label. The root ``()`` holds the 0-order label frequencies.
    counts_ : dict of tuple of int to (n_labels,) ndarray
        The next-label counts behind each context's distribution: the root's are all the
        labels; every other context's are the labels it is the longest kept context of (the
        histories it predicts in :meth:`sample`), or all that follow it where it is no label's.

    Notes
    -----
    Learning follows Ron et al.'s Learn-PST with the thesis' criterion. Candidates are grown
    breadth first from the one-label contexts: a candidate ``s`` is *kept* if
    ``P(s)·D(P(·|s) ‖ P(·|suffix(s))) > ε``, where ``suffix(s)`` drops the oldest label, and
    then so are all its suffixes, so the tree stays suffix-closed. Independently of that
    decision, each extension ``σs`` with ``|s| < L`` and ``P(σs) ≥ P_min`` becomes a candidate.
    Growth therefore rests on the probability test alone: a context that predicts no differently
    from its parent can still have a child that does (for example when the next label depends on
    the label two steps back but not on the last one), and that child is found and kept, its
    parent with it. Stopping at the first failed divergence test would miss such contexts.

    Contexts never span a sequence boundary: with ``lengths``, a label's history starts at the
    beginning of its own sequence. The divergence test uses the maximum-likelihood
    distributions; ``gamma_min`` smoothing is applied to the stored ones afterwards, as in Ron
    et al. The stored distributions are estimated on the histories each context predicts: a
    context's full counts also hold the occurrences that a kept longer context predicts, and a
    chain drawn from them drifts from the data's long-run label frequencies (on a real clip's
    42 labels, one group of 21 % of the pieces fell to 5 % of the generated labels; it is 22 %
    with these counts). The root keeps the 0-order frequencies: it starts a sample.

    References
    ----------
    F. Bettinger and T. F. Cootes, "A model of facial behaviour", FG 2004, sections 3.5 and 3.6.
    D. Ron, Y. Singer and N. Tishby, "The power of amnesia: learning probabilistic automata with
    variable memory length", Machine Learning 25, 1996.
    """

    _fit_call = "fit(labels)"
    _fitted_private = ("_depth", "_predict", "_cum")

    def __init__(self, max_depth: int = 4, p_min: float = 0.01, epsilon: float = 0.01,
                 divergence: str = "matusita", gamma_min: float = 0.0, unseen: float = 1e-3,
                 keep_depth: int = 0):
        self.max_depth = max_depth
        self.keep_depth = keep_depth
        self.p_min = p_min
        self.epsilon = epsilon
        self.divergence = divergence
        self.gamma_min = gamma_min
        self.unseen = unseen

    def _check_params(self, n_labels: int) -> None:
        if int(self.max_depth) != self.max_depth or self.max_depth < 0:
            raise InputError(f"max_depth={self.max_depth}: must be an integer >= 0")
        if not 0 <= self.p_min <= 1:
            raise InputError(f"p_min={self.p_min}: must lie in [0, 1]")
        if not self.epsilon >= 0:
            raise InputError(f"epsilon={self.epsilon}: must be >= 0")
        if self.divergence not in _DIVERGENCES:
            raise InputError(f"divergence={self.divergence!r}: must be one of {_DIVERGENCES}")
        if not 0 <= self.gamma_min <= 1 / n_labels:
            raise InputError(f"gamma_min={self.gamma_min}: must lie in [0, 1/n_labels={1 / n_labels:.4g}]")
        if not self.unseen >= 0:
            raise InputError(f"unseen={self.unseen}: must be >= 0")

    def fit(self, labels, lengths=None, n_labels: int | None = None) -> "VLMM":
        """Learn the suffix tree from one or several label sequences.

        Parameters
        ----------
        labels : (n,) int ndarray
            Labels in ``[0, n_labels)``, several sequences concatenated.
        lengths : (n_sequences,) int ndarray, optional
            Length of each sequence (hmmlearn style); default one sequence.
        n_labels : int, optional
            Alphabet size; default ``max(labels) + 1``.

        Returns
        -------
        self
        """
        x, lengths, K = _check_labels(labels, lengths, n_labels)
        self._check_params(K)
        L, n = int(self.max_depth), len(x)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        pos = np.arange(n)
        # offset of each label from the start of its own sequence: the history it may use
        offset = pos - np.repeat(starts, lengths)
        counts: dict[tuple, np.ndarray] = {}
        for k in range(L + 1):
            t = pos[offset >= k]
            if len(t) == 0:
                break
            windows = np.stack([x[t - k + j] for j in range(k + 1)], axis=1)
            rows, freq = np.unique(windows, axis=0, return_counts=True)
            for row, f in zip(rows.tolist(), freq.tolist()):
                counts.setdefault(tuple(row[:-1]), np.zeros(K, np.int64))[row[-1]] = f

        def prob(c):
            return counts[c] / counts[c].sum()

        keep = min(int(self.keep_depth), L)

        def candidate(c):           # contexts up to keep_depth are candidates whenever seen
            return c in counts and (len(c) <= keep or counts[c].sum() / n >= self.p_min)

        kept = {()}
        queue = deque((a,) for a in range(K) if candidate((a,)))
        while queue:
            c = queue.popleft()
            p_c = counts[c].sum() / n
            if len(c) <= keep or p_c * _divergence(prob(c), prob(c[1:]), self.divergence) > self.epsilon:
                kept.update(c[i:] for i in range(len(c)))
            if len(c) < L:
                queue.extend((a,) + c for a in range(K) if candidate((a,) + c))
        reach = _reaching_counts(x, offset, kept, K)
        self.n_labels_, self.n_samples_fit_ = K, n
        self.counts_ = {c: counts[c] if c == () or not reach[c].any() else reach[c]
                        for c in sorted(kept, key=lambda c: (len(c), c))}
        self._finish()
        return self

    def _finish(self) -> None:
        """Derive the smoothed distributions and the sampling tables from ``counts_``."""
        K, g = self.n_labels_, self.gamma_min
        self.contexts_ = {c: (1 - K * g) * (v / v.sum()) + g for c, v in self.counts_.items()}
        self._depth = max(len(c) for c in self.contexts_)
        self._predict = {}
        for c, p in self.contexts_.items():
            q = np.where(p > 0, p, self.unseen)
            self._predict[c] = q / q.sum()
        # plain lists: a draw searches one with bisect, several times faster than np.searchsorted
        self._cum = {c: np.cumsum(q).tolist() for c, q in self._predict.items()}

    def context_of(self, history) -> tuple:
        """The longest suffix of ``history`` (labels, oldest first) that is a node of the tree."""
        h = tuple(history[-self._depth:]) if self._depth else ()     # numpy ints hash as ints
        for i in range(len(h) + 1):
            if h[i:] in self._predict:
                return h[i:]
        return ()

    def next_distribution(self, history=()) -> np.ndarray:
        """Distribution of the next label after ``history``.

        Parameters
        ----------
        history : sequence of int
            Past labels, oldest first; may be empty.

        Returns
        -------
        (n_labels,) ndarray
            The longest matching context's distribution, with each zero-probability label given
            ``unseen`` mass and the whole renormalised.

        References
        ----------
        Bettinger & Cootes (2004), section 3.6.
        """
        return self._predict[self.context_of(history)].copy()

    def sample(self, n: int, rng=None, history=()) -> np.ndarray:
        """Generate ``n`` labels, continuing ``history`` (oldest first).

        Parameters
        ----------
        n : int
            Number of labels.
        rng : None, int or numpy.random.Generator
        history : sequence of int, optional
            Labels preceding the sample; empty starts from the root distribution.

        Returns
        -------
        (n,) int ndarray
        """
        if n < 0:
            raise InputError(f"n={n}: must be >= 0")
        rng = np.random.default_rng(rng)
        return self._sample(int(n), list(history), rng=rng)

    def _sample(self, n: int, history: list, *, rng: np.random.Generator) -> np.ndarray:
        out = np.empty(n, np.int64)
        h = [int(a) for a in history]
        for i, u in enumerate(rng.random(n).tolist()):
            h.append(self._draw(h, u))
            out[i] = h[-1]
        return out

    def _draw(self, history, u: float) -> int:
        """The label after ``history`` given a uniform variate ``u`` (inverse-CDF sampling)."""
        cum = self._cum[self.context_of(history)]
        return min(bisect_right(cum, u * cum[-1]), self.n_labels_ - 1)

    def next_label(self, history=(), rng=None) -> int:
        """Draw one label from :meth:`next_distribution` of ``history`` (oldest first).

        Parameters
        ----------
        history : sequence of int
        rng : None, int or numpy.random.Generator
            A Generator is used as is, so a caller drawing label after label passes its own.

        Returns
        -------
        int
        """
        return self._draw(history, np.random.default_rng(rng).random())

    def log_likelihood(self, labels, lengths=None) -> float:
        """Natural-log likelihood of label sequences under :meth:`next_distribution`.

        Parameters
        ----------
        labels : (n,) int ndarray
        lengths : (n_sequences,) int ndarray, optional
            Each sequence starts again from the root.

        Returns
        -------
        float
        """
        x, lengths, _ = _check_labels(labels, lengths, self.n_labels_)
        total, start = 0.0, 0
        for m in lengths.tolist():
            seq = x[start:start + m].tolist()
            for t in range(m):
                total += np.log(self._predict[self.context_of(seq[:t])][seq[t]])
            start += m
        return float(total)

    def to_text(self) -> str:
        """The tree as text: one line per context (oldest label first), indented by depth,
        children under their parent, with its count and next-label distribution."""
        lines = []

        def visit(c):
            dist = " ".join(f"{p:.3f}" for p in self.contexts_[c])
            name = " ".join(map(str, c)) if c else "(root)"
            lines.append(f"{'  ' * len(c)}{name}  n={int(self.counts_[c].sum())}  [{dist}]")
            for a in range(self.n_labels_):
                if (a,) + c in self.contexts_:
                    visit((a,) + c)

        visit(())
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.to_text()

    def plot(self, ax=None):
        """Draw the tree: the root on top, each node labelled with the label it prepends to its
        parent's context and its most likely next label.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Drawn into a new figure if omitted.

        Returns
        -------
        matplotlib Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            ax = plt.figure(figsize=(8, 4)).add_subplot()
        xs: dict[tuple, float] = {}
        leaves = [0]

        def place(c):
            kids = [(a,) + c for a in range(self.n_labels_) if (a,) + c in self.contexts_]
            for k in kids:
                place(k)
            if kids:
                xs[c] = float(np.mean([xs[k] for k in kids]))
            else:
                xs[c], leaves[0] = float(leaves[0]), leaves[0] + 1

        place(())
        for c, x0 in xs.items():
            if c:
                ax.plot([x0, xs[c[1:]]], [-len(c), -len(c) + 1], color="0.6", lw=1, zorder=1)
        for c, x0 in xs.items():
            text = f"{c[0]}\n→{int(np.argmax(self.contexts_[c]))}" if c else f"root\n→{int(np.argmax(self.contexts_[c]))}"
            ax.text(x0, -len(c), text, ha="center", va="center", fontsize=8, zorder=2,
                    bbox=dict(boxstyle="round", fc="white", ec="0.3"))
        ax.set_xlim(-1, max(leaves[0], 1))
        ax.set_ylim(-self._depth - 0.7, 0.7)
        ax.set_yticks(-np.arange(self._depth + 1), [str(k) for k in range(self._depth + 1)])
        ax.set_ylabel("context length")
        ax.set_xticks([])
        ax.set_title(f"VLMM: {len(self.contexts_)} contexts over {self.n_labels_} labels")
        return ax

    def to_dict(self) -> dict:
        """The fitted model as a JSON-safe dict (settings and each context's counts)."""
        return {"max_depth": int(self.max_depth), "p_min": float(self.p_min),
                "epsilon": float(self.epsilon), "divergence": self.divergence,
                "gamma_min": float(self.gamma_min), "unseen": float(self.unseen),
                "keep_depth": int(self.keep_depth),
                "n_labels": int(self.n_labels_), "n": int(self.n_samples_fit_),
                "contexts": [[list(c), v.tolist()] for c, v in self.counts_.items()]}

    @classmethod
    def from_dict(cls, d: dict) -> "VLMM":
        """Rebuild a fitted model from :meth:`to_dict` output."""
        m = cls(d["max_depth"], d["p_min"], d["epsilon"], d["divergence"], d["gamma_min"], d["unseen"],
                d["keep_depth"])
        m.n_labels_, m.n_samples_fit_ = int(d["n_labels"]), int(d["n"])
        m.counts_ = {tuple(int(a) for a in c): np.asarray(v, np.int64) for c, v in d["contexts"]}
        m._finish()
        return m
