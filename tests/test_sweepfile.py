"""Sweep files that are not what they should be: one line naming the file and its key."""

import subprocess
import sys

import numpy as np
import pytest

from replicate.archives import save_trajectory
from replicate.errors import InputError
from replicate.sweepfile import read_sweep

VIDEO = "videos:\n  - name: V1\n    trajectory: t.npz\n"

CASES = {
    "not UTF-8": ("e.toml", b'out = "\xff\xfe"\n', r"e.toml: not UTF-8 text \(byte 7 is 0xff\); save the sweep file as UTF-8"),
    "not UTF-8 YAML": ("e.yaml", b"out: \xe9t\xe9\n", r"e.yaml: not UTF-8 text"),
    "a number as a top-level key": ("k.yaml", b"1: 2\n" + VIDEO.encode(), r"k.yaml: key 1 is not a name"),
    "a number as a video's key": ("v.yaml", (VIDEO + "    3: x\n").encode(), r"v.yaml: videos\[0\]: key 3 is not a name"),
    "a number as a grid key": ("g.yaml", (VIDEO + "grid:\n  7: [1]\n").encode(), r"g.yaml: grid: key 7 is not a name"),
    "a fraction of groups": ("f.yaml", (VIDEO + "grid:\n  n_groups: [2.5]\n").encode(),
                             r"f.yaml: grid.n_groups = 2.5: give whole numbers or 'auto'"),
    "text for groups": ("x.toml", b"[grid]\nn_groups = ['x']\n[[videos]]\nname = 'V1'\ntrajectory = 't.npz'\n",
                        r"x.toml: grid.n_groups = 'x': give whole numbers or 'auto'"),
}


@pytest.fixture
def folder(tmp_path):
    save_trajectory(tmp_path / "t.npz", "TrackedTrajectory", np.random.default_rng(0).standard_normal((50, 2)), 25.0)
    return tmp_path


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bad_sweep_file_is_refused_by_key(folder, case):
    name, text, message = CASES[case]
    (folder / name).write_bytes(text)
    with pytest.raises(InputError, match=message):
        read_sweep(folder / name, out=folder / "out")


def test_the_command_names_the_files_keys_not_its_flags(folder):
    """`n_groups` is `--groups` on the command line, but in a sweep file it is the key's own name."""
    (folder / "s.yaml").write_text(VIDEO + "    index_base: 1\n" + "grid:\n  n_groups: [2.5]\n")
    r = subprocess.run([sys.executable, "-m", "replicate.cli", "sweep", "s.yaml", "--out", "out"], cwd=folder,
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "index_base belong to a video" in r.stderr and "--" not in r.stderr
    assert not (folder / "out").exists()


@pytest.mark.parametrize("case", ["not UTF-8", "a number as a top-level key", "a number as a video's key"])
def test_the_command_refuses_them_in_one_line(folder, case):
    """These ended in a UnicodeDecodeError or a TypeError traceback."""
    name, text, message = CASES[case]
    (folder / name).write_bytes(text)
    r = subprocess.run([sys.executable, "-m", "replicate.cli", "sweep", name, "--out", "out"], cwd=folder,
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"replicate: error: {name}: ")
