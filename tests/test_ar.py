"""Tests of the AR(2) baseline: estimation, simulation, stability, persistence, bad input."""

import functools

import numpy as np
import pytest

from replicate.ar import AR2Process, fit_ar2

A1 = np.array([[0.5, 0.1, 0.0], [-0.2, 0.6, 0.1], [0.0, 0.1, 0.4]])
A2 = np.array([[0.2, 0.0, 0.05], [0.1, -0.1, 0.0], [0.0, 0.05, 0.3]])
B0 = np.array([[1.0, 0.0, 0.0], [0.3, 0.8, 0.0], [-0.2, 0.1, 0.5]])   # any gain; the fit returns C^{1/2}
MEAN = np.array([1.0, -2.0, 3.0])
N = 20000


def true_process():
    return AR2Process(MEAN, A1, A2, B0)


@functools.cache
def long_run():
    """A read-only 20000-frame sample of the true process (shared by several tests)."""
    Y = true_process().simulate(N, rng=1)
    Y.setflags(write=False)
    return Y


def lagged(Y, lengths):
    """Targets and ``[x_{k-2}, x_{k-1}]`` regressors, built sequence by sequence."""
    x = Y - Y.mean(axis=0)
    parts = np.split(x, np.cumsum(lengths)[:-1])
    target = np.vstack([p[2:] for p in parts])
    Z = np.vstack([np.hstack([p[:-2], p[1:-1]]) for p in parts])
    return target, Z


def test_recovers_the_true_process():
    Y = long_run()
    fit = fit_ar2(Y)
    assert fit.n_frames == N and fit.n_transitions == N - 2
    # asymptotic standard errors of least squares: Cov(row i of [A2 A1]) = C_ii (Z^T Z)^{-1}
    _, Z = lagged(Y, [N])
    C = B0 @ B0.T
    se = np.sqrt(np.outer(np.diag(C), np.diag(np.linalg.inv(Z.T @ Z))))
    coef = np.hstack([fit.A2, fit.A1])
    assert (np.abs(coef - np.hstack([A2, A1])) < 5 * se).all()
    # Var(C_ij estimate) ~ (C_ii C_jj + C_ij^2) / n for Gaussian innovations
    se_C = np.sqrt((np.outer(np.diag(C), np.diag(C)) + C ** 2) / N)
    assert (np.abs(fit.B0 @ fit.B0.T - C) < 5 * se_C).all()
    np.testing.assert_allclose(fit.B0, fit.B0.T)             # the symmetric square root
    np.testing.assert_allclose(fit.B0 @ fit.B0, fit.residual_cov, atol=1e-12)
    np.testing.assert_allclose(fit.mean, Y.mean(axis=0))


def test_agrees_with_statsmodels_var():
    from statsmodels.tsa.api import VAR

    Y = long_run()
    fit = fit_ar2(Y)
    res = VAR(Y - Y.mean(axis=0)).fit(2, trend="n")
    # statsmodels stacks lag matrices as coefs[0] = lag 1 = A1, coefs[1] = lag 2 = A2
    np.testing.assert_allclose(res.coefs[0], fit.A1, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res.coefs[1], fit.A2, rtol=0, atol=1e-8)
    # sigma_u divides by the residual degrees of freedom (n - 2d); ours is the ML estimate (/ n)
    assert res.nobs == fit.n_transitions and res.df_resid == fit.n_transitions - 2 * 3
    np.testing.assert_allclose(res.sigma_u * res.df_resid / res.nobs, fit.residual_cov, rtol=1e-8)
    np.testing.assert_allclose(res.sigma_u_mle, fit.residual_cov, rtol=1e-8)


def test_lengths_exclude_transitions_across_joins():
    rng = np.random.default_rng(3)
    proc = true_process()
    first, second = proc.simulate(400, rng=rng), proc.simulate(300, rng=rng) + 5.0   # a jump at the join
    Y = np.vstack([first, second])
    fit = fit_ar2(Y, lengths=[400, 300])
    assert fit.n_transitions == 398 + 298
    target, Z = lagged(Y, [400, 300])
    coef = np.linalg.lstsq(Z, target, rcond=None)[0].T
    np.testing.assert_allclose(np.hstack([fit.A2, fit.A1]), coef, atol=1e-10)
    resid = target - Z @ coef.T
    np.testing.assert_allclose(fit.residual_cov, resid.T @ resid / len(resid), atol=1e-10)
    joined = fit_ar2(Y)
    assert np.abs(joined.A1 - fit.A1).max() > 1e-3               # the join does matter
    np.testing.assert_allclose(fit_ar2(Y, lengths=[700]).A1, joined.A1)


def drift(seed: int) -> np.ndarray:
    """300 frames of white noise integrated twice in 3 dimensions: a drifting velocity, as a slow
    head movement over a short clip, where least squares puts a root outside the unit circle."""
    return np.cumsum(np.cumsum(np.random.default_rng(seed).standard_normal((300, 3)), axis=0), axis=0)


def test_yule_walker_recovers_the_true_process_and_agrees_with_least_squares():
    Y = long_run()
    yw, ml = fit_ar2(Y, method="yule-walker"), fit_ar2(Y)
    _, Z = lagged(Y, [N])
    se = np.sqrt(np.outer(np.diag(B0 @ B0.T), np.diag(np.linalg.inv(Z.T @ Z))))
    coef = np.hstack([yw.A2, yw.A1])
    assert (np.abs(coef - np.hstack([A2, A1])) < 5 * se).all()
    # the two estimators differ by O(1/N), far below their standard errors
    assert (np.abs(coef - np.hstack([ml.A2, ml.A1])) < 0.2 * se).all()
    np.testing.assert_allclose(yw.residual_cov, ml.residual_cov, rtol=0.01)
    assert yw.n_transitions == N - 2


def test_yule_walker_agrees_with_statsmodels_on_a_scalar_series():
    from statsmodels.regression.linear_model import yule_walker

    x = drift(0)[:, 0]
    rho, sigma = yule_walker(x, order=2, method="mle", result_object=False)
    fit = fit_ar2(x[:, None], method="yule-walker")
    np.testing.assert_allclose([fit.A1[0, 0], fit.A2[0, 0]], rho, rtol=1e-10)
    np.testing.assert_allclose(fit.residual_cov[0, 0], sigma ** 2, rtol=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_yule_walker_is_stable_where_least_squares_is_not(seed):
    Y = drift(seed)
    assert not fit_ar2(Y).is_stable()
    fit = fit_ar2(Y, method="yule-walker")
    assert 0.95 < fit.spectral_radius() < 1
    assert np.isfinite(fit.simulate(5000, rng=0)).all() and np.isfinite(fit.stationary_covariance()).all()


def test_yule_walker_lags_stay_within_their_sequences():
    rng = np.random.default_rng(3)
    proc = true_process()
    first, second = proc.simulate(400, rng=rng), proc.simulate(300, rng=rng) + 5.0   # a jump at the join
    Y = np.vstack([first, second])
    fit = fit_ar2(Y, lengths=[400, 300], method="yule-walker")
    x = Y - Y.mean(axis=0)
    parts = np.split(x, [400])
    G = [sum(p[h:].T @ p[:len(p) - h] for p in parts) / 700 for h in range(3)]
    coef = np.linalg.solve(np.block([[G[0], G[1]], [G[1].T, G[0]]]), np.hstack([G[1], G[2]]).T).T
    np.testing.assert_allclose(np.hstack([fit.A1, fit.A2]), coef, atol=1e-12)
    assert np.abs(fit_ar2(Y, method="yule-walker").A1 - fit.A1).max() > 1e-3      # the join does matter


def test_simulation_matches_the_stationary_moments():
    proc = true_process()
    Y = long_run()
    P = proc.stationary_covariance()
    # spectral radius 0.78 shrinks the effective sample size to ~N / 4: a covariance entry's
    # standard error is ~0.015 sqrt(P_ii P_jj) (measured over 20 seeds); allow 5 of them
    scale = np.sqrt(np.outer(np.diag(P), np.diag(P)))
    assert (np.abs(np.cov(Y.T) - P) < 0.075 * scale).all()
    # the mean's integrated autocorrelation time is below 10 frames
    assert (np.abs(Y.mean(axis=0) - MEAN) < 5 * np.sqrt(np.diag(P) * 10 / N)).all()


def test_stationary_covariance_of_a_scalar_ar2():
    a1, a2, s = 0.5, 0.24, 0.7
    proc = AR2Process([0.0], [[a1]], [[a2]], [[s]])
    # the textbook variance of y_k = a1 y_{k-1} + a2 y_{k-2} + s w_k
    var = (1 - a2) * s ** 2 / ((1 + a2) * ((1 - a2) ** 2 - a1 ** 2))
    np.testing.assert_allclose(proc.stationary_covariance(), [[var]], rtol=1e-12)


def test_companion_and_stability():
    np.testing.assert_array_equal(true_process().companion(),
                                  np.block([[A1, A2], [np.eye(3), np.zeros((3, 3))]]))
    # z^2 - 0.5 z - 0.24 has roots 0.8 and -0.3; z^2 + 0.81 has roots +-0.9i
    proc = AR2Process([0, 0], np.diag([0.5, 0.0]), np.diag([0.24, -0.81]), np.eye(2))
    assert proc.spectral_radius() == pytest.approx(0.9, abs=1e-12)
    assert proc.is_stable()
    unstable = AR2Process([0], [[1.2]], [[0.0]], [[1.0]])
    assert unstable.spectral_radius() == pytest.approx(1.2) and not unstable.is_stable()
    assert not AR2Process([0], [[1.0]], [[0.0]], [[1.0]]).is_stable()    # a random walk
    with pytest.raises(ValueError, match="unstable"):
        unstable.stationary_covariance()


def test_simulate_is_the_equation_3_recursion_and_deterministic():
    proc = true_process()
    initial = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    Y = proc.simulate(50, rng=7, initial=initial)
    assert Y.shape == (50, 3)
    np.testing.assert_array_equal(Y[:2], initial)
    w = np.random.default_rng(7).standard_normal((48, 3))
    x = np.zeros((50, 3))
    x[:2] = initial - MEAN
    for k in range(2, 50):
        x[k] = A2 @ x[k - 2] + A1 @ x[k - 1] + B0 @ w[k - 2]
    np.testing.assert_allclose(Y, x + MEAN, atol=1e-12)
    np.testing.assert_array_equal(Y, proc.simulate(50, rng=np.random.default_rng(7), initial=initial))
    assert not np.array_equal(Y, proc.simulate(50, rng=8, initial=initial))
    np.testing.assert_array_equal(proc.simulate(2, rng=0), [MEAN, MEAN])   # default start: the mean


def test_save_load_round_trip(tmp_path):
    fit = fit_ar2(long_run()[:500])
    fit.save(tmp_path / "ar")
    back = AR2Process.load(tmp_path / "ar")
    for key in ("mean", "A1", "A2", "B0", "residual_cov"):
        np.testing.assert_array_equal(getattr(back, key), getattr(fit, key))
    assert (back.n_frames, back.n_transitions) == (500, 498)
    true_process().save(tmp_path / "true")
    back = AR2Process.load(tmp_path / "true.npz")
    assert back.residual_cov is None and back.n_frames is None
    np.testing.assert_array_equal(back.simulate(20, rng=1), true_process().simulate(20, rng=1))


def test_fewest_frames():
    d = 3
    Y = np.random.default_rng(0).standard_normal((2 * d + 3, d))
    assert fit_ar2(Y).n_transitions == 2 * d + 1
    with pytest.raises(ValueError, match=r"at least 2\*d \+ 1 = 7 transitions"):
        fit_ar2(Y[:-1])
    # each sequence loses its first two frames: 9 frames as 4 + 5 give only 2 + 3 transitions
    with pytest.raises(ValueError, match="9 frames in 2 sequence"):
        fit_ar2(Y, lengths=[4, 5])


@pytest.mark.parametrize("Y, lengths, match", [
    (np.full((20, 2), np.nan), None, "NaN"),
    (np.c_[np.arange(20.0), np.r_[np.inf, np.zeros(19)]], None, "NaN or infinity"),
    (np.zeros((20, 0)), None, "d=0"),
    (np.arange(20.0), None, "2-D"),
    (np.c_[np.random.default_rng(0).standard_normal(20), np.ones(20)], None, r"constant in dimension\(s\) \[1\]"),
    (np.random.default_rng(0).standard_normal((20, 2)) @ [[1, 1, 2], [0, 1, 1]], None, "collinear"),
    (np.random.default_rng(0).standard_normal((20, 2)), [10, 9], "sums to 19"),
    (np.random.default_rng(0).standard_normal((20, 2)), [18, 2], "shorter than 3"),
    (np.random.default_rng(0).standard_normal((20, 2)), [10.0, 10.0], "integers"),
])
@pytest.mark.parametrize("method", ["ml", "yule-walker"])
def test_fit_bad_input(Y, lengths, match, method):
    with pytest.raises(ValueError, match=match):
        fit_ar2(Y, lengths=lengths, method=method)
    with pytest.raises(ValueError, match="method='ols' must be one of"):
        fit_ar2(np.random.default_rng(0).standard_normal((20, 2)), method="ols")


def test_process_bad_input():
    with pytest.raises(ValueError, match=r"A2 must have shape \(3, 3\)"):
        AR2Process(MEAN, A1, A2[:2], B0)
    with pytest.raises(ValueError, match="mean"):
        AR2Process([], A1, A2, B0)
    with pytest.raises(ValueError, match="B0 contains NaN"):
        AR2Process(MEAN, A1, A2, np.full((3, 3), np.nan))
    proc = true_process()
    with pytest.raises(ValueError, match="at least 2"):
        proc.simulate(1)
    with pytest.raises(ValueError, match=r"\(2, 3\)"):
        proc.simulate(10, initial=np.zeros(3))
