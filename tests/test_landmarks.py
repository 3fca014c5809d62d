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
