"""Tests of atomic writes and model persistence."""

import numpy as np
import pytest

from replicate.io import load_model, save_model, write_text_atomic


def test_save_load_round_trip(tmp_path):
    arrays = {"a": np.arange(6.0).reshape(2, 3), "b": np.array([1, 2], np.int32)}
    npz, js = save_model(tmp_path / "m.npz", "Thing", arrays, {"alpha": 0.5, "names": ["x"]})
    assert npz.name == "m.npz" and js.name == "m.json"
    got, meta = load_model(tmp_path / "m", "Thing")
    assert meta == {"alpha": 0.5, "names": ["x"]}
    for k in arrays:
        np.testing.assert_array_equal(got[k], arrays[k])
    with pytest.raises(ValueError, match="holds a 'Thing', not a 'Other'"):
        load_model(tmp_path / "m", "Other")
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "none", "Thing")


def test_refuses_object_arrays(tmp_path):
    with pytest.raises(TypeError):
        save_model(tmp_path / "m", "Thing", {"o": np.array([{}], dtype=object)}, {})


def test_atomic_write_replaces_whole(tmp_path):
    p = tmp_path / "t.txt"
    write_text_atomic(p, "one")
    write_text_atomic(p, "two")
    assert p.read_text() == "two" and [f.name for f in tmp_path.iterdir()] == ["t.txt"]
