"""The protocols against tuning to the book's videos: contiguous folds (replicate.evaluation.folds)
and a setting chosen on all videos but one (replicate.evaluation.leave_one_out)."""

import numpy as np
import pytest

from replicate.ar import fit_ar2
from replicate.errors import InputError
from replicate import evaluation
from replicate.evaluation import folds, leave_one_out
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


def test_leave_one_out_chooses_on_the_other_videos(monkeypatch):
    """The value chosen for a video is the best on average over the others, whatever it scores
    on the video itself; a value that cannot be fitted to a video is never chosen."""
    table = {("A", None): 0.5, ("B", None): 0.6, ("C", None): 0.7,
             ("A", 1): 0.9, ("B", 1): 0.1, ("C", 1): 0.1,
             ("A", 2): 0.4, ("B", 2): 0.8, ("C", 2): 0.8,
             ("A", 3): 0.99, ("B", 3): 0.99, ("C", 3): None}

    def fake(Y, fps, reference, *, n_seeds, seed, **setting):
        score = table[Y, setting.get("k")]
        if score is None:
            raise ValueError("cannot be fitted")
        return {"heldout": {"position": score, "speed": score}}

    monkeypatch.setattr(evaluation, "score_ours", fake)
    videos = {name: (name, 25.0, None) for name in "ABC"}
    r = leave_one_out(videos, "k", {"default": None, "one": 1, "two": 2, "three": 3})
    assert r["scores"]["three"]["C"] is None
    assert r["left_out"]["A"] == {"chosen": "two", "chosen_score": 0.4, "default_score": 0.5,
                                  "best": "one", "best_score": 0.9}
    assert r["left_out"]["B"]["chosen"] == "two" and r["left_out"]["C"]["chosen"] == "two"


def test_leave_one_out_on_real_fits(source):
    """On two trajectories, every score is an overlap and each choice is one of the candidates."""
    videos = {"first": (source[:900], FPS, source[900:1350]), "second": (source[900:], FPS, source[:450])}
    r = leave_one_out(videos, "n_groups", {"from the data": None, "K = 3": 3}, n_seeds=1)
    assert all(0 <= v <= 1 for row in r["scores"].values() for v in row.values())
    assert {row["chosen"] for row in r["left_out"].values()} <= {"from the data", "K = 3"}


def test_leave_one_out_refuses_what_it_cannot_do(source):
    with pytest.raises(InputError, match="at least 2"):
        leave_one_out({"only": (source, FPS, source)}, "n_groups", {"d": None})
    with pytest.raises(InputError, match="exactly one default"):
        leave_one_out({"a": (source, FPS, source), "b": (source, FPS, source)}, "n_groups", {"K": 3})


def test_a_split_too_short_to_model_is_named():
    """Long enough to model whole but not in its first 60%: the error names the split, not the
    trajectory the caller passed."""
    Y = np.random.default_rng(0).standard_normal((50, 20))          # the AR(2) fit needs 2d + 3 = 43 frames
    with pytest.raises(InputError, match=r"the held-out split's training part, the first 60% of the 50 frames, "
                                         r"has 30 frames; modelling its 20 parameters needs at least 43"):
        evaluation.fit(Y, FPS, n_groups=5)
