"""Reading and writing videos.

Frames are ``(height, width, 3)`` uint8 arrays in BGR order, as in OpenCV. Videos are read lazily
with OpenCV and written as browser-playable H.264 MP4 through the ffmpeg binary that
``imageio-ffmpeg`` ships, so nothing depends on a system ffmpeg.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

from .errors import InputError

__all__ = ["VideoReader", "VideoWriter", "write_video", "concat_videos", "video_info", "frames_every",
           "frames_every_indices"]


def _capture(path) -> cv2.VideoCapture:
    """OpenCV's reader of ``path``, decoding on one thread.

    The frames are the same with any number of threads, and the build gives each process a core
    of its own: decoding the dialog's 20000 frames took 5.6 s of CPU and wall time with one
    thread, and 7.1 s of CPU (6.1 s of wall) with FFmpeg's default of one per core.
    """
    return cv2.VideoCapture(str(path), cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, 1])


class VideoReader:
    """Lazy, sequential or random access to the frames of a video file.

    Parameters
    ----------
    path : str or Path
        A video file that OpenCV can decode (MP4, AVI, ...).

    Attributes
    ----------
    fps : float
        Frames per second stated by the container.
    size : (int, int)
        ``(width, height)`` in pixels.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file cannot be decoded as a video.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such video file")
        cap = _capture(self.path)
        ok, first = cap.read() if cap.isOpened() else (False, None)
        if not ok:
            cap.release()
            raise InputError(f"{self.path}: not a readable video (OpenCV could not decode a frame); "
                             "check that the file is complete and in a common codec such as H.264")
        self.fps = float(cap.get(cv2.CAP_PROP_FPS)) or 25.0
        self.size = (first.shape[1], first.shape[0])
        self._n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        cap.release()

    def __len__(self) -> int:
        """Number of frames stated by the container (may overcount for damaged files)."""
        return self._n

    def __iter__(self) -> Iterator[np.ndarray]:
        """Yield every frame in order, as ``(height, width, 3)`` uint8 BGR arrays."""
        cap = _capture(self.path)
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    return
                yield frame
        finally:
            cap.release()

    def frames(self, indices: Iterable[int]) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(index, frame)`` for the frames at ``indices``, in increasing order, one at a time.

        Decodes sequentially (seeking in H.264 is not frame-exact in every build), converting
        only the frames asked for: a sparse set costs one pass up to its largest index, but
        holds one frame in memory at a time.

        Parameters
        ----------
        indices : iterable of int
            Frame indices, each in ``[0, len(self))``; repeats are yielded once.

        Raises
        ------
        InputError
            If the video ends before the largest index.
        """
        wanted = sorted({int(i) for i in indices})
        if not wanted:
            return
        cap = _capture(self.path)
        try:
            k = 0
            for i in range(wanted[-1] + 1):
                if i == wanted[k]:
                    ok, frame = cap.read()
                    if ok:
                        yield i, frame
                        k += 1
                else:
                    ok = cap.grab()          # decode but skip the colour conversion
                if not ok:
                    raise InputError(f"{self.path}: frames {wanted[k:k + 5]} are past the end of the video "
                                     f"({i} frames decoded)")
        finally:
            cap.release()

    def read(self, indices: Iterable[int]) -> np.ndarray:
        """Read the frames at ``indices`` (:meth:`frames`, gathered).

        Parameters
        ----------
        indices : iterable of int
            Frame indices, in any order, each in ``[0, len(self))``.

        Returns
        -------
        (n, height, width, 3) uint8 ndarray
            The frames in the order of ``indices``.
        """
        indices = [int(i) for i in indices]
        got = dict(self.frames(indices))
        w, h = self.size
        return np.stack([got[i] for i in indices]) if indices else np.empty((0, h, w, 3), np.uint8)


def video_info(path: str | os.PathLike) -> dict:
    """Count the frames of a video by decoding it, and report its fps and size.

    Returns
    -------
    dict
        ``{"frames": int, "fps": float, "width": int, "height": int}``.
    """
    reader = VideoReader(path)
    cap = _capture(reader.path)
    n = 0
    while cap.grab():
        n += 1
    cap.release()
    return {"frames": n, "fps": reader.fps, "width": reader.size[0], "height": reader.size[1]}


class VideoWriter:
    """Write frames to an H.264 MP4 file atomically.

    The file is written under a temporary name in the same folder and renamed into place by
    :meth:`close`, so an interrupted write never leaves a truncated video at ``path``. Use it as a
    context manager; an exception inside the block discards the partial file.

    Parameters
    ----------
    path : str or Path
        Output ``.mp4`` file.
    fps : float
        Frame rate.
    size : (int, int)
        ``(width, height)``; both must be even (yuv420p chroma subsampling).
    crf : int
        x264 constant rate factor (lower is better quality; 18 is visually lossless).
    preset : str
        x264 speed preset.
    threads : int or None
        x264 threads; a fixed count (1 by default) makes the bitstream the same on every run of
        a machine, whatever its load.
    opencv_yuv : bool
        Convert the frames to 4:2:0 with OpenCV rather than with ffmpeg's scaler: half the bytes
        through the pipe, a sixth less encoder CPU, and closer to the frames once decoded (a
        generated clip: PSNR 44.2 against 40.4 dB). The synthetic videos are encoded without
        it: their bytes are the data of the recorded Table 1.
    """

    def __init__(self, path, fps: float, size: tuple[int, int], crf: int = 18, preset: str = "veryfast",
                 threads: int | None = 1, opencv_yuv: bool = True):
        import imageio_ffmpeg

        w, h = size
        if w % 2 or h % 2 or w < 16 or h < 16:
            raise InputError(f"video size {w}x{h}: width and height must be even and at least 16")
        self.path = Path(path)
        self.size = (int(w), int(h))
        fd, tmp = tempfile.mkstemp(suffix=".mp4", prefix=f".{self.path.stem}-", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        self._opencv_yuv = bool(opencv_yuv)
        self._gen = imageio_ffmpeg.write_frames(
            str(self._tmp), self.size, fps=fps, codec="libx264", pix_fmt_in="yuv420p" if opencv_yuv else "bgr24",
            pix_fmt_out="yuv420p", macro_block_size=1, quality=None,
            output_params=["-crf", str(crf), "-preset", preset, "-movflags", "+faststart"]
            + (["-threads", str(threads)] if threads else []),
            ffmpeg_log_level="error")
        self._gen.send(None)
        self.n_frames = 0

    def write(self, frame: np.ndarray) -> None:
        """Append one ``(height, width, 3)`` uint8 BGR frame."""
        w, h = self.size
        if frame.shape != (h, w, 3) or frame.dtype != np.uint8:
            raise InputError(f"frame of shape {frame.shape} and dtype {frame.dtype}: "
                             f"expected ({h}, {w}, 3) uint8")
        self._gen.send(cv2.cvtColor(frame, cv2.COLOR_BGR2YUV_I420) if self._opencv_yuv else np.ascontiguousarray(frame))
        self.n_frames += 1

    def close(self) -> None:
        """Finish encoding and move the file into place."""
        self._gen.close()
        os.chmod(self._tmp, 0o644)
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        """Stop encoding and delete the partial file."""
        try:
            self._gen.close()
        finally:
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_video(path, frames: Iterable[np.ndarray], fps: float, **kwargs) -> int:
    """Write an iterable of BGR frames to an H.264 MP4 file atomically.

    Parameters
    ----------
    path : str or Path
        Output file.
    frames : iterable of (height, width, 3) uint8 ndarray
        The frames; the first one fixes the size.
    fps : float
        Frame rate.
    **kwargs
        Passed to :class:`VideoWriter` (``crf``, ``preset``).

    Returns
    -------
    int
        The number of frames written.
    """
    it = iter(frames)
    first = next(it, None)
    if first is None:
        raise InputError(f"{path}: no frames to write")
    with VideoWriter(path, fps, (first.shape[1], first.shape[0]), **kwargs) as out:
        out.write(first)
        for frame in it:
            out.write(frame)
    return out.n_frames


def concat_videos(parts, path) -> None:
    """Join MP4 files encoded with identical settings into one, without re-encoding, atomically.

    Parameters
    ----------
    parts : sequence of str or Path
        The pieces, in order.
    path : str or Path
        Output file.
    """
    import subprocess

    import imageio_ffmpeg

    path = Path(path)
    fd, listing = tempfile.mkstemp(suffix=".txt", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        f.writelines(f"file '{Path(p).resolve()}'\n" for p in parts)
    tmp = path.with_name(f".{path.stem}-concat.mp4")
    try:
        subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "concat",
                        "-safe", "0", "-i", listing, "-c", "copy", "-movflags", "+faststart", str(tmp)],
                       check=True, capture_output=True)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except subprocess.CalledProcessError as err:
        raise OSError(f"{path}: ffmpeg could not join {len(parts)} parts: {err.stderr.decode()[-300:]}") from None
    finally:
        os.unlink(listing)
        tmp.unlink(missing_ok=True)


def frames_every_indices(n_frames: int, fps: float, seconds: float = 4.0) -> np.ndarray:
    """The indices of one frame every ``seconds`` seconds: ``round(k * seconds * fps)``, k = 0, 1, ...

    Parameters
    ----------
    n_frames : int
        Number of frames of the video.
    fps : float
        Its frame rate.
    seconds : float
        Time between picked frames; must be positive.

    Returns
    -------
    (n,) int ndarray
        Ascending indices in ``[0, n_frames)``; frame 0 first (empty if ``n_frames`` is 0).
    """
    if not seconds > 0 or not fps > 0:
        raise InputError(f"seconds={seconds!r}, fps={fps!r}: the time between frames and the frame "
                         "rate must be positive")
    step = seconds * fps
    indices = np.round(np.arange(int(np.ceil(n_frames / step)) + 1) * step).astype(int)
    return indices[indices < n_frames]


def frames_every(reader_or_path, seconds: float = 4.0, max_frames: int | None = None):
    """Pick one frame every ``seconds`` seconds of a video.

    Frame ``round(k * seconds * fps)`` is taken for ``k = 0, 1, ...`` while it lies inside the
    video, so the first frame is always frame 0 (see :func:`frames_every_indices`). Only frames up
    to the last one picked are decoded.

    Parameters
    ----------
    reader_or_path : VideoReader or str or Path
        The video, or an open :class:`replicate.video.VideoReader`.
    seconds : float
        Time between picked frames; must be positive.
    max_frames : int, optional
        Keep at most this many frames (the first ones). ``None`` keeps all.

    Returns
    -------
    indices : (n,) int ndarray
        The frame indices, ascending.
    frames : (n, height, width, 3) uint8 ndarray
        The frames, BGR.

    Raises
    ------
    ValueError
        If ``seconds`` or ``max_frames`` is not positive.
    """
    if max_frames is not None and max_frames < 1:
        raise InputError(f"max_frames={max_frames!r}: must be at least 1, or None for all frames")
    reader = reader_or_path if isinstance(reader_or_path, VideoReader) else VideoReader(reader_or_path)
    indices = frames_every_indices(len(reader), reader.fps, seconds)
    if max_frames is not None:
        indices = indices[:max_frames]
    return indices, reader.read(indices)
