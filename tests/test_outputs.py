"""Output paths: a refusal touches nothing, clean-up is this host's alone, the swap cannot be cut."""

import signal
import subprocess
import sys

import pytest

import replicate.outputs as outputs
from replicate.errors import InputError
from replicate.io import HOST
from replicate.outputs import MARKER, prepare_output, swap_into_place


def dead_pid() -> int:
    return int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)


def snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


@pytest.fixture
def leftovers(tmp_path):
    """Beside ``x/mine``: a look-alike with no host, another host's temporary and this host's
    temporary of a dead process (stale, and cleared only once ``--out`` is accepted)."""
    (tmp_path / "x").mkdir()
    pid = dead_pid()
    for name in (".mine.replicate-old-999999-ab", f".mine.replicate-tmp-elsewhere-{pid}-cd",
                 f".mine.replicate-tmp-{HOST}-{pid}-ef"):
        (tmp_path / "x" / name).write_text("p")
    return tmp_path / "x"


def test_a_refused_out_deletes_nothing(leftovers):
    (leftovers / "mine").mkdir()
    (leftovers / "mine" / "notes.txt").write_text("the user's own")
    before = snapshot(leftovers)
    with pytest.raises(InputError, match="--out .*mine: exists and is not an earlier result of `replicate run`"):
        prepare_output(leftovers / "mine", "run")
    assert snapshot(leftovers) == before


def test_an_accepted_out_clears_this_hosts_dead_temporaries_only(leftovers):
    stale = {p.name for p in leftovers.iterdir() if p.name.startswith(f".mine.replicate-tmp-{HOST}-")}
    others = {p.name for p in leftovers.iterdir()} - stale
    assert len(stale) == 1 and len(others) == 2
    assert prepare_output(leftovers / "mine", "run") == leftovers / "mine"
    assert {p.name for p in leftovers.iterdir()} == others


def test_a_signal_during_the_swap_does_not_stop_it(tmp_path, monkeypatch):
    """SIGINT raised inside the swap (here, at its first rename) is held back: the new result is
    in place, the earlier one gone with nothing left of it, and the signal is returned."""
    out, new = tmp_path / "result", tmp_path / "new"
    for folder, text in ((out, "earlier"), (new, "new")):
        folder.mkdir()
        (folder / MARKER).write_text(text)
    rename = outputs._rename

    def interrupted_rename(a, b):
        signal.raise_signal(signal.SIGINT)
        rename(a, b)

    monkeypatch.setattr(outputs, "_rename", interrupted_rename)
    assert swap_into_place(new, out) == signal.SIGINT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result"]
    assert (out / MARKER).read_text() == "new"


def test_a_failed_swap_leaves_the_earlier_result(tmp_path, monkeypatch):
    out = tmp_path / "result"
    out.mkdir()
    (out / MARKER).write_text("earlier")
    with pytest.raises(OSError):
        swap_into_place(tmp_path / "missing", out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result"]
    assert (out / MARKER).read_text() == "earlier"
