"""Telling machines apart: tests/fingerprint.py's digests (equal for equal bytes, different for a
one-ulp change) and the recorded table each kind of machine compares with (table_run)."""

import json

import numpy as np
import pytest

from fingerprint import digest, model_arrays
from table_run import EXPECTED_DIR, expected_file


def test_a_digest_sees_the_last_bit_and_not_how_the_frames_came():
    rng = np.random.default_rng(0)
    frames = rng.random((5, 4, 3))
    assert digest(frames[0], frames[1:]) != digest(frames)             # shapes are part of it
    assert digest(iter(list(frames))) == digest(*frames)               # frames one by one, or all
    nudged = frames.copy()
    nudged[2, 1, 0] = np.nextafter(nudged[2, 1, 0], 2)
    assert digest(nudged)["sha1"] != digest(frames)["sha1"]
    assert digest(nudged)["abs_sum"] == np.abs(nudged).sum()


def test_model_arrays_walks_attributes_in_order():
    class Part:
        def __init__(self, a):
            self.b, self.a = a + 1, a

    class Whole:
        def __init__(self):
            self.part, self.name, self.x = Part(np.zeros(2)), "w", np.ones(3)

    got = model_arrays(Whole())
    assert [a.tolist() for a in got] == [[0, 0], [1, 1], [1, 1, 1]]


def test_each_kind_compares_with_its_own_table_else_its_makers(tmp_path):
    for kind in ("AuthenticAMD-avx2", "GenuineIntel-avx512"):
        (tmp_path / f"table1-{kind}.json").write_text("{}")
    assert expected_file("GenuineIntel-avx512", tmp_path).name == "table1-GenuineIntel-avx512.json"
    assert expected_file("AuthenticAMD-avx512", tmp_path).name == "table1-AuthenticAMD-avx2.json"
    assert expected_file("GenuineIntel-avx2", tmp_path).name == "table1-GenuineIntel-avx512.json"
    assert expected_file("aarch64", tmp_path).name == "table1-AuthenticAMD-avx2.json"
    with pytest.raises(FileNotFoundError, match="make expected"):
        expected_file("aarch64", tmp_path / "empty")


def test_the_recorded_tables_are_of_kinds_this_code_names():
    """Every recorded table holds the three videos, under a name cpu_kind can return."""
    for path in EXPECTED_DIR.glob("table1-*.json"):
        maker, _, isa = path.stem.removeprefix("table1-").partition("-")
        assert maker in ("AuthenticAMD", "GenuineIntel") and isa in ("avx512", "avx2", "sse"), path.name
        assert set(json.loads(path.read_text())) == {"no", "expressions", "dialog"}, path.name
