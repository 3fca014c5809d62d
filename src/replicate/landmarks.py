"""Landmark files and point layouts.

Points are ``(n_points, 2)`` float arrays in (x, y) pixel order, as in OpenCV. ``.pts`` files come in
two forms, both read here: the IBUG form::

    version: 1
    n_points: 68
    {
    x y
    ...
    }

and headerless ``x y`` lines. Files are written in the IBUG form, atomically.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from .io import write_text_atomic
from .errors import InputError

__all__ = ["read_pts", "write_pts", "annotation_files", "read_annotation_folder", "shape_trajectory",
           "IBUG68_MIRROR", "IBUG68_GROUPS", "inter_ocular"]

#: Index ranges of the facial parts in the iBUG 68-point layout (0-based, end exclusive).
IBUG68_GROUPS = {
    "jaw": range(0, 17), "right_brow": range(17, 22), "left_brow": range(22, 27),
    "nose_bridge": range(27, 31), "nose_base": range(31, 36), "right_eye": range(36, 42),
    "left_eye": range(42, 48), "outer_lips": range(48, 60), "inner_lips": range(60, 68),
}


def _mirror_pairs() -> np.ndarray:
    """The index each iBUG point maps to under a left/right flip of the face."""
    m = np.arange(68)
    pairs = [(i, 16 - i) for i in range(8)]                      # jaw
    pairs += [(17 + i, 26 - i) for i in range(5)]                # brows
    pairs += [(31, 35), (32, 34)]                                # nostrils
    pairs += [(36, 45), (37, 44), (38, 43), (39, 42), (40, 47), (41, 46)]  # eyes
    pairs += [(48, 54), (49, 53), (50, 52), (59, 55), (58, 56)]  # outer lips
    pairs += [(60, 64), (61, 63), (67, 65)]                      # inner lips
    for a, b in pairs:
        m[a], m[b] = b, a
    return m


#: ``IBUG68_MIRROR[i]`` is the point that mirrors point ``i`` (itself on the mid-line).
IBUG68_MIRROR = _mirror_pairs()


def inter_ocular(points: np.ndarray) -> np.ndarray:
    """Distance between the outer eye corners (points 36 and 45) of iBUG-68 shapes.

    Parameters
    ----------
    points : (..., 68, 2) ndarray
        Shapes in (x, y) pixels.

    Returns
    -------
    (...) ndarray
        The inter-ocular distance of each shape.
    """
    points = np.asarray(points, dtype=float)
    return np.linalg.norm(points[..., 36, :] - points[..., 45, :], axis=-1)


def write_pts(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write points as an IBUG ``.pts`` file, atomically.

    Parameters
    ----------
    path : str or Path
        Output file.
    points : (n_points, 2) ndarray
        (x, y) pixel coordinates; must be finite.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise InputError(f"{path}: points of shape {points.shape}, expected (n_points, 2)")
    if not np.isfinite(points).all():
        raise InputError(f"{path}: points contain NaN or infinity")
    body = "\n".join(f"{x:.3f} {y:.3f}" for x, y in points)
    write_text_atomic(path, f"version: 1\nn_points: {len(points)}\n{{\n{body}\n}}\n")


def read_pts(path: str | os.PathLike) -> np.ndarray:
    """Read a ``.pts`` file, in the IBUG form or as headerless ``x y`` lines.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    (n_points, 2) float64 ndarray
        (x, y) pixel coordinates.

    Raises
    ------
    ValueError
        If the file is malformed, its point count disagrees with its header, or a coordinate is
        not finite.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not a text .pts file (byte {err.start} is not UTF-8)") from None
    header = re.search(r"n_points\s*:\s*(\d+)", text)
    braced = "{" in text
    inside = not braced
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):      # numbered as in the file
        line = line.strip()
        if braced and not inside:
            inside = line.startswith("{")
            line = line[1:].strip() if inside else ""
        if line.startswith("}"):
            break
        if not line or re.match(r"(version|n_points)\s*:", line):
            continue
        parts = line.replace(",", " ").split()
        try:
            if len(parts) != 2:
                raise ValueError
            rows.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise InputError(f"{path}: line {lineno} is not 'x y': {line[:60]!r}") from None
    points = np.array(rows, dtype=float).reshape(-1, 2)
    if header and int(header.group(1)) != len(points):
        raise InputError(f"{path}: header says n_points: {header.group(1)} but {len(points)} "
                         "points follow; fix the header or the point list")
    if len(points) == 0:
        raise InputError(f"{path}: no points")
    if not np.isfinite(points).all():
        raise InputError(f"{path}: coordinates contain NaN or infinity; re-annotate those points")
    return points


def annotation_files(folder: str | os.PathLike, index_base: int = 0) -> dict[int, Path]:
    """The ``.pts`` files of a folder by frame index, ascending.

    The frame index is the last run of digits in the file name minus ``index_base``, so
    ``frame_12.pts`` and ``000012.pts`` both name frame 12, or frame 11 with ``index_base=1``
    (datasets that number the first frame 1, such as 300-VW).

    Raises
    ------
    FileNotFoundError
        If the folder does not exist.
    ValueError
        If it holds no ``.pts`` file, a name has no frame index, or two files name one frame.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such annotation folder")
    files = sorted(folder.glob("*.pts"))
    if not files:
        raise InputError(f"{folder}: no .pts files; annotate some frames first")
    indexed: dict[int, Path] = {}
    for f in files:
        # the frame index is the last run of digits; a minus sign that starts the name, or
        # follows a separator, makes it negative (a hyphen inside a word, frame-12, does not)
        m = re.search(r"(?:(^|[^0-9A-Za-z])-)?(\d+)(?!.*\d)", f.stem)
        if not m:
            raise InputError(f"{f}: the file name carries no frame index; name it like 000123.pts")
        if m.group(1) is not None:
            raise InputError(f"{f}: names frame -{m.group(2)}; frame indices are non-negative integers")
        i = int(m.group(2)) - index_base
        if i < 0:
            raise InputError(f"{f}: names frame {i + index_base}, before the first frame "
                             f"({index_base}); check index_base")
        if i in indexed:
            raise InputError(f"{f} and {indexed[i]} both name frame {i}")
        indexed[i] = f
    return dict(sorted(indexed.items()))


def read_annotation_folder(folder: str | os.PathLike, index_base: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Read every ``.pts`` file of a folder, each named by its frame index (``000123.pts``).

    Parameters
    ----------
    folder : str or Path
        A folder of ``.pts`` files (see :func:`annotation_files` for the naming).
    index_base : int
        The number that names the video's first frame (0, or 1 for 1-based datasets).

    Returns
    -------
    frames : (n_files,) int ndarray
        Frame indices, ascending.
    points : (n_files, n_points, 2) float64 ndarray
        The shapes, in (x, y) pixels.

    Raises
    ------
    ValueError
        As :func:`annotation_files`, and if the files differ in their number of points.
    """
    indexed = annotation_files(folder, index_base)
    frames = np.array(list(indexed))
    shapes = [read_pts(f) for f in indexed.values()]
    first = len(shapes[0])
    for f, s in zip(indexed.values(), shapes):
        if len(s) != first:
            raise InputError(f"{f}: {len(s)} points, but {indexed[frames[0]]} has {first}; "
                             "every annotation must use the same point layout")
    return frames, np.stack(shapes)


def shape_trajectory(frames, points, n_frames: int | None = None, variance: float = 0.98) -> tuple[np.ndarray, int]:
    """A trajectory of landmarks alone: every frame's shape, aligned by similarities and projected
    on the modes of its principal components (the shape half of an appearance model).

    A second trajectory of a clip that needs no appearance model and no tracker: what an
    automatic landmarker marks on every frame, with its own noise.

    Parameters
    ----------
    frames : (n_marked,) int ndarray
        The marked frames, ascending (:func:`read_annotation_folder`).
    points : (n_marked, n_points, 2) ndarray
        Their landmarks.
    n_frames : int, optional
        The clip's length (default: one past the last marked frame). Frames without marks (where
        the landmarker found no face) take the aligned shapes linearly interpolated between
        their marked neighbours, or the nearest marked one's at the ends.
    variance : float
        Share of the aligned shapes' variance the modes keep, in (0, 1].

    Returns
    -------
    Y : (n_frames, n_modes) ndarray
    filled : int
        Frames without marks, whose shapes were interpolated.
    """
    from .pca import PCA
    from .procrustes import generalised_procrustes

    frames, points = np.asarray(frames), np.asarray(points, float)
    if points.ndim != 3 or points.shape[2] != 2 or len(points) != len(frames) or len(frames) < 3:
        raise InputError(f"points must be (n_marked, n_points, 2) with one shape per frame of at least 3 marked "
                         f"frames; got {points.shape} for {len(frames)} frames")
    if (np.diff(frames) <= 0).any() or frames[0] < 0 or not np.isfinite(points).all():
        raise InputError("frames must be ascending, non-negative and distinct, and the points finite")
    n = int(frames[-1]) + 1 if n_frames is None else int(n_frames)
    if n <= frames[-1]:
        raise InputError(f"n_frames={n} does not reach the last marked frame {frames[-1]}")
    if not 0 < variance <= 1:
        raise InputError(f"variance={variance} must lie in (0, 1]")
    _, aligned = generalised_procrustes(points)
    flat = aligned.reshape(len(frames), -1)
    t = np.arange(n)
    every = np.stack([np.interp(t, frames, flat[:, k]) for k in range(flat.shape[1])], axis=1)
    return PCA(variance).fit(flat).transform(every), n - len(frames)
