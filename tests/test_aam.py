"""Tests of the appearance model: warps, Procrustes, synthesis and fitting, tracking, bad input."""


import numpy as np
import pytest

from data_synth.generate import render_sequence
from replicate.aam import AAM, AAMFitter, AAMTracker, build_from_annotations, to_grey
from replicate.aam.warp import to_grey_window
from replicate.aam.diagnostics import encode_video, landmark_errors, longest_run, mode_correlations
from replicate.landmarks import read_annotation_folder, write_pts
from replicate.mesh import triangulate, warp_mesh
from replicate.procrustes import (align_similarity, apply_similarity, compose_similarity,
                                  generalised_procrustes, invert_similarity)
from replicate.video import VideoReader


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 200-frame synthetic 'expressions' clip with its sparse annotations."""
    out = tmp_path_factory.mktemp("clip") / "expressions"
    render_sequence("expressions", out, seed=3, n_frames=200, progress=False)
    return out


@pytest.fixture(scope="module")
def trained(clip):
    fitter, frames, shapes = build_from_annotations(clip / "video.mp4", clip / "annotations")
    return fitter


@pytest.fixture(scope="module")
def truth(clip):
    return np.load(clip / "landmarks.npy")


def random_similarity(rng):
    a, s = rng.uniform(-np.pi, np.pi), rng.uniform(0.5, 3)
    return np.array([[s * np.cos(a), -s * np.sin(a), rng.uniform(-50, 50)],
                     [s * np.sin(a), s * np.cos(a), rng.uniform(-50, 50)]])


# --- geometry -----------------------------------------------------------------------------------

def test_align_similarity_recovers_a_known_transform():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(20, 2))
    T = random_similarity(rng)
    np.testing.assert_allclose(align_similarity(pts, apply_similarity(T, pts)), T, atol=1e-10)
    np.testing.assert_allclose(compose_similarity(T, invert_similarity(T)), np.c_[np.eye(2), [0, 0]], atol=1e-10)


def test_procrustes_is_invariant_to_similarities():
    rng = np.random.default_rng(1)
    shapes = rng.normal(size=(12, 15, 2)) * 0.1 + rng.normal(size=(15, 2))
    mean, aligned = generalised_procrustes(shapes)
    moved = np.stack([apply_similarity(random_similarity(rng), s) for s in shapes])
    mean2, aligned2 = generalised_procrustes(moved)
    # the mean is defined up to the pose of the first shape: compare after aligning the means
    T = align_similarity(mean2, mean)
    np.testing.assert_allclose(apply_similarity(T, mean2), mean, atol=1e-8)
    np.testing.assert_allclose(apply_similarity(T, aligned2), aligned, atol=1e-8)
    assert abs(np.sqrt((mean ** 2).sum(axis=1).mean()) - 1) < 1e-12


def test_warp_round_trip_reproduces_the_face_interior(clip, truth):
    """Warp a frame to the mean shape and back: the interior comes back (at equal resolution)."""
    frame = VideoReader(clip / "video.mp4").read([10])[0].astype(np.float32)
    pts = truth[10].astype(float)
    mean, _ = generalised_procrustes(truth[::20].astype(float))
    ref = apply_similarity(align_similarity(mean, pts), mean)           # same scale as the face
    ref = ref - ref.min(axis=0) + 5
    tri = triangulate(mean)
    size = tuple(int(v) for v in np.ceil(ref.max(axis=0)[::-1] + 5))
    flat, _ = warp_mesh(frame, pts, ref, tri, size)
    back, mask = warp_mesh(flat, ref, pts, tri, frame.shape[:2])
    import cv2
    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert inner.sum() > 3000
    assert np.abs(back[inner] - frame[inner]).mean() < 4.0


# --- the model ----------------------------------------------------------------------------------

def test_model_dimensions_and_training_projection(trained):
    m = trained.model
    assert 1 <= m.n_params <= m.shape_pca_.n_components_ + m.texture_pca_.n_components_
    assert 2000 < m.frame_.n_samples < 4500
    # encoding a training frame and rebuilding its shape lands close to its annotation
    c = m.training_params_[0]
    assert np.abs(c / m.param_std_).max() < 6


def test_training_gives_the_finite_differences_of_the_search_residual(trained, clip):
    """The update is learned from each parameter's samples moved along its displacement and the
    model texture's own slope; the same slopes as differencing the residual the search computes."""
    m = trained.model
    index, shapes = read_annotation_folder(clip / "annotations")
    frames = [m.prepare(f) for f in VideoReader(clip / "video.mp4").read(index[:2])]
    shapes = shapes[:2]
    fitter = AAMFitter(m).train(frames, shapes, prepared=True)
    n_c = m.n_params
    J = np.zeros((m.frame_.n_samples, n_c + 4))
    for grey, pts in zip(frames, shapes):
        enc = m.encode(grey, pts, prepared=True)
        r0 = fitter.residual(grey, enc["c"], enc["T"])[0]
        for k in range(n_c + 4):
            sizes = (np.multiply(AAMFitter.C_STEPS, m.param_std_[k]) if k < n_c else AAMFitter.T_STEPS[k - n_c])
            for st in sizes:
                c, T = enc["c"].copy(), enc["T"]
                if k < n_c:
                    c[k] += st
                else:
                    t = np.zeros(4)
                    t[k - n_c] = st
                    T = compose_similarity(T, np.array([[1 + t[0], -t[1], t[2]], [t[1], 1 + t[0], t[3]]]))
                J[:, k] += st * (fitter.residual(grey, c, T)[0] - r0) / (np.square(sizes).sum() * len(frames))
    assert np.linalg.norm(fitter.jacobian_ - J) < 1e-9 * np.linalg.norm(J)


def test_synthesise_then_fit_recovers_known_parameters(clip):
    """Faces drawn by the model are found again from perturbed starts.

    Unsmoothed model, so that sampling the synthesised face returns its texture up to
    interpolation; the search must then reach (or beat) the error at the true parameters.
    """
    fitter, _, _ = build_from_annotations(clip / "video.mp4", clip / "annotations", smoothing=0.0)
    m = fitter.model
    rng = np.random.default_rng(2)
    T = np.array([[1.9, -0.1, 160.0], [0.1, 1.9, 118.0]])
    for k in range(3):
        c_true = 0.8 * m.training_params_[k * 7]
        grey = m.prepare(m.synthesise(c_true, T, (320, 240), background=100.0))
        at_truth = np.mean(fitter.residual(grey, c_true, T)[0] ** 2)
        start = T.copy()
        start[:, 2] += rng.normal(0, 3, 2)                  # a few pixels off, and the mean face
        fit = fitter.search(grey, np.zeros(m.n_params), start)
        assert np.all(np.diff(fit.history_error) < 0)          # accepted steps only lower it
        assert fit.error < 1.2 * at_truth
        np.testing.assert_allclose(fit.T, T, atol=0.3)
        assert np.linalg.norm(fit.shape - m.shape(c_true, T), axis=1).mean() < 0.5   # pixels
        assert np.abs((fit.c - c_true) / m.param_std_)[:3].max() < 0.35


def test_fit_converges_from_displaced_starts(trained, clip, truth):
    f = trained
    frames = [35, 85, 135, 185]                                # not necessarily annotated
    images = VideoReader(clip / "video.mp4").read(frames)
    for image, i in zip(images, frames):
        grey = f.model.prepare(image)
        enc = f.model.encode(grey, truth[i], prepared=True)
        T = enc["T"].copy()
        T[:, 2] += 0.07 * np.ptp(truth[i][:, 0]) * np.array([0.6, -0.8])
        fit = f.search(grey, np.zeros(f.model.n_params), T)
        assert landmark_errors(fit.shape[None], truth[i][None])[0] < 0.02


def test_save_and_load_give_the_same_fit(trained, clip, truth, tmp_path):
    trained.save(tmp_path / "aam")
    again = AAMFitter.load(tmp_path / "aam")
    image = VideoReader(clip / "video.mp4").read([50])[0]
    grey = trained.model.prepare(image)
    enc = trained.model.encode(grey, truth[50], prepared=True)
    a = trained.search(grey, np.zeros(trained.model.n_params), enc["T"])
    b = again.search(again.model.prepare(image), np.zeros(again.model.n_params), enc["T"])
    np.testing.assert_allclose(a.c, b.c, atol=1e-9)
    np.testing.assert_allclose(a.shape, b.shape, atol=1e-9)
    trained.model.save(tmp_path / "model")
    np.testing.assert_allclose(AAM.load(tmp_path / "model").texture(a.c), trained.model.texture(a.c))


# --- tracking -------------------------------------------------------------------------------------

def test_tracking_a_clip_within_the_error_bounds(trained, clip, truth):
    reader = VideoReader(clip / "video.mp4")
    result = AAMTracker(trained).track(reader, truth[0], progress=False)
    assert result.c.shape == (200, trained.model.n_params)
    err = landmark_errors(result.shapes, truth)
    assert err.mean() < 0.02 and np.percentile(err, 95) < 0.05
    assert longest_run(err > 0.05) == 0
    # the tracked trajectory follows the one projected from the true landmarks
    ref = encode_video(trained.model, VideoReader(clip / "video.mp4"), truth, progress=False)["c"]
    assert (mode_correlations(result.c, ref)[:3] > 0.95).all()


def test_global_search_recovers_a_lost_face(trained, clip, truth):
    tracker = AAMTracker(trained)
    image = VideoReader(clip / "video.mp4").read([120])[0]
    grey = trained.model.prepare(image)
    enc = trained.model.encode(grey, truth[120], prepared=True)
    T = enc["T"].copy()
    T[:, 2] += 0.28 * np.ptp(truth[120][:, 0]) * np.array([1.0, 0.0])   # far outside the basin
    lost = trained.search(grey, np.zeros(trained.model.n_params), T)
    assert lost.error > tracker.threshold
    found = tracker.global_search(grey, np.zeros(trained.model.n_params), T)
    assert found.error < tracker.threshold
    assert landmark_errors(found.shape[None], truth[120][None])[0] < 0.03


def test_a_search_step_undoes_the_similarity_displacement(trained):
    """The step's closed-form similarity is the composition with the inverted displacement."""
    rng = np.random.default_rng(5)
    n_c = trained.model.n_params
    bound = trained.clamp * trained.model.param_std_
    for _ in range(20):
        T, delta, k = random_similarity(rng), rng.normal(0, 0.05, n_c + 4), rng.choice([1.0, 0.5, 0.25])
        delta[-2:] *= 40
        c, T_new = trained._apply(np.zeros(n_c), T, delta, k, bound)
        t = k * delta[n_c:]
        step = np.array([[1 + t[0], -t[1], t[2]], [t[1], 1 + t[0], t[3]]])
        np.testing.assert_allclose(T_new, compose_similarity(T, invert_similarity(step)), rtol=1e-13, atol=1e-12)
        np.testing.assert_array_equal(c, np.clip(-k * delta[:n_c], -bound, bound))


def test_a_window_of_the_grey_frame_is_the_whole_frames_bit_for_bit():
    rng = np.random.default_rng(4)
    image = rng.integers(0, 256, (251, 333, 3), dtype=np.uint8)        # widths off OpenCV's lanes
    for smoothing in (0.0, 1.0, 1.7):
        whole = to_grey(image, smoothing)
        for _ in range(60):
            x0, y0 = rng.integers(0, 330), rng.integers(0, 248)
            x1, y1 = rng.integers(x0 + 1, 334), rng.integers(y0 + 1, 252)
            np.testing.assert_array_equal(to_grey_window(image, (x0, y0, x1, y1), smoothing), whole[y0:y1, x0:x1])


def test_a_search_in_a_window_is_the_whole_frames_or_none(trained, truth, clip):
    f = trained
    image = VideoReader(clip / "video.mp4").read([60])[0]
    enc = f.model.encode(image, truth[59])
    whole = f.search(f.model.prepare(image), enc["c"], enc["T"])
    lo, hi = np.floor(truth[59].min(axis=0)).astype(int), np.ceil(truth[59].max(axis=0)).astype(int)
    box = (lo[0] - 10, lo[1] - 10, hi[0] + 10, hi[1] + 10)
    inside = f.search(f.model.prepare_window(image, box), enc["c"], enc["T"], origin=box[:2])
    np.testing.assert_array_equal(inside.history_c, whole.history_c)
    np.testing.assert_array_equal(inside.shape, whole.shape)
    assert inside.error == whole.error
    # a window that cuts the face off: the search says it needs more of the frame
    cut = (box[0], box[1], (box[0] + box[2]) // 2, box[3])
    assert f.search(f.model.prepare_window(image, cut), enc["c"], enc["T"], origin=cut[:2]) is None


def test_longest_run():
    assert longest_run([0, 1, 1, 0, 1, 1, 1, 0]) == 3
    assert longest_run([0, 0]) == 0 and longest_run([1, 1]) == 2


# --- bad input ------------------------------------------------------------------------------------

def make_annotations(folder, shapes):
    folder.mkdir()
    for i, s in shapes.items():
        write_pts(folder / f"{i:06d}.pts", s)
    return folder


@pytest.mark.parametrize("case, message", [
    ("count", "points, but"),
    ("outside", "outside the 320x240 frame"),
    ("past_end", "names frame 500"),
    ("single", "at least 2 annotated frames"),
])
def test_bad_annotations_name_the_file(clip, truth, tmp_path, case, message):
    shapes = {0: truth[0], 10: truth[10], 20: truth[20]}
    if case == "count":
        shapes[10] = truth[10][:60]
    elif case == "outside":
        shapes[20] = truth[20] + [300, 0]
    elif case == "past_end":
        shapes[500] = truth[0]
    elif case == "single":
        shapes = {0: truth[0]}
    folder = make_annotations(tmp_path / "ann", shapes)
    with pytest.raises(ValueError, match=message) as err:
        build_from_annotations(clip / "video.mp4", folder)
    if case in ("count", "outside", "past_end"):
        assert ".pts" in str(err.value)


def test_nan_and_size_errors(truth):
    images = [np.zeros((240, 320), np.uint8)] * 3
    bad = truth[:3].astype(float).copy()
    bad[1, 5, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        AAM().fit(images, bad)
    with pytest.raises(ValueError, match="same size"):
        AAM().fit([np.zeros((240, 320)), np.zeros((200, 320)), np.zeros((240, 320))], truth[:3])
    with pytest.raises(ValueError, match="at least 2"):
        AAM().fit([], np.zeros((0, 68, 2)))
    with pytest.raises(ValueError, match="expected"):
        AAM().fit(images, truth[:2])


def test_face_detector_finds_a_face_lost_far_away(trained, clip, truth):
    image = VideoReader(clip / "video.mp4").read([60])[0]
    grey = trained.model.prepare(image)
    T = trained.model.encode(grey, truth[60], prepared=True)["T"].copy()
    T[:, 2] += 0.7 * np.ptp(truth[60][:, 0]) * np.array([1.0, 0.0])     # beyond every shift
    zero = np.zeros(trained.model.n_params)
    blind = AAMTracker(trained, detector=False).global_search(grey, zero, T)
    seeing = AAMTracker(trained).global_search(grey, zero, T)
    assert landmark_errors(blind.shape[None], truth[60][None])[0] > 0.05
    assert landmark_errors(seeing.shape[None], truth[60][None])[0] < 0.03


# --- colour and the scene ---------------------------------------------------------------------------

def test_colour_synthesis_reproduces_a_training_frame(trained, clip):
    """A training frame's own parameters, drawn in colour at its pose over the frame itself,
    give back its face region within 12 levels RMS (of 255) in every channel; the pixels away
    from the face are the background's, unchanged."""
    from replicate.landmarks import read_annotation_folder

    model = trained.model
    frames, shapes = read_annotation_folder(clip / "annotations")
    i = len(frames) // 2
    frame = VideoReader(clip / "video.mp4").read([frames[i]])[0]
    enc = model.encode(frame, shapes[i])
    drawn = model.synthesise_colour(enc["c"], enc["T"], frame, gain=enc["gain"], offset=enc["offset"])
    assert drawn.shape == frame.shape and drawn.dtype == np.uint8
    _, inside = warp_mesh(np.zeros(model.frame_.mask.shape, np.float32), model.frame_.points,
                          model.shape(enc["c"], enc["T"]), model.triangles_, frame.shape[:2])
    diff = drawn[inside].astype(float) - frame[inside]
    rms = np.sqrt((diff ** 2).mean(axis=0))
    assert (rms < 12).all(), rms
    # a flat, off-face colour would not do: the synthesis carries the face's colours
    assert np.sqrt(((frame[inside] - frame[inside].mean(axis=0)) ** 2).mean(axis=0)).min() > 2 * rms.max()
    far = np.ones(frame.shape[:2], bool)
    x0, y0 = shapes[i].min(axis=0).astype(int) - 10
    x1, y1 = shapes[i].max(axis=0).astype(int) + 10
    far[max(y0, 0):y1, max(x0, 0):x1] = False
    np.testing.assert_array_equal(drawn[far], frame[far])


def test_training_frames_must_all_be_colour_or_all_grey(clip):
    from replicate.landmarks import read_annotation_folder

    frames, shapes = read_annotation_folder(clip / "annotations")
    images = list(VideoReader(clip / "video.mp4").read(frames[:4]))
    images[2] = images[2][..., 0]
    with pytest.raises(ValueError, match="a grey frame, but the first is 3-channel colour"):
        AAM().fit(images, shapes[:4])


AAM_DAMAGES = {
    "NaN in the update": ("update", lambda x: np.where(np.arange(x.size).reshape(x.shape) == 0, np.nan, x),
                          "update must be finite"),
    "triangle past the points": ("triangles", lambda x: np.where(x == x.max(), x.max() + 5, x),
                                 "triangles must be (n, 3) indices of the"),
    "a zero texture mode": ("texture_components", lambda x: np.vstack([np.zeros_like(x[:1]), x[1:]]),
                            "texture_components must be unit vectors"),
    "flat mean shape": ("mean_shape", lambda x: x.ravel(), "mean_shape must be (n_points >= 3, 2) points"),
}


@pytest.mark.parametrize("case", sorted(AAM_DAMAGES))
def test_a_damaged_appearance_model_is_refused_by_name(trained, tmp_path, case):
    from replicate.errors import InputError
    from replicate.io import load_model, save_model

    key, damage, message = AAM_DAMAGES[case]
    arrays, meta = load_model(trained.save(tmp_path / "aam"), "AAMFitter")
    arrays = dict(arrays)
    arrays[key] = damage(arrays[key])
    path = save_model(tmp_path / "bad", "AAMFitter", arrays, meta)
    with pytest.raises(InputError, match="^" + str(path) + ": damaged AAMFitter archive") as err:
        AAMFitter.load(path)
    assert message in str(err.value), err.value
