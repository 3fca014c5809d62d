"""Tests of the model of one group of sub-trajectories (paper section 3.4.1, equation 2)."""

import numpy as np
import pytest

from replicate.behaviour.groups import GroupModel, split_vector
from replicate.behaviour.subtrajectory import extract_subtrajectories
from replicate.io import load_model, save_model


def low_rank_gaussian(n, seed=0, D=20):
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(rng.standard_normal((D, 3)))[0]     # orthonormal columns
    mean = rng.standard_normal(D) * 5
    sd = np.array([4.0, 2.0, 0.5])
    cov = basis @ np.diag(sd ** 2) @ basis.T
    return mean + rng.standard_normal((n, 3)) * sd @ basis.T, mean, cov


def test_recovers_a_known_gaussian():
    X, mean, cov = low_rank_gaussian(3000)
    model = GroupModel(n_components=None).fit(X)
    assert model.n_members_ == 3000 and model.pca_.n_components_ == 3
    np.testing.assert_allclose(model.mean_, X.mean(axis=0))
    np.testing.assert_allclose(model.b_var_, model.pca_.variances_, rtol=1e-9)
    samples = model.sample(20000, rng=1)
    assert samples.shape == (20000, 20)
    np.testing.assert_allclose(samples.mean(axis=0), mean, atol=0.15)
    err = np.linalg.norm(np.cov(samples.T) - cov) / np.linalg.norm(cov)
    assert err < 0.08


def test_default_keeps_95_percent_of_the_variance():
    X, _, cov = low_rank_gaussian(3000)
    model = GroupModel().fit(X)                       # variances 16, 4, 0.25: two modes reach 95 %
    assert model.n_components == 0.95 and model.pca_.n_components_ == 2
    kept = np.trace(np.cov(model.sample(20000, rng=2).T)) / np.trace(cov)
    assert kept == pytest.approx(20 / 20.25, abs=0.03)


def test_singleton_group_samples_its_member():
    v = np.arange(12.0)
    model = GroupModel().fit(v[None])
    assert model.n_members_ == 1 and model.pca_.n_components_ == 0
    np.testing.assert_array_equal(model.sample(rng=0), v)
    np.testing.assert_array_equal(model.sample(4, rng=0), np.tile(v, (4, 1)))


def test_sampling_is_deterministic_for_a_seed():
    model = GroupModel().fit(low_rank_gaussian(50)[0])
    one = model.sample(rng=7)
    assert one.shape == (20,)
    np.testing.assert_array_equal(one, model.sample(rng=7))
    np.testing.assert_array_equal(model.sample(5, rng=np.random.default_rng(3)),
                                  model.sample(5, rng=np.random.default_rng(3)))
    assert not np.array_equal(model.sample(rng=7), model.sample(rng=8))


@pytest.mark.parametrize("n_components", [0.9, 2, None])
def test_round_trip_many_groups_in_one_file(tmp_path, n_components):
    X = low_rank_gaussian(40, seed=4)[0]
    groups = [GroupModel(n_components).fit(X[:30]), GroupModel(n_components).fit(X[30:31])]
    arrays = {}
    for k, g in enumerate(groups):
        arrays.update(g.to_arrays(f"group{k}_"))
    save_model(tmp_path / "groups", "groups", arrays, {"n_groups": 2})
    loaded, meta = load_model(tmp_path / "groups", "groups")
    for k, g in enumerate(groups):
        again = GroupModel.from_arrays(loaded, f"group{k}_")
        assert again.n_components == n_components and again.n_members_ == g.n_members_
        np.testing.assert_array_equal(again.sample(3, rng=5), g.sample(3, rng=5))


def test_split_vector_inverts_the_layout():
    rng = np.random.default_rng(0)
    Y = np.cumsum(rng.standard_normal((40, 4)), axis=0)
    sub = extract_subtrajectories(Y, np.array([[0, 10], [10, 39]]), 25.0, n_samples=20)
    v = sub.vectors(time_weight=3.0)
    s, delta = split_vector(v, d=4, n_samples=20, time_weight=3.0)
    np.testing.assert_array_equal(s, sub.s)
    np.testing.assert_allclose(delta, sub.delta)
    s1, delta1 = split_vector(v[1], 4, 20, 3.0)
    assert s1.shape == (20, 4) and delta1.shape == (20,)


def test_bad_input():
    with pytest.raises(ValueError, match="NaN"):
        GroupModel().fit(np.full((3, 4), np.nan))
    with pytest.raises(ValueError, match="non-empty"):
        GroupModel().fit(np.zeros((0, 4)))
    with pytest.raises(ValueError, match="d=0"):
        split_vector(np.zeros(100), d=0, n_samples=50)
    with pytest.raises(ValueError, match="need 150"):
        split_vector(np.zeros(100), d=2, n_samples=50)
    with pytest.raises(ValueError, match="time_weight"):
        split_vector(np.zeros(150), d=2, n_samples=50, time_weight=0)
