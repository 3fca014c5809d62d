"""The claim measures on trajectories whose answers are known."""

import numpy as np
import pytest

from replicate.measures import (dispersion, high_frequency_ratio, junction_jumps, memorisation, piece_weighted_spread,
                                spread, swing_rate)

FPS = 25.0


def test_junction_jumps_finds_the_steps_at_the_starts():
    # five pieces of 10 frames moving by 0.1 a frame; jumping by 1 more where each starts
    starts = np.arange(0, 50, 10)
    smooth = 0.1 * np.arange(50)[:, None]
    assert junction_jumps(smooth, starts)["ratio"] == pytest.approx(1.0)
    jumpy = smooth + np.repeat(np.arange(5), 10)[:, None]
    j = junction_jumps(jumpy, starts)
    assert (j["junction"], j["within"], j["ratio"]) == pytest.approx((1.1, 0.1, 11.0))
    assert np.isnan(junction_jumps(smooth, [0])["ratio"])       # one piece: no junction


def test_high_frequency_ratio_is_one_on_itself_and_grows_with_jitter():
    t = np.arange(2000) / FPS
    Y = np.c_[np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 0.3 * t)]
    assert high_frequency_ratio(Y, Y, FPS) == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    noisy = Y + 0.01 * rng.standard_normal(Y.shape)
    assert high_frequency_ratio(noisy, Y + 0.005 * rng.standard_normal(Y.shape), FPS) == pytest.approx(4.0, rel=0.15)


def test_swing_rate_counts_half_cycles():
    t = np.arange(1000) / FPS                          # 40 s of a 0.5 Hz shake: 40 half cycles
    Y = np.sin(2 * np.pi * 0.5 * t)[:, None]
    assert swing_rate(Y, FPS) * 40 == pytest.approx(39, abs=1)
    assert swing_rate(0.01 * Y, FPS, reference=Y) == 0  # too small against the reference's spread


def test_memorisation_is_one_for_a_copy_and_zero_far_away():
    rng = np.random.default_rng(1)
    training = rng.standard_normal((500, 6))
    assert memorisation(training[::-1], training) == 1.0
    assert memorisation(training + 10, training) == 0.0
    half = np.r_[training[:100], rng.standard_normal((100, 6))]
    assert memorisation(half, training) == pytest.approx(0.5, abs=0.02)   # chance is small in 6-D


def test_dispersion_reads_the_scale_of_each_mode():
    rng = np.random.default_rng(2)
    training = rng.standard_normal((5000, 8))
    ratios = dispersion(training * np.arange(1, 9), training)
    assert ratios.shape == (6,)
    np.testing.assert_allclose(ratios, np.arange(1, 7), rtol=0.05)
    assert spread(3 * training) == pytest.approx(3 * spread(training))


def test_piece_weighted_spread_when_the_long_piece_carries_the_excursion():
    # an 8-frame piece at +-1 and four 2-frame pieces at +-0.5 (and a closing frame at 0, the
    # last piece's end): frame-weighted mean square (8 + 8 / 4) / 16 = 0.625, piece-weighted
    # (1 + 4 / 4) / 5 = 0.4, so the ratio is sqrt(0.4 / 0.625) = 0.8
    Y = np.r_[np.tile([1.0, -1.0], 4), np.tile([0.5, -0.5], 4), 0.0][:, None]
    pieces = np.array([[0, 8], [8, 10], [10, 12], [12, 14], [14, 16]])
    assert piece_weighted_spread(Y, pieces) == pytest.approx([0.8])
    even = np.array([[0, 4], [4, 8], [8, 12], [12, 16]])
    assert piece_weighted_spread(np.r_[np.tile([1.0, -1.0], 8), 0.0][:, None], even) == pytest.approx([1.0])


def test_group_spread_shares_by_hand():
    """Two groups: the data spend half their frames in each; the generated frames stay in group 0
    and so lose group 1's excursions, which its part of the moment shows."""
    from replicate.measures import group_spread_shares

    Y = np.r_[np.zeros(4), np.full(4, 2.0), [0.0]][:, None]           # mean 8/9; last frame in no piece
    pieces, labels = np.array([[0, 4], [4, 8]]), np.array([0, 1])
    generated, generated_labels = np.zeros((6, 1)), np.zeros(6, int)
    r = group_spread_shares(Y, pieces, labels, generated, generated_labels)
    centre = 8 / 9
    scale = (4 * centre ** 2 + 4 * (2 - centre) ** 2) / 8
    np.testing.assert_allclose(r["frames"]["data"], [0.5, 0.5])
    np.testing.assert_allclose(r["frames"]["generated"], [1.0, 0.0])
    np.testing.assert_allclose(r["moment"]["data"], [4 * centre ** 2 / 8 / scale, 4 * (2 - centre) ** 2 / 8 / scale])
    assert r["moment"]["data"].sum() == pytest.approx(1.0)
    np.testing.assert_allclose(r["moment"]["generated"], [centre ** 2 / scale, 0.0])
