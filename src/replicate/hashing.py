"""Content digests: what the tracking cache and the sweep key their stored results by."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

__all__ = ["file_digest", "folder_digest", "sources_digest", "json_key"]


def file_digest(path) -> str:
    """SHA-256 of a file's bytes (hex), read a megabyte at a time."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def folder_digest(folder) -> str:
    """SHA-256 of a folder's visible files: their names and :func:`file_digest`, in name order."""
    h = hashlib.sha256()
    for p in sorted(Path(folder).iterdir()):
        if p.is_file() and not p.name.startswith("."):
            h.update(p.name.encode() + b"\0" + file_digest(p).encode())
    return h.hexdigest()


def sources_digest(root, names=None) -> str:
    """SHA-256 of the ``.py`` files under ``root`` (their paths relative to it, and contents, in
    path order): all of them, or those of ``names``, each a module file or a subpackage folder."""
    root = Path(root)
    if names is None:
        paths = root.rglob("*.py")
    else:
        paths = (p for name in names for p in ([root / name] if name.endswith(".py") else (root / name).rglob("*.py")))
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def json_key(**parts) -> str:
    """SHA-256 (hex) of ``parts`` as JSON with sorted keys: a key for whatever they describe."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()
