"""Tests of video reading, writing and joining."""

import numpy as np
import pytest

from replicate.errors import InputError
from replicate.video import (VideoReader, VideoWriter, concat_videos, frames_every, frames_every_indices,
                             video_info, write_video)


def frames(n, start=0, size=(64, 48)):
    w, h = size
    out = np.zeros((n, h, w, 3), np.uint8)
    out[..., 1] = ((np.arange(start, start + n) * 8) % 256)[:, None, None]
    return out


def test_write_read_round_trip(tmp_path):
    path = tmp_path / "v.mp4"
    assert write_video(path, frames(20), fps=25) == 20
    reader = VideoReader(path)
    assert reader.fps == 25 and reader.size == (64, 48) and len(reader) == 20
    got = reader.read([19, 0, 5])
    np.testing.assert_allclose(got[..., 1].mean(axis=(1, 2)), [152, 0, 40], atol=3)
    assert video_info(path) == {"frames": 20, "fps": 25.0, "width": 64, "height": 48}


def test_frames_yields_the_asked_frames_once_each_in_order_as_read_gathers_them(tmp_path):
    path = tmp_path / "v.mp4"
    write_video(path, frames(20), fps=25)
    reader = VideoReader(path)
    got = list(reader.frames([12, 3, 12, 0]))
    assert [i for i, _ in got] == [0, 3, 12]
    np.testing.assert_array_equal(np.stack([f for _, f in got]), reader.read([0, 3, 12]))
    np.testing.assert_array_equal(got[2][1], np.stack(list(reader))[12])      # a full decode's frame
    assert list(reader.frames([])) == []
    with pytest.raises(InputError, match=r"frames \[20, 25\] are past the end .*20 frames decoded"):
        list(reader.frames([25, 1, 20]))


def test_opencvs_chroma_conversion_decodes_closer_to_the_frames_than_ffmpegs(tmp_path):
    """A smooth colour image comes back within a few grey levels either way (a noisy one loses its
    noise to the compression, as it should), and closer with OpenCV's 4:2:0 conversion."""
    h, w = 48, 64
    y, x = np.mgrid[:h, :w]
    image = np.stack([x * 3, y * 4, (x + y) * 2], axis=-1).clip(0, 255).astype(np.uint8)
    error = {}
    for opencv in (True, False):
        write_video(tmp_path / f"{opencv}.mp4", [image] * 5, fps=25, opencv_yuv=opencv)
        error[opencv] = np.abs(VideoReader(tmp_path / f"{opencv}.mp4").read([4])[0].astype(float) - image).mean()
    assert error[True] < error[False] < 3.0


def test_concat_joins_without_loss_of_frames(tmp_path):
    parts = []
    for k in range(3):
        parts.append(tmp_path / f"p{k}.mp4")
        write_video(parts[-1], frames(10, start=10 * k), fps=25)
    concat_videos(parts, tmp_path / "all.mp4")
    all_frames = np.stack(list(VideoReader(tmp_path / "all.mp4")))
    assert len(all_frames) == 30
    np.testing.assert_allclose(all_frames[..., 1].mean(axis=(1, 2)), (np.arange(30) * 8) % 256, atol=3)


def test_failed_write_leaves_nothing(tmp_path):
    path = tmp_path / "v.mp4"
    with pytest.raises(RuntimeError):
        with VideoWriter(path, 25, (64, 48)) as out:
            out.write(frames(1)[0])
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_bad_input(tmp_path):
    with pytest.raises(FileNotFoundError):
        VideoReader(tmp_path / "none.mp4")
    (tmp_path / "junk.mp4").write_bytes(b"not a video" * 100)
    with pytest.raises(ValueError, match="not a readable video"):
        VideoReader(tmp_path / "junk.mp4")
    with pytest.raises(ValueError, match="even"):
        VideoWriter(tmp_path / "odd.mp4", 25, (63, 48))
    with VideoWriter(tmp_path / "w.mp4", 25, (64, 48)) as out:
        with pytest.raises(ValueError, match="expected"):
            out.write(np.zeros((10, 10, 3), np.uint8))
        out.write(frames(1)[0])
    with pytest.raises(InputError, match="past the end"):
        VideoReader(tmp_path / "w.mp4").read([0, 5])


def test_frames_every_indices(video):
    reader = VideoReader(video)
    assert reader.fps == pytest.approx(25)
    idx, frames = frames_every(reader, seconds=1.0)
    assert idx.tolist() == [0, 25, 50, 75, 100]                  # 120 frames = 4.8 s
    assert frames.shape == (5, 48, 64, 3)
    # They are the frames at those indices: each is nearest to that frame of a full decode.
    every = np.stack(list(reader)).astype(float)
    nearest = [int(np.argmin(np.abs(every - f).mean(axis=(1, 2, 3)))) for f in frames]
    assert nearest == idx.tolist()
    idx, _ = frames_every(video, seconds=0.5, max_frames=3)
    assert idx.tolist() == [0, 12, 25]                           # round(12.5) is 12 (to even)
    idx, _ = frames_every(video, seconds=4.0)
    assert idx.tolist() == [0, 100]
    with pytest.raises(ValueError, match="positive"):
        frames_every(reader, seconds=0)


def test_frames_every_indices_edges():
    assert frames_every_indices(20000, 25, 4.0).size == 200      # the paper's 800 s video
    assert frames_every_indices(101, 25, 4.0).tolist() == [0, 100]
    assert frames_every_indices(100, 25, 4.0).tolist() == [0]
    assert frames_every_indices(0, 25, 4.0).tolist() == []
    assert frames_every_indices(10, 30, 0.1).tolist() == [0, 3, 6, 9]
    with pytest.raises(ValueError):
        frames_every_indices(10, 0, 1.0)


def test_one_decoding_thread_gives_the_frames_of_ffmpegs_default(tmp_path):
    # the reader decodes on one thread (replicate.video._capture); FFmpeg's frame threads, one per
    # core by default, must give the same pixels, with motion so that frames refer to each other
    import cv2

    rng = np.random.default_rng(0)
    texture = rng.integers(0, 256, (96, 128, 3), dtype=np.uint8)
    path = tmp_path / "moving.mp4"
    write_video(path, np.stack([np.roll(texture, (k, 2 * k), axis=(0, 1)) for k in range(40)]), fps=25)
    cap = cv2.VideoCapture(str(path))
    default = []
    while (got := cap.read())[0]:
        default.append(got[1])
    cap.release()
    ours = np.stack(list(VideoReader(path)))
    assert len(default) == len(ours) == 40 and np.array_equal(np.stack(default), ours)
    from replicate.video import _capture

    assert _capture(path).get(cv2.CAP_PROP_N_THREADS) == 1
