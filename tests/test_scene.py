"""The scene around the face: background plates and pose coordinates."""

import numpy as np
import pytest

from replicate.procrustes import similarity_params
from replicate.scene import PoseCoordinates, background_plate, similarity_from_params


def test_similarity_from_params_inverts_similarity_params():
    p = np.array([[1.7, -12.0, 30.0, -4.0], [0.4, 170.0, 0.0, 5.5]])
    T = similarity_from_params(p)
    np.testing.assert_allclose([similarity_params(t) for t in T], p, atol=1e-12)


def test_pose_coordinates_round_trip_and_weigh_like_an_average_mode():
    rng = np.random.default_rng(0)
    n = 500
    p = np.c_[2.0 * np.exp(0.05 * rng.standard_normal(n)), 5 * rng.standard_normal(n),
              160 + 8 * rng.standard_normal(n), 120 + 3 * rng.standard_normal(n)]
    T = similarity_from_params(p)
    Y = rng.standard_normal((n, 6)) * [9, 5, 3, 2, 1, 1]
    pose = PoseCoordinates().fit(T, Y)
    P = pose.transform(T)
    assert P.shape == (n, 4)
    np.testing.assert_allclose(P.mean(axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(P.std(axis=0), np.sqrt(np.mean(Y.std(axis=0) ** 2)), rtol=1e-9)
    np.testing.assert_allclose(pose.inverse_transform(P), T, atol=1e-9)


def test_a_still_pose_stays_still():
    T = np.repeat(similarity_from_params(np.array([[1.5, 3.0, 50.0, 40.0]])), 10, axis=0)
    pose = PoseCoordinates().fit(T, np.ones((10, 3)) * np.arange(10)[:, None])
    np.testing.assert_allclose(pose.transform(T), 0)
    np.testing.assert_allclose(pose.inverse_transform(np.ones((2, 4))), T[:2], atol=1e-12)


def test_background_plate_keeps_the_scene_outside_the_face():
    """A static scene with a moving bright square face: outside the face's reach the plate is the
    scene itself; where the face was, it is filled (no face left)."""
    rng = np.random.default_rng(1)
    scene = rng.integers(0, 100, (120, 160, 3)).astype(np.uint8)
    frames, shapes = [], []
    for x in np.linspace(40, 90, 9):
        f = scene.copy()
        f[40:70, int(x):int(x) + 30] = 250
        frames.append(f)
        shapes.append(np.array([[x, 40], [x + 29, 40], [x + 29, 69], [x, 69]], float))
    plate = background_plate(frames, np.stack(shapes))
    assert plate.shape == scene.shape and plate.dtype == np.uint8
    np.testing.assert_array_equal(plate[:25], scene[:25])            # far from the face: untouched
    np.testing.assert_array_equal(plate[90:], scene[90:])
    assert plate[45:65, 60:110].max() < 200                           # the face is gone
    with pytest.raises(ValueError, match="one landmark set per frame"):
        background_plate(frames, np.stack(shapes)[:3])


@pytest.fixture(scope="module")
def tracked_clip(tmp_path_factory):
    from data_synth.generate import render_sequence
    from replicate.tracking import track_video

    out = tmp_path_factory.mktemp("scene") / "no"
    render_sequence("no", out, seed=1, n_frames=200, progress=False)
    run = track_video(out / "video.mp4", out / "annotations")
    return out, run.fitter, run.result, run.fps


def test_rendered_videos_have_the_videos_size_and_rate_and_its_scene(tracked_clip, tmp_path):
    from replicate import rendering
    from replicate.video import VideoReader, VideoWriter

    out, fitter, tracked, fps = tracked_clip
    reader = VideoReader(out / "video.mp4")
    paths = rendering.render_in_scene(fitter, reader, tracked, {"still": (tracked.c[:30], None)}, tmp_path, fps)
    video = VideoReader(paths["still"])
    assert (video.size, video.fps, len(video)) == (reader.size, reader.fps, 30)
    plate = rendering.scene_of(reader, tracked)["background"]
    # the plate through the same codec (its colour conversion shifts levels by a few)
    with VideoWriter(tmp_path / "plate.mp4", fps, reader.size) as w:
        for _ in range(2):
            w.write(plate)
    plate = VideoReader(tmp_path / "plate.mp4").read([0])[0]
    frame = video.read([10])[0]
    shape = fitter.model.shape(tracked.c[10], tracked.T.mean(axis=0))
    x0, y0 = shape.min(axis=0).astype(int) - 8
    x1, y1 = shape.max(axis=0).astype(int) + 8
    outside = np.ones(frame.shape[:2], bool)
    outside[y0:y1, x0:x1] = False
    # the scene is the plate's, up to the codec's noise
    assert np.abs(frame[outside].astype(float) - plate[outside]).mean() < 1.0
    assert np.abs(frame[~outside].astype(float) - plate[~outside]).mean() > 5.0   # a face is drawn there


@pytest.mark.parametrize("own_nodes", [True, False])
def test_with_the_pose_option_the_face_moves(tracked_clip, tmp_path, own_nodes):
    """Whether appearance and pose are cut at nodes of their own or at the appearance's."""
    from replicate import generators

    out, fitter, tracked, fps = tracked_clip
    nodes = None if own_nodes else generators.fit_models(tracked.c, fps)["ours"].segmentation_
    moving = generators.generate_with_pose(tracked.c, tracked.T, fps, 100, seed=0, segmentation=nodes)
    c, poses = moving["ours"]
    assert c.shape == (100, tracked.c.shape[1]) and poses.shape == (100, 2, 3)
    centres = np.array([fitter.model.shape(ci, p).mean(axis=0) for ci, p in zip(c, poses)])
    tracked_centres = tracked.shapes.mean(axis=1)
    # the head moves about as much as the tracked head does, around the same place
    assert 0.3 < centres.std(axis=0).sum() / tracked_centres.std(axis=0).sum() < 3
    assert np.linalg.norm(centres.mean(axis=0) - tracked_centres.mean(axis=0)) < 3 * tracked_centres.std(axis=0).sum()


def test_with_the_pose_video_textures_copy_the_recorded_poses(tracked_clip):
    """Given the generators fitted to the appearance, the video textures are not fitted again
    with the pose: their walk is the appearance's, each frame with the pose it was tracked with."""
    from replicate import generators

    _, _, tracked, fps = tracked_clip
    models = generators.fit_models(tracked.c, fps)
    moving = generators.generate_with_pose(tracked.c, tracked.T, fps, 100, seed=0, models=models,
                                           segmentation=models["ours"].segmentation_)
    c, frames = models["textures"].sample(100, rng=0)
    np.testing.assert_array_equal(moving["textures"][0], c)
    np.testing.assert_array_equal(moving["textures"][1], tracked.T[frames])
    assert list(moving) == [m for m in generators.MODELS if m in moving] and "ar2" in moving


def test_the_plate_of_a_long_video_reads_only_its_first_frames(tracked_clip):
    """Its frames are spread over the first PLATE_SPAN: a long video is not decoded again to its end."""
    from types import SimpleNamespace

    from replicate import rendering
    from replicate.scene import PLATE_FRAMES, PLATE_SPAN
    from replicate.video import VideoReader

    out, _, tracked, _ = tracked_clip
    frame = VideoReader(out / "video.mp4").read([0])[0]
    asked = []

    class Reader:
        def read(self, indices):
            asked.extend(indices)
            return np.stack([frame] * len(indices))

    n = 4 * PLATE_SPAN              # a long video's tracking: the clip's first frame's, repeated
    long = SimpleNamespace(c=np.repeat(tracked.c[:1], n, axis=0), shapes=np.repeat(tracked.shapes[:1], n, axis=0),
                           gain=np.repeat(tracked.gain[:1], n), offset=np.repeat(tracked.offset[:1], n))
    scene = rendering.scene_of(Reader(), long)
    assert len(asked) == PLATE_FRAMES and min(asked) == 0 and max(asked) == PLATE_SPAN - 1
    assert scene["background"].shape == frame.shape
