"""Automatic 68-point annotation with dlib's face detector and shape predictor (optional).

dlib is an optional dependency: ``pip install -r requirements-dlib.txt`` (the ``dlib-bin`` and
``face-recognition-models`` packages; the latter ships the iBUG 68-point predictor). Points are
``(68, 2)`` arrays in (x, y) pixels.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DlibAnnotator"]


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
