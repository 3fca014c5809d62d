"""Tests of atomic writes, single-archive model persistence, and loaders that name a bad file."""

import json
import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from replicate.errors import InputError
from replicate.io import (HOST, load_model, read_model, remove_stale_temporaries, save_model, temp_prefix,
                          write_npz_atomic, write_text_atomic)


def test_save_load_round_trip(tmp_path):
    arrays = {"a": np.arange(6.0).reshape(2, 3), "b": np.array([1, 2], np.int32)}
    path = save_model(tmp_path / "m.npz", "Thing", arrays, {"alpha": 0.5, "names": ["x"]})
    assert path.name == "m.npz" and [f.name for f in tmp_path.iterdir()] == ["m.npz"]
    got, meta = load_model(tmp_path / "m", "Thing")
    assert meta == {"alpha": 0.5, "names": ["x"]}
    for k in arrays:
        np.testing.assert_array_equal(got[k], arrays[k])
    with pytest.raises(InputError, match="holds a 'Thing', not a Other"):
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


def test_a_write_that_fails_midway_leaves_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "t.txt"
    write_text_atomic(p, "old")
    real_fdopen = os.fdopen

    class DiskFull:
        """A file that takes half of what it is given, then fails (a full disk)."""

        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            self.f.write(data[:len(data) // 2])
            self.f.flush()
            raise OSError(28, "No space left on device")

    monkeypatch.setattr("replicate.io.os.fdopen", lambda fd, mode: DiskFull(real_fdopen(fd, mode)))
    with pytest.raises(OSError, match="No space left"):
        write_text_atomic(p, "new and longer")
    assert p.read_text() == "old" and [f.name for f in tmp_path.iterdir()] == ["t.txt"]


def _good(path):
    save_model(path, "Thing", {"a": np.arange(3.0)}, {"alpha": 0.5})


def _truncated(path):
    _good(path)
    path.write_bytes(path.read_bytes()[:200])


def _pickled(path):
    np.savez(path, a=np.array([{}], dtype=object), __kind__=np.str_("Thing"), __meta__=np.str_("{}"))


def _npy(path):
    np.save(path.with_suffix(".npy"), np.arange(4.0))
    os.replace(path.with_suffix(".npy"), path)


def _meta(value):
    def make(path):
        arrays = {"a": np.arange(3.0), "__kind__": np.str_("Thing"), "__meta__": np.str_(value)}
        write_npz_atomic(path, arrays)
    return make


def _plain_npz(path):
    write_npz_atomic(path, {"a": np.arange(3.0)})


@pytest.mark.parametrize("make, message", [
    (_truncated, "not a readable .npz archive"),
    (_pickled, "pickled \\(object\\) arrays, which are never loaded"),
    (_npy, "a single .npy array"),
    (lambda p: p.write_text("hello\n"), "not a readable .npz archive"),
    (lambda p: p.write_bytes(b"\xff\xfe\x00garbage"), "not a readable .npz archive"),
    (_plain_npz, "not a Thing archive written by replicate"),
    (_meta("[1, 2]"), "is not a JSON object"),
    (_meta("{not json"), "is not a JSON object"),
])
def test_every_damaged_archive_is_an_input_error_naming_the_file(tmp_path, make, message):
    path = tmp_path / "m.npz"
    make(path)
    with pytest.raises(InputError, match=message) as err:
        load_model(path, "Thing")
    assert str(err.value).startswith(str(path))


@pytest.mark.parametrize("meta", ['{}', '{"alpha": null}', '{"alpha": [1, 2]}'])
def test_content_that_does_not_rebuild_names_the_file(tmp_path, meta):
    path = tmp_path / "m.npz"
    _meta(meta)(path)
    with pytest.raises(InputError, match="damaged") as err:
        read_model(path, "Thing", lambda arrays, m: float(m["alpha"]) + arrays["missing"])
    assert str(path) in str(err.value)


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    out = tmp_path / "result"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    (tmp_path / f".result.replicate-tmp-{HOST}-{dead}-abc").mkdir()
    (tmp_path / f".result.replicate-tmp-{HOST}-{dead}-def").write_text("partial")
    mine = tmp_path / (temp_prefix(out) + "x")
    mine.write_text("this process is alive")
    kept = [tmp_path / ".other.replicate-tmp-1-x",                          # another output's
            tmp_path / f".result.replicate-tmp-elsewhere-{dead}-x",        # another host's, maybe alive
            tmp_path / f".result.replicate-old-{dead}-ab"]                  # a look-alike without a host
    for p in kept:
        p.write_text("not ours to remove")
    removed = remove_stale_temporaries(out)
    assert len(removed) == 2 and mine.exists() and all(p.read_text() == "not ours to remove" for p in kept)
    # a run killed mid-swap left the earlier result aside and none in place: it comes back
    (tmp_path / f".result.replicate-old-{HOST}-{dead}-q").mkdir()
    (tmp_path / f".result.replicate-old-{HOST}-{dead}-q" / "results.json").write_text(json.dumps({"old": 1}))
    remove_stale_temporaries(out)
    assert json.loads((out / "results.json").read_text()) == {"old": 1}


def test_an_archive_is_a_zip_with_no_pickle(tmp_path):
    _good(tmp_path / "m.npz")
    with zipfile.ZipFile(tmp_path / "m.npz") as z:
        assert sorted(z.namelist()) == ["__kind__.npy", "__meta__.npy", "a.npy"]
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:
        assert str(z["__kind__"]) == "Thing" and json.loads(str(z["__meta__"])) == {"alpha": 0.5}
