"""Tests of the model of one group of sub-trajectories (paper section 3.4.1, equation 2)."""

import numpy as np
import pytest

from replicate.behaviour.groups import GroupModel, duration_bandwidth, split_vector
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
    # the members' mean square: (n - 1) / n of the PCA's unbiased variances
    np.testing.assert_allclose(model.b_var_, model.pca_.variances_ * 2999 / 3000, rtol=1e-9)
    samples = model.sample(20000, rng=1)
    assert samples.shape == (20000, 20)
    np.testing.assert_allclose(samples.mean(axis=0), mean, atol=0.15)
    err = np.linalg.norm(np.cov(samples.T) - cov) / np.linalg.norm(cov)
    assert err < 0.08


def test_a_small_group_draws_with_its_members_spread():
    """Five members: the draws' mean square about the mean, per coordinate, is the members' own
    (the maximum-likelihood variance), not the unbiased estimate's 5/4 of it."""
    X, _, _ = low_rank_gaussian(5, seed=3)
    model = GroupModel(n_components=None).fit(X)
    drawn = model.sample(40000, rng=0)
    ratio = ((drawn - X.mean(axis=0)) ** 2).mean(axis=0).sum() / ((X - X.mean(axis=0)) ** 2).mean(axis=0).sum()
    assert ratio == pytest.approx(1.0, abs=0.03)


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


@pytest.mark.parametrize("density", ["kernel", "gaussian", "frames"])
@pytest.mark.parametrize("n_components", [0.9, 2, None])
def test_round_trip_many_groups_in_one_file(tmp_path, n_components, density):
    X = low_rank_gaussian(40, seed=4)[0]
    X[:, -1] = np.abs(X[:, -1]) + 1                    # a duration, positive
    groups = [GroupModel(n_components, density).fit(X[:30]), GroupModel(n_components, density).fit(X[30:31])]
    arrays = {}
    for k, g in enumerate(groups):
        arrays.update(g.to_arrays(f"group{k}_"))
    save_model(tmp_path / "groups", "groups", arrays, {"n_groups": 2})
    loaded, meta = load_model(tmp_path / "groups", "groups")
    for k, g in enumerate(groups):
        again = GroupModel.from_arrays(loaded, f"group{k}_")
        assert again.n_components == n_components and again.n_members_ == g.n_members_
        assert again.density == density and again.bandwidth_ == g.bandwidth_
        for name in ("durations_", "frame_mean_", "frame_cov_"):
            np.testing.assert_array_equal(getattr(again, name), getattr(g, name))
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
    with pytest.raises(ValueError, match="density='histogram' must be one of"):
        GroupModel(density="histogram").fit(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="NaN"):
        GroupModel().fit(np.full((3, 4), np.nan))
    with pytest.raises(ValueError, match="at least 1 are needed"):
        GroupModel().fit(np.zeros((0, 4)))
    with pytest.raises(ValueError, match="density='frames' weighs each member by its duration.*must be positive"):
        GroupModel(density="frames").fit(np.random.default_rng(0).standard_normal((5, 4)))
    with pytest.raises(ValueError, match="d=0"):
        split_vector(np.zeros(100), d=0, n_samples=50)
    with pytest.raises(ValueError, match="need 150"):
        split_vector(np.zeros(100), d=2, n_samples=50)
    with pytest.raises(ValueError, match="time_weight"):
        split_vector(np.zeros(150), d=2, n_samples=50, time_weight=0)


def test_conditioned_pieces_start_at_the_point_with_the_gaussian_conditional():
    """All modes kept: drawn given its first 2 coordinates, a vector starts there exactly and
    the rest follows the conditional of the group's Gaussian (mean and covariance in closed form)."""
    X, _, _ = low_rank_gaussian(4000, seed=3)
    model = GroupModel(n_components=None).fit(X, start_dims=2)
    m, Q, lam = model.mean_, model.pca_.components_, np.diag(model.b_var_)
    S = Q.T @ lam @ Q                                      # the model's covariance, rank 3
    x0 = m[:2] + np.array([1.0, -0.5])
    v = model.sample(40000, rng=5, start=x0)
    # exact up to the floor on the residual noise (1e-12 of the variance per coordinate: sd 1e-6)
    np.testing.assert_allclose(v[:, :2], np.broadcast_to(x0, (len(v), 2)), atol=1e-5)
    gain = S[2:, :2] @ np.linalg.inv(S[:2, :2])
    np.testing.assert_allclose(v[:, 2:].mean(axis=0), m[2:] + gain @ (x0 - m[:2]), atol=0.05)
    cond = S[2:, 2:] - gain @ S[:2, 2:]
    assert np.linalg.norm(np.cov(v[:, 2:].T) - cond) / np.linalg.norm(cond) < 0.05


def test_conditioning_with_unmodelled_residual_is_the_linear_gaussian_posterior():
    """Modes dropped: the start is an observation of b with the residual as noise, and b's
    posterior is the Schur complement of the joint Gaussian of (b, start)."""
    X, _, _ = low_rank_gaussian(4000, seed=4)
    X = X + 0.3 * np.random.default_rng(4).standard_normal(X.shape)
    model = GroupModel(n_components=2).fit(X, start_dims=3)
    lam, A = np.diag(model.b_var_), model.pca_.components_[:, :3].T
    joint = np.block([[lam, lam @ A.T], [A @ lam, A @ lam @ A.T + model.start_residual_var_ * np.eye(3)]])
    x0 = model.mean_[:3] + 0.5
    y = x0 - model.mean_[:3] - A @ model.b_mean_
    post_mean = model.b_mean_ + joint[:2, 2:] @ np.linalg.solve(joint[2:, 2:], y)
    post_cov = joint[:2, :2] - joint[:2, 2:] @ np.linalg.solve(joint[2:, 2:], joint[2:, :2])
    mean, chol = model.conditional(x0)
    np.testing.assert_allclose(mean, post_mean, rtol=1e-9)
    np.testing.assert_allclose(chol @ chol.T, post_cov, rtol=1e-9, atol=1e-12)
    b = model.pca_.transform(model.sample(40000, rng=6, start=x0))
    np.testing.assert_allclose(np.cov(b.T), post_cov, rtol=0.05, atol=1e-3)


def test_a_start_unlike_any_member_does_not_blow_the_piece_up():
    X, _, _ = low_rank_gaussian(2000, seed=5)
    model = GroupModel(n_components=None).fit(X, start_dims=2)
    far = model.mean_[:2] + 1e3
    mean, _ = model.conditional(far)
    z = (mean - model.b_mean_) / np.sqrt(model.b_var_)
    assert np.linalg.norm(z) == pytest.approx(np.sqrt(3))     # held at the group's typical radius
    assert np.abs(model.sample(2000, rng=7, start=far)).max() < 100


def test_a_one_member_group_borrows_the_variation_of_another():
    X, _, cov = low_rank_gaussian(3000, seed=6)
    donor = GroupModel(n_components=None).fit(X)
    member = X[:1] + 10.0
    single = GroupModel().fit(member)
    assert single.pca_.n_components_ == 0 and np.array_equal(single.sample(rng=0), member[0])   # a replay
    single.borrow(donor)
    samples = single.sample(20000, rng=1)
    np.testing.assert_allclose(samples.mean(axis=0), member[0], atol=0.15)     # around its member
    err = np.linalg.norm(np.cov(samples.T) - cov) / np.linalg.norm(cov)
    assert err < 0.08 and single.n_members_ == 1                                # varying as the donor


def skewed_group(n=400, seed=0, D=12):
    """Members whose first mode is skewed (an exponential), the others Gaussian."""
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(rng.standard_normal((D, 3)))[0]
    b = np.c_[rng.exponential(3.0, n) - 3.0, rng.standard_normal(n), 0.5 * rng.standard_normal(n)]
    return b @ basis.T + 2.0


def test_the_kernel_density_keeps_the_members_mean_variance_and_skew():
    """Variance-corrected kernel draws have the members' mean and per-mode variance, and their
    third moments shrunk by (1 + h^2)^(-3/2); the paper's Gaussian has the same first two
    moments and no skew."""
    X = skewed_group()
    kernel, gauss = GroupModel(None, density="kernel").fit(X), GroupModel(None).fit(X)
    q = kernel.pca_.n_components_
    assert q == 3 and kernel.bandwidth_ == pytest.approx(400 ** (-1 / 7)) and len(kernel.b_members_) == 400
    assert gauss.bandwidth_ == 0 and len(gauss.b_members_) == 0
    members = kernel.pca_.transform(X)
    third = np.mean((members - kernel.b_mean_) ** 3, axis=0)
    for model, shrink in ((kernel, (1 + kernel.bandwidth_ ** 2) ** -1.5), (gauss, 0.0)):
        b = model.pca_.transform(model.sample(200_000, rng=3))
        np.testing.assert_allclose(b.mean(axis=0), model.b_mean_, atol=0.03)
        np.testing.assert_allclose(b.var(axis=0), model.b_var_, rtol=0.02)
        drawn = np.mean((b - model.b_mean_) ** 3, axis=0)
        assert drawn[0] == pytest.approx(shrink * third[0], abs=0.05 * third[0]), model.density


def test_a_long_excursion_keeps_its_share_of_a_groups_frames():
    """Nineteen short small bumps and one long far one (a look-away among nods). The long one
    holds most of the group's frame-weighted mean square, since it lasts long. The Gaussian of
    the frames keeps it within the spread target (0.85-1.15 in standard deviation); the kernel
    density keeps most of it, and the paper's Gaussian, whose long draws are no farther out than
    its short ones, under half (as on the real clip cap12_edit)."""
    from replicate.behaviour.subtrajectory import piece_to_frames

    rng = np.random.default_rng(1)
    durations = np.r_[rng.integers(8, 14, 19), 80]
    heights = np.r_[1 + 0.2 * rng.standard_normal(19), 8.0]
    frames = [np.zeros((1, 2))]
    for n, a in zip(durations, heights):
        t = np.arange(1, n + 1) / n
        frames.append(np.c_[a * np.sin(np.pi * t), 0.3 * a * np.sin(2 * np.pi * t)])
    Y = np.concatenate(frames)
    ends = np.cumsum(durations)
    sub = extract_subtrajectories(Y, np.c_[np.r_[0, ends[:-1]], ends], 25.0)
    weight = 0.1 * np.sqrt(((Y - Y.mean(axis=0)) ** 2).sum(axis=1).mean()) / sub.delta.std()

    def frame_weighted_mean_square(vectors):
        pieces = [piece_to_frames(*split_vector(v, 2, 50, weight), 25.0)[:-1] for v in vectors]
        return sum((p[:, 0] ** 2).sum() for p in pieces) / sum(len(p) for p in pieces)

    data = frame_weighted_mean_square(sub.vectors(weight))
    kept = {density: frame_weighted_mean_square(GroupModel(density=density).fit(sub.vectors(weight)).sample(4000, rng=2)) / data
            for density in ("kernel", "frames", "gaussian")}
    assert 0.85 ** 2 < kept["frames"] < 1.15 ** 2 and kept["kernel"] > 0.7 and kept["gaussian"] < 0.5, kept


def test_frames_draws_take_a_smoothed_members_duration_and_the_frames_gaussian_given_it():
    """density="frames": each member weighs by its duration (the weighted mean and covariance
    are the frames'), every draw's last timing is a member's plus Silverman's bandwidth times a
    standard normal, reflected at the shortest member's (all modes kept, so exactly, up to the
    residual floor), and the rest is the conditional of the frames' Gaussian given it (mean and
    covariance in closed form)."""
    from scipy.stats import ks_2samp

    X = skewed_group(n=60, seed=2)
    X[:, -1] = np.exp(0.5 * X[:, 0])                   # durations: positive, skewed, tied to the shape
    model = GroupModel(None, density="frames").fit(X)
    D, b_members = X[:, -1], model.pca_.transform(X)
    w = D / D.sum()
    np.testing.assert_allclose(model.frame_mean_, w @ b_members, atol=1e-12)
    np.testing.assert_allclose(model.frame_cov_, np.cov(b_members.T, aweights=w, ddof=0), atol=1e-12)
    v = model.sample(60000, rng=4)
    h = duration_bandwidth(D)
    reference = np.random.default_rng(5)
    smoothed = D.min() + np.abs(reference.choice(D, 60000) + h * reference.standard_normal(60000) - D.min())
    assert v[:, -1].min() >= D.min() - 1e-6 and ks_2samp(v[:, -1], smoothed).pvalue > 0.01
    C, a = model.frame_cov_, model.pca_.components_[:, -1]
    gain = C @ a / (a @ C @ a + model.duration_residual_var_)
    b = model.pca_.transform(v)
    expected = model.frame_mean_ + np.outer(v[:, -1] - model.mean_[-1] - a @ model.frame_mean_, gain)
    cov = C - np.outer(gain, a @ C)
    np.testing.assert_allclose(b.mean(axis=0), expected.mean(axis=0), atol=0.03)
    assert np.linalg.norm(np.cov((b - expected).T) - cov) / np.linalg.norm(cov) < 0.05


def test_duration_bandwidth_is_silvermans_robust_rule():
    """0.9 min(s, IQR / 1.34) n^(-1/5): the interquartile range where one long piece widens s,
    the standard deviation where the range is 0, and 0 for equal durations."""
    D = np.r_[np.arange(10, 20), 200.0]
    iqr = np.subtract(*np.percentile(D, [75, 25]))
    assert duration_bandwidth(D) == pytest.approx(0.9 * iqr / 1.34 * 11 ** -0.2)
    tied = np.r_[np.full(9, 5.0), 1.0, 9.0]
    assert duration_bandwidth(tied) == pytest.approx(0.9 * tied.std(ddof=1) * 11 ** -0.2)
    assert duration_bandwidth(np.full(4, 3.0)) == 0
