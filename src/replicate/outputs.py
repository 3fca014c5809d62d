"""Where results go: output paths that touch nothing they should not, atomic replacement, signals.

An output folder is built under a temporary name beside its target and swapped in only when it is
complete; an earlier result at the target is moved aside first and removed after, with signals
held back from the first rename to the end of that removal, so an interrupt at any moment leaves
either the earlier result untouched (before the swap; the command stops) or the new one, whole,
and nothing else (during it; the command ends normally and says so). Every folder written here carries a marker file (:data:`MARKER`) naming
the command that wrote it, and a target that exists is replaced only when it carries the marker
of the same command (or is empty): a user's own folder is never deleted. Single-file outputs are
archives whose ``__kind__`` entry plays the marker's part (:func:`replicate.io.archive_kind`).
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from .errors import InputError
from .io import archive_kind, remove_stale_temporaries, temp_prefix, write_text_atomic

__all__ = ["MARKER", "SIGNALS", "Interrupted", "prepare_output", "output_folder", "swap_into_place",
           "deferred_signals", "raise_on_signals"]

#: The file naming the command that wrote an output folder.
MARKER = ".replicate-output.json"
#: The signals that stop a run cleanly: interrupt, terminate (timeout, schedulers), hang-up.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_rename = os.rename          # module-level so a test can slow the swap down


class Interrupted(BaseException):
    """Raised by :func:`raise_on_signals`' handlers; ``signum`` is the signal received."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def raise_on_signals() -> None:
    """Make SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted`, so ``finally`` blocks clean up."""
    def handler(signum, frame):
        raise Interrupted(signum)

    for s in SIGNALS:
        signal.signal(s, handler)


@contextmanager
def deferred_signals(reraise: bool = True) -> Iterator[list[int]]:
    """Hold SIGINT, SIGTERM and SIGHUP back inside the block, and yield the list they arrive in.

    With ``reraise``, the first one that arrived is raised after the block. Python runs signal
    handlers in the main thread between bytecodes, whichever thread the kernel delivered the
    signal to, so a mask would not hold; a recording handler does. Elsewhere than in the main
    thread nothing is held (no handler can be set there) and the list stays empty.
    """
    pending: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield pending
        return
    previous = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in SIGNALS}
    try:
        yield pending
    finally:
        for s, h in previous.items():
            signal.signal(s, signal.SIG_DFL if h is None else h)
        if pending and reraise:
            signal.raise_signal(pending[0])


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def swap_into_place(new: str | os.PathLike, out: str | os.PathLike) -> int | None:
    """Move the complete folder (or file) ``new`` to ``out``, replacing what is there.

    The earlier ``out`` is renamed aside, ``new`` renamed in, and the earlier one removed, with
    signals held back from the first rename to the end of the removal: once the swap has begun
    it completes, and the only outcomes are the earlier result untouched (a rename failed, and
    the error is raised) or the new one in place with nothing else left. Only SIGKILL can stop
    the run in between, leaving the earlier result as ``.NAME.replicate-old-HOST-PID-*``, which
    :func:`replicate.io.remove_stale_temporaries` moves back on the next run.

    Returns
    -------
    int or None
        The signal that arrived during the swap, which did not stop it; None if none did.
    """
    out = Path(out)
    with deferred_signals(reraise=False) as held:
        old = None
        if out.exists() or out.is_symlink():
            old = out.with_name(temp_prefix(out, "old") + secrets.token_hex(4))
            _rename(out, old)
        try:
            _rename(new, out)
        except BaseException:
            if old is not None:
                _rename(old, out)
            raise
        if old is not None:
            _remove(old)
    return held[0] if held else None


def _marker_command(folder: Path) -> str | None:
    try:
        return json.loads((folder / MARKER).read_text()).get("command")
    except (OSError, ValueError, AttributeError):
        return None


def prepare_output(out, command: str, inputs: Iterable = (), *, kind: str = "folder",
                   archive: str | None = None, flag: str = "--out") -> Path:
    """Check that ``out`` may be written by ``command``, and clear what killed runs left beside it.

    Refused, with an :class:`InputError` naming ``flag``: an empty path; the current folder or
    one of its parents; a path equal to an input, inside one, or containing one; an existing
    path of the other kind (a file for a folder, or the reverse); an existing folder that is
    neither empty nor marked as written by ``command``; an existing file that is not an
    ``archive`` of that kind.

    Parameters
    ----------
    out : str or Path
    command : str
        The command writing it (``"run"``, ``"annotate"``, ...).
    inputs : iterable of str or Path
        The files and folders the command reads.
    kind : {"folder", "file"}
    archive : str, optional
        For a file: the ``__kind__`` its earlier versions carry.
    flag : str
        How the message names the setting.

    Returns
    -------
    Path
    """
    what = "folder" if kind == "folder" else "file"
    if not str(out).strip():
        raise InputError(f"{flag} is empty: name the output {what}")
    out = Path(out)
    real = Path(os.path.realpath(out))
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise InputError(f"{flag} {out}: is the current folder or one of its parents; "
                         f"writing there would replace everything in it: name a new {what}")
    for given in inputs:
        inp = Path(os.path.realpath(given))
        if inp == real:
            raise InputError(f"{flag} {out}: is the input {given}; name a new {what}")
        if real in inp.parents:
            raise InputError(f"{flag} {out}: contains the input {given}; name a new {what}")
        if inp in real.parents:
            raise InputError(f"{flag} {out}: lies inside the input {given}; name a {what} elsewhere")
    if out.parent.is_dir() and not os.access(out.parent, os.W_OK):
        raise InputError(f"{flag} {out}: the folder {out.parent} is not writable")
    _check_existing(out, command, kind, archive, flag)
    # only once the output is accepted: a refusal leaves everything beside it as it was
    if remove_stale_temporaries(out):
        _check_existing(out, command, kind, archive, flag)        # an earlier result may be back
    return out


def _check_existing(out: Path, command: str, kind: str, archive: str | None, flag: str) -> None:
    """Refuse an existing ``out`` that ``command`` may not replace (see :func:`prepare_output`)."""
    if out.exists():
        if kind == "folder":
            if not out.is_dir():
                raise InputError(f"{flag} {out}: is an existing file; name a folder")
            if any(out.iterdir()) and _marker_command(out) != command:
                raise InputError(f"{flag} {out}: exists and is not an earlier result of `replicate {command}`; "
                                 "name a new folder, or remove this one yourself")
        else:
            if out.is_dir():
                raise InputError(f"{flag} {out}: is an existing folder; name a file")
            if archive_kind(out) != archive:
                raise InputError(f"{flag} {out}: exists and is not an earlier result of `replicate {command}`; "
                                 "name a new file, or remove this one yourself")
    elif kind == "file" and not out.parent.is_dir():
        raise InputError(f"{flag} {out}: the folder {out.parent} does not exist")


@contextmanager
def output_folder(out, command: str) -> Iterator[Path]:
    """A temporary folder beside ``out`` that replaces it, whole, when the block succeeds.

    The folder gets the :data:`MARKER` of ``command``; on failure or interrupt before the swap
    it is removed and ``out`` is left as it was. A signal during the swap does not stop it
    (:func:`swap_into_place`): the block then ends normally, after a line on stderr saying that
    the new result is complete. Check ``out`` with :func:`prepare_output` first.
    """
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(out), dir=out.parent))
    except OSError as err:
        raise InputError(f"cannot write the output folder {out}: {err.strerror or err}") from None
    try:
        yield tmp
        write_text_atomic(tmp / MARKER, json.dumps({"command": command}))
        os.chmod(tmp, 0o755)
        held = swap_into_place(tmp, out)
        if held is not None:
            print(f"replicate: {signal.Signals(held).name} arrived while the result was put in place; "
                  f"{out} holds the new result, complete", file=sys.stderr)
    finally:
        with deferred_signals():                # a second signal must not cut the clean-up short
            shutil.rmtree(tmp, ignore_errors=True)
