"""Tests of the variable length Markov model (probabilistic suffix tree)."""

import itertools
import json

import matplotlib
import numpy as np
import pytest

from replicate.behaviour.vlmm import VLMM, _divergence

matplotlib.use("Agg")

# A variable-order source over 3 labels: after 1 or 2 the next label depends on that label only,
# after 0 it depends on the label before the 0 as well. Each true context beats the default
# epsilon=0.01 by a factor of 3 or more (P(s)·D is 0.035-0.05), spurious ones stay below 3e-4 on
# 20000 labels. The context (0,) alone scores only 0.002: it is in the tree as a suffix.
FIRST = {1: [0.4, 0.05, 0.55], 2: [0.5, 0.45, 0.05]}
SECOND = {0: [0.05, 0.05, 0.9], 1: [0.05, 0.9, 0.05], 2: [0.8, 0.1, 0.1]}
TRUE_CONTEXTS = {(), (0,), (1,), (2,), (0, 0), (1, 0), (2, 0)}


def source_next(a, b):
    """True next-label distribution after the labels ``a, b`` (oldest first)."""
    return np.array(SECOND[a] if b == 0 else FIRST[b])


def source(n, seed):
    rng = np.random.default_rng(seed)
    cum = {(a, b): np.cumsum(source_next(a, b)) for a in range(3) for b in range(3)}
    x = [1, 0]
    for u in rng.random(n - 2):
        x.append(int(np.searchsorted(cum[x[-2], x[-1]], u, side="right")))
    return np.array(x)


def exact_context_distributions():
    """Stationary next-label distribution of every context of length <= 2 of the source."""
    pairs = [(a, b) for a in range(3) for b in range(3)]
    T = np.zeros((9, 9))
    for i, (a, b) in enumerate(pairs):
        for c, p in enumerate(source_next(a, b)):
            T[i, pairs.index((b, c))] += p
    w, v = np.linalg.eig(T.T)
    pi = np.real(v[:, np.argmin(abs(w - 1))])
    pi /= pi.sum()
    joint = {pair: pi[i] * source_next(*pair) for i, pair in enumerate(pairs)}
    out = {pair: joint[pair] / joint[pair].sum() for pair in pairs}
    for b in range(3):
        s = sum(joint[a, b] for a in range(3))
        out[(b,)] = s / s.sum()
    s = sum(joint.values())
    out[()] = s / s.sum()
    return out


@pytest.fixture(scope="module")
def labels():
    return source(20000, seed=0)


@pytest.mark.parametrize("divergence", ["matusita", "kl"])
def test_learns_the_true_contexts_and_no_spurious_ones(labels, divergence):
    m = VLMM(max_depth=4, divergence=divergence).fit(labels)
    assert set(m.contexts_) == TRUE_CONTEXTS


def test_probabilities_within_counting_error(labels):
    m = VLMM(max_depth=4).fit(labels)
    exact = exact_context_distributions()
    for c, p_hat in m.contexts_.items():
        p, n = exact[c], m.counts_[c].sum()
        # Given a full state ((1,), (2,) or (x, 0)) the next labels are independent draws, so the
        # error is binomial: 4 standard errors. The root and (0,) mix states whose frequencies
        # fluctuate along one Markov chain, which inflates the error: allow 6.
        k = 4 if c in {(1,), (2,), (0, 0), (1, 0), (2, 0)} else 6
        np.testing.assert_array_less(abs(p_hat - p), k * np.sqrt(p * (1 - p) / n))


def test_samples_reproduce_bigram_and_trigram_statistics(labels):
    m = VLMM().fit(labels)
    y = m.sample(100000, rng=1)
    assert y.dtype.kind == "i" and y.shape == (100000,)
    exact = exact_context_distributions()
    bigram = np.zeros((3, 3))
    np.add.at(bigram, (y[:-1], y[1:]), 1)
    bigram /= bigram.sum()
    root = exact[()]
    expected_bigram = np.array([root[b] * exact[(b,)] for b in range(3)])
    # 4 standard errors of a frequency from the 20000 training and the 100000 sampled labels
    tol = 4 * np.sqrt(expected_bigram * (1 - expected_bigram)) * (1 / np.sqrt(len(labels)) + 1 / np.sqrt(len(y)))
    np.testing.assert_array_less(abs(bigram - expected_bigram), tol)
    trigram = np.zeros((3, 3, 3))
    np.add.at(trigram, (y[:-2], y[1:-1], y[2:]), 1)
    for a in range(3):
        for b in range(3):
            n, p = trigram[a, b].sum(), source_next(a, b)
            n_fit = m.counts_[m.context_of([a, b])].sum()
            # the sample's error plus the fitted model's: 4 binomial standard errors each
            tol = 4 * np.sqrt(p * (1 - p)) * (1 / np.sqrt(n) + 1 / np.sqrt(n_fit))
            np.testing.assert_array_less(abs(trigram[a, b] / n - p), tol)


def test_context_growth_does_not_stop_at_an_uninformative_parent():
    # x_t repeats x_{t-2} (two interleaved persistent streams): the last label alone says
    # nothing, the last two say almost everything. Ron et al. grow on the probability test only.
    rng = np.random.default_rng(3)
    x = list(rng.integers(0, 3, 2))
    for u, r in zip(rng.random(20000), rng.integers(0, 3, 20000)):
        x.append(x[-2] if u < 0.9 else int(r))
    m = VLMM(max_depth=3).fit(x)
    exact_pairs = {(a, b) for a in range(3) for b in range(3)}
    assert exact_pairs <= set(m.contexts_)
    for a, b in exact_pairs:
        assert m.next_distribution([a, b]).argmax() == a
        # the parent is in the tree as a suffix, though it fails the divergence test itself
        p = m.counts_[(b,)].sum() / m.n_samples_fit_
        assert p * _divergence(m.contexts_[(b,)], m.contexts_[()], "matusita") < m.epsilon
    assert all(len(c) <= 2 for c in m.contexts_)


def test_divergences():
    p, q = np.array([0.5, 0.5, 0.0]), np.array([0.25, 0.25, 0.5])
    assert _divergence(q, q, "matusita") == pytest.approx(0)
    assert _divergence(q, q, "kl") == pytest.approx(0)
    assert _divergence(p, q, "matusita") == pytest.approx(2 - 2 * np.sqrt(0.5))
    assert _divergence(p, q, "kl") == pytest.approx(np.log(2))
    assert _divergence(np.array([1.0, 0]), np.array([0, 1.0]), "matusita") == pytest.approx(2)


def test_unseen_contexts_fall_back_to_shorter_suffixes(labels):
    m = VLMM().fit(labels, n_labels=4)      # label 3 never occurs
    assert m.context_of([2, 1, 0]) == (1, 0)
    assert m.context_of([0, 0, 1]) == (1,)
    assert m.context_of([]) == ()
    assert m.context_of([1, 3]) == ()
    np.testing.assert_allclose(m.next_distribution([2, 1, 0])[:3], m.contexts_[(1, 0)][:3], rtol=2e-3)
    root = m.next_distribution([0, 3])
    assert root.sum() == pytest.approx(1)
    assert root[3] == pytest.approx(1e-3 / (1 + 1e-3))
    assert VLMM(unseen=0.0).fit(labels, n_labels=4).next_distribution([])[3] == 0


def test_smoothing():
    x = np.array([0, 1] * 50)
    m = VLMM(max_depth=1, p_min=0, epsilon=0, gamma_min=0.1).fit(x, n_labels=3)
    np.testing.assert_allclose(m.contexts_[(0,)], [0.1, 0.8, 0.1])
    np.testing.assert_allclose(m.contexts_[()], [0.7 * 0.5 + 0.1, 0.7 * 0.5 + 0.1, 0.1])


def test_no_context_spans_a_sequence_boundary():
    # every sequence starts with 3 and ends with 4: a context holding "4 then 3" crosses a boundary
    rng = np.random.default_rng(5)
    seqs = [np.r_[3, rng.integers(0, 3, rng.integers(3, 12)), 4] for _ in range(300)]
    x, lengths = np.concatenate(seqs), [len(s) for s in seqs]
    m = VLMM(max_depth=3, p_min=0, epsilon=0).fit(x, lengths)
    for c in m.counts_:
        assert all(c[i:i + 2] != (4, 3) for i in range(len(c) - 1))
        assert not c or c[-1] != 4            # 4 is never followed within a sequence
    assert m.counts_[()].sum() == len(x)
    joined = VLMM(max_depth=3, p_min=0, epsilon=0).fit(x)
    assert (4,) in joined.counts_ and joined.counts_[(4,)][3] == 299
    # each sequence is scored from the root
    single = VLMM(max_depth=3, p_min=0, epsilon=0).fit(seqs[0])
    assert single.log_likelihood(np.r_[seqs[0], seqs[0]], [len(seqs[0])] * 2) == \
        pytest.approx(2 * single.log_likelihood(seqs[0]))


def test_memoryless_model():
    x = np.array([0, 0, 1, 2] * 100)
    m = VLMM(max_depth=0).fit(x)
    assert set(m.contexts_) == {()}
    np.testing.assert_allclose(m.contexts_[()], [0.5, 0.25, 0.25])
    y = m.sample(4000, rng=0, history=[1, 2])
    np.testing.assert_allclose(np.bincount(y) / 4000, [0.5, 0.25, 0.25], atol=0.03)


def test_sampling_is_deterministic_and_continues_history(labels):
    m = VLMM().fit(labels)
    np.testing.assert_array_equal(m.sample(500, rng=7), m.sample(500, rng=7))
    assert m.sample(0).shape == (0,)
    # after 1, 0 the source says 1 with probability 0.9
    first = np.array([m.sample(1, rng=s, history=[1, 0])[0] for s in range(300)])
    assert np.mean(first == 1) > 0.8


def test_dict_round_trip_and_text(labels):
    m = VLMM(gamma_min=0.01, divergence="kl").fit(labels)
    back = VLMM.from_dict(json.loads(json.dumps(m.to_dict())))
    assert back.contexts_.keys() == m.contexts_.keys()
    for c in m.contexts_:
        np.testing.assert_array_equal(back.contexts_[c], m.contexts_[c])
    np.testing.assert_array_equal(back.sample(300, rng=2), m.sample(300, rng=2))
    assert str(back) == m.to_text()
    lines = m.to_text().splitlines()
    assert len(lines) == len(m.contexts_)
    assert lines[0].startswith("(root)") and any(line.startswith("    1 0") for line in lines)
    ax = m.plot()
    assert len(ax.texts) == len(m.contexts_)


@pytest.mark.parametrize("kwargs, fit_args, match", [
    ({}, ([0, 1, -1],), "labels: must be >= 0"),
    ({}, ([],), "labels: need a non-empty"),
    ({}, ([0.5, 1],), "labels: must be integers"),
    ({"max_depth": -1}, ([0, 1],), "max_depth=-1: must be an integer >= 0"),
    ({"divergence": "js"}, ([0, 1],), "divergence='js'"),
    ({"gamma_min": 0.6}, ([0, 1],), r"gamma_min=0.6: must lie in \[0, 1/n_labels"),
    ({}, ([0, 1, 2], [2, 2]), "lengths sums to 4 but the data have 3"),
    ({}, ([0, 1, 2], None, 2), "n_labels=2: must be at least"),
])
def test_bad_input(kwargs, fit_args, match):
    with pytest.raises(ValueError, match=match):
        VLMM(**kwargs).fit(*fit_args)



def long_run_frequencies(model, depth):
    """Exact long-run label frequencies of a chain drawn from ``model``: the stationary
    distribution over every history of ``depth`` labels (the tree's deepest context)."""
    K = model.n_labels_
    histories = list(itertools.product(range(K), repeat=depth))
    index = {h: i for i, h in enumerate(histories)}
    T = np.zeros((len(histories), len(histories)))
    for h in histories:
        T[index[h], [index[h[1:] + (a,)] for a in range(K)]] = model.next_distribution(list(h))
    w, V = np.linalg.eig(T.T)
    pi = np.real(V[:, np.argmin(abs(w - 1))])
    return np.bincount([h[-1] for h in histories], weights=pi / pi.sum(), minlength=K)


def test_long_run_frequencies_are_the_datas_on_short_sequences():
    """On a few dozen labels (a short clip's pieces) the tree keeps deep contexts seen once or
    twice. A chain drawn from it must still visit each label about as often as the data do.
    Predicting from each context's full counts, rather than from the histories it is the longest
    context of, counts the occurrences its kept children predict twice: over 30 sequences of 50
    labels the total variation from the data's frequencies averaged 0.052 (up to 0.12), against
    0.021 now. What remains is of the order of one label in 50: the ends of the sequence, and
    trees whose next context is not set by the current one and the label alone."""
    tv = []
    for seed in range(30):
        x = source(50, seed)
        model = VLMM(max_depth=4, keep_depth=1).fit(x)
        assert max(map(len, model.contexts_)) == 4
        tv.append(0.5 * np.abs(long_run_frequencies(model, 4) - np.bincount(x, minlength=3) / len(x)).sum())
    assert np.mean(tv) < 0.03


def test_first_order_chain_keeps_its_full_counts(labels):
    """Where no longer context is kept, a context predicts every label that follows it."""
    m = VLMM(max_depth=1, keep_depth=1).fit(labels)
    for c in m.counts_:
        if c:
            follows = np.flatnonzero(labels[:-1] == c[0]) + 1
            np.testing.assert_array_equal(m.counts_[c], np.bincount(labels[follows], minlength=3))
