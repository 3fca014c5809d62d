"""Tests for replicate.figures: frame strips and landmark overlays."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from replicate import figures


def _frames(n, h=24, w=32):
    """n BGR frames whose blue channel encodes the frame index (i * 2, so it survives H.264)."""
    out = np.zeros((n, h, w, 3), np.uint8)
    for i in range(n):
        out[i, ..., 0] = (i * 2) % 256
    return out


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


def test_trajectory_3d_four_panels_two_by_two():
    """Figure 4's four panels are laid out two by two, each as wide as half the figure."""
    Y = np.random.default_rng(0).normal(size=(50, 3))
    fig = figures.trajectory_3d({k: Y for k in "abcd"})
    boxes = [ax.get_position() for ax in fig.axes]
    assert len(boxes) == 4
    assert len({round(b.y0, 3) for b in boxes}) == 2 and len({round(b.x0, 3) for b in boxes}) == 2
    assert min(b.width for b in boxes) * fig.get_figwidth() > 4.0       # inches per panel
    plt.close(fig)
