"""Render a whole synthetic sequence to a folder, atomically and reproducibly.

Output layout (one folder per sequence):

- ``video.mp4``: H.264, yuv420p, browser-playable;
- ``landmarks.npy``: ``(n_frames, 68, 2)`` float32, (x, y) pixels;
- ``pose.npy``: ``(n_frames, 6)`` float32, columns :data:`~data_synth.face.POSE_COLUMNS`;
- ``controls.npy``: ``(n_frames, n_controls)`` float32, expression weights and gaze,
  columns :data:`~data_synth.face.CONTROLS`;
- ``actions.json``: the timeline, ``[{"action", "start", "end", "params"}]`` (end exclusive);
- ``meta.json``: fps, size, seed, frame count, generator version and hash, column names;
- ``annotations/NNNNNN.pts``: the landmarks of a sparse subset of frames, frame 0 always among
  them, as a user's hand-annotated video would have.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import replicate
from replicate.io import write_text_atomic
from replicate.landmarks import write_pts
from replicate.processes import start_method
from replicate.video import VideoWriter, concat_videos

from . import __version__
from .behaviour import ANNOTATION_NOISE, SCENARIOS, controls_from_timeline, make_timeline
from .face import CONTROLS, POSE_COLUMNS
from .render import Renderer

__all__ = ["generator_hash", "annotated_frames", "parse_size", "simulate", "render_sequence"]

MAX_ANNOTATIONS = 150
_SEGMENT = 500   # frames per independently encoded piece of the video
#: The modules of ``replicate`` whose code decides the rendered and encoded frames.
_REPLICATE_SOURCES = ("mesh.py", "video.py")


def generator_hash() -> str:
    """SHA-256 (first 16 hex digits) of what decides the videos' bytes: the generator's source
    files and the modules of ``replicate`` it rasterises and encodes with. Changes when any of
    them does."""
    h = hashlib.sha256()
    package = Path(replicate.__file__).parent
    for f in sorted(Path(__file__).parent.glob("*.py")) + [package / m for m in _REPLICATE_SOURCES]:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def annotated_frames(n_frames: int) -> np.ndarray:
    """Frames given sparse annotations: evenly spread, frame 0 first, at most 150.

    A third of the frames for short sequences (at least one), 150 for long ones.
    """
    n = min(MAX_ANNOTATIONS, max(1, n_frames // 3))
    return np.unique(np.round(np.linspace(0, n_frames - 1, n)).astype(int))


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``"WxH"`` into ``(width, height)``, checking that the face fits and H.264 accepts it."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"bad size {text!r}: write it as WIDTHxHEIGHT, e.g. 320x240") from None
    if not (96 <= w <= 3840 and 72 <= h <= 2160) or w % 2 or h % 2:
        raise ValueError(f"bad size {text!r}: width and height must be even, "
                         "width in [96, 3840] and height in [72, 2160]")
    if w < 1.1 * h:
        raise ValueError(f"bad size {text!r}: the frame must be wider than tall (width >= 1.1 x height) "
                         "so the turning head stays inside it")
    return w, h


def simulate(scenario: str, seed: int, n_frames: int | None = None, fps: float = 25.0):
    """Draw a scenario's timeline and its per-frame controls and pose (no rendering).

    Returns
    -------
    actions : list of dict
    controls : (n_frames, n_controls) float32 ndarray
    pose : (n_frames, 6) float32 ndarray
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    n_frames = SCENARIOS[scenario] if n_frames is None else int(n_frames)
    if n_frames < 1:
        raise ValueError(f"--frames must be at least 1, got {n_frames}")
    rng = np.random.default_rng([seed, 1])
    actions = make_timeline(scenario, n_frames, fps, rng)
    controls, pose = controls_from_timeline(actions, n_frames, fps, rng)
    return actions, controls, pose


_worker: Renderer | None = None


def _init_worker(size, seed):
    global _worker
    _worker = Renderer(size, noise_seed=seed)


def _render_segment(args, renderer: Renderer | None = None):
    """Render frames ``start ..`` and encode them to their own MP4; return their landmarks.

    ``renderer`` defaults to the worker process's own (:func:`_init_worker`).
    """
    start, controls, pose, path, fps = args
    renderer = renderer or _worker
    points = np.empty((len(controls), 68, 2), np.float32)
    with VideoWriter(path, fps, renderer.size, opencv_yuv=False) as video:   # the recorded data's bytes
        for i, (c, p) in enumerate(zip(controls, pose)):
            frame, points[i] = renderer.render(c, p, start + i)
            video.write(frame)
    return points


@contextmanager
def _renderers(size, seed, workers: int):
    """A function from parts to their landmarks, in order: rendered in this process for one
    worker, else by a pool. The pool starts before anything else here starts a thread (the
    progress bar's monitor among them), so that a command-line render forks its workers."""
    if workers == 1:
        renderer = Renderer(size, noise_seed=seed)
        yield lambda parts: (_render_segment(p, renderer) for p in parts)
        return
    with mp.get_context(start_method()).Pool(workers, _init_worker, (size, seed)) as pool:
        yield lambda parts: pool.imap(_render_segment, parts)


def _meta(scenario, seed, n_frames, size, fps) -> dict:
    return dict(scenario=scenario, seed=int(seed), frames=int(n_frames), fps=float(fps),
                width=int(size[0]), height=int(size[1]), generator_version=__version__,
                generator_hash=generator_hash())


def _up_to_date(out: Path, wanted: dict) -> bool:
    try:
        have = json.loads((out / "meta.json").read_text())
    except (OSError, ValueError):
        return False
    return all(have.get(k) == v for k, v in wanted.items()) and (out / "video.mp4").is_file()


def render_sequence(scenario: str, out, seed: int = 1, n_frames: int | None = None,
                    size: tuple[int, int] = (320, 240), fps: float = 25.0, force: bool = False,
                    workers: int | None = None, progress: bool = True) -> bool:
    """Render a scenario into the folder ``out`` (see the module docstring for its contents).

    The folder is assembled under a temporary name and swapped in at the end, so an interrupted
    run leaves any previous version intact. A folder already holding the same scenario, seed,
    length, size and generator is left alone unless ``force``.

    Parameters
    ----------
    scenario : {"no", "expressions", "dialog", "stress"}
    out : str or Path
        Output folder.
    seed : int
        Same seed, same video; another seed, another take of the same behaviour.
    n_frames : int, optional
        Length; defaults to the scenario's length (the paper's 317, 1069, 20000; 3000 for stress).
    size : (int, int)
        Frame ``(width, height)``.
    fps : float
    force : bool
        Re-render even when up to date.
    workers : int, optional
        Rendering processes; defaults to the number of CPUs.
    progress : bool
        Show a progress bar.

    Returns
    -------
    bool
        True if it rendered, False if the folder was already up to date.
    """
    from tqdm import tqdm

    out = Path(out)
    actions, controls, pose = simulate(scenario, seed, n_frames, fps)
    n_frames = len(controls)
    meta = _meta(scenario, seed, n_frames, size, fps)
    if not force and _up_to_date(out, meta):
        return False
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        # each worker renders and encodes whole segments; the segments are joined without
        # re-encoding, so no frame crosses a process boundary
        parts = [(s, controls[s:s + _SEGMENT], pose[s:s + _SEGMENT], tmp / f"part{s:06d}.mp4", fps)
                 for s in range(0, n_frames, _SEGMENT)]
        landmarks = np.empty((n_frames, 68, 2), np.float32)
        workers = min(workers or os.cpu_count() or 1, len(parts))
        with _renderers(size, seed, workers) as render, \
                tqdm(total=n_frames, desc=f"{scenario} seed {seed}", unit="frame", disable=not progress) as bar:
            for (start, c, *_), points in zip(parts, render(parts)):
                landmarks[start:start + len(c)] = points
                bar.update(len(c))
        concat_videos([p[3] for p in parts], tmp / "video.mp4")
        for p in parts:
            p[3].unlink()
        np.save(tmp / "landmarks.npy", landmarks)
        np.save(tmp / "pose.npy", pose)
        np.save(tmp / "controls.npy", controls)
        (tmp / "annotations").mkdir()
        annotated = annotated_frames(n_frames)
        # the marks of an automatic landmarker, where the scenario asks for them; landmarks.npy stays true
        noise = ANNOTATION_NOISE.get(scenario, 0.0) * np.random.default_rng([seed, 3]).standard_normal((len(annotated), 68, 2))
        for i, moved in zip(annotated, noise):
            write_pts(tmp / "annotations" / f"{i:06d}.pts", landmarks[i] + moved)
        write_text_atomic(tmp / "actions.json", json.dumps(actions, indent=1))
        meta.update(pose_columns=list(POSE_COLUMNS), control_columns=list(CONTROLS),
                    annotated_frames=[int(i) for i in annotated],
                    landmark_layout="iBUG 68, (x, y) pixels")
        write_text_atomic(tmp / "meta.json", json.dumps(meta, indent=1))
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, old / out.name)
        os.chmod(tmp, 0o755)
        os.replace(tmp, out)
        if old:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return True
