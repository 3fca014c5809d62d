"""Signals at several moments of a real run: no temporary is left and the earlier output is intact.

SIGINT, SIGTERM and SIGHUP end the command with status 128 + the signal, after removing what it
had written. During the final swap they wait until the swap is done, the earlier result's
removal included, and the command then ends normally with the new result, whole, saying so. SIGKILL cannot be caught: what it leaves is named after the output and the
dead process, and the next run of the command clears it (restoring the earlier result if the
kill landed between the two renames of the swap).
"""

import hashlib
import json
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from data_synth.generate import render_sequence

# many subprocesses, each tracking a clip
pytestmark = pytest.mark.slow


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("signals") / "no"
    render_sequence("no", out, seed=1, progress=False)
    return out


@pytest.fixture(scope="module")
def earlier(clip, tmp_path_factory):
    """An earlier result of `replicate run` (seed 1), to be kept whole by every interrupted run."""
    ws = tmp_path_factory.mktemp("earlier")
    r = subprocess.run(command(clip, "--seed", "1", "--quiet"), cwd=ws, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return ws / "result"


def command(clip, *extra, prefix=("-m", "replicate.cli"), annotations=None):
    return [sys.executable, *prefix, "run", str(clip / "video.mp4"), "--annotations", str(annotations or clip / "annotations"),
            "--out", "result", "--seconds", "12", *extra]


def interrupt_when(argv, cwd, text: str, signum: int, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run ``argv``, send ``signum`` once its stderr shows ``text``, and wait for it to end."""
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen, err = threading.Event(), bytearray()

    def read():
        while chunk := proc.stderr.read1(4096):
            err.extend(chunk)
            if text.encode() in err:
                seen.set()
        seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert seen.wait(timeout), f"never saw {text!r}"
    assert proc.poll() is None, f"the run ended before {text!r} could be interrupted: {err.decode()[-300:]}"
    proc.send_signal(signum)
    proc.wait(timeout)
    reader.join(timeout)
    return subprocess.CompletedProcess(argv, proc.returncode, proc.stdout.read().decode(), err.decode())


def workspace(earlier, tmp_path):
    import shutil

    ws = tmp_path / "ws"
    ws.mkdir()
    shutil.copytree(earlier, ws / "result")
    return ws


def paused_at(step: str) -> tuple:
    """A ``python`` prefix that runs the CLI with the swap paused at ``step`` (printing
    ``swapping``): ``"aside"`` before the earlier result is moved aside, ``"between"`` between
    the two renames, ``"removal"`` while the earlier result is being removed."""
    return ("-c", "import sys, time, replicate.outputs as o\n"
                  f"step = {step!r}\n"
                  "rename, remove = o._rename, o._remove\n"
                  "def pause(at):\n"
                  "    if at == step:\n"
                  "        print('swapping', file=sys.stderr, flush=True); time.sleep(2)\n"
                  "def slow_rename(a, b):\n"
                  "    if '.replicate-old-' in str(b):\n"
                  "        pause('aside'); rename(a, b); pause('between')\n"
                  "    else:\n"
                  "        rename(a, b)\n"
                  "def slow_remove(p):\n"
                  "    pause('removal'); remove(p)\n"
                  "o._rename, o._remove = slow_rename, slow_remove\n"
                  "from replicate.cli import main\n"
                  "sys.exit(main(sys.argv[1:]))\n")


# killed between the renames: what SIGKILL can leave
SLOW_SWAP = paused_at("between")


@pytest.mark.parametrize("step, signum", [("aside", signal.SIGINT), ("between", signal.SIGTERM),
                                          ("removal", signal.SIGINT)])
def test_a_signal_during_the_swap_lets_it_finish_and_says_so(clip, earlier, tmp_path, step, signum):
    """Once the swap has begun, a signal waits for its end, the earlier result's removal
    included: the new result is in place, whole, nothing else is left, the command ends with
    status 0, and its last words on stderr say so (not that nothing was written)."""
    ws = workspace(earlier, tmp_path)
    old = json.loads((ws / "result" / "results.json").read_text())
    r = interrupt_when(command(clip, "--quiet", prefix=paused_at(step)), ws, "swapping", signum)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip().splitlines()[-1] == (f"replicate: {signal.Signals(signum).name} arrived while the "
                                                 "result was put in place; result holds the new result, complete")
    assert "results in result" in r.stdout
    assert [p.name for p in ws.iterdir()] == ["result"]
    new = json.loads((ws / "result" / "results.json").read_text())
    assert new["timings"] != old["timings"]             # the new result, whole
    assert {p.name for p in (ws / "result").iterdir()} == {p.name for p in earlier.iterdir()}


def test_sigkill_leftovers_are_cleared_by_the_next_run(clip, earlier, tmp_path):
    ws = workspace(earlier, tmp_path)
    before = snapshot(ws)
    r = interrupt_when(command(clip, "--quiet", prefix=SLOW_SWAP), ws, "swapping", signal.SIGKILL)
    assert r.returncode == -signal.SIGKILL
    # killed between the renames: no result in place, the earlier one aside, the new one unfinished
    left = sorted(p.name for p in ws.iterdir())
    assert [n.split("-")[:2] for n in left] == [[".result.replicate", "old"], [".result.replicate", "tmp"]], left
    # the next run, even one that fails on its input, first puts the earlier result back
    r = subprocess.run(command(clip, annotations=tmp_path / "nope"), cwd=ws, capture_output=True, text=True)
    assert r.returncode == 2 and "nope: no such annotation folder" in r.stderr
    assert snapshot(ws) == before
    # killed while rendering: the partial folder is named after the output and cleared next time
    r = interrupt_when(command(clip), ws, "rendering generated-ours", signal.SIGKILL)
    assert any(p.name.startswith(".result.replicate-tmp-") for p in ws.iterdir())
    r = subprocess.run(command(clip, annotations=tmp_path / "nope"), cwd=ws, capture_output=True, text=True)
    assert r.returncode == 2
    assert snapshot(ws) == before


# the CLI's start-up slowed down at its numpy import, after the interpreter and replicate are up
SLOW_START = ("-c", "import builtins, sys, time\n"
                    "real = builtins.__import__\n"
                    "def slow(name, *args, **kwargs):\n"
                    "    if name == 'numpy' and 'numpy' not in sys.modules:\n"
                    "        sys.stderr.write('starting\\n'); sys.stderr.flush(); time.sleep(3)\n"
                    "    return real(name, *args, **kwargs)\n"
                    "builtins.__import__ = slow\n"
                    "from replicate.cli import main\n"
                    "sys.exit(main(sys.argv[1:]))\n")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_start_up_is_one_line(clip, tmp_path, signum):
    r = interrupt_when(command(clip, prefix=SLOW_START), tmp_path, "starting", signum)
    assert r.returncode == 128 + signum
    assert r.stderr.strip().splitlines()[-1] == \
        f"replicate: stopped by {signal.Signals(signum).name} while starting; nothing was written"
    assert "Traceback" not in r.stderr and list(tmp_path.iterdir()) == []
