"""Held-out scores over contiguous folds (replicate.evaluation.folds)."""

import numpy as np
import pytest

from replicate.ar import fit_ar2
from replicate.errors import InputError
from replicate.evaluation import folds
from replicate.generators import fit_models
from test_behaviour_model import FPS, N_NEIGHBOURS, behaviour_source

SETTINGS = {"n_groups": 5, "n_neighbours": N_NEIGHBOURS}


@pytest.fixture(scope="module")
def source():
    return behaviour_source(1800, seed=4)[0]


@pytest.fixture(scope="module")
def result(source):
    return folds(source, FPS, n_seeds=2, **SETTINGS)


def test_the_folds_hold_out_every_frame_once(result, source):
    edges = [f["frames"] for f in result["folds"]]
    assert edges[0][0] == 0 and edges[-1][1] == len(source)
    assert all(a[1] == b[0] for a, b in zip(edges, edges[1:]))
    assert [b - a for a, b in edges] == [600, 600, 600]
    assert result["n_folds"] == 3 and result["n_seeds"] == 2


def test_the_summary_is_over_the_folds(result):
    for model, kinds in result["summary"].items():
        for kind, s in kinds.items():
            if model == "ours - ar2":
                values = [f["scores"]["ours"][kind] - f["scores"]["ar2"][kind] for f in result["folds"]]
            else:
                values = [f["scores"][model][kind] for f in result["folds"]]
            assert s["mean"] == pytest.approx(np.mean(values), abs=1e-12)
            assert s["spread"] == pytest.approx(np.std(values, ddof=1), abs=1e-12)
            assert s["folds"] == 3
    for f in result["folds"]:
        assert all(0 <= v <= 1 for scores in f["scores"].values() for v in scores.values())


def test_a_fold_in_the_middle_trains_on_two_sequences(source):
    """The models of the middle fold never learn the step from the first third's end to the last
    third's start: AR(2) equals the fit with the two sequences' lengths, and no piece of ours
    straddles the boundary."""
    train = np.concatenate([source[:600], source[1200:] + 0.5])         # a jump where they meet
    models = fit_models(train, FPS, lengths=[600, 600], **SETTINGS)
    np.testing.assert_allclose(models["ar2"].process_.A1, fit_ar2(train, [600, 600]).A1)
    assert not np.allclose(models["ar2"].process_.A1, fit_ar2(train).A1, atol=1e-3)
    pieces = models["ours"].pieces_
    assert not ((pieces[:, 0] < 600) & (pieces[:, 1] >= 600)).any()


def test_a_changed_last_third_shows_in_the_spread(source):
    """A clip whose last third is somewhere else (the head moved): the fold that holds it out
    scores far below the others, for the replay of the training frames and for AR(2), whose
    mean lies between the two places when it is trained on both."""
    changed = source.copy()
    changed[1200:] += 3 * source.std(axis=0)
    r = folds(changed, FPS, n_seeds=2, n_groups=5)
    last, others = r["folds"][-1]["scores"], r["folds"][:-1]
    for model in ("replay", "ar2"):
        assert last[model]["position"] < min(f["scores"][model]["position"] for f in others) - 0.05
    assert r["summary"]["replay"]["position"]["spread"] > 0.05


def test_bad_fold_counts_are_refused(source):
    for n in (1, 2.5):
        with pytest.raises(InputError, match="n_folds"):
            folds(source, FPS, n_folds=n)
