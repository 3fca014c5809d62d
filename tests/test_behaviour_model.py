"""Tests of the behaviour model: fit, generation with and without residuals, persistence."""

import json

import numpy as np
import pytest

from replicate.ar import fit_ar2
from replicate.behaviour import BehaviourModel
from replicate.behaviour.model import SMOOTH_FRAMES, default_group_band, step_autocorrelation
from replicate.compare import compare
from replicate.errors import InputError, NotFittedError
from replicate.measures import high_frequency_ratio

FPS = 25.0
# Five actions between three nodes A, B, C: (start node, end node, bump axis, bump height).
ACTIONS = [(0, 1, 2, 1.5), (1, 0, 2, -1.5), (1, 0, 3, 1.5), (0, 2, 3, -1.5), (2, 0, 2, 1.5)]
# About 500 of the 3000 frames hold at each node. Mean shift needs a window spanning many holds
# to see one density mode per node: 150 to 400 neighbours find exactly the 3 nodes on every seed
# tried, while the default sqrt(N) = 55 also finds modes inside the holds and along the moves.
N_NEIGHBOURS = 300


def next_action(history, rng):
    """The grammar: at B, action 1 if the action before the last was 4, else 2 (second order);
    at A, 0 or 3 at random; at C, 4."""
    end = ACTIONS[history[-1]][1]
    if end == 1:
        return 1 if len(history) > 1 and history[-2] == 4 else 2
    if end == 0:
        return 0 if rng.random() < 0.5 else 3
    return 4


def behaviour_source(n_frames, seed=0, d=4, jitter=0.02, noise=0.03, hold=8, duration=(8, 13)):
    """A trajectory of actions: eased moves between jittered node points, each with a bump of
    random amplitude (0.8-1.2 times its template) and a random duration, then a hold.

    Returns the ``(n_frames, d)`` trajectory and the action of each frame (-1 while holding).
    """
    rng = np.random.default_rng(seed)
    nodes = np.zeros((3, d))
    nodes[0, 0], nodes[1, 0], nodes[2, 1] = -3, 3, 4
    frames, actions, history = [], [], [0]
    pos, total = nodes[0] + jitter * rng.standard_normal(d), 0
    while total < n_frames:
        a = history[-1]
        _, end_node, axis, height = ACTIONS[a]
        end = nodes[end_node] + jitter * rng.standard_normal(d)
        n = int(rng.integers(*duration))
        u = np.arange(1, n + 1) / n
        bump = np.zeros(d)
        bump[axis] = height * rng.uniform(0.8, 1.2)
        path = pos + np.outer((1 - np.cos(np.pi * u)) / 2, end - pos) + np.outer(np.sin(np.pi * u), bump)
        frames += [path, np.repeat(end[None], hold, axis=0)]
        actions += [np.full(n, a), np.full(hold, -1)]
        total, pos = total + n + hold, end
        history.append(next_action(history, rng))
    Y = np.concatenate(frames)[:n_frames]
    return Y + noise * rng.standard_normal(Y.shape), np.concatenate(actions)[:n_frames]


def known_sample(n_frames=6000):
    """``n_frames`` sampled from a known behaviour model: the paper's Gaussian groups, on every
    frequency, fitted to 6000 frames of the action source; its settings are given, so that
    the data do not move with the generator's defaults."""
    from replicate.behaviour import BehaviourModel

    known = BehaviourModel(group_density="gaussian", group_band=0).fit(behaviour_source(6000, seed=5, noise=0.01)[0], FPS)
    return known.sample(n_frames, rng=1)[0]


def true_actions(model, actions):
    """The action of each fitted piece (the one whose middle frame it contains), -1 if it
    contains none or several."""
    moving = actions >= 0
    first = np.flatnonzero(moving & (np.r_[-1, actions[:-1]] != actions))
    last = np.flatnonzero(moving & (np.r_[actions[1:], -1] != actions))
    middle = (first + last) // 2
    out = np.full(len(model.pieces_), -1)
    for i, (a, b) in enumerate(model.pieces_):
        inside = middle[(middle >= a) & (middle < b)]
        if len(inside) == 1:
            out[i] = actions[inside[0]]
    return out


def path_fraction(piece):
    """How far along its path each frame of a piece is, from 0 to 1."""
    steps = np.linalg.norm(np.diff(piece, axis=0), axis=1)
    return np.r_[0, np.cumsum(steps)] / steps.sum()


def junction_steps(Y, labels):
    """Frame-to-frame steps at label changes (junctions) and elsewhere."""
    step = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    at = labels[1:] != labels[:-1]
    return step[at], step[~at]


@pytest.fixture(scope="module")
def source():
    return behaviour_source(3000, seed=0)


@pytest.fixture(scope="module")
def model(source):
    return BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS).fit(source[0], FPS)


@pytest.fixture(scope="module")
def plain_model(source):
    """Without the residual: generated pieces are their groups' draws plus the junction
    correction, nothing else."""
    return BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS, residual_process=False).fit(source[0], FPS)


def test_fitted_attributes(model, source):
    Y = source[0]
    P = len(model.pieces_)
    assert model.d_ == 4 and model.fps_ == FPS
    assert model.labels_.shape == (P,) and set(model.labels_) == set(range(5))
    assert len(model.groups_) == 5 and sum(g.n_members_ for g in model.groups_) == P
    assert model.label_lengths_.sum() == P
    assert model.vlmm_.n_labels_ == 5 and model.vlmm_.counts_[()].sum() == P
    np.testing.assert_array_equal(model.pieces_, model.segmentation_.pieces())
    assert model.pieces_[-1, 1] < len(Y)


def test_recovers_the_actions_and_their_grammar(model, source):
    actions = true_actions(model, source[1])
    matched = actions >= 0
    assert matched.mean() >= 0.9                    # pieces are single actions
    table = np.zeros((5, 5), int)                   # group x action
    np.add.at(table, (model.labels_[matched], actions[matched]), 1)
    assert table.max(axis=1).sum() / table.sum() >= 0.9      # each group is one action
    assert table.max(axis=0).sum() / table.sum() >= 0.9      # each action is one group
    group = table.argmax(axis=0)                    # action -> its group
    # the second-order rule at node B: "4 0" -> 1, "1 0" or "2 0" -> 2
    vlmm = model.vlmm_
    assert vlmm.next_distribution([group[4], group[0]])[group[1]] > 0.9
    assert vlmm.next_distribution([group[1], group[0]])[group[2]] > 0.9
    assert vlmm.next_distribution([group[3]])[group[4]] > 0.9


def test_samples_score_like_the_source_and_better_than_ar2(model, source):
    Y = source[0]
    generated, _ = model.sample(len(Y), rng=1)
    independent, _ = behaviour_source(len(Y), seed=1)
    ar = fit_ar2(Y).simulate(len(Y), rng=1)
    ours, theirs, baseline = (compare(Y, X) for X in (generated, independent, ar))
    # measured over 5 seeds without the residual: position 0.96 (ours), 0.99 (source),
    # 0.36 (AR); speed 0.84-0.85, 0.95, 0.63, each group's PCA dropping the frame noise; with it
    # (seeds 1-3) position 0.96, speed 0.93
    assert ours["position"].mu > theirs["position"].mu - 0.15
    assert ours["position"].mu > baseline["position"].mu + 0.3
    assert ours["speed"].mu > theirs["speed"].mu - 0.2
    assert ours["speed"].mu > baseline["speed"].mu + 0.1


def test_the_residual_restores_the_frame_noise(model, plain_model, source):
    """The source's frames carry white noise (0.03 in every parameter) that the groups' kept
    modes drop: without the residual the generated trajectory is far smoother than the data;
    with it, it shakes as much, and its speeds are distributed as the data's."""
    Y = source[0]
    # one misfit series per group, a frame for each of its pieces' frames but the last
    assert len(model.residuals_) == model.n_groups_
    sizes = np.diff(model.pieces_, axis=1)[:, 0]
    assert [len(r) for r in model.residuals_] == [sizes[model.labels_ == k].sum() for k in range(model.n_groups_)]
    # the misfit is the noise plus the little the modes miss of the moves (measured: 0.030-0.033)
    sd = np.concatenate(model.residuals_).std(axis=0)
    assert np.all((sd > 0.8 * 0.03) & (sd < 1.5 * 0.03))
    with_noise, _ = model.sample(len(Y), rng=1)
    smooth, _ = plain_model.sample(len(Y), rng=1)
    # measured on seeds 1-3: 0.86-0.91 with the residual, 0.40-0.46 without it; speed
    # overlap 0.93 against 0.82 (an independent sample of the source: 0.95)
    assert 0.7 < high_frequency_ratio(with_noise, Y, FPS) < 1.3
    assert high_frequency_ratio(smooth, Y, FPS) < 0.6
    assert compare(Y, with_noise)["speed"].mu > compare(Y, smooth)["speed"].mu + 0.05


def test_each_members_misfits_go_on_from_the_previous_members():
    """In a group's misfit series, each member's misfits start where the previous member's
    would have gone on (the series is a loop), so a stretch drawn across two members does
    not jump: on a smooth trajectory, whose misfits are smooth, the steps between members
    are as small as those within them."""
    t = np.arange(3000) / FPS
    Y = np.c_[np.sin(2 * t) * (1 + 0.5 * np.sin(0.3 * t)), np.cos(3.1 * t + np.sin(0.7 * t)),
              np.sin(1.3 * t) * np.cos(0.2 * t)]
    model = BehaviourModel(n_groups=5).fit(Y, FPS)
    sizes = np.diff(model.pieces_, axis=1)[:, 0]
    for k, bank in enumerate(model.residuals_):
        steps = np.linalg.norm(np.roll(bank, -1, axis=0) - bank, axis=1)    # frame i to i + 1, as a loop
        last = np.cumsum(sizes[model.labels_ == k]) - 1                     # each member's last frame
        between = np.zeros(len(bank), bool)
        between[last] = True
        # measured: 1.2-1.8 times the steps within members; laid end to end, 5-7 times
        assert np.sqrt(np.mean(steps[between] ** 2)) < 2 * np.sqrt(np.mean(steps[~between] ** 2)), f"group {k}"


def test_each_piece_takes_a_stretch_of_its_groups_misfits(model):
    """The residual added to a generated piece is as many consecutive frames of its group's
    misfit series (taken as a loop) as the piece has, from some start; after the first piece it
    is shifted to go on from the previous stretch by that stretch's next step in its series,
    the shift gone by the piece's second half."""
    on = model.sample_junctions(800, rng=3, junctions=("smooth",), residual=True)["smooth"]
    off = model.sample_junctions(800, rng=3, junctions=("smooth",), residual=False)["smooth"][0]
    Y, labels, starts = on
    added = Y - off
    previous = None
    for a, b in zip(starts[:-1], starts[1:]):          # whole pieces only
        bank, m = model.residuals_[labels[a]], b - a
        h = -(-m // 2) if previous is not None else 0   # the first frame the shift has left
        found = [f for f in range(len(bank))
                 if np.allclose(added[a + h:b], bank[(f + np.arange(h, m)) % len(bank)], rtol=0, atol=1e-12)]
        assert found, f"piece at frame {a}"
        if previous is not None:
            prev_bank, f = previous
            np.testing.assert_allclose(added[a] - added[a - 1], prev_bank[f % len(prev_bank)]
                                       - prev_bank[(f - 1) % len(prev_bank)], rtol=0, atol=1e-12)
        previous = bank, found[0] + m


def test_the_groups_model_the_band_below_5_hz_where_the_steps_are_noise(source):
    """Frame steps that undo each other (white noise dominating them) put the groups below
    5 Hz, and the misfits, taken against the frames themselves, then carry the noise; steps
    that carry the motion keep every frequency in the groups. Sequence boundaries do not count."""
    Y = source[0]
    assert step_autocorrelation(Y) > 0 and default_group_band(Y, FPS) == 0
    rng = np.random.default_rng(7)
    noisy = Y + 0.5 * Y.std(axis=0) * rng.standard_normal(Y.shape)
    assert step_autocorrelation(noisy) < 0 and default_group_band(noisy, FPS) == 5.0
    assert default_group_band(noisy, 15.0) == 3.0                     # a fifth of the frame rate
    # a jump between two sequences is no step
    two = np.r_[Y[:1500], Y[1500:] + 100]
    assert step_autocorrelation(two, [1500, 1500]) == pytest.approx(step_autocorrelation(two[:1500]), abs=0.05)
    model = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS).fit(noisy, FPS)
    plain = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS, group_band=0).fit(noisy, FPS)
    assert model.group_band_ == 5.0 and plain.group_band_ == 0.0
    noise_sd = 0.5 * Y.std(axis=0)
    # measured: the misfits 0.75-0.90 times the noise's spread with the groups below 5 Hz (white
    # noise at 25 fps has 60% of its power above 5 Hz: sqrt(0.6) = 0.77), 0.22-0.59 with every frequency
    assert np.all(np.concatenate(model.residuals_).std(axis=0) > 0.7 * noise_sd)
    assert np.all(np.concatenate(plain.residuals_).std(axis=0) < 0.65 * noise_sd)
    with pytest.raises(InputError, match="group_band=13"):
        BehaviourModel(group_band=13).fit(Y, FPS)


def test_no_residuals_means_no_misfits(model, plain_model):
    """junction="none" is equation 2 with R = 0: the same trajectory with or without the misfits."""
    np.testing.assert_array_equal(model.sample_pieces(500, rng=2, junction="none")[0],
                                  plain_model.sample_pieces(500, rng=2, junction="none")[0])


def test_one_draw_joined_several_ways_is_each_junction_alone(model):
    """sample_junctions draws the pieces and their residuals once: each junction's output
    is exactly sample_pieces' with the same seed; "condition" draws its own pieces, alone."""
    joined = model.sample_junctions(700, rng=6, junctions=("smooth", "linear", "none"))
    for junction, (Y, labels, starts) in joined.items():
        alone = model.sample_pieces(700, rng=6, junction=junction)
        for got, expected in zip((Y, labels, starts), alone):
            np.testing.assert_array_equal(got, expected)
    with pytest.raises(ValueError, match="draws its own pieces"):
        model.sample_junctions(100, rng=0, junctions=("condition", "none"))
    with pytest.raises(ValueError, match="junction='kinked' must be one of"):
        model.sample_junctions(100, junctions=("kinked",))


def test_the_parts_of_a_generated_trajectory_add_up(model):
    """With the same seed, the residual is drawn once, and added with any junction or none:
    pieces as drawn, junction corrections and residual can each be measured alone."""
    kw = dict(rng=6, junctions=("smooth", "none"))
    on, off, default = (model.sample_junctions(700, residual=r, **kw) for r in (True, False, None))
    noise = on["none"][0] - off["none"][0]
    assert np.abs(noise).max() > 0
    np.testing.assert_allclose(on["smooth"][0] - off["smooth"][0], noise, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(default["smooth"][0], on["smooth"][0])
    np.testing.assert_array_equal(default["none"][0], off["none"][0])
    for j in kw["junctions"]:
        np.testing.assert_array_equal(on[j][2], off[j][2])          # the same pieces


@pytest.mark.parametrize("junction, reach", [("linear", 1.0), ("early", 0.5)])
def test_residual_models_are_exact(plain_model, junction, reach):
    """The same seed makes the same pieces with and without residuals; on each piece their
    difference is w_i * e, w falling linearly along the piece's path from 1 at its first frame
    to 0 at its (dropped) last one (the paper's), or to 0 half-way along it ("early")."""
    model = plain_model
    with_res, labels, starts = model.sample_pieces(2000, rng=4, junction=junction)
    without, labels2, starts2 = model.sample_pieces(2000, rng=4, junction="none")
    np.testing.assert_array_equal(labels, labels2)
    np.testing.assert_array_equal(starts, starts2)
    diff = with_res - without
    np.testing.assert_array_equal(diff[:starts[1]], 0)                 # the first piece is kept
    for a, b in zip(starts[1:-1], starts[2:]):
        # the drawn piece ends where the next one starts: no correction moves a piece's end
        w = np.clip(1 - path_fraction(np.vstack([without[a:b], with_res[b]]))[:-1] / reach, 0, None)
        np.testing.assert_allclose(diff[a:b], np.outer(w, diff[a]), atol=1e-9)


def test_smooth_junctions_keep_the_position_and_the_velocity(plain_model):
    """"smooth": each piece starts at the previous one's end, and both pieces bend to the mean
    of their steps at the junction: the new piece by the cubic Hermite blend of the gap over the
    first half of its path and of its velocity change over its first SMOOTH_FRAMES frames, the previous one
    by the mirrored velocity term over its last frames; the middle of each piece is as drawn."""
    model = plain_model
    smooth, _, starts = model.sample_pieces(2000, rng=4, junction="smooth")
    raw, _, starts2 = model.sample_pieces(2000, rng=4, junction="none")
    np.testing.assert_array_equal(starts, starts2)

    def hermite(piece):
        n, u = len(piece), np.clip(2 * path_fraction(piece), 0, 1)
        w = min(SMOOTH_FRAMES, (n - 1) / 2)
        v = np.clip(np.arange(n) / w, 0, 1)
        return 2 * u ** 3 - 3 * u ** 2 + 1, w * (v ** 3 - 2 * v ** 2 + v)

    # a piece's drawn frames, with its end (dropped from the output) where the next one starts
    drawn = lambda k: np.vstack([raw[starts[k]:starts[k + 1]], smooth[starts[k + 1]]])
    mean_step = lambda k: ((drawn(k - 1)[-1] - drawn(k - 1)[-2]) + (raw[starts[k] + 1] - raw[starts[k]])) / 2
    for k in range(len(starts) - 2):
        piece = drawn(k)
        h00, h10 = hermite(piece)
        expected = piece + np.outer(h10[::-1], (piece[-1] - piece[-2]) - mean_step(k + 1))
        if k:
            first = raw[starts[k] + 1] - raw[starts[k]]
            expected += np.outer(h00, smooth[starts[k]] - raw[starts[k]]) + np.outer(h10, mean_step(k) - first)
        np.testing.assert_allclose(smooth[starts[k]:starts[k + 1] + 1], expected, atol=1e-9)
        # past the gap's fade and the first steps' blend, before the next junction's blend
        i = np.arange(len(piece))
        middle = starts[k] + i[(path_fraction(piece) >= 0.5) & (i >= SMOOTH_FRAMES) & (i < len(piece) - SMOOTH_FRAMES - 1)]
        np.testing.assert_allclose(smooth[middle], raw[middle], atol=1e-12)


def test_smooth_junctions_bend_less_than_early_ones(plain_model):
    """The acceleration at the junctions (second difference across them) is smaller with
    velocity matching than with the position-only "early" correction."""
    def bend(junction):
        Y, _, starts = plain_model.sample_pieces(3000, rng=5, junction=junction)
        acc = np.linalg.norm(Y[2:] - 2 * Y[1:-1] + Y[:-2], axis=1)
        s = starts[(starts > 1) & (starts < len(Y) - 1)]
        return np.median(acc[s - 1])
    # measured on seeds 5-7: "smooth" 0.43-0.44 times "early"
    assert bend("smooth") < 0.6 * bend("early")


def test_residuals_remove_the_jumps_at_junctions():
    # nodes jittered per visit, so the pieces of one group start at varied points
    Y, _ = behaviour_source(3000, seed=0, jitter=0.6)
    model = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS).fit(Y, FPS)
    at, within = junction_steps(*model.sample(5000, rng=0))
    at_raw, within_raw = junction_steps(*model.sample_pieces(5000, rng=0, junction="none")[:2])
    # measured over 4 seeds: 0.6-1.0 and 5.2-5.8 times the median step within a piece
    assert np.median(at) < 1.5 * np.median(within)
    assert np.median(at_raw) > 3 * np.median(within_raw)


def test_sample_shapes_and_labels(model):
    for n in (0, 1, 7, 500):
        Y, labels = model.sample(n, rng=0)
        assert Y.shape == (n, 4) and labels.shape == (n,)
    assert set(np.unique(labels)) <= set(range(5))


def test_determinism_and_save_load(model, tmp_path):
    a, la = model.sample(1000, rng=11)
    b, lb = model.sample(1000, rng=11)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(la, lb)
    assert not np.array_equal(a, model.sample(1000, rng=12)[0])
    assert model.save(tmp_path / "behaviour") == tmp_path / "behaviour.npz"
    assert [f.name for f in tmp_path.iterdir()] == ["behaviour.npz"]          # one file: no halves
    with np.load(tmp_path / "behaviour.npz") as z:
        meta = json.loads(str(z["__meta__"]))
        assert str(z["__kind__"]) == "BehaviourModel" and meta["params"]["n_groups"] == 5
    loaded = BehaviourModel.load(tmp_path / "behaviour")
    for junction in ("linear", "condition", "none"):
        c, lc, _ = loaded.sample_pieces(1000, rng=11, junction=junction)
        d, ld, _ = model.sample_pieces(1000, rng=11, junction=junction)
        np.testing.assert_array_equal(c, d)
        np.testing.assert_array_equal(lc, ld)
    np.testing.assert_array_equal(loaded.segmentation_.nodes, model.segmentation_.nodes)
    assert loaded.vlmm_.to_text() == model.vlmm_.to_text()
    assert loaded.high_frequency_checks_ == model.high_frequency_checks_ and 0.0 in model.high_frequency_checks_
    for a, b in zip(loaded.residuals_, model.residuals_, strict=True):
        np.testing.assert_array_equal(a, b)


def test_no_piece_or_context_crosses_a_sequence_boundary(source):
    Y = source[0]
    lengths = [1500, 1500]
    model = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS).fit(Y, FPS, lengths=lengths)
    seq = np.repeat([0, 1], lengths)
    assert (seq[model.pieces_[:, 0]] == seq[model.pieces_[:, 1]]).all()
    assert len(model.label_lengths_) >= 2 and model.label_lengths_.sum() == len(model.pieces_)
    every = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS).fit(Y, FPS)
    assert len(model.pieces_) == len(every.pieces_) - 1       # the straddling piece is dropped


@pytest.mark.parametrize("Y, fps, kwargs, match", [
    (np.full((100, 3), np.nan), FPS, {}, "Y contains NaN"),
    (np.zeros((100, 0)), FPS, {}, "d=0 columns"),
    (np.zeros(100), FPS, {}, r"2-D \(n_frames, d\) array"),
    (np.random.default_rng(0).standard_normal((100, 3)), 0, {}, "fps=0 must be a number of frames per second from"),
    (np.random.default_rng(0).standard_normal((100, 3)), -25, {}, "fps=-25 must be a number of frames per second from"),
    (np.random.default_rng(0).standard_normal((5, 3)), FPS, {"n_groups": 12},
     "Y has 5 frames; at least n_groups \\+ 1 = 13 are needed"),
    (np.random.default_rng(0).standard_normal((100, 3)), FPS, {"lengths": [50, 40]},
     "lengths sums to 90 but the data have 100"),
    (np.random.default_rng(0).standard_normal((100, 3)), FPS, {"timing_floor": 1.0},
     r"timing_floor=1.0 must lie in \[0, 1\)"),
    (np.random.default_rng(0).standard_normal((100, 3)), FPS, {"group_density": "kde"},
     r"group_density='kde' must be one of \('gaussian', 'frames', 'kernel'\)"),
])
def test_bad_input(Y, fps, kwargs, match):
    lengths = kwargs.pop("lengths", None)
    with pytest.raises(ValueError, match=match):
        BehaviourModel(**kwargs).fit(Y, fps, lengths=lengths)


def test_more_groups_than_pieces(source):
    Y = source[0][:300]
    with pytest.raises(ValueError, match=r"n_groups=200 exceeds the \d+ sub-trajectories found in 300 frames"):
        BehaviourModel(n_groups=200, n_neighbours=70).fit(Y, FPS)


@pytest.mark.parametrize("scale", [0.01, 100.0])
def test_the_units_of_the_trajectory_do_not_matter(source, scale):
    """AAM parameter units are arbitrary: rescaling the trajectory rescales what is generated and
    changes no score (mean shift, grouping and the timing weight work relative to the data)."""
    from replicate.compare import compare
    from replicate.generators import MODELS, fit_models, generate

    Y = source[0]
    base, scaled = fit_models(Y, FPS), fit_models(scale * Y, FPS)
    assert scaled["ours"].time_weight_ == pytest.approx(scale * base["ours"].time_weight_)
    assert scaled["ours"].n_groups_ == base["ours"].n_groups_
    a, b = generate(base, 1500, seed=3), generate(scaled, 1500, seed=3)
    assert set(MODELS) <= set(a)
    for m in MODELS:
        np.testing.assert_allclose(b[m], scale * a[m], rtol=1e-6, atol=1e-9 * scale, err_msg=m)
        sa, sb = compare(Y, a[m]), compare(scale * Y, b[m])
        assert sb["position"].mu == pytest.approx(sa["position"].mu, abs=1e-9)
        assert sb["speed"].mu == pytest.approx(sa["speed"].mu, abs=1e-9)


def test_settings_come_from_the_data_and_the_paper_preset_stays():
    from replicate.behaviour.model import PAPER, default_n_groups, default_p_min

    assert [default_n_groups(n) for n in (1, 9, 10, 33, 59, 60, 2000)] == [1, 2, 2, 6, 11, 12, 12]
    assert default_p_min(30) == pytest.approx(0.1) and default_p_min(5000) == 0.01
    assert default_p_min(2) == default_p_min(1) == 1.0      # a probability, even below 3 labels
    Y = behaviour_source(600, seed=2)[0]
    fitted = BehaviourModel(n_neighbours=N_NEIGHBOURS // 3).fit(Y, FPS)
    n = len(fitted.pieces_)
    assert fitted.n_groups_ == default_n_groups(n) and fitted.vlmm_.p_min == pytest.approx(default_p_min(n))
    paper = BehaviourModel(n_neighbours=N_NEIGHBOURS // 3, **{**PAPER, "n_groups": 5}).fit(Y, FPS)
    assert paper.time_weight_ == 1.0 and paper.vlmm_.p_min == 0.01 and paper.n_groups_ == 5
    assert all(g.density == "gaussian" and not len(g.b_members_) for g in paper.groups_)
    assert paper.timing_floor_ == 0.0


def test_a_trajectory_of_two_pieces_fits_and_generates():
    """Two pieces give P_min = 3 / 2 by the count rule; it is held to 1, so a 40-frame clip fits."""
    Y = behaviour_source(40, seed=2)[0]
    model = BehaviourModel().fit(Y, FPS)
    assert len(model.pieces_) == 2 and model.vlmm_.p_min == 1.0
    X, labels = model.sample(200, rng=0)
    assert X.shape == (200, Y.shape[1]) and np.isfinite(X).all() and set(labels) <= set(range(model.n_groups_))


def test_the_timing_floor_comes_from_the_training_pieces(source, tmp_path):
    """The smallest step of a drawn piece's timings is the smallest of the training pieces' own
    steps, each relative to its piece's mean step; saved with the model."""
    from replicate.behaviour.model import default_timing_floor
    from replicate.behaviour.subtrajectory import extract_subtrajectories

    model = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS).fit(source[0], FPS)
    delta = extract_subtrajectories(source[0], model.pieces_, FPS).delta
    steps = np.diff(delta, axis=1)
    expected = (steps / steps.mean(axis=1, keepdims=True)).min()
    assert model.timing_floor_ == pytest.approx(expected) == default_timing_floor(delta)
    assert 0 < model.timing_floor_ < 1
    model.save(tmp_path / "floor")
    assert BehaviourModel.load(tmp_path / "floor").timing_floor_ == model.timing_floor_


def test_kernel_groups_sample_reproducibly_and_survive_save_load(source, tmp_path):
    """With group_density="kernel", every group of two or more members keeps its members as
    kernels (singletons borrow a Gaussian), and a saved model draws the same trajectory."""
    model = BehaviourModel(n_groups=5, n_neighbours=N_NEIGHBOURS, group_density="kernel").fit(source[0], FPS)
    for g in model.groups_:
        assert g.density == "kernel" and len(g.b_members_) == (g.n_members_ if g.n_members_ > 1 else 0)
    model.save(tmp_path / "kernel")
    loaded = BehaviourModel.load(tmp_path / "kernel")
    assert loaded.group_density == "kernel"
    np.testing.assert_array_equal(loaded.sample(800, rng=4)[0], model.sample(800, rng=4)[0])


def test_a_few_long_look_aways_keep_their_spread(tmp_path):
    """Short nods and three slow 70-frame look-aways, twice as far out: the look-aways are a
    few of their group's members but a large part of its frames and of the first parameter's
    spread. By default each group is the Gaussian of its frames, and the generated spread of
    that parameter is within the target (0.85-1.15 of the data's); with the paper's Gaussian,
    which weighs each member once, it falls short by 0.1. The densities are saved with the
    model."""
    rng = np.random.default_rng(3)
    frames = [np.zeros((1, 2))]
    for k in range(90):
        n = 70 if k in (20, 50, 75) else int(rng.integers(8, 13))
        t = np.arange(1, n + 1) / n
        a = 2.0 if n == 70 else 1 + 0.2 * rng.standard_normal()
        frames.append(np.c_[a * np.sin(np.pi * t), (k % 3) * np.sin(2 * np.pi * t)])
    Y = np.concatenate(frames) + 0.01 * rng.standard_normal((sum(map(len, frames)), 2))
    spread = {}
    for density in ("frames", "gaussian"):
        model = BehaviourModel(n_groups=4, group_density=density).fit(Y, FPS)
        assert {g.density for g in model.groups_} == {density}
        spread[density] = np.vstack([model.sample(len(Y), rng=s)[0] for s in range(10)])[:, 0].std() / Y[:, 0].std()
    assert 0.85 <= spread["frames"] <= 1.15 and spread["gaussian"] < spread["frames"] - 0.05, spread
    model = BehaviourModel(n_groups=4).fit(Y, FPS)
    assert model.group_density == "frames" and all(len(g.durations_) == g.n_members_ for g in model.groups_ if g.n_members_ > 1)
    model.save(tmp_path / "frames")
    loaded = BehaviourModel.load(tmp_path / "frames")
    assert [g.density for g in loaded.groups_] == [g.density for g in model.groups_]
    np.testing.assert_array_equal(loaded.sample(800, rng=4)[0], model.sample(800, rng=4)[0])


def test_an_unfitted_model_says_so():
    with pytest.raises(NotFittedError, match=r"not fitted yet: call fit\(Y, fps\) first"):
        BehaviourModel().sample(10)


def test_held_out_scores_of_a_known_piecewise_process(source):
    """Trained on one sample of the action process and scored against an independent one, our
    model comes close to the agreement of the two samples, spreads as the data do, does not
    copy, and beats AR(2) held out."""
    from replicate.evaluation import evaluate

    Y, take2 = source[0], behaviour_source(3000, seed=1)[0]
    results, _, _ = evaluate(Y, FPS, reference=take2, n_seeds=3, n_groups=5, n_neighbours=N_NEIGHBOURS)
    held, train = results.table("heldout"), results.table("training")
    assert results.heldout == {"kind": "second take", "train_frames": 3000, "heldout_frames": 3000}
    assert held["ours"]["position"].mean > train["take2"]["position"].mean - 0.05
    assert held["ours"]["position"].mean > held["ar2"]["position"].mean + 0.3
    assert held["ours"]["position"].p_vs_ar2 < 0.05
    np.testing.assert_allclose(results.dispersion["ours"], 1, atol=0.15)
    assert results.memorisation["ours"] <= 2 * results.memorisation["reference"] + 0.01
    assert results.groups["visited"] == 5 and results.memorisation["singleton_pieces"] == 0
    assert results.groups["unexpected_unvisited"] == []


def test_miss_probabilities_of_a_rare_label():
    """Labels drawn i.i.d. with frequencies 0.5, 0.49 and 0.01: a 50-label sequence misses the
    third with probability 0.99 ** 50 = 0.61, and the others almost never."""
    from replicate.behaviour.vlmm import VLMM
    from replicate.evaluation import miss_probabilities

    labels = np.random.default_rng(4).choice(3, size=20000, p=[0.5, 0.49, 0.01])
    vlmm = VLMM(max_depth=1).fit(labels, n_labels=3)
    p = miss_probabilities(vlmm, 50, n_sequences=2000, rng=0)
    assert p[:2] == pytest.approx([0, 0], abs=1e-3)
    assert p[2] == pytest.approx(0.99 ** 50, abs=0.04)


def test_held_out_without_a_second_take_splits_the_video(source):
    from replicate.evaluation import evaluate
    from replicate.generators import MODELS

    results, models, first = evaluate(source[0], FPS, n_seeds=2, n_groups=5, n_neighbours=N_NEIGHBOURS)
    assert results.heldout == {"kind": "split", "train_frames": 1800, "heldout_frames": 1200}
    assert set(results.generators("heldout")) == {*MODELS, "replay"}
    assert "take2" not in results.generators("training") and len(first["ours"]) == 3000
    assert results.score("training", "ours", "speed").n == 2
    assert "NaN" not in results.to_json()


def test_a_given_segmentation_cuts_more_dimensions_where_it_cut_the_first(model, source):
    """A model of the trajectory with more dimensions (appearance and pose) fitted with the first
    model's nodes has its pieces and, its pieces' first dimensions being the same, its groups;
    a segmentation of other frames is refused."""
    Y = source[0]
    extra = np.c_[Y, np.sin(np.arange(len(Y)) / 7.0)[:, None] * np.ones((1, 2))]
    both = BehaviourModel(n_groups=5).fit(extra, FPS, segmentation=model.segmentation_)
    assert both.segmentation_ is model.segmentation_
    np.testing.assert_array_equal(both.pieces_, model.pieces_)
    assert both.d_ == Y.shape[1] + 2
    X, _ = both.sample(400, rng=0)
    assert X.shape == (400, Y.shape[1] + 2) and np.isfinite(X).all()
    with pytest.raises(ValueError, match="segmentation is of 3000 frames and Y of 2999"):
        BehaviourModel(n_groups=5).fit(extra[:-1], FPS, segmentation=model.segmentation_)


def test_an_unstable_baseline_is_left_out_and_says_so(source, monkeypatch):
    from replicate.baselines import VAR
    from replicate.evaluation import evaluate, folds
    from replicate.findings import COMPARISONS

    monkeypatch.setattr(VAR, "is_stable", lambda self: False)
    results, models, first = evaluate(source[0], FPS, n_seeds=2, n_groups=5, n_neighbours=N_NEIGHBOURS)
    assert "var" not in models and "var" not in first and "ar2" in models
    assert "var" not in results.generators("training") and "var" not in results.generators("heldout")
    assert set(results.left_out) == {"training", "split"}
    assert all("unstable" in results.left_out[side]["var"] for side in results.left_out)
    assert "VAR(p) has no held-out score" in results.heldout["note"]
    assert not {k for k in results.findings() if "var" in k} and "ours_over_textures_heldout_speed" in results.findings()
    assert {k for k in COMPARISONS if "var" not in k} <= set(results.findings())
    assert "left out" in results.summary()
    fold = folds(source[0], FPS, n_seeds=1, n_groups=5, n_neighbours=N_NEIGHBOURS)["folds"][0]
    assert "var" not in fold["scores"] and "VAR(p) has no score here" in fold["note"]


def test_a_baseline_that_cannot_fit_one_parameter_is_left_out(source):
    from replicate.generators import fit_models, generate

    models = fit_models(source[0][:, :1], FPS, n_groups=5, n_neighbours=N_NEIGHBOURS)
    assert "var" not in models and "at least 2 parameters" in models.left_out["var"]
    assert {"ours", "ar2", "textures", "iid"} <= set(models)
    assert "var" not in generate(models, 200, seed=0)
