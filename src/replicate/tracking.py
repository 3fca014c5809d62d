"""Tracking a video: the AAM built from its annotations, every frame tracked, optionally kept on disk.

One path serves every caller (`replicate run` and `track`, the per-video page, the sweep, the
book's build): :func:`track_video` builds the AAM from the annotated frames (its capacity
validated on them) and tracks every frame from the first annotated one (the frames before it
backwards); :func:`track_take` tracks another take of the same behaviour with that AAM, the same
way, from the take's first annotated frame.

Given a ``cache_dir``, what they compute is kept there under a key hashing every input that
decides it: the bytes of the video and of every annotation file, the settings, the source of the
modules that track (:data:`TRACKING_SOURCES`) and the versions of numpy and OpenCV. A later call
with the same inputs loads the entry instead of tracking again; a changed video, annotation,
setting, code or library misses it. A book build tracks the same videos from several pages this
way. Without a cache the same functions compute and keep nothing; both hand back what an entry
holds (the AAM rebuilt from its arrays), so a cached and an uncached run see the same objects.

Entries are ``KEY.npz`` archives written atomically (:func:`replicate.io.save_model`, no pickle).
Two processes asking for the same entry at once take turns (a lock file per key): the second
loads what the first wrote.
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

from .aam import AAMFitter, AAMTracker, TrackResult
from .errors import InputError
from .hashing import file_digest, json_key, sources_digest
from .io import read_archive, save_model
from .video import VideoReader

__all__ = ["Tracked", "LOST_SHARE", "track_video", "track_take", "track_from", "tracking_report", "fitter_for", "track",
           "accuracy_between_annotations", "prune", "code_digest"]

#: The archive kinds of the entries.
ENTRY_KINDS = {"model": "CachedAAM", "track": "CachedTrack", "accuracy": "CachedAccuracy"}
#: Share of frames needing a global search (or failing even after it) above which tracking is
#: reported as having lost the face. Tracking a face that stays in view needs far fewer: 0.2% of
#: the synthetic dialog's frames, 0–1.6% of the real clips'.
LOST_SHARE = 0.05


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

    def report(self) -> dict:
        """:func:`tracking_report` of the result, with the AAM's validated ``capacity``."""
        return {**tracking_report(self.result), "capacity": self.fitter.model.capacity_}


def _annotations_digest(annotations, index_base: int) -> str:
    from .landmarks import annotation_files

    h = hashlib.sha256()
    for index, path in sorted(annotation_files(annotations, index_base).items()):
        h.update(f"{index}:{file_digest(path)};".encode())
    return h.hexdigest()


#: The package's sources that decide a model or a trajectory (the AAM and what it imports, and
#: this module): a change to any of them rebuilds the entries.
TRACKING_SOURCES = ("aam", "errors.py", "hashing.py", "io.py", "landmarks.py", "mesh.py", "pca.py", "procrustes.py",
                    "video.py", "tracking.py")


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


def _result_of(arrays: dict) -> TrackResult:
    return TrackResult(**{f: arrays[f] for f in TrackResult.__dataclass_fields__})


def track_from(fitter: AAMFitter, video, start: int, first_shape: np.ndarray,
               progress: bool = False) -> tuple[TrackResult, float]:
    """Track every frame of a video with a trained fitter (:meth:`AAMTracker.track_from`): from
    frame ``start``, whose landmarks are ``first_shape``, to the end, and the frames before it
    backwards from it.

    Returns
    -------
    result : TrackResult
        One row per frame of the video.
    fps : float

    Raises
    ------
    InputError
        If far fewer frames decode than the video's header announces.
    """
    reader = VideoReader(video)
    result = AAMTracker(fitter).track_from(reader, start, first_shape, progress=progress)
    # containers may overstate the count by a frame or two (variable frame rate); a truncated
    # file loses far more
    if len(result.c) < len(reader) - max(2, len(reader) // 100):
        raise InputError(f"{video}: truncated or corrupt: its header announces {len(reader)} frames but "
                         f"only {len(result.c)} decode; re-encode or re-download it")
    return result, reader.fps


def tracking_report(result: TrackResult) -> dict:
    """How often tracking lost the face, and where.

    Parameters
    ----------
    result : TrackResult

    Returns
    -------
    dict
        ``frames``; ``global_searches`` (frames whose first fit failed); ``lost`` (frames still
        above the failure threshold after the global search); ``troubled_share`` (frames with
        either); ``troubled_ranges``: ``[first, last]`` frame ranges of those frames; and
        ``warning``: a sentence when the share exceeds :data:`LOST_SHARE`, else None.
    """
    bad = np.asarray(result.global_search, bool) | np.asarray(result.lost, bool)
    edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(np.int8), 0]))
    ranges = [[int(a), int(b) - 1] for a, b in zip(edges[::2], edges[1::2])]
    share = float(bad.mean()) if len(bad) else 0.0
    warning = None
    if share > LOST_SHARE:
        shown = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in ranges[:6]) + (", ..." if len(ranges) > 6 else "")
        warning = (f"tracking lost the face in {int(bad.sum())} of {len(bad)} frames ({share:.0%}; frames {shown}): "
                   "the trajectory there may not follow the face; check those frames, annotate some of "
                   "them, or trim the video")
    return {"frames": len(bad), "global_searches": int(np.sum(result.global_search)),
            "lost": int(np.sum(result.lost)), "troubled_share": share, "troubled_ranges": ranges,
            "warning": warning}


def fitter_for(video, annotations, index_base: int = 0, cache_dir=None,
               progress: bool = False) -> tuple[AAMFitter, str | None, float]:
    """The AAM of :func:`replicate.aam.build_from_annotations` (its capacity validated on the
    annotations), kept in ``cache_dir`` (None: computed, not kept); ``progress`` shows bars.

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
        arrays, meta = build_from_annotations(video, annotations, index_base=index_base, progress=progress)[0].to_arrays()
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
          cache_dir=None, progress: bool = False) -> tuple[TrackResult, float, float, bool]:
    """:func:`track_from` with the model of entry ``model_key``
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
    first_shape = np.asarray(first_shape, float)

    def compute():
        t = time.perf_counter()
        result, fps = track_from(fitter, video, start, first_shape, progress=progress)
        return _track_arrays(result), {"fps": fps, "seconds": time.perf_counter() - t}

    if cache_dir is None or model_key is None:
        (arrays, meta), loaded = compute(), False
    else:
        key = _key(what="track", model=model_key, video=file_digest(video), start=int(start),
                   first_shape=hashlib.sha256(first_shape.tobytes()).hexdigest())
        arrays, meta, loaded = _entry(cache_dir, key, ENTRY_KINDS["track"], compute)
    return _result_of(arrays), float(meta["fps"]), float(meta["seconds"]), loaded


def track_video(video, annotations, index_base: int = 0, cache_dir=None, progress: bool = False) -> Tracked:
    """Build an AAM from a video's annotated frames and track every frame, kept in ``cache_dir``
    (None: computed, not kept).

    Tracking starts at the first annotated frame (frame 0 in the paper) and runs to the end; if
    that is not frame 0, the frames before it are tracked backwards from it (:func:`track_from`).

    Parameters
    ----------
    video : str or Path
    annotations : str or Path
        Folder of ``.pts`` files named by frame index.
    index_base : int
        The number naming the first frame in the file names (0, or 1 for 1-based datasets).
    cache_dir : str or Path, optional
    progress : bool

    Returns
    -------
    Tracked
        ``.result.c`` is the trajectory ``Y``, one row per frame of the video.
    """
    from .landmarks import read_annotation_folder

    fitter, key, build_s = fitter_for(video, annotations, index_base, cache_dir, progress=progress)
    frames, shapes = read_annotation_folder(annotations, index_base)
    result, fps, track_s, loaded = track(fitter, key, video, int(frames[0]), shapes[0], cache_dir, progress=progress)
    return Tracked(fitter, result, fps, key, {"build": build_s, "track": track_s}, loaded)


def track_take(tracked: Tracked, video, annotations, index_base: int = 0, cache_dir=None,
               progress: bool = False) -> TrackResult:
    """Another take tracked with ``tracked``'s AAM as :func:`track_video` tracks: from its first
    annotated frame, the frames before it backwards; kept in ``cache_dir`` (None: computed, not kept)."""
    from .landmarks import read_annotation_folder

    frames, shapes = read_annotation_folder(annotations, index_base)
    return track(tracked.fitter, tracked.key, video, int(frames[0]), shapes[0], cache_dir, progress=progress)[0]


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
