"""A damaged behaviour-model archive is refused, naming the file and the field, not generated from.

Each case takes a fitted model's archive, damages one field as a hand edit or a bad write
could, and loads it: the constraints of :mod:`replicate.behaviour.validity` must catch it.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from replicate.behaviour import BehaviourModel
from replicate.errors import InputError
from replicate.io import load_model, save_model
from test_behaviour_model import FPS, N_NEIGHBOURS, behaviour_source


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    model = BehaviourModel(n_groups=4, n_neighbours=N_NEIGHBOURS).fit(behaviour_source(1500, seed=2)[0], FPS)
    assert model.residuals_ is not None and max(map(len, model.vlmm_.contexts_)) >= 1
    return model.save(tmp_path_factory.mktemp("model") / "model")


def _set(key, value):
    def damage(arrays, meta):
        arrays[key] = value(arrays[key])
    return damage


def _meta(*keys, value):
    def damage(arrays, meta):
        target = meta
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value(target[keys[-1]])
    return damage


def _context(arrays, meta):
    meta["vlmm"]["contexts"][1][0] = [-1]


def _negative(x):
    x = x.copy()
    x[0] = -abs(x[0]) - 1
    return x


def _zero_row(x):
    x = x.copy()
    x[0] = 0
    return x


def _nan(x):
    x = np.array(x, float)
    x.flat[0] = np.nan
    return x


DAMAGES = {
    "negative group variance": (_set("group0_b_var", _negative), "group0_b_var must be at least 0"),
    "negative PCA variance": (_set("group0_pca_variances", _negative), "group0_pca_variances must be at least 0"),
    "all-zero component": (_set("group0_pca_components", _zero_row), "group0_pca_components must be unit vectors"),
    "NaN in a group": (_set("group1_pca_mean", _nan), "group1_pca_mean must be finite"),
    "components of another width": (_set("group0_pca_components", lambda x: x[:, :-1]),
                                    "group0_pca_components must have shape"),
    "label out of range": (_set("labels", lambda x: np.r_[4, x[1:]]), "labels must be group numbers below 4"),
    "label lengths that do not add up": (_set("label_lengths", lambda x: x + 1), "label_lengths must add up"),
    "negative piece length": (_set("pieces", lambda x: x[:, ::-1]), "pieces must each end after they start"),
    "residual of another width": (_set("residuals", lambda x: x[:, :-1]), "residuals must have shape"),
    "NaN in the residual": (_set("residuals", _nan), "residuals must be finite"),
    "residual lengths that do not add up": (_set("residual_lengths", lambda x: x + 1),
                                            "residual_lengths must be whole numbers of at least 1 adding up"),
    "a residual per group missing": (_set("residual_lengths", lambda x: np.r_[x[:-2], x[-2:].sum()]),
                                     "residual_lengths must hold one length per group"),
    "frame covariance not positive": (_set("group0_frame_cov", lambda x: -x), "group0_frame_cov must be positive semi-definite"),
    "frame covariance not symmetric": (_set("group0_frame_cov", lambda x: x + np.triu(np.ones_like(x), 1)),
                                       "group0_frame_cov must be symmetric"),
    "frame mean of another width": (_set("group0_frame_mean", lambda x: x[:-1]), "group0_frame_mean must hold one value per mode"),
    "durations of another group": (_set("group0_durations", lambda x: x[:-1]), "group0_durations must be none or the"),
    "a negative duration": (_set("group0_durations", _negative), "group0_durations must be at least 0"),
    "a density of an earlier version": (_meta("params", "group_density", value=lambda x: "auto"),
                                        "params.group_density is 'auto', which this version does not know"),
    "negative VLMM context": (_context, "vlmm.contexts holds [-1]"),
    "negative VLMM depth": (_meta("vlmm", "max_depth", value=lambda x: -1), "vlmm.max_depth is -1"),
    "string VLMM depth": (_meta("vlmm", "max_depth", value=lambda x: "4"), "vlmm.max_depth is '4'"),
    "VLMM of 2 of the labels": (_meta("vlmm", "n_labels", value=lambda x: 2), "vlmm.n_labels is 2: the model has 4"),
    "unknown junction": (_meta("params", "junction", value=lambda x: "wobbly"), "params.junction is 'wobbly'"),
    "band checks of an earlier version": (lambda arrays, meta: meta.update(high_frequency_checks={"0.0": 0.9}),
                                          "high_frequency_checks are not (power, standard error) pairs"),
    "a setting of another version": (lambda arrays, meta: meta["params"].update(residual_level="fitted"),
                                     "params has settings this version does not know (residual_level)"),
    "fps 0": (_meta("fps", value=lambda x: 0.0), "fps is 0.0"),
    "fps -25": (_meta("fps", value=lambda x: -25.0), "fps is -25.0"),
    "fps NaN": (_meta("fps", value=lambda x: float("nan")), "fps is nan"),
    "time weight NaN": (_meta("time_weight", value=lambda x: float("nan")), "time_weight is nan"),
}


def damaged(archive, tmp_path, damage):
    arrays, meta = load_model(archive, "BehaviourModel")
    arrays, meta = dict(arrays), json.loads(json.dumps(meta))
    damage(arrays, meta)
    return save_model(tmp_path / "damaged", "BehaviourModel", arrays, meta)


def test_the_undamaged_archive_loads(archive):
    BehaviourModel.load(archive).sample(100, rng=0)


@pytest.mark.parametrize("case", sorted(DAMAGES))
def test_a_damaged_field_is_refused_by_name(archive, tmp_path, case):
    damage, message = DAMAGES[case]
    path = damaged(archive, tmp_path, damage)
    with pytest.raises(InputError) as err:
        BehaviourModel.load(path)
    text = str(err.value)
    assert text.startswith(f"{path}: damaged BehaviourModel archive") and message in text, text
    assert "\n" not in text


@pytest.mark.parametrize("case", ["fps 0", "components of another width", "VLMM of 2 of the labels"])
def test_generate_refuses_a_damaged_model_in_one_line(archive, tmp_path, case):
    path = damaged(archive, tmp_path, DAMAGES[case][0])
    r = subprocess.run([sys.executable, "-m", "replicate.cli", "generate", str(path), "--frames", "300",
                        "--out", "out.npz"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and DAMAGES[case][1] in r.stderr, r.stderr
    assert not (tmp_path / "out.npz").exists()


TRAJECTORY_DAMAGES = {
    "NaN in Y": (lambda a, m: a.update(Y=_nan(a["Y"])), "damaged trajectory: Y of shape"),
    "complex Y": (lambda a, m: a.update(Y=a["Y"] + 1j), "dtype complex128"),
    "one-dimensional Y": (lambda a, m: a.update(Y=a["Y"][:, 0]), "damaged trajectory: Y of shape (40,)"),
    "fps 0": (lambda a, m: m.update(fps=0.0), "fps=0.0 must be a number of frames per second"),
    "fps as text": (lambda a, m: m.update(fps="25"), "fps is '25', not a number"),
}
AR2_DAMAGES = {
    "A1 of another shape": (lambda a, m: a.update(A1=a["A1"][:1]), "A1 must have shape (2, 2)"),
    "NaN in B0": (lambda a, m: a.update(B0=_nan(a["B0"])), "B0 contains NaN"),
}


@pytest.mark.parametrize("case", sorted(TRAJECTORY_DAMAGES))
def test_a_damaged_trajectory_is_refused_by_name(tmp_path, case):
    from replicate.archives import load_trajectory

    arrays, meta = {"Y": np.random.default_rng(0).standard_normal((40, 2))}, {"fps": 25.0}
    damage, message = TRAJECTORY_DAMAGES[case]
    damage(arrays, meta)
    path = save_model(tmp_path / "t", "TrackedTrajectory", arrays, meta)
    with pytest.raises(InputError, match="^" + str(path)) as err:
        load_trajectory(path)
    assert message in str(err.value), err.value


@pytest.mark.parametrize("case", sorted(AR2_DAMAGES))
def test_a_damaged_ar2_process_is_refused_by_name(tmp_path, case):
    from replicate.ar import AR2Process

    good = AR2Process(np.zeros(2), 0.5 * np.eye(2), 0.1 * np.eye(2), np.eye(2))
    arrays, meta = good.to_arrays()
    damage, message = AR2_DAMAGES[case]
    damage(arrays, meta)
    path = save_model(tmp_path / "ar", "AR2Process", arrays, meta)
    with pytest.raises(InputError, match="^" + str(path) + ": damaged AR2Process archive") as err:
        AR2Process.load(path)
    assert message in str(err.value), err.value
