"""Tests of the mean-shift segmentation into sub-trajectories (paper section 3.3)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from replicate.behaviour.segmentation import Segmentation, find_nodes, mean_shift_modes, segment

CENTRES = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0]])
VISITS = [0, 1, 0, 2, 0, 1, 0, 2, 0, 1, 0, 2, 0]


def blobs(seed, per=400):
    """Three well-separated unit Gaussian blobs, points in random order."""
    rng = np.random.default_rng(seed)
    Y = np.concatenate([c + rng.standard_normal((per, 2)) for c in CENTRES])
    return Y[rng.permutation(len(Y))]


def loops(seed, travel=30, noise=0.02):
    """Smooth loops between the centres in the order VISITS, slowing to a near stop at each."""
    rng = np.random.default_rng(seed)
    parts = []
    for a, b in zip(VISITS, VISITS[1:]):
        u = (1 - np.cos(np.pi * np.arange(travel) / travel)) / 2
        step = CENTRES[b] - CENTRES[a]
        side = np.array([-step[1], step[0]]) / np.linalg.norm(step)
        bump = rng.uniform(2, 6) * rng.choice([-1, 1]) * np.sin(np.pi * u)   # every loop differs
        parts.append(CENTRES[a] + np.outer(u, step) + np.outer(bump, side))
    Y = np.concatenate(parts + [CENTRES[VISITS[-1]][None]])
    return Y + noise * rng.standard_normal(Y.shape)


@pytest.mark.parametrize("seed, every", [(0, 1), (1, 1), (2, 7)])
def test_modes_of_a_known_mixture(seed, every):
    Y, n = blobs(seed), 150
    modes, radii = mean_shift_modes(Y, n, every)
    assert len(modes) == 3
    dist = np.linalg.norm(modes[:, None] - CENTRES[None], axis=2)
    assert sorted(dist.argmin(axis=1)) == [0, 1, 2]
    assert dist.min(axis=1).max() < 0.6
    # converged: one more mean-shift step leaves every mode where it is
    d, idx = cKDTree(Y).query(modes, k=n)
    np.testing.assert_allclose(Y[idx].mean(axis=1), modes, atol=1e-9)
    np.testing.assert_allclose(radii, d[:, -1])
    assert np.all(np.diff(radii) >= 0)                    # densest first


def test_stalled_estimates_are_credited_to_their_peak():
    # a flat kernel stalls all along the sparse loops; only the three centres are modes
    Y = loops(0)
    modes, _ = mean_shift_modes(Y, 38, 1)
    assert len(modes) == 3
    assert np.linalg.norm(modes[:, None] - CENTRES[None], axis=2).min(axis=1).max() < 1.5


@pytest.mark.parametrize("seed", range(3))
def test_one_node_per_visit_near_the_centre(seed):
    Y = loops(seed)
    seg = segment(Y, n_neighbours=38)
    assert isinstance(seg, Segmentation) and seg.n_neighbours == 38 and seg.every == 6
    dist = np.linalg.norm(Y[seg.nodes][:, None] - CENTRES[None], axis=2)
    assert dist.argmin(axis=1).tolist() == VISITS         # one node per pass, in time order
    assert dist.min(axis=1).max() < 1.5
    # the same centre is always the same mode, and different centres are different modes
    mode_of_centre = {c: {m for m, v in zip(seg.node_modes, VISITS) if v == c} for c in range(3)}
    assert all(len(m) == 1 for m in mode_of_centre.values())
    assert len(set.union(*mode_of_centre.values())) == 3
    assert np.all(np.diff(seg.nodes) >= 2)
    pieces = seg.pieces()
    assert pieces.shape == (len(VISITS) - 1, 2)
    np.testing.assert_array_equal(pieces[1:, 0], pieces[:-1, 1])
    assert seg.basin.shape == (len(Y),)


def test_defaults_segment_the_loops():
    seg = segment(loops(3))
    assert seg.n_neighbours == 19 and seg.every == 4        # round(sqrt(361)), floor(sqrt(19))
    assert len(seg.nodes) >= 2


def test_find_nodes_with_given_modes():
    # a back-and-forth 0 -> 10 -> 0 ... on a line: nodes exactly at the turning points
    t = np.arange(101)
    Y = np.c_[5 - 5 * np.cos(2 * np.pi * t / 40), np.zeros(101)]
    modes = np.array([[0.0, 0.0], [10.0, 0.0]])
    nodes, node_modes = find_nodes(Y, modes, np.array([1.0, 1.0]))
    np.testing.assert_array_equal(nodes, [0, 20, 40, 60, 80, 100])
    np.testing.assert_array_equal(node_modes, [0, 1, 0, 1, 0, 1])


def test_jitter_at_the_edge_is_one_visit():
    x = np.r_[np.linspace(5, 0, 10), 0.9 + 0.2 * (np.arange(9) % 2),   # in, flicker at r = 1, in
              np.linspace(0, 0.5, 5), np.linspace(0.5, 5, 10)]
    Y = np.c_[x, np.zeros_like(x)]
    modes, radii = np.zeros((1, 2)), np.ones(1)
    nodes, _ = find_nodes(Y, modes, radii, min_run=3)
    assert len(nodes) == 1
    nodes, _ = find_nodes(Y, modes, radii, min_run=1)       # every crossing counts
    assert len(nodes) > 2


def test_min_gap_keeps_the_node_nearer_its_mode():
    # basins touch: the visit to mode 1 lasts 3 frames, its node would be 1 frame after mode 0's
    Y = np.c_[np.r_[np.full(5, 0.5), 0.0, 1.6, 1.5, 1.7, np.full(5, 4.0)], np.zeros(14)]
    modes = np.array([[0.0, 0.0], [1.5, 0.0], [4.0, 0.0]])
    basin = np.r_[np.zeros(6, int), np.ones(3, int), np.full(5, 2)]
    nodes, node_modes = find_nodes(Y, modes, np.ones(3), basin=basin, min_gap=1)
    np.testing.assert_array_equal(nodes, [5, 7, 9])
    nodes, node_modes = find_nodes(Y, modes, np.ones(3), basin=basin, min_gap=3)
    np.testing.assert_array_equal(nodes, [5, 9])            # 5 and 7 both sit on their mode: first kept
    np.testing.assert_array_equal(node_modes, [0, 2])


def test_bad_input():
    Y = loops(0)
    with pytest.raises(ValueError, match="NaN"):
        segment(np.where(np.arange(len(Y))[:, None] == 5, np.nan, Y))
    with pytest.raises(ValueError, match="at least 3"):
        segment(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="d=0 columns"):
        segment(np.zeros((10, 0)))
    with pytest.raises(ValueError, match="n_neighbours"):
        mean_shift_modes(Y, len(Y) + 1, 1)
    with pytest.raises(ValueError, match="every"):
        mean_shift_modes(Y, 10, 0)
    with pytest.raises(ValueError, match="lower n_neighbours"):
        segment(np.ones((50, 2)))                           # one mode, one visit, one node
    with pytest.raises(ValueError, match="basin"):
        find_nodes(Y, CENTRES, np.ones(3), basin=np.zeros(3, int))


def test_a_default_that_finds_one_node_is_lowered(monkeypatch):
    """Where the default n finds fewer than 2 nodes, segment lowers it by NEIGHBOURS_STEP at a time
    until it finds 2, and records the n it used; a given n is refused instead."""
    import replicate.behaviour.segmentation as seg_module

    tried, real = [], seg_module.find_nodes

    def first_two_tries_find_one(Y, modes, radii, **kwargs):
        tried.append(len(modes))
        nodes, node_modes = real(Y, modes, radii, **kwargs)
        return (nodes[:1], node_modes[:1]) if len(tried) <= 2 else (nodes, node_modes)

    monkeypatch.setattr(seg_module, "find_nodes", first_two_tries_find_one)
    Y = loops(3)
    seg = segment(Y)
    n0 = seg_module.default_n_neighbours(len(Y))
    assert len(tried) == 3
    assert seg.n_neighbours == int(seg_module.NEIGHBOURS_STEP * int(seg_module.NEIGHBOURS_STEP * n0))
    assert seg.every == seg_module.default_every(seg.n_neighbours) and len(seg.nodes) >= 2
    tried.clear()
    with pytest.raises(ValueError, match="1 node"):
        segment(Y, n0)
    assert len(tried) == 1
