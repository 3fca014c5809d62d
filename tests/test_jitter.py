"""Tracing a generated trajectory's high-frequency power to its parts (replicate.jitter)."""

import numpy as np
import pytest

from replicate.behaviour import BehaviourModel
from replicate.behaviour.model import band_gain, default_group_band, step_autocorrelation
from replicate.findings import Z_VERDICT
from replicate.errors import InputError
from replicate.jitter import SOURCES, jitter_sources
from replicate.measures import acceleration_power, high_frequency_ratio
from test_behaviour_model import FPS, N_NEIGHBOURS, behaviour_source


@pytest.fixture(scope="module")
def source():
    return behaviour_source(2000, seed=3)[0]


@pytest.fixture(scope="module")
def model(source):
    return BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS).fit(source, FPS)


def test_power_within_pieces_leaves_the_junctions_out():
    """Steps added at piece starts dominate the acceleration's power; measured within the pieces
    it is the smooth signal's again (up to the share of accelerations left out)."""
    t = np.arange(1000) / FPS
    smooth = np.c_[np.sin(2 * np.pi * t), np.cos(2 * np.pi * 0.7 * t)]
    smooth += 0.01 * np.random.default_rng(0).standard_normal(smooth.shape)      # white: power at every frequency
    starts = np.arange(0, 1000, 37)
    jumps = np.cumsum(np.isin(np.arange(1000), starts[1:]))[:, None] * np.array([[0.5, -0.3]])
    within = acceleration_power(smooth + jumps, FPS, starts=starts)
    assert acceleration_power(smooth + jumps, FPS) > 3 * acceleration_power(smooth, FPS)
    assert within == pytest.approx(acceleration_power(smooth, FPS), rel=0.1)


def test_the_generated_part_is_the_models_own_jitter(model, source):
    """"generated" is the jitter the evaluation reports, seed by seed; the parts are finite and
    the residual adds power of its own."""
    sources = jitter_sources(model, source, FPS, n_frames=1500, seeds=(4, 5))
    assert list(sources) == list(SOURCES)
    expected = [high_frequency_ratio(model.sample_pieces(1500, rng=s)[0], source, FPS) for s in (4, 5)]
    assert sources["generated"][0] == pytest.approx(np.mean(expected), rel=1e-12)
    assert sources["residual"][0] > 0
    assert all(np.isfinite(m) and m >= 0 and se >= 0 for m, se in sources.values())


def test_without_a_residual_process_the_residual_part_is_zero(source):
    plain = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS, residual_process=False).fit(source, FPS)
    sources = jitter_sources(plain, source, FPS, n_frames=800, seeds=(0, 1))
    assert sources["residual"] == (0.0, 0.0)
    assert sources["generated"] == pytest.approx(sources["pieces + junctions"], rel=1e-12)


def test_bad_requests_are_refused(model, source):
    with pytest.raises(InputError, match="no corrections"):
        jitter_sources(model, source, FPS, junction="none")
    with pytest.raises(InputError, match="at least one seed"):
        jitter_sources(model, source, FPS, seeds=())


@pytest.fixture(scope="module")
def known_sample():
    """6000 frames sampled from a known behaviour model: the paper's Gaussian groups fitted to
    the action source, fixed here so that the data do not move with the generator's defaults."""
    known = BehaviourModel(group_density="gaussian").fit(behaviour_source(6000, seed=5, noise=0.01)[0], FPS)
    return known.sample(6000, rng=1)[0]


def test_a_held_out_check_finds_the_noise_that_the_steps_do_not_show(known_sample):
    """At 10% measurement noise the frame steps still carry the motion (lag-1 autocorrelation
    +0.41), yet the groups fitted below 5 Hz score higher held out (measured: +0.0072 +- 0.0005
    over 4 seeds), so the default takes the band; on the noiseless sample every frequency scores
    higher (-0.016 +- 0.0005) and the groups keep it. The check is seeded: it gives the same."""
    noisy = known_sample + 0.1 * known_sample.std(axis=0) * np.random.default_rng(2).standard_normal(known_sample.shape)
    params = BehaviourModel().get_params()
    assert step_autocorrelation(noisy) > 0.3
    gain, se = band_gain(noisy, FPS, 5.0, **params)
    assert gain > Z_VERDICT * se and default_group_band(noisy, FPS, **params) == 5.0
    assert band_gain(noisy, FPS, 5.0, **params) == (gain, se)
    gain, se = band_gain(known_sample, FPS, 5.0, **params)
    assert gain < -Z_VERDICT * se and default_group_band(known_sample, FPS, **params) == 0.0
    # too short to hold any frames out: every frequency
    assert default_group_band(known_sample[:12], FPS, **params) == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("level", [0.05, 0.1, 0.2, 0.3])
def test_the_default_keeps_the_high_frequencies_of_noisy_data(known_sample, level):
    """A known model's trajectory plus white measurement noise of ``level`` times each
    parameter's spread. The default generation keeps its acceleration power above 5 Hz within
    the jitter claim's 0.7-1.3 with the groups below 5 Hz (measured, seeds 3-4: 1.11 at 5% and
    0.96-1.02 at 10%, where the held-out check chose it; about 1 at 20% and 30%, where the steps
    are noise; with every frequency in the groups 10% kept 0.63-0.65); the noise added once more
    on top lands above 1.3 (1.9-2.0), so the band tells a doubled noise apart."""
    sd = level * known_sample.std(axis=0)
    Y = known_sample + sd * np.random.default_rng(2).standard_normal(known_sample.shape)
    model = BehaviourModel().fit(Y, FPS)
    assert model.group_band_ == 5.0
    for seed in (3, 4):
        X = model.sample(6000, rng=seed)[0]
        twice = X + sd * np.random.default_rng(seed).standard_normal(X.shape)
        assert high_frequency_ratio(twice, Y, FPS) > 1.3
        assert 0.7 <= high_frequency_ratio(X, Y, FPS) <= 1.3
