"""Tests for replicate.figures: frame strips, landmark overlays, picked frames, video tags."""

import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from replicate import figures
from replicate.video import VideoReader, write_video


def _frames(n, h=24, w=32):
    """n BGR frames whose blue channel encodes the frame index (i * 2, so it survives H.264)."""
    out = np.zeros((n, h, w, 3), np.uint8)
    for i in range(n):
        out[i, ..., 0] = (i * 2) % 256
    return out


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    """A 25 fps H.264 video of 120 frames (4.8 s) in which frame i is uniformly grey level 2i."""
    path = tmp_path_factory.mktemp("vid") / "v.mp4"
    frames = np.repeat(_frames(120, 48, 64)[..., :1], 3, axis=-1)
    write_video(path, frames, fps=25)
    return path


def test_frame_strip_axes_and_labels():
    frames = _frames(7)
    fig = figures.frame_strip(frames, times=[0, 4, 8, 12, 16, 20, 24.333], ncols=3, title="t")
    try:
        axes = fig.get_axes()
        assert len(axes) == 7                                     # 3 rows of 3, 2 cells removed
        assert [a.get_xlabel() for a in axes] == ["0 s", "4 s", "8 s", "12 s", "16 s", "20 s", "24.33 s"]
        assert all(len(a.images) == 1 for a in axes)
        assert fig._suptitle.get_text() == "t"
        # BGR -> RGB: a pure-blue BGR frame shows as blue, i.e. in the third RGB channel.
        shown = axes[1].images[0].get_array()
        assert shown[0, 0, 2] == frames[1, 0, 0, 0] and shown[0, 0, 0] == 0
    finally:
        plt.close(fig)


def test_frame_strip_default_single_row_without_labels():
    fig = figures.frame_strip(list(_frames(4)))
    try:
        axes = fig.get_axes()
        assert len(axes) == 4
        assert {round(a.get_position().y0, 6) for a in axes} == {round(axes[0].get_position().y0, 6)}
        assert all(a.get_xlabel() == "" for a in axes)
    finally:
        plt.close(fig)


def test_frame_strip_rejects_bad_input():
    with pytest.raises(ValueError, match="no frames"):
        figures.frame_strip([])
    with pytest.raises(ValueError, match="2 times for 3 frames"):
        figures.frame_strip(_frames(3), times=[0, 1])


def test_draw_landmarks_local_and_pure():
    frame = np.full((60, 80, 3), 10, np.uint8)
    before = frame.copy()
    pts = np.array([[10.0, 20.0], [60.5, 40.25]])                # (x, y)
    out = figures.draw_landmarks(frame, pts, color=(0, 255, 0), radius=2)
    assert np.array_equal(frame, before)                         # input untouched
    assert out is not frame and out.shape == frame.shape and out.dtype == np.uint8
    changed = np.argwhere((out != frame).any(axis=-1))           # (row, col)
    assert len(changed) > 0
    d = np.min(np.linalg.norm(changed[:, None, ::-1] - pts[None], axis=-1), axis=1)
    assert d.max() <= 2 + 2                                      # radius + anti-aliasing
    # (x, y) order: the point at x=10, y=20 paints row 20, column 10 green.
    assert out[20, 10].tolist() == [0, 255, 0]
    assert out[10, 20, 1] == 10


def test_draw_landmarks_skips_nan_and_checks_shape():
    frame = np.zeros((20, 20, 3), np.uint8)
    out = figures.draw_landmarks(frame, np.array([[np.nan, 3.0]]))
    assert not out.any()
    with pytest.raises(ValueError, match=r"\(n_points, 2\)"):
        figures.draw_landmarks(frame, np.zeros((68, 3)))


def test_frames_every_indices(video):
    reader = VideoReader(video)
    assert reader.fps == pytest.approx(25)
    idx, frames = figures.frames_every(reader, seconds=1.0)
    assert idx.tolist() == [0, 25, 50, 75, 100]                  # 120 frames = 4.8 s
    assert frames.shape == (5, 48, 64, 3)
    # They are the frames at those indices: each is nearest to that frame of a full decode.
    every = np.stack(list(reader)).astype(float)
    nearest = [int(np.argmin(np.abs(every - f).mean(axis=(1, 2, 3)))) for f in frames]
    assert nearest == idx.tolist()
    idx, _ = figures.frames_every(video, seconds=0.5, max_frames=3)
    assert idx.tolist() == [0, 12, 25]                           # round(12.5) is 12 (to even)
    idx, _ = figures.frames_every(video, seconds=4.0)
    assert idx.tolist() == [0, 100]
    with pytest.raises(ValueError, match="positive"):
        figures.frames_every(reader, seconds=0)


def test_video_html_contains_src():
    h = figures.video_html("../_static/videos/dia log.mp4", width=320, caption="a <b> c")
    s = h.data
    assert '<video controls loop muted playsinline' in s
    assert 'src="../_static/videos/dia log.mp4"' in s
    assert 'width="320"' in s
    assert "a &lt;b&gt; c" in s


def test_publish_video_copies_and_returns_relative_url(tmp_path, video):
    book = tmp_path / "book"
    page = book / "chapter"
    page.mkdir(parents=True)
    url = figures.publish_video(video, book / "_static", name="x.mp4", page_dir=page)
    assert url == "../_static/videos/x.mp4"
    copied = page / url
    assert copied.is_file() and copied.read_bytes() == video.read_bytes()
    assert os.stat(copied).st_mode & 0o044                       # readable by a web server
    assert figures.publish_video(video, book / "_static", name="x.mp4", page_dir=page) == url
    with pytest.raises(FileNotFoundError):
        figures.publish_video(tmp_path / "missing.mp4", book / "_static")


def test_frames_every_indices_edges():
    assert figures.frames_every_indices(20000, 25, 4.0).size == 200      # the paper's 800 s video
    assert figures.frames_every_indices(101, 25, 4.0).tolist() == [0, 100]
    assert figures.frames_every_indices(100, 25, 4.0).tolist() == [0]
    assert figures.frames_every_indices(0, 25, 4.0).tolist() == []
    assert figures.frames_every_indices(10, 30, 0.1).tolist() == [0, 3, 6, 9]
    with pytest.raises(ValueError):
        figures.frames_every_indices(10, 0, 1.0)


def test_markdown_table():
    t = figures.markdown_table([["a|b", 1], ["c", 2.5]], ["name", "x"])
    assert t.splitlines() == ["| name | x |", "|---|---|", "| a\\|b | 1 |", "| c | 2.5 |"]
    with pytest.raises(ValueError, match="row 0 has 1 cells for 2 columns"):
        figures.markdown_table([["a"]], ["name", "x"])


def test_trajectory_3d_four_panels_two_by_two():
    """Figure 4's four panels are laid out two by two, each as wide as half the figure."""
    Y = np.random.default_rng(0).normal(size=(50, 3))
    fig = figures.trajectory_3d({k: Y for k in "abcd"})
    boxes = [ax.get_position() for ax in fig.axes]
    assert len(boxes) == 4
    assert len({round(b.y0, 3) for b in boxes}) == 2 and len({round(b.x0, 3) for b in boxes}) == 2
    assert min(b.width for b in boxes) * fig.get_figwidth() > 4.0       # inches per panel
    plt.close(fig)
