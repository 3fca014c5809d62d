"""Atomic writes and the single-archive persistence of fitted models (no pickle anywhere).

A model is saved as one ``NAME.npz`` archive: its arrays, plus two text entries, ``__kind__``
(the class) and ``__meta__`` (its scalars and settings as JSON). It is written through a
temporary file and a rename, so a save never leaves a new half beside an old half, and it loads
with ``allow_pickle=False``, so loading runs no code. A damaged or foreign file raises
:class:`~replicate.errors.InputError` naming it.

Temporary files and folders are named ``.NAME.replicate-tmp-HOST-PID-XXXX`` beside their
target, so that what a killed run leaves behind is recognisable and :func:`remove_stale_temporaries`
can clear it on the next run on the same host: on a file system shared across a cluster, another
host's process cannot be seen, so its temporaries are never taken for stale.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, TypeVar

import numpy as np

from .errors import InputError

__all__ = ["write_text_atomic", "write_bytes_atomic", "write_npz_atomic", "write_json", "to_json", "save_model", "load_model",
           "read_archive", "read_model", "archive_kind", "temp_prefix", "remove_stale_temporaries"]

T = TypeVar("T")
_KIND, _META = "__kind__", "__meta__"
#: This host in temporaries' names: its name with every character but letters and digits as "_".
HOST = re.sub(r"[^A-Za-z0-9]", "_", socket.gethostname()) or "_"


def temp_prefix(path: str | os.PathLike, tag: str = "tmp") -> str:
    """The name prefix of this process's temporaries for ``path``: ``.NAME.replicate-TAG-HOST-PID-``."""
    return f".{Path(path).name}.replicate-{tag}-{HOST}-{os.getpid()}-"


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove the temporaries that killed runs of this host left beside ``path``.

    Stale means named by :func:`temp_prefix` with this :data:`HOST` and the PID of a process
    that no longer exists. Anything else is left alone: another host's temporaries (its process
    may be alive), and files that merely look like temporaries. A run killed between moving an
    earlier result aside and moving the new one in (only SIGKILL can land there) leaves the
    earlier result as ``.NAME.replicate-old-HOST-PID-*``; it is moved back to ``path`` when
    ``path`` is missing, and removed otherwise.

    Returns
    -------
    list of Path
        What was removed or restored.
    """
    path = Path(path)
    found = re.compile(rf"\.{re.escape(path.name)}\.replicate-(tmp|old)-{re.escape(HOST)}-(\d+)-")
    done = []
    if not path.parent.is_dir():
        return done
    for p in sorted(path.parent.iterdir()):
        m = found.match(p.name)
        if not m or _alive(int(m.group(2))):
            continue
        if m.group(1) == "old" and not path.exists() and not path.is_symlink():
            os.replace(p, path)
        elif p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        done.append(p)
    return done


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # someone else's live process
        return True
    return True


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp makes files private; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_npz_atomic(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """Write numeric arrays to an ``.npz`` file atomically (object arrays are refused, so the
    file loads with ``allow_pickle=False``)."""
    import io

    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    bad = [k for k, v in arrays.items() if v.dtype == object]
    if bad:
        raise TypeError(f"arrays {bad} have dtype object; only numeric arrays can be saved")
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    write_bytes_atomic(path, buf.getvalue())


class _Encoder(json.JSONEncoder):
    def default(self, o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        return super().default(o)


def to_json(value, *, indent: int | None = 1) -> str:
    """``value`` as JSON text, numpy scalars and arrays converted; ``indent=None`` writes it on one
    line, through the json module's C encoder (several times faster for large dicts)."""
    return json.dumps(value, indent=indent, cls=_Encoder)


def write_json(path: str | os.PathLike, value, *, indent: int | None = 1) -> None:
    """Write ``value`` as JSON (:func:`to_json`) atomically."""
    write_text_atomic(path, to_json(value, indent=indent))


def _npz(path) -> Path:
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def save_model(path: str | os.PathLike, kind: str, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Save a model as one ``.npz`` archive: ``arrays``, and ``meta`` and ``kind`` as text entries.

    Parameters
    ----------
    path : str or Path
        The archive; ``.npz`` is appended when the name lacks it.
    kind : str
        The class that :func:`load_model` callers expect back.
    arrays : dict of str to ndarray
        Numeric arrays only (object arrays are refused).
    meta : dict
        JSON-serialisable settings and scalars.

    Returns
    -------
    Path
        The file written.
    """
    path = _npz(path)
    clash = {_KIND, _META} & arrays.keys()
    if clash:
        raise InputError(f"array names {sorted(clash)} are reserved for the archive's own entries")
    write_npz_atomic(path, {**arrays, _KIND: np.str_(kind), _META: np.str_(json.dumps(meta))})
    return path


def read_archive(path: str | os.PathLike, kind: str | tuple[str, ...]) -> tuple[dict, dict, str]:
    """Read what :func:`save_model` wrote, checking that it holds one of the expected kinds.

    Parameters
    ----------
    path : str or Path
        The archive (``.npz`` is appended when the name lacks it and the file is not found).
    kind : str or tuple of str
        The kinds accepted.

    Returns
    -------
    arrays : dict of str to ndarray
        A missing key raises :class:`InputError` naming the file.
    meta : dict
        The JSON entry; a missing key raises :class:`InputError` naming the file.
    kind : str
        The kind found.

    Raises
    ------
    FileNotFoundError
        If the file is missing.
    InputError
        If it is not such an archive (another format, damaged, truncated) or holds another kind.
    """
    kinds = (kind,) if isinstance(kind, str) else tuple(kind)
    path = Path(path)
    if not path.is_file() and _npz(path).is_file():
        path = _npz(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    what = " or ".join(kinds)
    with open(path, "rb") as f:
        magic = f.read(6)
    # np.load would read anything else as a pickle and suggest allow_pickle: never
    if magic == b"\x93NUMPY":
        raise InputError(f"{path}: a single .npy array, not a {what} archive written by replicate")
    try:
        if not magic.startswith(b"PK"):
            raise zipfile.BadZipFile
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zipfile.LargeZipFile) as err:
        reason = "it holds pickled (object) arrays, which are never loaded" if "Object arrays" in str(err) \
            else "it is not a readable .npz archive (damaged, truncated or another format)"
        raise InputError(f"{path}: not a {what} file written by replicate: {reason}") from None
    found = str(arrays.pop(_KIND, ""))
    if found not in kinds:
        raise InputError(f"{path}: holds a {found!r}, not a {what}" if found else
                         f"{path}: not a {what} archive written by replicate (it has no {_KIND} entry)")
    try:
        meta = json.loads(str(arrays.pop(_META)))
    except (KeyError, ValueError):
        meta = None
    if not isinstance(meta, dict):
        raise InputError(f"{path}: damaged {found} archive: its {_META} entry is not a JSON object")
    return _Checked(arrays, path, "array"), _Checked(meta, path, "setting"), found


def archive_kind(path: str | os.PathLike) -> str | None:
    """The ``__kind__`` of an archive written by :func:`save_model`, or None for any other file."""
    try:
        with zipfile.ZipFile(path) as z, z.open(f"{_KIND}.npy") as f:
            return str(np.lib.format.read_array(f, allow_pickle=False))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return None


def load_model(path: str | os.PathLike, kind: str) -> tuple[dict[str, np.ndarray], dict]:
    """``(arrays, meta)`` of a model archive of ``kind`` (see :func:`read_archive`)."""
    arrays, meta, _ = read_archive(path, kind)
    return arrays, meta


def read_model(path: str | os.PathLike, kind: str, rebuild: Callable[[dict, dict], T]) -> T:
    """Load a model archive and rebuild the object with ``rebuild(arrays, meta)``.

    A file can be a well-formed archive of the right kind and still hold nonsense (a list where
    a dict belongs, a null setting, an array of the wrong shape): any error that rebuilding
    raises from such content becomes an :class:`InputError` naming the file.
    """
    arrays, meta = load_model(path, kind)
    with _damaged(path, kind):
        return rebuild(arrays, meta)


@contextmanager
def _damaged(path, kind):
    try:
        yield
    except InputError as err:
        if str(err).startswith(str(path)):
            raise
        raise InputError(f"{path}: damaged {kind} archive: {err}") from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as err:
        raise InputError(f"{path}: damaged {kind} archive ({type(err).__name__}: {err}); "
                         "save the model again") from None


class _Checked(dict):
    """A dict whose missing keys raise an :class:`InputError` naming the file they came from."""

    def __init__(self, items, path, what):
        super().__init__(items)
        self._path, self._what = path, what

    def __missing__(self, key):
        raise InputError(f"{self._path}: damaged archive: no {self._what} {key!r}")
