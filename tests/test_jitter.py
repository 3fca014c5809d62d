"""Tracing a generated trajectory's high-frequency power to its parts (replicate.jitter)."""

import numpy as np
import pytest

from replicate.behaviour import BehaviourModel
from replicate.errors import InputError
from replicate.jitter import SOURCES, jitter_sources
from replicate.measures import acceleration_power, high_frequency_ratio
from test_behaviour_model import FPS, N_NEIGHBOURS, behaviour_source, known_sample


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


@pytest.fixture(scope="module", name="known_sample")
def known_sample_fixture():
    return known_sample()


@pytest.mark.slow
@pytest.mark.parametrize("level", [0.05, 0.1, 0.15, 0.2, 0.3])
def test_the_default_keeps_the_high_frequencies_of_noisy_data(known_sample, level):
    """A known model's trajectory plus white measurement noise of ``level`` times each
    parameter's spread. The default generation keeps its acceleration power above 5 Hz within
    the jitter claim's 0.7-1.3 (measured, seeds 3-4: 0.96-1.04 at 5%, where the groups model
    every frequency; 0.92-1.05 from 10% on, where they model the band below 5 Hz). At 20% and
    30% the steps are noise (negatively correlated), which sets the band. At 10% and 15% they
    are not (+0.41, +0.13), but groups fitted to every frequency give back 0.73 +- 0.03 and
    0.65 +- 0.03 of the data's power above 5 Hz (other draws of the 10% case: 0.63-0.71), which
    does not keep 0.7 by two standard errors; the fit's check then tries the band, which gives
    back about 1.05, and keeps it: split at 10%, the data's
    power above 5 Hz is 0.48 in the groups' reconstructions, 0.32 in their misfits and 0.2 in
    twice their covariance, which misfits drawn apart from the pieces lose. The noise added
    once more on top lands above 1.3 (1.8-2.0), so the band tells a doubled noise apart."""
    sd = level * known_sample.std(axis=0)
    Y = known_sample + sd * np.random.default_rng(2).standard_normal(known_sample.shape)
    model = BehaviourModel().fit(Y, FPS)
    assert model.group_band_ == (5.0 if level >= 0.1 else 0.0)
    checks = model.high_frequency_checks_            # the fit's own: both fits where it tried the band
    assert set(checks) == ({0.0} if level < 0.1 else {0.0, 5.0} if level < 0.2 else set())
    if len(checks) == 2:     # tried: every frequency did not keep 0.7 by two standard errors
        (power, se), (band, _) = checks[0.0], checks[5.0]
        assert power - 0.7 <= 2 * se and abs(np.log(band)) < abs(np.log(power))
    for seed in (3, 4):
        X = model.sample(6000, rng=seed)[0]
        twice = X + sd * np.random.default_rng(seed).standard_normal(X.shape)
        assert high_frequency_ratio(twice, Y, FPS) > 1.3
        assert 0.7 <= high_frequency_ratio(X, Y, FPS) <= 1.3
