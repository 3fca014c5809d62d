"""Tests of the baselines' generator interface (AR(2) and the i.i.d. floor)."""

import numpy as np
import pytest

from replicate.ar import fit_ar2
from replicate.baselines import AR2, GaussianIID
from replicate.errors import InputError, NotFittedError
from replicate.generators import BASELINES

FPS = 25.0


def trajectory(n=400, seed=0):
    t = np.arange(n) / FPS
    noise = np.random.default_rng(seed).standard_normal((n, 3))
    return np.c_[np.sin(2 * t), np.cos(3.1 * t), np.sin(0.7 * t)] + 0.05 * noise


def test_ar2_runs_the_fitted_process_from_the_first_two_frames():
    Y = trajectory()
    ar = AR2().fit(Y, FPS)
    generated, states = ar.sample(300, rng=4)
    expected = fit_ar2(Y).simulate(300, rng=4, initial=Y[:2])
    np.testing.assert_array_equal(generated, expected)
    np.testing.assert_array_equal(states, np.zeros(300, int))
    from_mean, _ = AR2(start="mean").fit(Y, FPS).sample(300, rng=4)
    np.testing.assert_array_equal(from_mean[:2], np.tile(Y.mean(axis=0), (2, 1)))


def test_iid_draws_independent_frames_of_the_data_moments():
    Y = trajectory()
    iid = GaussianIID().fit(Y, FPS)
    np.testing.assert_allclose(iid.mean_, Y.mean(axis=0))
    np.testing.assert_allclose(iid.cov_, np.cov(Y, rowvar=False))
    generated, states = iid.sample(20000, rng=1)
    assert generated.shape == (20000, 3) and not states.any()
    np.testing.assert_allclose(np.cov(generated, rowvar=False), iid.cov_, atol=0.02)
    lag1 = np.corrcoef(generated[1:, 0], generated[:-1, 0])[0, 1]
    assert abs(lag1) < 0.03                       # no dynamics


@pytest.mark.parametrize("cls", list(BASELINES.values()))
def test_every_baseline_shares_the_interface_and_round_trips(cls, tmp_path):
    Y = trajectory()
    model = cls()
    with pytest.raises(NotFittedError, match=r"not fitted yet .*call fit\(Y, fps\) first"):
        model.sample(10)
    assert model.fit(Y, FPS) is model and model.is_stable() and model.fps_ == FPS
    again = cls.load(model.save(tmp_path / "model"))
    np.testing.assert_array_equal(again.sample(50, rng=3)[0], model.sample(50, rng=3)[0])
    with pytest.raises(InputError, match="NaN"):
        cls().fit(np.where(Y > 0.9, np.nan, Y), FPS)
    with pytest.raises(InputError, match="fps"):
        cls().fit(Y, 0)
    with pytest.raises(InputError, match="sums to 10"):
        cls().fit(Y, FPS, lengths=[5, 5])


def test_an_unknown_start_is_refused():
    with pytest.raises(InputError, match="start='first'"):
        AR2(start="first").fit(trajectory(), FPS)
