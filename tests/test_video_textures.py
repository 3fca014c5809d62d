"""Tests of the video-textures generator (Schödl et al. 2000) on trajectories of repeated loops."""

import numpy as np
import pytest

from replicate.compare import compare
from replicate.errors import InputError
from replicate.video_textures import WINDOW, VideoTextures

FPS = 25.0


def loops(n_loops=12, seed=0):
    """Three closed loops of different shapes and speeds in three dimensions, each played
    ``n_loops / 3`` times in a random order, with a little noise: ``(n_frames, 3)``."""
    rng = np.random.default_rng(seed)
    shapes = []
    for period, a, b in ((40, 1.0, 0.5), (55, 0.6, 1.2), (30, 1.4, 0.9)):
        u = 2 * np.pi * np.arange(period) / period
        shapes.append(np.c_[a * np.cos(u), b * np.sin(u), 0.5 * np.sin(2 * u)])
    order = rng.permutation(np.repeat(np.arange(3), n_loops // 3))
    Y = np.concatenate([shapes[k] for k in order])
    return Y + 0.01 * rng.standard_normal(Y.shape)


def test_every_generated_step_is_a_step_of_the_recording():
    """A jump from frame i to frame j lands where frame i + 1 would have been: the step taken
    is the recording's own step out of frame i, up to the filter's window of mismatch."""
    Y = loops()
    model = VideoTextures().fit(Y, FPS)
    X, source = model.sample(5000, rng=1)
    np.testing.assert_array_equal(X, Y[source])
    continued = source[1:] == source[:-1] + 1
    assert 0 < continued.mean() < 1                       # it both plays on and jumps
    # where it jumps, the frame landed on is close to the one the recording would have played
    # next: nine in ten within half the recording's median step (measured: 0.036 against 0.157),
    # every one within its largest (0.20 against 0.80)
    mismatch = np.linalg.norm(Y[source[1:]] - Y[source[:-1] + 1], axis=1)[~continued]
    step = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    assert np.quantile(mismatch, 0.9) < 0.5 * np.median(step) and mismatch.max() < step.max()
    # and no jump skips or repeats frames of the moment it follows
    assert np.all(np.abs(source[1:] - (source[:-1] + 1))[~continued] > WINDOW)


def test_the_walk_never_stalls_at_the_end_of_the_recording():
    """Far longer than the recording, the walk never reaches its last frame, never stands
    still, and visits all of it but the end it anticipates."""
    Y = loops()
    model = VideoTextures().fit(Y, FPS)
    _, source = model.sample(50 * len(Y), rng=2)
    assert source.max() < len(Y) - 1 and np.all(np.diff(source) != 0)
    assert len(np.unique(source)) > 0.9 * len(Y)
    assert not model.probabilities_[-1].any() and np.allclose(model.probabilities_[:-1].sum(axis=1), 1)


def test_a_held_out_take_of_the_same_loops_scores_close_to_the_training():
    """It copies its recording, so it scores high against it; another take of the same loops
    scores within 0.05 of that: what it copies is the behaviour, not this take's noise."""
    train, take = loops(seed=0), loops(seed=1)
    X, _ = VideoTextures().fit(train, FPS).sample(len(train), rng=3)
    on_train, held = compare(train, X), compare(take, X)
    assert on_train["position"].mu > 0.85 and on_train["speed"].mu > 0.85
    for kind in ("position", "speed"):
        assert held[kind].mu > on_train[kind].mu - 0.05, kind


def test_no_walk_crosses_from_one_sequence_into_the_next():
    """Several sequences (lengths): a sequence's last frame is a dead end like the recording's,
    never played on into the next sequence's first."""
    Y = loops()
    half = len(Y) // 2
    model = VideoTextures().fit(Y, FPS, lengths=[half, len(Y) - half])
    assert model.next_[half - 1, 0] == half - 1 and not model.probabilities_[half - 1].any()
    _, source = model.sample(20000, rng=4)
    assert half - 1 not in source and len(Y) - 1 not in source


def test_too_short_a_recording_is_refused():
    with pytest.raises(InputError, match="at least"):
        VideoTextures().fit(loops()[:10], FPS)
    with pytest.raises(InputError, match="n_frames=0"):
        VideoTextures().fit(loops(), FPS).sample(0)
