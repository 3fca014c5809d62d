"""Atomic writes and the ``.npz`` + JSON persistence of fitted models (no pickle anywhere).

A model is saved as two files side by side: ``NAME.npz`` with its arrays (loaded with
``allow_pickle=False``, so loading runs no code) and ``NAME.json`` with its scalars, settings and
a ``"kind"`` tag naming the class. Both are written through a temporary file and a rename.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["write_text_atomic", "write_bytes_atomic", "write_npz_atomic", "save_model", "load_model"]


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}-", dir=path.parent)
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


def _paths(path) -> tuple[Path, Path]:
    path = Path(path)
    base = path.with_suffix("") if path.suffix in (".npz", ".json") else path
    return base.with_name(base.name + ".npz"), base.with_name(base.name + ".json")


def save_model(path: str | os.PathLike, kind: str, arrays: dict[str, np.ndarray], meta: dict) -> tuple[Path, Path]:
    """Save a model as ``path.npz`` (arrays) and ``path.json`` (``meta`` plus ``kind``).

    Parameters
    ----------
    path : str or Path
        Base name; a ``.npz`` or ``.json`` suffix is dropped.
    kind : str
        The class that :func:`load_model` callers expect back.
    arrays : dict of str to ndarray
        Numeric arrays only (object arrays are refused).
    meta : dict
        JSON-serialisable settings and scalars.

    Returns
    -------
    (Path, Path)
        The two files written.
    """
    npz, js = _paths(path)
    write_npz_atomic(npz, arrays)
    write_text_atomic(js, json.dumps({"kind": kind, **meta}, indent=1))
    return npz, js


def load_model(path: str | os.PathLike, kind: str) -> tuple[dict[str, np.ndarray], dict]:
    """Load what :func:`save_model` wrote, checking its ``kind``.

    Returns
    -------
    arrays : dict of str to ndarray
    meta : dict
        The JSON content without ``kind``.

    Raises
    ------
    FileNotFoundError
        If either file is missing.
    ValueError
        If the files hold another kind of model.
    """
    npz, js = _paths(path)
    for f in (npz, js):
        if not f.is_file():
            raise FileNotFoundError(f"{f}: missing; a saved model is a .npz and a .json side by side")
    meta = json.loads(js.read_text())
    found = meta.pop("kind", None)
    if found != kind:
        raise ValueError(f"{js}: holds a {found!r}, not a {kind!r}")
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return arrays, meta
