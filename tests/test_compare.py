"""Tests of the evaluation measure: Scott's bins, Bhattacharyya overlaps, speeds, the paired test."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from replicate.compare import (Overlap, bhattacharyya, bin_edges, compare, overlap, paired_test,
                               scott_bin_widths, speed)

# 8 points on the corners of the unit square, 2 per corner: sigma = sqrt(2/7) (ddof=1) and
# N^{-1/3} = 1/2, so h = 1.75 sqrt(2/7) = 0.935 and each dimension has 2 bins, [0, h) and [h, 2h]
SQUARE = np.array([[0, 0], [0, 0], [0, 1], [0, 1], [1, 0], [1, 0], [1, 1], [1, 1]], float)
H = 1.75 * np.sqrt(2 / 7)


def gaussian(n=2000, d=4, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, d)) @ rng.standard_normal((d, d))


def histogram_overlap(R, G, i, j):
    """The pair (i, j) overlap by np.histogram2d, with the overflow bins as infinite edges."""
    def full(e):
        # np.histogram2d closes only its last bin; nudge our closed top edge to keep it in range
        return np.r_[-np.inf, e[:-1], np.nextafter(e[-1], np.inf), np.inf]
    E = bin_edges(R)
    bins = [full(E[i]), full(E[j])]
    p = np.histogram2d(R[:, i], R[:, j], bins=bins)[0] / len(R)
    q = np.histogram2d(G[:, i], G[:, j], bins=bins)[0] / len(G)
    return np.sqrt(p * q).sum()


def test_scott_widths_by_hand_and_by_formula():
    np.testing.assert_allclose(scott_bin_widths(SQUARE), [H, H], rtol=1e-14)
    X = gaussian()
    np.testing.assert_allclose(scott_bin_widths(X), 3.5 * X.std(axis=0, ddof=1) * len(X) ** (-1 / 3),
                               rtol=1e-14)


def test_scott_widths_agree_with_numpy():
    # numpy uses (24 sqrt(pi))^{1/3} = 3.49 and ddof=0, then rounds the bin count up to fit the
    # range; heavy tails give many bins, so that rounding changes the width by < 0.1 %
    x = np.random.default_rng(1).standard_t(3, size=100_000)
    edges = np.histogram_bin_edges(x, "scott")
    assert len(edges) > 1000
    ours = scott_bin_widths(x[:, None])[0]
    assert ours / np.diff(edges).mean() == pytest.approx(1, rel=0.005)


def test_bin_edges_anchor_at_the_minimum_and_cover_the_maximum():
    X = gaussian(500, 3) + 10
    for e, h, lo, hi in zip(bin_edges(X), scott_bin_widths(X), X.min(axis=0), X.max(axis=0)):
        np.testing.assert_allclose(np.diff(e), h, rtol=1e-9)
        assert e[0] == lo and e[-2] < hi <= e[-1]
    np.testing.assert_allclose(bin_edges(SQUARE)[0], [0, H, 2 * H])


def test_identical_sets_overlap_exactly_once():
    X = gaussian()
    for pairs in ("upper", "all"):
        result = compare(X, X, pairs=pairs)
        for o in result.values():
            np.testing.assert_allclose(o.per_pair, 1, rtol=0, atol=1e-12)
            assert o.sigma == pytest.approx(0, abs=1e-12)


def test_disjoint_supports_overlap_zero():
    X = gaussian()
    far = X + 1e30                 # an exploded generator: counted in overflow bins, no huge grid
    assert overlap(X, far).mu == 0 and overlap(X, far, pairs="all").per_pair.max() == 0
    assert bhattacharyya([1, 0], [0, 1]) == 0


def test_hand_computed_square():
    # the generated points fill cells (0,0) x3 and (1,1) x1; a sixth point lies beyond the top
    # edge 2h = 1.87 and one below the minimum: both count in q's total, in no reference cell
    G = np.array([[0, 0], [0.2, 0.1], [0.9, 0.3], [1.5, 1.8], [1.9, 0.0], [-0.5, 1.0]])
    p = 2 / 8
    expected = np.sqrt(p * 3 / 6) + np.sqrt(p * 1 / 6)
    o = overlap(SQUARE, G)
    assert o.pairs.tolist() == [[0, 1]]
    assert o.mu == pytest.approx(expected, rel=1e-14) and o.sigma == 0
    # "all": the diagonal pairs are 1-D overlaps over the bins [0, h), [h, 2h] and overflow
    o = overlap(SQUARE, G, pairs="all")
    diag0 = np.sqrt(0.5 * 3 / 6) + np.sqrt(0.5 * 1 / 6)
    diag1 = np.sqrt(0.5 * 4 / 6) + np.sqrt(0.5 * 2 / 6)
    np.testing.assert_allclose(o.per_pair, [diag0, expected, expected, diag1], rtol=1e-14)


def test_the_last_bin_is_closed():
    top = bin_edges(SQUARE)[0][-1]                       # 2h, as np.histogram closes its last bin
    o = overlap(SQUARE, [[top, top], [0, 0]])
    assert o.mu == pytest.approx(2 * np.sqrt(2 / 8 * 1 / 2), rel=1e-14)


def test_a_shifted_copy_is_counted_not_dropped():
    # shift the square by 1 along x: the points at x = 1 share the reference's right-hand cells,
    # those at x = 2 fall beyond the grid (2 > 2h) and carry half of q's mass into no cell
    o = overlap(SQUARE, SQUARE + [1, 0])
    assert o.mu == pytest.approx(2 * np.sqrt(2 / 8 * 2 / 8), rel=1e-14)
    assert 0 < o.mu < 1


def test_matches_histogram2d_on_random_data():
    R = gaussian(1500, 3, seed=2)
    G = 1.3 * gaussian(900, 3, seed=3) + 0.5          # partly outside the reference range
    o = overlap(R, G, pairs="all")
    expected = [histogram_overlap(R, G, i, j) for i, j in o.pairs]
    np.testing.assert_allclose(o.per_pair, expected, rtol=1e-12)
    assert 0.1 < o.mu < 0.95


@pytest.mark.parametrize("chunk", [30, 20000])
def test_counting_a_few_pairs_at_a_time_changes_nothing(monkeypatch, chunk):
    """The generated points are counted over runs of pairs sharing their first dimension, bounded
    by CHUNK_CELLS: one pair at a time (30) or a whole run (20000); the overlaps are those of
    histogram2d, bit for bit alike."""
    from replicate import compare

    R = gaussian(1500, 6, seed=4)
    G = 1.2 * gaussian(700, 6, seed=5) + 0.3
    whole = overlap(R, G, pairs="all")
    monkeypatch.setattr(compare, "CHUNK_CELLS", chunk)
    compare._references.clear()
    chunked = overlap(R, G, pairs="all")
    np.testing.assert_array_equal(chunked.per_pair, whole.per_pair)
    expected = [histogram_overlap(R, G, i, j) for i, j in whole.pairs]
    np.testing.assert_allclose(chunked.per_pair, expected, rtol=1e-12)



def test_scores_are_kept_by_the_content_of_the_arrays():
    """compare() scores the same trajectories once: equal content (other arrays) gets the kept
    overlaps, which are those of a recount; changed content is counted anew."""
    from replicate import compare as module

    R, G = gaussian(400, 3, seed=6), gaussian(300, 3, seed=7)
    first = compare(R, G)
    again = compare(R.copy(), G.copy())
    assert all(again[k] is first[k] for k in first)
    module._scores.clear()
    recount = compare(R, G)
    for k in first:
        assert recount[k] is not first[k] and recount[k].mu == first[k].mu
        np.testing.assert_array_equal(recount[k].per_pair, first[k].per_pair)
    moved = G.copy()
    moved[0, 0] += 1.0
    assert compare(R, moved)["position"] is not first["position"]
    assert compare(R, G, lengths=[200, 200])["speed"] is not first["speed"]

def test_pair_sets():
    R, G = gaussian(d=5), gaussian(d=5, seed=1)
    upper, full = overlap(R, G), overlap(R, G, pairs="all")
    assert len(upper.per_pair) == 10 and upper.pairs.tolist() == np.column_stack(np.triu_indices(5, 1)).tolist()
    assert len(full.per_pair) == 25 and full.pairs.tolist() == [[i, j] for i in range(5) for j in range(5)]
    square = full.per_pair.reshape(5, 5)
    np.testing.assert_allclose(square, square.T, rtol=1e-14)     # (i, j) and (j, i) are the same cells
    np.testing.assert_allclose(square[np.triu_indices(5, 1)], upper.per_pair, rtol=1e-14)


def test_standard_error():
    values = np.array([0.9, 0.7, 0.8, 0.6])
    o = Overlap.from_pairs(values, [[0, 1], [0, 2], [1, 2], [0, 3]])
    assert o.mu == pytest.approx(0.75)
    assert o.sigma == pytest.approx(np.sqrt(((values - 0.75) ** 2).sum() / 3) / 2)
    assert Overlap.from_pairs([0.5], [[0, 1]]).sigma == 0
    assert str(o) == "0.750 ± 0.065"
    with pytest.raises(ValueError):
        o.per_pair[0] = 1                                        # results are read-only
    R, G = gaussian(d=4), gaussian(d=4, seed=1)
    o = overlap(R, G)
    assert o.sigma == pytest.approx(o.per_pair.std(ddof=1) / np.sqrt(6))


def test_bhattacharyya():
    rng = np.random.default_rng(0)
    p, q = rng.random((4, 5)), rng.random((4, 5))
    p, q = p / p.sum(), q / q.sum()
    assert bhattacharyya(p, q) == bhattacharyya(q, p)
    assert bhattacharyya(p, p) == pytest.approx(1)
    assert bhattacharyya([0.5, 0.5], [1, 0]) == pytest.approx(np.sqrt(0.5))
    with pytest.raises(ValueError, match="non-negative"):
        bhattacharyya([1.5, -0.5], [0.5, 0.5])
    with pytest.raises(ValueError, match="normalise"):
        bhattacharyya([2, 0], [1, 0])
    with pytest.raises(ValueError, match="same shape"):
        bhattacharyya([1, 0], [1, 0, 0])


def test_speed_within_sequences():
    Y = np.arange(12.0).reshape(6, 2) ** 2
    np.testing.assert_array_equal(speed(Y), np.diff(Y, axis=0))
    np.testing.assert_array_equal(speed(Y, lengths=[2, 4]), np.diff(Y, axis=0)[[0, 2, 3, 4]])
    R, G = gaussian(d=3), gaussian(d=3, seed=1)
    result = compare(R, G, lengths=[1000, 1000], generated_lengths=[500, 1500])
    expected = overlap(speed(R, [1000, 1000]), speed(G, [500, 1500]))
    np.testing.assert_array_equal(result["speed"].per_pair, expected.per_pair)
    np.testing.assert_array_equal(result["position"].per_pair, overlap(R, G).per_pair)


def test_paired_test():
    R = gaussian(d=5)
    good = overlap(R, gaussian(d=5, seed=0)[::-1] + 0.01)
    bad = overlap(R, 1.5 * gaussian(d=5, seed=1) + 0.5)
    stat, p = paired_test(good, bad)
    assert p < 0.01 and stat == 55                      # all 10 differences positive: 1 + ... + 10
    assert paired_test(bad, good)[1] > 0.5
    assert paired_test(good, good) == (0.0, 1.0)
    with pytest.raises(ValueError, match="same dimension pairs"):
        paired_test(good, overlap(R, R, pairs="all"))


@settings(max_examples=60, deadline=None)
@given(arrays(float, st.tuples(st.integers(2, 30), st.just(3)),
              elements=st.floats(-1e3, 1e3, allow_subnormal=False)),
       arrays(float, st.tuples(st.integers(2, 30), st.just(3)),
              elements=st.floats(-1e6, 1e6, allow_subnormal=False)))
def test_overlap_lies_in_the_unit_interval(R, G):
    assume((np.ptp(R, axis=0) > 1e-6).all())
    for pairs in ("upper", "all"):
        o = overlap(R, G, pairs=pairs)
        assert ((o.per_pair >= 0) & (o.per_pair <= 1)).all()
        np.testing.assert_allclose(o.per_pair, [histogram_overlap(R, G, i, j) for i, j in o.pairs],
                                   rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(overlap(R, R).per_pair, 1, atol=1e-12)


@pytest.mark.parametrize("call, match", [
    (lambda: overlap(np.zeros((10, 0)), np.zeros((10, 0))), "d=0"),
    (lambda: overlap(np.r_[SQUARE, [[np.nan, 0]]], SQUARE), "reference contains NaN"),
    (lambda: overlap(SQUARE, np.r_[SQUARE, [[0, np.inf]]]), "generated contains NaN or infinity"),
    (lambda: overlap(SQUARE[:1], SQUARE), "reference has 1 frames; at least 2"),
    (lambda: overlap(SQUARE, SQUARE[:1]), "generated has 1 frames"),
    (lambda: overlap(SQUARE, np.zeros((5, 3))), "generated has d=3 dimensions but reference has d=2"),
    (lambda: overlap(SQUARE, SQUARE, pairs="lower"), "pairs='lower'"),
    (lambda: overlap(SQUARE[:, :1], SQUARE[:, :1]), "pairs='all' for the 1-D"),
    (lambda: overlap(np.c_[SQUARE, np.ones(8)], np.c_[SQUARE, np.ones(8)]), r"constant in dimension\(s\) \[2\]"),
    (lambda: compare(SQUARE, SQUARE[:2]), "generated has 2 frames; its speed histogram needs at least 2 speeds"),
    (lambda: compare(SQUARE, SQUARE, lengths=[4, 5]), "sums to 9"),
    (lambda: scott_bin_widths(np.arange(5.0)), "2-D"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_bins_are_those_of_a_search_of_the_edges_at_every_edge():
    """compare._codes guesses each bin by arithmetic: on points at every edge, one ulp either
    side of it, far outside the grid and in it, its bins are those of
    searchsorted(side="right"), the last in-range bin closed."""
    from replicate import compare

    R = gaussian(800, 3, seed=8) * [1.0, 1e-3, 1e4]
    edges = bin_edges(R)
    X = R.copy()
    for j, e in enumerate(edges):
        tried = np.r_[e, np.nextafter(e, -np.inf), np.nextafter(e, np.inf), -1e30, 1e30]
        X[:len(tried), j] = tried
    expected = np.column_stack([np.searchsorted(e, X[:, j], side="right") for j, e in enumerate(edges)])
    for j, e in enumerate(edges):
        expected[X[:, j] == e[-1], j] = len(e) - 1
    np.testing.assert_array_equal(compare._codes(X, edges), expected)
