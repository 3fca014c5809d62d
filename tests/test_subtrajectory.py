"""Tests of sub-trajectory resampling and timings (paper section 3.4.1)."""

import numpy as np
import pytest

from replicate.behaviour.subtrajectory import (SubTrajectories, extract_subtrajectories,
                                               piece_to_frames, resample_piece)

FPS = 25.0


def curve(n_frames=30, fps=FPS):
    """A smooth 3-D curve whose speed varies along it."""
    t = np.arange(n_frames) / fps
    return np.c_[np.sin(2 * t), np.cos(3 * t), t ** 2], t


def test_straight_line_at_constant_speed():
    t = np.arange(12) / FPS
    points = np.outer(t, [3.0, -1.0]) + [1.0, 2.0]
    s, delta = resample_piece(points, t, n_samples=50)
    i = np.arange(50) / 49
    np.testing.assert_allclose(s, points[0] + np.outer(i, points[-1] - points[0]), atol=1e-9)
    np.testing.assert_allclose(delta, i * t[-1], atol=1e-9)


def test_uniform_arc_length_and_timings_on_a_varying_speed_curve():
    # a circle arc traced with angle t**2: arc length grows as t**2, so point i is reached at
    # t = t_end * sqrt(i / (n - 1))
    t = np.linspace(0, 1.2, 40)
    points = np.c_[np.cos(t ** 2), np.sin(t ** 2)]
    s, delta = resample_piece(points, t)
    step = np.linalg.norm(np.diff(s, axis=0), axis=1)
    assert step.std() / step.mean() < 1e-3
    assert delta[0] == 0 and delta[-1] == pytest.approx(1.2)
    assert np.all(np.diff(delta) > 0)
    np.testing.assert_allclose(delta, 1.2 * np.sqrt(np.arange(50) / 49), atol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(s, axis=1), 1, atol=1e-4)


@pytest.mark.parametrize("n_points", [2, 3])
def test_short_pieces(n_points):
    points, t = curve(n_points)
    s, delta = resample_piece(points, t, n_samples=50)
    assert s.shape == (50, 3) and delta.shape == (50,)
    np.testing.assert_array_equal(s[[0, -1]], points[[0, -1]])
    assert delta[-1] == pytest.approx(t[-1]) and np.all(np.diff(delta) > 0)
    # PCHIP is exact for a line and within rounding of the spline for a parabola
    np.testing.assert_allclose(piece_to_frames(s, delta, FPS), points, atol=1e-6 * np.ptp(points))


def test_stationary_piece_is_resampled_equally_in_time():
    s, delta = resample_piece(np.ones((5, 2)), np.arange(5) / FPS, n_samples=9)
    np.testing.assert_allclose(delta, np.arange(9) / 8 * 4 / FPS)
    np.testing.assert_array_equal(s, 1.0)


def test_round_trip_reproduces_the_frames():
    points, t = curve(30)
    s, delta = resample_piece(points, t)
    frames = piece_to_frames(s, delta, FPS)
    assert frames.shape == points.shape
    # PCHIP (not a C2 spline) back to frames: about 2e-4 of the range on this curve
    np.testing.assert_allclose(frames, points, atol=5e-4 * np.ptp(points))


def test_piece_to_frames_repairs_sampled_timings():
    points, t = curve(30)
    s, delta = resample_piece(points, t)
    rng = np.random.default_rng(0)
    noisy = delta + 0.01 + rng.normal(0, 0.02, delta.shape)  # offset, non-monotone, with ties below
    noisy[10:14] = noisy[10]
    frames = piece_to_frames(s, noisy, FPS)
    assert np.isfinite(frames).all()
    np.testing.assert_array_equal(frames[[0, -1]], s[[0, -1]])
    duration = np.maximum.accumulate(noisy - noisy[0])[-1]
    assert len(frames) == max(1, round(duration * FPS)) + 1
    # a duration of a fraction of a frame still gives the piece's two ends
    two = piece_to_frames(s, np.linspace(0, 0.01, 50), FPS)
    np.testing.assert_array_equal(two, s[[0, -1]])
    np.testing.assert_array_equal(piece_to_frames(s, np.zeros(50), FPS), s[[0, -1]])


def test_a_timing_floor_crosses_a_backward_stretch_at_bounded_speed():
    """A timing that runs backwards: the running maximum holds points 10-39 at one instant and
    the frames jump across them; with a floor of a quarter of the mean step, no frame step exceeds
    what crossing one sampled interval per floored step allows, and the duration is kept."""
    s = np.c_[np.arange(50.0), np.zeros(50)]                # a line, one unit between samples
    delta = np.linspace(0, 2.0, 50)
    delta[10:40] = delta[9] - 0.01 * np.arange(1, 31)       # backwards, then a jump forwards
    plain = piece_to_frames(s, delta, FPS)
    floored = piece_to_frames(s, delta, FPS, min_step=0.25)
    assert len(plain) == len(floored) == round(2.0 * FPS) + 1
    np.testing.assert_array_equal(floored[[0, -1]], s[[0, -1]])
    step = lambda f: np.linalg.norm(np.diff(f, axis=0), axis=1).max()
    assert step(plain) > 10                                 # thirty points in no time
    # each unit interval now lasts at least 0.25 mean steps times the rescaling to the
    # duration (2 / 2.65 here): at most 1 / FPS / (0.75 * 0.25 * mean step) units per frame
    assert step(floored) <= (1 / FPS) / (0.75 * 0.25 * 2.0 / 49)
    # the members' own timings are monotone: a floor below their smallest step changes nothing
    points, t = curve(30)
    s2, d2 = resample_piece(points, t)
    small = np.diff(d2).min() / np.diff(d2).mean()
    np.testing.assert_allclose(piece_to_frames(s2, d2, FPS, min_step=0.99 * small), piece_to_frames(s2, d2, FPS), atol=1e-9)
    with pytest.raises(ValueError, match="min_step=1"):
        piece_to_frames(s, delta, FPS, min_step=1)


def test_extract_and_vector_layout():
    points, _ = curve(60)
    pieces = np.array([[0, 9], [9, 30], [30, 59]])
    sub = extract_subtrajectories(points, pieces, FPS, n_samples=50)
    assert isinstance(sub, SubTrajectories) and sub.fps == FPS
    assert sub.s.shape == (3, 50, 3) and sub.delta.shape == (3, 50)
    np.testing.assert_array_equal(sub.s[:, 0], points[pieces[:, 0]])
    np.testing.assert_array_equal(sub.s[:, -1], points[pieces[:, 1]])
    np.testing.assert_allclose(sub.delta[:, -1], np.diff(pieces, axis=1)[:, 0] / FPS)
    v = sub.vectors(time_weight=2.0)
    assert v.shape == (3, 50 * 3 + 50)
    np.testing.assert_array_equal(v[1, :3], sub.s[1, 0])      # point by point, then timings
    np.testing.assert_array_equal(v[:, 150:], 2.0 * sub.delta)
    np.testing.assert_array_equal(sub.vectors()[:, 150:], sub.delta)


def test_bad_input():
    points, t = curve(10)
    with pytest.raises(ValueError, match="at least 2"):
        resample_piece(points[:1], t[:1])
    with pytest.raises(ValueError, match="strictly increasing"):
        resample_piece(points, t[::-1])
    with pytest.raises(ValueError, match="NaN"):
        resample_piece(np.where(points > 0.5, np.nan, points), t)
    with pytest.raises(ValueError, match="d=0 columns"):
        resample_piece(np.zeros((10, 0)), t)
    with pytest.raises(ValueError, match="n_samples"):
        resample_piece(points, t, n_samples=1)
    with pytest.raises(ValueError, match="start < end"):
        extract_subtrajectories(points, [[3, 3]], FPS)
    with pytest.raises(ValueError, match="start < end"):
        extract_subtrajectories(points, [[0, 10]], FPS)
    with pytest.raises(ValueError, match="integer"):
        extract_subtrajectories(points, [[0.0, 5.0]], FPS)
    with pytest.raises(ValueError, match="fps"):
        extract_subtrajectories(points, [[0, 5]], 0)
    with pytest.raises(ValueError, match="delta"):
        piece_to_frames(points, t[:-1], FPS)
    sub = extract_subtrajectories(points, [[0, 5]], FPS)
    with pytest.raises(ValueError, match="time_weight"):
        sub.vectors(0)


def test_piece_to_frames_never_overshoots_a_jittered_timing():
    """Generated timings can be far from monotone; the frames must not fly off (a plain running
    maximum of δ sent some pieces beyond twice their range)."""
    from replicate.behaviour.subtrajectory import piece_to_frames

    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(300):
        s = np.cumsum(rng.normal(size=(50, 3)), axis=0)
        delta = np.linspace(0, 1.2, 50) + rng.normal(0, 0.05, 50)
        frames = piece_to_frames(s, delta, fps=25)
        span = s.max(axis=0) - s.min(axis=0)
        over = np.maximum(frames - s.max(axis=0), s.min(axis=0) - frames) / span
        worst = max(worst, over.max())
    assert worst <= 1e-9                      # PCHIP never leaves the knots' range
