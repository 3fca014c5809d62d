"""Tests of the baselines' generator interface (AR(2), the i.i.d. floor, VAR(p) and video textures)."""

import numpy as np
import pytest

from replicate.ar import fit_ar2
from replicate.baselines import AR2, VAR, GaussianIID, default_max_order, estimator_note
from replicate.errors import InputError, NotFittedError
from replicate.generators import BASELINES
from replicate.video_textures import VideoTextures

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


def test_ar2_falls_back_to_yule_walker_only_where_the_ml_fit_is_unstable(tmp_path):
    ar = AR2().fit(trajectory(), FPS)
    assert ar.estimator_ == "ml" and ar.settings()["estimator"] == "ml" and estimator_note(ar.settings()) == ""
    # a drifting velocity over a short clip: least squares puts a root just outside the unit circle
    drift = np.cumsum(np.cumsum(np.random.default_rng(0).standard_normal((300, 3)), axis=0), axis=0)
    ar = AR2().fit(drift, FPS)
    assert ar.estimator_ == "yule-walker" and ar.is_stable()
    assert ar.ml_spectral_radius_ == fit_ar2(drift).spectral_radius() > 1
    np.testing.assert_array_equal(ar.process_.A1, fit_ar2(drift, method="yule-walker").A1)
    assert ar.settings() == {"spectral_radius": ar.process_.spectral_radius(), "estimator": "yule-walker",
                             "ml_spectral_radius": ar.ml_spectral_radius_}
    assert f"yule-walker (ml: {ar.ml_spectral_radius_:.3f})" in repr(ar)
    assert estimator_note(ar.settings()) == ("Yule-Walker: the maximum-likelihood fit's spectral radius "
                                             f"{ar.ml_spectral_radius_:.3f} is unstable")
    again = AR2.load(ar.save(tmp_path / "ar2"))
    assert again.settings() == ar.settings()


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


@pytest.mark.parametrize("cls", [*BASELINES.values(), VAR, VideoTextures])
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


def simulate_var3(n=6000, seed=0):
    """A stable VAR(3) in two dimensions with a constant, and its coefficients ``(3, 2, 2)``."""
    A = np.array([[[0.5, 0.1], [0.0, 0.4]], [[0.2, 0.0], [0.1, 0.2]], [[-0.3, 0.05], [0.0, 0.25]]])
    c = np.array([0.1, -0.2])
    rng = np.random.default_rng(seed)
    Y = np.zeros((n + 100, 2))
    for t in range(3, n + 100):
        Y[t] = c + sum(A[i] @ Y[t - 1 - i] for i in range(3)) + 0.5 * rng.standard_normal(2)
    return Y[100:], A, c


def test_var_recovers_the_order_and_coefficients_of_a_var3():
    """The order AIC chooses is the true 3, as statsmodels' own selection on the same data, and
    every coefficient lies within 4 of the estimator's standard errors of the truth."""
    from statsmodels.tsa.api import VAR as StatsmodelsVAR

    Y, A, c = simulate_var3()
    var = VAR().fit(Y, FPS)
    assert var.max_order_ == default_max_order(len(Y), 2) == 10
    assert var.order_ == 3 == StatsmodelsVAR(Y).select_order(var.max_order_, trend="c").selected_orders["aic"]
    se = StatsmodelsVAR(Y).fit(3, trend="c").stderr        # (1 + 3 d, d): the constant, then lag by lag
    assert np.all(np.abs(var.intercept_ - c) < 4 * se[0])
    for i in range(3):
        assert np.all(np.abs(var.coefs_[i] - A[i]) < 4 * se[1 + 2 * i:3 + 2 * i].T)
    assert var.is_stable()
    # its sample has the process's dynamics: refitted at order 3 it gives the coefficients back
    X, states = var.sample(6000, rng=2)
    np.testing.assert_array_equal(X[:3], Y[:3])
    assert not states.any()
    np.testing.assert_allclose(VAR(max_order=3).fit(X, FPS).coefs_, A, atol=0.06)


def test_var_of_several_sequences_is_the_fit_of_the_longest():
    Y = trajectory()
    joined, alone = VAR().fit(Y, FPS, lengths=[150, 250]), VAR().fit(Y[150:], FPS)
    assert joined.settings() == alone.settings() and joined.settings()["frames"] == 250
    np.testing.assert_array_equal(joined.coefs_, alone.coefs_)
    np.testing.assert_array_equal(joined.sample(60, rng=3)[0], alone.sample(60, rng=3)[0])


def test_var_flags_an_explosive_fit_and_refuses_what_it_cannot_fit():
    rng = np.random.default_rng(1)
    grow = np.cumprod(np.full((300, 2), 1.02), axis=0) + 0.01 * rng.standard_normal((300, 2))
    assert not VAR(max_order=2).fit(grow, FPS).is_stable()
    Y = trajectory()
    with pytest.raises(InputError, match="criterion='aicc'"):
        VAR(criterion="aicc").fit(Y, FPS)
    with pytest.raises(InputError, match="max_order=0"):
        VAR(max_order=0).fit(Y, FPS)
    with pytest.raises(InputError, match="needs at least"):
        VAR(max_order=5).fit(Y[:30], FPS)
    with pytest.raises(InputError, match="constant in dimension"):
        VAR().fit(np.c_[Y, np.ones(len(Y))], FPS)
    with pytest.raises(InputError, match="at least 2 parameters"):
        VAR().fit(Y[:, :1], FPS)
    for cls in (VAR, VideoTextures):          # units floating point cannot square, or no motion at all
        with pytest.raises(InputError, match="outside"):
            cls().fit(Y * 1e150, FPS)
        with pytest.raises(InputError, match="constant"):
            cls().fit(np.ones((400, 3)), FPS)
    var = VAR(criterion="bic").fit(Y, FPS)
    assert var.order_ == var.orders_["bic"] >= 1
    with pytest.raises(InputError, match=f"n_frames={var.order_} must be a whole number of at least {var.order_ + 1}"):
        var.sample(var.order_)
