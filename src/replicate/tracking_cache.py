"""Tracking each video once: the AAM built from its annotations and its trajectory, kept on disk.

A book build tracks the same videos from several pages (the appearance model's accuracy, the
per-video page, Table 1's second takes); :func:`track_video` and :func:`track_take` keep what
they compute in a folder, under a key hashing every input that decides it: the bytes of the
video and of every annotation file, the settings, the source of the modules that track
(:data:`TRACKING_SOURCES`) and the versions of numpy and OpenCV. A later call with the same
inputs loads the entry instead of tracking again; a changed video, annotation, setting, code or
library misses it.

Entries are ``KEY.npz`` archives written atomically (:func:`replicate.io.save_model`, no pickle).
The first call returns what it loads back from the entry it wrote, so that a build that computes
and one that loads hand the pages the same objects. Two processes asking for the same entry at
once take turns (a lock file per key): the second loads what the first wrote.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .aam import AAMFitter, TrackResult
from .hashing import file_digest, json_key, sources_digest
from .io import read_archive, save_model

__all__ = ["Tracked", "fitter_for", "track", "track_video", "track_take", "accuracy_between_annotations",
           "prune", "code_digest"]

#: The archive kinds of the entries.
ENTRY_KINDS = {"model": "CachedAAM", "track": "CachedTrack", "accuracy": "CachedAccuracy"}


@dataclass
class Tracked:
    """A tracked video (:func:`track_video`).

    Attributes
    ----------
    fitter : AAMFitter
        Built from the video's annotations, trained.
    result : TrackResult
        ``result.c`` is the trajectory ``Y``.
    fps : float
    key : str or None
        The model's entry key (None without a cache); :func:`track_take` keys on it.
    seconds : dict
        ``build`` and ``track``: how long building the model and tracking took when the entries
        were computed (not when they were loaded).
    loaded : bool
        Whether the trajectory came from an existing entry (no tracking ran).
    """

    fitter: AAMFitter
    result: TrackResult
    fps: float
    key: str | None
    seconds: dict
    loaded: bool


def _annotations_digest(annotations, index_base: int) -> str:
    from .landmarks import annotation_files

    h = hashlib.sha256()
    for index, path in sorted(annotation_files(annotations, index_base).items()):
        h.update(f"{index}:{file_digest(path)};".encode())
    return h.hexdigest()


#: The package's sources that decide a model or a trajectory (the AAM and what it imports, the
#: tracking in ``pipeline.py``, this module): a change to any of them rebuilds the entries.
TRACKING_SOURCES = ("aam", "errors.py", "io.py", "landmarks.py", "mesh.py", "pca.py", "procrustes.py",
                    "video.py", "pipeline.py", "tracking_cache.py")


@functools.lru_cache(maxsize=None)
def code_digest() -> str:
    """:func:`~replicate.hashing.sources_digest` of the installed package's :data:`TRACKING_SOURCES`."""
    return sources_digest(Path(__file__).resolve().parent, TRACKING_SOURCES)


def _key(**parts) -> str:
    import cv2

    return json_key(**parts, code=code_digest(), numpy=np.__version__, opencv=cv2.__version__)


@contextmanager
def _locked(folder: Path, key: str):
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _entry(cache_dir, key: str, kind: str, compute):
    """``(arrays, meta, loaded)`` of the entry ``key``, computing and saving it (``compute()``
    returns ``(arrays, meta)``) when it is missing."""
    folder = Path(cache_dir)
    path = folder / f"{key}.npz"
    with _locked(folder, key):
        loaded = path.is_file()
        if loaded:
            path.touch()             # used by this build (:func:`prune` keeps it)
        else:
            save_model(path, kind, *compute())
        arrays, meta, _ = read_archive(path, kind)
    return arrays, meta, loaded


def prune(cache_dir, before: float) -> list[Path]:
    """Remove the entries of ``cache_dir`` last written or used before ``before`` (a
    ``time.time()``), and their lock files; return the entries removed."""
    removed = []
    for path in sorted(Path(cache_dir).glob("*.npz")):
        if path.stat().st_mtime < before:
            path.unlink()
            path.with_suffix(".lock").unlink(missing_ok=True)
            removed.append(path)
    return removed


def _track_arrays(result: TrackResult) -> dict:
    return {f: getattr(result, f) for f in TrackResult.__dataclass_fields__}


def _track_from(arrays: dict) -> TrackResult:
    return TrackResult(**{f: arrays[f] for f in TrackResult.__dataclass_fields__})


def fitter_for(video, annotations, index_base: int = 0, cache_dir=None) -> tuple[AAMFitter, str | None, float]:
    """The AAM of :func:`replicate.aam.build_from_annotations` (its capacity validated on the
    annotations), kept in ``cache_dir`` (None: computed, not kept).

    Returns
    -------
    fitter : AAMFitter
    key : str or None
        The entry's key (None without a cache).
    seconds : float
        How long building took when the entry was computed.
    """
    from .aam import build_from_annotations

    def compute():
        t = time.perf_counter()
        arrays, meta = build_from_annotations(video, annotations, index_base=index_base)[0].to_arrays()
        return arrays, {"aam": meta, "seconds": time.perf_counter() - t}

    if cache_dir is None:
        arrays, meta = compute()
        key = None
    else:
        key = _key(what="model", video=file_digest(video), annotations=_annotations_digest(annotations, index_base),
                   index_base=index_base)
        arrays, meta, _ = _entry(cache_dir, key, ENTRY_KINDS["model"], compute)
    return AAMFitter.from_arrays(arrays, meta["aam"]), key, float(meta["seconds"])


def track(fitter: AAMFitter, model_key: str | None, video, start: int, first_shape,
          cache_dir=None) -> tuple[TrackResult, float, float, bool]:
    """:func:`replicate.pipeline.track_from` with the model of entry ``model_key``
    (:func:`fitter_for`), kept in ``cache_dir`` under the key of the model, the video and the
    start (None, or no ``model_key``: computed, not kept).

    Returns
    -------
    result : TrackResult
    fps : float
    seconds : float
        How long tracking took when the entry was computed.
    loaded : bool
        Whether it came from an existing entry (no tracking ran).
    """
    from .pipeline import track_from

    first_shape = np.asarray(first_shape, float)

    def compute():
        t = time.perf_counter()
        result, fps = track_from(fitter, video, start, first_shape)
        return _track_arrays(result), {"fps": fps, "seconds": time.perf_counter() - t}

    if cache_dir is None or model_key is None:
        (arrays, meta), loaded = compute(), False
    else:
        key = _key(what="track", model=model_key, video=file_digest(video), start=int(start),
                   first_shape=hashlib.sha256(first_shape.tobytes()).hexdigest())
        arrays, meta, loaded = _entry(cache_dir, key, ENTRY_KINDS["track"], compute)
    return _track_from(arrays), float(meta["fps"]), float(meta["seconds"]), loaded


def track_video(video, annotations, index_base: int = 0, cache_dir=None) -> Tracked:
    """:func:`replicate.pipeline.track_video` (build the AAM from the annotations, track every
    frame from the first annotated one), kept in ``cache_dir`` (None: computed, not kept)."""
    from .landmarks import read_annotation_folder

    fitter, key, build_s = fitter_for(video, annotations, index_base, cache_dir)
    frames, shapes = read_annotation_folder(annotations, index_base)
    result, fps, track_s, loaded = track(fitter, key, video, int(frames[0]), shapes[0], cache_dir)
    return Tracked(fitter, result, fps, key, {"build": build_s, "track": track_s}, loaded)


def track_take(tracked: Tracked, video, annotations, index_base: int = 0, cache_dir=None) -> TrackResult:
    """Another take tracked with ``tracked``'s AAM, from its first annotated frame, kept in
    ``cache_dir`` (None: computed, not kept)."""
    from .landmarks import read_annotation_folder

    frames, shapes = read_annotation_folder(annotations, index_base)
    return track(tracked.fitter, tracked.key, video, int(frames[0]), shapes[0], cache_dir)[0]


def accuracy_between_annotations(video, annotations, every: int = 10, index_base: int = 0, cache_dir=None) -> dict:
    """:func:`replicate.aam.accuracy.accuracy_between_annotations`, kept in ``cache_dir`` (None:
    computed, not kept); its ``fps`` are those measured when the entry was computed."""
    from .aam.accuracy import accuracy_between_annotations as accuracy

    def compute():
        return {}, {"accuracy": accuracy(video, annotations, every=every, index_base=index_base)}

    if cache_dir is None:
        return compute()[1]["accuracy"]
    key = _key(what="accuracy", video=file_digest(video), annotations=_annotations_digest(annotations, index_base),
               every=every, index_base=index_base)
    return dict(_entry(cache_dir, key, ENTRY_KINDS["accuracy"], compute)[1]["accuracy"])
