"""Tests of the PCA model."""

import numpy as np
import pytest

from replicate.pca import PCA


def data(n=200, d=6, rank=3, seed=0):
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(rng.standard_normal((d, rank)))[0].T
    return rng.standard_normal((n, rank)) * [5, 2, 1][:rank] @ basis + rng.standard_normal(d) * 3


@pytest.mark.parametrize("n, d", [(200, 6), (10, 50)])   # SVD and Gram routes
def test_reconstruction_and_variances(n, d):
    X = data(n, d)
    X0 = X.copy()
    pca = PCA().fit(X)
    np.testing.assert_array_equal(X, X0)                   # input untouched
    assert pca.n_components_ == 3
    np.testing.assert_allclose(pca.inverse_transform(pca.transform(X)), X, atol=1e-9)
    np.testing.assert_allclose(pca.components_ @ pca.components_.T, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(pca.variances_, pca.transform(X).var(axis=0, ddof=1), rtol=1e-9)
    np.testing.assert_allclose(pca.total_variance_, X.var(axis=0, ddof=1).sum(), rtol=1e-9)


@pytest.mark.parametrize("n, d", [(30, 20), (10, 50)])   # SVD and Gram routes
def test_both_routes_find_the_covariance_eigenvectors(n, d):
    X = data(n, d)
    pca = PCA().fit(X)
    evals, evecs = np.linalg.eigh(np.cov(X, rowvar=False))
    k = pca.n_components_
    top = evecs[:, ::-1][:, :k].T                            # largest eigenvalues first
    np.testing.assert_allclose(np.abs(pca.components_ @ top.T), np.eye(k), atol=1e-7)
    np.testing.assert_allclose(pca.variances_, evals[::-1][:k], rtol=1e-9)


def test_both_routes_agree():
    X = data(30, 20)
    small = PCA().fit(X[:15])                               # Gram route
    big = PCA().fit(np.repeat(X[:15], 2, axis=0))           # SVD route, same directions
    np.testing.assert_allclose(np.abs(small.components_), np.abs(big.components_), atol=1e-7)


def test_variance_fraction_and_count():
    X = data()
    full = PCA().fit(X)
    frac = np.cumsum(full.variances_) / full.total_variance_
    assert PCA(float(frac[0])).fit(X).n_components_ == 1
    assert PCA(float(frac[0]) + 1e-6).fit(X).n_components_ == 2
    assert PCA(1.0).fit(X).n_components_ == 3
    assert PCA(2).fit(X).n_components_ == 2
    with pytest.raises(ValueError):
        PCA(1.5).fit(X)


def test_single_sample_and_bad_input():
    pca = PCA(0.98).fit(np.ones((1, 4)))
    assert pca.n_components_ == 0
    np.testing.assert_array_equal(pca.inverse_transform(np.zeros(0)), np.ones(4))
    with pytest.raises(ValueError, match="NaN"):
        PCA().fit(np.array([[1.0, np.nan]]))
    with pytest.raises(ValueError):
        PCA().fit(np.zeros((0, 3)))


def test_round_trip_arrays():
    pca = PCA(0.9).fit(data())
    again = PCA.from_arrays(pca.to_arrays("s_"), "s_")
    np.testing.assert_array_equal(again.components_, pca.components_)
    assert again.total_variance_ == pca.total_variance_


@pytest.mark.parametrize("n, d", [(200, 6), (10, 50)])
def test_a_truncated_model_is_the_one_fitted_with_fewer_modes(n, d):
    X = data(n, d)
    full = PCA(None).fit(X)
    for keep in (0.9, 0.99, 2):
        alone, cut = PCA(keep).fit(X), full.truncated(keep)
        np.testing.assert_array_equal(cut.components_, alone.components_)
        np.testing.assert_array_equal(cut.variances_, alone.variances_)
        assert cut.total_variance_ == alone.total_variance_
