"""Tests of the agglomerative grouping of sub-trajectories (paper section 3.4.2)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replicate.behaviour.clustering import GroupingResult, group_subtrajectories


def total_variance(U):
    return ((U - U.mean(axis=0)) ** 2).sum(axis=1).mean()


def brute_force(X, n_groups):
    """The paper's algorithm read literally: every pair's union variance from its members."""
    groups = [[i] for i in range(len(X))]
    ids = list(range(len(X)))
    merges = []
    while len(groups) > n_groups:
        v, i, j = min((total_variance(X[groups[i] + groups[j]]), i, j)
                      for i in range(len(groups)) for j in range(i + 1, len(groups)))
        merges.append((min(ids[i], ids[j]), max(ids[i], ids[j]), v))
        groups[i] += groups.pop(j)
        ids[i] = len(X) + len(merges) - 1
        ids.pop(j)
    labels = np.empty(len(X), int)
    for k, g in enumerate(sorted(groups, key=min)):           # numbered by first appearance
        labels[g] = k
    return np.array(merges).reshape(-1, 3), labels


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), P=st.integers(1, 14), D=st.integers(1, 5),
       data=st.data())
def test_matches_brute_force_merge_for_merge(seed, P, D, data):
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((P, D)) * rng.uniform(0.1, 10) + rng.uniform(-1e3, 1e3, D)
    K = data.draw(st.integers(1, P))
    result = group_subtrajectories(X, K)
    merges, labels = brute_force(X, K)
    np.testing.assert_array_equal(result.merges[:, :2], merges[:, :2])
    np.testing.assert_allclose(result.merges[:, 2], merges[:, 2], rtol=1e-7, atol=1e-9)
    np.testing.assert_array_equal(result.labels, labels)
    for k in range(K):
        assert result.variances[k] == pytest.approx(total_variance(X[labels == k]), rel=1e-7, abs=1e-9)


def test_well_separated_clusters():
    rng = np.random.default_rng(1)
    truth = rng.integers(0, 5, 300)
    centres = rng.standard_normal((5, 750)) * 10
    X = centres[truth] + rng.standard_normal((300, 750))
    result = group_subtrajectories(X, 5)
    assert isinstance(result, GroupingResult) and result.n_groups == 5
    # the same partition, numbered by first appearance
    _, first = np.unique(truth, return_index=True)
    relabel = np.argsort(np.argsort(first))
    np.testing.assert_array_equal(result.labels, relabel[truth])
    assert result.merges.shape == (295, 3)
    assert np.all(result.merges[:, 0] < result.merges[:, 1])
    assert result.merges[:, 1].max() < 300 + 295


def test_variance_threshold_stops_before_the_first_larger_merge():
    rng = np.random.default_rng(2)
    X = rng.standard_normal((40, 6))
    full = group_subtrajectories(X, 1)
    limit = float(np.median(full.merges[:, 2]))
    cut = int(np.argmax(full.merges[:, 2] > limit))
    result = group_subtrajectories(X, max_variance=limit)
    np.testing.assert_array_equal(result.merges, full.merges[:cut])
    assert result.n_groups == 40 - cut
    both = group_subtrajectories(X, 30, max_variance=limit)   # the first rule reached stops
    assert both.n_groups == max(30, 40 - cut)


def test_translation_invariant_and_no_merge_at_k_equals_p():
    rng = np.random.default_rng(3)
    X = rng.standard_normal((25, 8))
    a = group_subtrajectories(X, 4)
    b = group_subtrajectories(X + 1e6, 4)                     # centring keeps the precision
    np.testing.assert_array_equal(a.merges[:, :2], b.merges[:, :2])
    np.testing.assert_allclose(a.merges[:, 2], b.merges[:, 2], rtol=1e-6)
    same = group_subtrajectories(X, 25)
    np.testing.assert_array_equal(same.labels, np.arange(25))
    assert same.merges.shape == (0, 3) and np.all(same.variances == 0)


def test_bad_input():
    X = np.zeros((5, 3))
    with pytest.raises(ValueError, match=r"n_groups=6 must lie in \[1, 5\]"):
        group_subtrajectories(X, 6)
    with pytest.raises(ValueError, match="n_groups=0"):
        group_subtrajectories(X, 0)
    with pytest.raises(ValueError, match="NaN"):
        group_subtrajectories(np.full((5, 3), np.nan), 2)
    with pytest.raises(ValueError, match="n_groups .* or max_variance"):
        group_subtrajectories(X)
    with pytest.raises(ValueError, match="max_variance"):
        group_subtrajectories(X, max_variance=-1.0)
    with pytest.raises(ValueError, match="at least 1 are needed"):
        group_subtrajectories(np.zeros((0, 3)), 1)
