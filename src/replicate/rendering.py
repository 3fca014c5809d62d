"""Rendering trajectories as videos through the AAM, in the tracked video's own scene.

:func:`render_trajectory` draws each point of a trajectory of appearance parameters as a face and
encodes the frames as H.264; :func:`render_in_scene` draws them in colour over the video's scene
without the face (:func:`scene_of`), the paper's Figures 3 and 5.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .aam import AAMFitter, TrackResult
from .errors import InputError
from .video import VideoReader, VideoWriter

__all__ = ["RENDERED", "render_trajectory", "scene_of", "render_in_scene"]

#: The generators whose trajectories are rendered as videos.
RENDERED = ("ours", "ours_no_residuals", "ar2", "var", "textures")


def render_trajectory(fitter: AAMFitter, Y: np.ndarray, T: np.ndarray, size: tuple[int, int], path,
                      fps: float, gain: float = 40.0, offset: float = 128.0, background: np.ndarray | None = None,
                      progress: bool = False) -> Path:
    """Render a trajectory of appearance parameters as an H.264 video through the AAM.

    Parameters
    ----------
    fitter : AAMFitter
        Its model draws the faces.
    Y : (n_frames, n_params) ndarray
    T : (2, 3) or (n_frames, 2, 3) ndarray
        One similarity placing every face (the mean pose of the tracked video: the paper's
        rendering, where the behaviour lives in ``c``), or one per frame (a generated head
        motion, :func:`replicate.generators.generate_with_pose`).
    size : (int, int)
        Frame ``(width, height)``.
    path : str or Path
        Output ``.mp4``, written atomically.
    fps : float
    gain, offset : float
        Grey levels of the model's normalised texture (the tracked frames' typical ones).
    background : (height, width, 3) uint8 ndarray, optional
        The video's scene without the face (:func:`replicate.scene.background_plate`): the face
        is then drawn in colour over it (:meth:`replicate.aam.AAM.synthesise_colour`). Without
        it, a grey face on a flat grey, as in the paper's figures.
    progress : bool

    Returns
    -------
    Path
    """
    import cv2
    from tqdm import tqdm

    model = fitter.model
    path = Path(path)
    T = np.asarray(T, float)
    poses = np.broadcast_to(T, (len(Y), 2, 3)) if T.ndim == 2 else T
    if len(poses) != len(Y):
        raise InputError(f"T has {len(poses)} poses for {len(Y)} frames of Y; pass one pose, or one per frame")
    if background is not None and background.shape[:2] != (size[1], size[0]):
        raise InputError(f"background of size {background.shape[1]}x{background.shape[0]} for "
                         f"{size[0]}x{size[1]} frames; build it from the same video")
    with VideoWriter(path, fps, size) as out, tqdm(Y, desc=f"rendering {path.name}", unit="frame",
                                                   disable=not progress) as bar:
        for c, pose in zip(bar, poses):
            if background is None:
                grey = model.synthesise(c, pose, size, background=float(offset), gain=gain, offset=offset)
                out.write(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
            else:
                out.write(model.synthesise_colour(c, pose, background, gain=gain, offset=offset))
    return path


def scene_of(reader: VideoReader, tracked: TrackResult) -> dict:
    """What rendering in the video's own scene needs: the ``background`` plate (from
    :data:`replicate.scene.PLATE_FRAMES` frames spread over the video's first
    :data:`~replicate.scene.PLATE_SPAN`, with the tracked face filled in), and the tracked
    frames' median texture ``gain`` and ``offset``."""
    from .scene import PLATE_FRAMES, PLATE_SPAN, background_plate

    n = min(len(tracked.c), PLATE_SPAN)
    idx = np.unique(np.linspace(0, n - 1, min(PLATE_FRAMES, n)).round().astype(int))
    frames = reader.read(idx)
    frames = [f if f.ndim == 3 else np.repeat(f[..., None], 3, axis=-1) for f in frames]
    return {"background": background_plate(frames, tracked.shapes[idx]),
            "gain": float(np.median(tracked.gain)), "offset": float(np.median(tracked.offset))}


def render_in_scene(fitter: AAMFitter, reader: VideoReader, tracked: TrackResult, trajectories: dict,
                    out_dir, fps: float, prefix: str = "", progress: bool = False) -> dict:
    """Render trajectories in colour in the video's own scene (:func:`scene_of`).

    ``trajectories`` maps a name to ``(c, poses)``: ``(n, d)`` parameters and ``(n, 2, 3)``
    similarities (from :func:`replicate.generators.generate_with_pose`), or ``(c, None)`` for the tracked mean pose.
    Writes ``out_dir / f"{prefix}{name}.mp4"`` for each (an odd frame side loses its last
    pixel row or column); returns ``{name: path}``."""
    scene = scene_of(reader, tracked)
    mean_pose = tracked.T.mean(axis=0)
    w, h = reader.size
    size = (w - w % 2, h - h % 2)             # H.264's 4:2:0 chroma needs even sides
    plate = np.ascontiguousarray(scene["background"][:size[1], :size[0]])
    return {name: render_trajectory(fitter, c, mean_pose if poses is None else poses, size,
                                    Path(out_dir) / f"{prefix}{name}.mp4", fps, gain=scene["gain"],
                                    offset=scene["offset"], background=plate, progress=progress)
            for name, (c, poses) in trajectories.items()}
