"""Tests of video reading, writing and joining."""

import numpy as np
import pytest

from replicate.errors import InputError
from replicate.video import VideoReader, VideoWriter, concat_videos, video_info, write_video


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
