"""Tests of .pts reading and writing and the iBUG-68 layout helpers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from replicate.landmarks import (IBUG68_MIRROR, inter_ocular, read_annotation_folder, read_pts,
                                 write_pts)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 80), st.just(2)),
              elements=st.floats(-1e4, 1e4, allow_nan=False)))
def test_pts_round_trip(tmp_path_factory, points):
    path = tmp_path_factory.mktemp("pts") / "000001.pts"
    write_pts(path, points)
    np.testing.assert_allclose(read_pts(path), points, atol=5e-4)


def test_reads_headerless_and_ibug_forms(tmp_path):
    (tmp_path / "a.pts").write_text("1.5 2\n3 4.25\n\n")
    (tmp_path / "b.pts").write_text("version: 1\nn_points:  2\n{\n1.5 2\n3 4.25\n}\n")
    np.testing.assert_array_equal(read_pts(tmp_path / "a.pts"), [[1.5, 2], [3, 4.25]])
    np.testing.assert_array_equal(read_pts(tmp_path / "b.pts"), [[1.5, 2], [3, 4.25]])


@pytest.mark.parametrize("text, message", [
    ("version: 1\nn_points: 3\n{\n1 2\n3 4\n}\n", "n_points: 3 but 2"),
    ("1 2\nnan 4\n", "NaN"),
    ("1 2\n3 four\n", "is not 'x y'"),
    ("1 2 3\n", "is not 'x y'"),
    ("", "no points"),
])
def test_bad_pts_files_name_the_file(tmp_path, text, message):
    path = tmp_path / "bad.pts"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        read_pts(path)
    assert "bad.pts" in str(err.value)


def test_write_rejects_nan(tmp_path):
    with pytest.raises(ValueError, match="NaN"):
        write_pts(tmp_path / "x.pts", np.array([[1.0, np.nan]]))
    assert not list(tmp_path.iterdir())


def test_annotation_folder(tmp_path):
    rng = np.random.default_rng(0)
    shapes = {i: rng.uniform(0, 100, (5, 2)) for i in (12, 0, 7)}
    for i, s in shapes.items():
        write_pts(tmp_path / f"{i:06d}.pts", s)
    frames, points = read_annotation_folder(tmp_path)
    assert list(frames) == [0, 7, 12]
    np.testing.assert_allclose(points, np.stack([shapes[i] for i in (0, 7, 12)]), atol=5e-4)
    write_pts(tmp_path / "000003.pts", rng.uniform(0, 100, (6, 2)))
    with pytest.raises(ValueError, match="same point layout"):
        read_annotation_folder(tmp_path)


def test_annotation_folder_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_annotation_folder(tmp_path / "missing")
    with pytest.raises(ValueError, match="no .pts files"):
        read_annotation_folder(tmp_path)
    write_pts(tmp_path / "face.pts", np.zeros((3, 2)))
    with pytest.raises(ValueError, match="no frame index"):
        read_annotation_folder(tmp_path)


def test_mirror_is_an_involution_and_inter_ocular():
    assert np.array_equal(IBUG68_MIRROR[IBUG68_MIRROR], np.arange(68))
    assert IBUG68_MIRROR[36] == 45 and IBUG68_MIRROR[8] == 8
    pts = np.zeros((2, 68, 2))
    pts[:, 45, 0] = [3, 4]
    np.testing.assert_allclose(inter_ocular(pts), [3, 4])


def _posed_shapes(n=200, seed=0):
    """Shapes that move along two known modes, each frame under its own similarity."""
    rng = np.random.default_rng(seed)
    mean = rng.standard_normal((20, 2))
    modes = rng.standard_normal((2, 20, 2)) * 0.1
    coeffs = np.c_[np.sin(np.arange(n) / 7), 0.5 * np.cos(np.arange(n) / 3)]
    shapes = mean + np.einsum("nk,kpd->npd", coeffs, modes)
    angle, scale, shift = rng.uniform(-0.3, 0.3, n), rng.uniform(50, 80, n), rng.uniform(100, 200, (n, 2))
    R = np.stack([np.c_[np.cos(angle), -np.sin(angle)], np.c_[np.sin(angle), np.cos(angle)]], axis=1)
    return np.einsum("npd,ned->npe", shapes, R) * scale[:, None, None] + shift[:, None, :], coeffs


def test_shape_trajectory_recovers_the_modes_whatever_the_pose():
    """Two modes of motion under per-frame similarities: the trajectory keeps two modes that span
    the known coefficients (a linear map recovers them up to the alignment's second-order terms),
    the pose taken out."""
    from replicate.landmarks import shape_trajectory

    points, coeffs = _posed_shapes()
    Y, filled = shape_trajectory(np.arange(len(points)), points)
    assert Y.shape == (len(points), 2) and filled == 0
    fit, *_ = np.linalg.lstsq(np.c_[Y, np.ones(len(Y))], coeffs, rcond=None)
    residual = coeffs - np.c_[Y, np.ones(len(Y))] @ fit
    assert (residual.var(axis=0) < 1e-3 * coeffs.var(axis=0)).all()


def test_shape_trajectory_fills_unmarked_frames_between_their_neighbours():
    from replicate.landmarks import shape_trajectory

    points, _ = _posed_shapes()
    keep = np.setdiff1d(np.arange(len(points)), [50, 51, 120])
    full, _ = shape_trajectory(np.arange(len(points)), points)
    Y, filled = shape_trajectory(keep, points[keep], n_frames=len(points) + 2)
    assert Y.shape == (len(points) + 2, 2) and filled == 5
    np.testing.assert_allclose(Y[-1], Y[-3])                          # the end holds the last marked shape
    np.testing.assert_allclose(Y[50], Y[49] + (Y[52] - Y[49]) / 3, atol=1e-9)   # linear in time
    assert np.abs(np.corrcoef(Y[keep, 0], full[keep, 0])[0, 1]) > 0.999


def test_shape_trajectory_refuses_bad_input():
    from replicate.errors import InputError
    from replicate.landmarks import shape_trajectory

    points, _ = _posed_shapes(10)
    for frames, pts, kw in ((np.arange(10)[::-1], points, {}), (np.arange(10), points[:, :, :1], {}),
                            (np.arange(10), points, {"n_frames": 5}), (np.arange(10), points, {"variance": 0})):
        with pytest.raises(InputError):
            shape_trajectory(frames, pts, **kw)
