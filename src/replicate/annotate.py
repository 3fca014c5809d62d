"""Automatic 68-point annotation with dlib's face detector and shape predictor (optional).

dlib is an optional dependency: ``pip install -r requirements-dlib.txt`` (the ``dlib-bin`` and
``face-recognition-models`` packages; the latter ships the iBUG 68-point predictor). Points are
``(68, 2)`` arrays in (x, y) pixels.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["DlibAnnotator", "annotate_video", "frames_to_annotate"]


class DlibAnnotator:
    """Detect the largest face in a frame and place the 68 iBUG landmarks on it.

    Parameters
    ----------
    upsample : int
        Times dlib's detector upsamples the frame (1 finds faces down to about 40 pixels).

    Raises
    ------
    ImportError
        If dlib or its model is not installed, saying how to install them.
    """

    def __init__(self, upsample: int = 1):
        import importlib.util
        from pathlib import Path

        # the models package's own __init__ needs pkg_resources, gone from current setuptools:
        # find its data file without importing it
        spec = importlib.util.find_spec("face_recognition_models")
        try:
            import dlib
        except ImportError as err:
            raise ImportError("automatic annotation needs dlib: pip install -r requirements-dlib.txt "
                              f"(dlib-bin and face-recognition-models); {err}") from None
        if spec is None or not spec.submodule_search_locations:
            raise ImportError("automatic annotation needs dlib and its model: pip install -r "
                              "requirements-dlib.txt (dlib-bin and face-recognition-models)")
        model = Path(spec.submodule_search_locations[0]) / "models" / "shape_predictor_68_face_landmarks.dat"
        self._detector = dlib.get_frontal_face_detector()
        self._predictor = dlib.shape_predictor(str(model))
        self._rect = dlib.rectangle
        self.upsample = upsample

    def __call__(self, frame: np.ndarray) -> np.ndarray | None:
        """Landmarks ``(68, 2)`` of the largest face of a BGR or grey frame, or None if there is none."""
        import cv2

        rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB) if frame.ndim == 3 else frame
        faces = self._detector(rgb, self.upsample)
        if not faces:
            return None
        face = max(faces, key=lambda r: r.width() * r.height())
        shape = self._predictor(rgb, face)
        return np.array([(p.x, p.y) for p in shape.parts()], dtype=float)


def frames_to_annotate(n_frames: int, count: int = 150, every: int | None = None) -> np.ndarray:
    """The frames :func:`annotate_video` marks in a video of ``n_frames``: ``count`` evenly spread
    (at most a third of them, frame 0 and the last among them), or ``0, every, 2 every, ...``."""
    if every is not None:
        return np.arange(0, n_frames, int(every))
    return np.unique(np.round(np.linspace(0, n_frames - 1, max(2, min(count, n_frames // 3)))).astype(int))


def annotate_video(video, out_dir, count: int = 150, max_tries: int = 25, progress: bool = True,
                   annotator: DlibAnnotator | None = None, every: int | None = None) -> np.ndarray:
    """Mark an evenly spread subset of a video's frames with dlib and write them as ``.pts`` files.

    Frame 0 is always among them (the tracker starts from it). The files are written into a
    temporary folder that replaces ``out_dir`` only when every frame is done
    (:func:`replicate.outputs.output_folder`; check ``out_dir`` with
    :func:`replicate.outputs.prepare_output` first).

    Parameters
    ----------
    video : str or Path
    out_dir : str or Path
        Folder of ``NNNNNN.pts`` files to create.
    count : int
        Frames to annotate, at least 2 (fewer for short videos: at most a third of them).
    max_tries : int
        Frames without a face after which the video is declared faceless.
    progress : bool
    annotator : DlibAnnotator, optional
        The landmarker to use (a new one by default; loading its model takes a second).
    every : int, optional
        Annotate frames ``0, every, 2 every, ...`` instead (``count`` is then ignored): for
        judging a tracker on the frames between those a model is built from.

    Returns
    -------
    (n,) int ndarray
        The annotated frames (those where a face was found).

    Raises
    ------
    InputError
        If no face is found in frame 0 or in any of the first ``max_tries`` frames tried, or
        dlib is missing (saying how to install it).
    """
    from tqdm import tqdm

    from .landmarks import write_pts
    from .outputs import output_folder
    from .video import VideoReader

    if every is None and count < 2:
        raise InputError(f"count={count}: annotate at least 2 frames (an appearance model needs 2)")
    if every is not None and not (int(every) == every and every >= 1):
        raise InputError(f"every={every} must be a positive whole number of frames")
    reader = VideoReader(video)
    wanted = frames_to_annotate(len(reader), count, every)
    if annotator is None:
        try:
            annotator = DlibAnnotator()
        except ImportError as err:        # dlib is optional: the message says how to install it
            raise InputError(str(err)) from None
    found, tried = [], 0
    frames = reader.read(wanted)
    with output_folder(out_dir, "annotate") as tmp, \
            tqdm(wanted, desc="annotating", unit="frame", disable=not progress) as bar:
        for i, frame in zip(bar, frames):
            points = annotator(frame)
            tried += 1
            if points is None:
                if not found and tried >= max_tries:
                    raise InputError(f"{video}: no face found in any of the {tried} frames tried")
                continue
            if i != 0 and not found:
                raise InputError(f"{video}: dlib finds no face in frame 0, where tracking starts, but "
                                 f"finds one in frame {i}; trim the video to start on a visible face")
            write_pts(tmp / f"{i:06d}.pts", points)
            found.append(i)
        if not found:
            raise InputError(f"{video}: no face found in any of the {tried} frames tried")
    return np.array(found)
