"""Capacity chosen from the annotations: a face with a known number of shape modes."""

import cv2
import numpy as np
import pytest

from replicate.aam import AAM, AAMFitter, build_from_annotations
from replicate.aam import capacity
from replicate.aam.build import build_model
from replicate.aam.model import TrainingFrames
from replicate.aam.capacity import DEFAULTS, MIN_FRAMES, describe, select_capacity, shape_floor
from replicate.landmarks import write_pts
from replicate.mesh import triangulate, warp_mesh
from replicate.video import VideoWriter

SIZE = 256
RADIUS = 90
#: Standard deviations (pixels, along unit-norm mode vectors) of the face's true shape modes: the
#: fourth carries 1.4% of the aligned shapes' variance, so keeping 98% of it drops that mode.
MODE_STD = (24.0, 16.0, 10.0, 4.0)


def known_modes_face(n_frames: int, noise: float, seed: int = 0):
    """Frames of a textured mesh deformed along ``len(MODE_STD)`` random smooth modes, and its
    landmarks with annotation noise of ``noise`` pixels."""
    rng = np.random.default_rng(seed)
    angle = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    ring = np.c_[np.cos(angle), np.sin(angle)]
    mean = np.r_[RADIUS * ring, RADIUS / 2 * ring[::2], [[0, 0]]] + SIZE / 2          # (31, 2)
    # smooth modes: low-order polynomials of the position, made orthogonal to the similarities
    # (which Procrustes alignment removes) and orthonormal
    c = (mean - SIZE / 2) / RADIUS
    u, v = c.T
    similar = np.stack([np.tile([1.0, 0.0], len(c)), np.tile([0.0, 1.0], len(c)), c.ravel(),
                        np.c_[-v, u].ravel()], axis=1)
    basis = np.stack([np.c_[u * u, 0 * u].ravel(), np.c_[0 * u, v * v].ravel(), np.c_[u * v, u].ravel(),
                      np.c_[v, u * v * v].ravel()], axis=1)
    q = np.linalg.qr(np.c_[similar, basis])[0][:, 4:]
    modes = q.T.reshape(len(MODE_STD), -1, 2)
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (SIZE, SIZE)).astype(np.float32), (0, 0), 6.0)
    texture = cv2.normalize(texture, None, 30, 225, cv2.NORM_MINMAX)
    tri = triangulate(mean)
    frames, shapes = [], []
    for _ in range(n_frames):
        shape = mean + np.tensordot(np.clip(rng.standard_normal(len(MODE_STD)), -2.5, 2.5) * MODE_STD, modes, axes=1)
        shape = shape + rng.uniform(-4, 4, 2)
        # lighting that varies from frame to frame gives the texture model modes of its own
        gx, gy = np.meshgrid(np.linspace(-1, 1, SIZE), np.linspace(-1, 1, SIZE))
        lit = texture * (1 + 0.25 * (rng.standard_normal() * gx + rng.standard_normal() * gy))
        face, mask = warp_mesh(np.clip(lit, 0, 255).astype(np.float32), mean, shape, tri, (SIZE, SIZE))
        frame = np.where(mask, face, 128).astype(np.uint8)
        frames.append(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
        shapes.append(shape + noise * rng.standard_normal(shape.shape))
    return frames, np.stack(shapes)


@pytest.fixture(scope="module")
def face():
    return known_modes_face(60, noise=0.1)


def test_capacity_keeps_the_known_modes_and_not_many_more(face):
    frames, shapes = face
    result = select_capacity(frames, shapes)
    assert result.note is None and result.n_heldout == 12
    default, chosen = result.default, result.chosen
    assert default["shape_modes"] == len(MODE_STD) - 1            # the defaults drop the fourth mode
    assert len(MODE_STD) <= chosen["shape_modes"] <= len(MODE_STD) + 3
    assert chosen["error_mean"] < 0.95 * default["error_mean"]
    assert chosen["error_mean"] >= chosen["floor_mean"] - 1e-3     # no search beats the model's floor
    assert all(r["within_budget"] == (r["cost"] <= 1.25) for r in result.curve)


def test_on_noise_free_annotations_the_choice_beats_the_defaults_held_out(face):
    frames, _ = face
    clean = known_modes_face(60, noise=0.0)[1]
    result = select_capacity(frames, clean)
    assert result.chosen["error_mean"] < result.default["error_mean"]
    # the defaults' shape model cannot represent the held-out landmarks as well as the chosen one
    assert result.chosen["floor_mean"] < result.default["floor_mean"]


def test_candidates_beyond_the_budget_are_not_fitted_and_could_not_win(face, monkeypatch):
    """Fitting every candidate, as before the budget let them be skipped, chooses the same and
    gives the same rows for the candidates within it."""
    frames, shapes = face
    result = select_capacity(frames, shapes)
    evaluate = capacity._evaluate
    monkeypatch.setattr(capacity, "_evaluate", lambda settings, train, heldout, budget=None:
                        evaluate(settings, train, heldout))
    every = select_capacity(frames, shapes)
    assert result.settings == every.settings
    assert any(not r["within_budget"] for r in result.curve)
    for skipped, fitted in zip(result.curve, every.curve):
        if skipped["within_budget"]:
            assert skipped == fitted
        else:
            assert skipped["error_mean"] is None and fitted["error_mean"] is not None
            assert {k: v for k, v in skipped.items() if not k.startswith("error_")} == \
                   {k: v for k, v in fitted.items() if not k.startswith("error_")}


def test_a_candidate_on_the_shared_frames_is_the_model_built_alone(face):
    """The Procrustes alignment, the samples and the full decompositions are computed once for
    every candidate; truncating them gives the model, and the fitter, built from scratch."""
    frames, shapes = face
    shared = TrainingFrames(frames, shapes)
    for settings in ({**DEFAULTS, "shape_variance": 0.95, "combined_variance": 0.95}, {**DEFAULTS, "n_pixels": 1500}):
        a = AAMFitter(AAM(**settings).fit_frames(shared)).train(shared.grey, shared.shapes, prepared=True)
        b = AAMFitter(AAM(**settings).fit(frames, shapes)).train(frames, shapes)
        for name in ("mean_shape_", "training_params_", "colour_A_"):
            np.testing.assert_array_equal(getattr(a.model, name), getattr(b.model, name))
        for pca in ("shape_pca_", "texture_pca_", "combined_pca_"):
            np.testing.assert_array_equal(getattr(a.model, pca).components_, getattr(b.model, pca).components_)
        np.testing.assert_array_equal(a.update_, b.update_)


def test_the_choice_is_deterministic(face):
    frames, shapes = face
    assert select_capacity(frames, shapes).to_dict() == select_capacity(frames, shapes).to_dict()


def test_too_few_annotated_frames_fall_back_to_the_defaults_with_a_note(face):
    frames, shapes = face
    fitter = build_model(frames[:MIN_FRAMES - 1], shapes[:MIN_FRAMES - 1])
    cap = fitter.model.capacity_
    assert cap["how"] == "default" and cap["settings"] == DEFAULTS
    assert f"at least {MIN_FRAMES} are needed" in cap["note"]
    assert "AAM capacity default" in describe(fitter.model)


def test_the_description_gives_the_built_models_parameter_count(face):
    """One count: that of the model that tracks (built on every annotated frame), not the
    candidate's built on the frames not held out (at the same variances it may keep fewer modes)."""
    frames, shapes = face
    model = build_model(frames, shapes).model
    text = describe(model)
    assert model.capacity_["how"] == "validated"
    assert f"({model.n_params} parameters)" in text and text.count("parameters") == 1


def test_explicit_settings_override_and_skip_validation(face):
    frames, shapes = face
    fitter = build_model(frames, shapes, shape_variance=0.9)
    assert fitter.model.capacity_["how"] == "explicit" and fitter.model.capacity_["curve"] == []
    assert fitter.model.shape_variance == 0.9 and fitter.model.texture_variance == DEFAULTS["texture_variance"]
    with pytest.raises(ValueError, match="capacity='best' must be 'auto'"):
        build_model(frames, shapes, capacity="best")


def test_shape_floor_is_zero_for_shapes_the_model_holds(face):
    frames, shapes = face
    model = build_model(frames, shapes, capacity="default").model
    rebuilt = shape_floor(model, shapes)
    assert rebuilt.shape == (len(shapes),) and (rebuilt >= 0).all()
    full = build_model(frames, shapes, shape_variance=1.0).model
    np.testing.assert_allclose(shape_floor(full, shapes), 0, atol=1e-9)


def test_the_capacity_travels_with_the_saved_model(face, tmp_path):
    from replicate.aam import AAMFitter

    frames, shapes = face
    video, folder = tmp_path / "face.mp4", tmp_path / "ann"
    with VideoWriter(video, 25, (SIZE, SIZE)) as w:
        for f in frames:
            w.write(f)
    folder.mkdir()
    for i, s in enumerate(shapes):
        write_pts(folder / f"{i:06d}.pts", s)
    fitter, _, _ = build_from_annotations(video, folder)
    assert fitter.model.capacity_["how"] == "validated"
    loaded = AAMFitter.load(fitter.save(tmp_path / "model"))
    assert loaded.model.capacity_ == fitter.model.capacity_
