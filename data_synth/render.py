"""A fast software renderer for the synthetic head.

Per frame: project the deformed mesh, rasterise triangle indices back to front with
``cv2.fillConvexPoly`` (painter's algorithm, back faces culled), turn each pixel's triangle into
an affine frame-to-atlas map, sample the albedo, normal and wrinkle atlases with ``cv2.remap``, and
shade with a directional light in the camera frame, so shading follows head turns. Eye and mouth
holes sample the atlas rigidly with the head (plus the gaze for the eyes), so eyelids close over
the eyeball and the teeth appear as the lips part.
"""

from __future__ import annotations

import cv2
import numpy as np

from replicate.mesh import pixel_maps, rasterise, signed_areas, triangle_affines

from .face import EXPRESSIONS, FaceGeometry
from .texture import ATLAS_SCALE, WRINKLE_DRIVERS, Atlas, make_atlas, make_background

__all__ = ["Renderer"]

_LIGHT = np.array([-0.45, -0.55, 0.7]) / np.linalg.norm([-0.45, -0.55, 0.7])
_AMBIENT, _DIFFUSE = 0.42, 0.75
# landmarks that expressions do not move: they fix the rigid head map used by the holes
_RIGID = np.array([0, 16, 27, 28, 29, 30, 31, 33, 35, 36, 39, 42, 45])


class Renderer:
    """Render frames of the synthetic head.

    Parameters
    ----------
    size : (int, int)
        Frame ``(width, height)``.
    noise_seed : int
        Seed of the sensor noise (a bank of noise fields reused with per-frame offsets).
    noise_sigma : float
        Standard deviation of the sensor noise, in grey levels.
    """

    def __init__(self, size: tuple[int, int], noise_seed: int = 0, noise_sigma: float = 2.5):
        self.size = (int(size[0]), int(size[1]))
        w, h = self.size
        self.geometry = FaceGeometry()
        self.atlas: Atlas = make_atlas(self.geometry)
        self.background = make_background(self.size)
        self._background255 = self.background * np.float32(255)
        self._albedo255 = self.atlas.albedo * np.float32(255)
        self._tri = self.geometry.triangles
        self._atlas_xy = Atlas.to_pixels(self.geometry.neutral).astype(np.float64)
        self._eyes = np.flatnonzero(self.geometry.kind == "eye")
        self._holes = np.flatnonzero(np.isin(self.geometry.kind, ("eye", "mouth")))
        rng = np.random.default_rng([noise_seed, 7])
        self._noise = (rng.standard_normal((16, h + 16, w + 16, 3)) * noise_sigma).astype(np.float32)
        self._noise_seed = noise_seed
        self._wrinkle_gain = np.zeros((len(EXPRESSIONS), 3), np.float32)   # expressions -> wrinkles
        for name, channel in WRINKLE_DRIVERS.items():
            self._wrinkle_gain[EXPRESSIONS.index(name), channel] = 1.0

    def _affines(self, pts: np.ndarray, gaze: np.ndarray) -> np.ndarray:
        """Frame-to-atlas affine maps of every triangle, ``(n_triangles, 2, 3)``."""
        m = triangle_affines(pts, self._atlas_xy, self._tri)
        # holes: the least-squares rigid (affine) map of the head, shifted to the hole half
        src = np.column_stack((pts[_RIGID], np.ones(len(_RIGID))))
        rigid = np.linalg.lstsq(src, self._atlas_xy[_RIGID], rcond=None)[0].T   # (2, 3)
        m[self._holes] = rigid
        m[self._holes, 0, 2] += self.atlas.hole_shift
        m[self._eyes, :, 2] -= gaze * ATLAS_SCALE
        return m

    def render(self, controls: np.ndarray, pose: np.ndarray, index: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Render one frame.

        Parameters
        ----------
        controls : (n_controls,) ndarray
            Blend-shape weights then gaze, in the order of :data:`data_synth.face.CONTROLS`.
        pose : (6,) ndarray
            In the order of :data:`data_synth.face.POSE_COLUMNS`.
        index : int
            Frame index; selects the sensor noise, so a frame renders the same alone or in a run.

        Returns
        -------
        frame : (height, width, 3) uint8 ndarray
            BGR image.
        landmarks : (68, 2) float32 ndarray
            The projected iBUG landmarks, (x, y) pixels.
        """
        w, h = self.size
        controls = np.asarray(controls, float)
        verts = self.geometry.deform(controls[: len(EXPRESSIONS)])
        pts, z, rot = self.geometry.project(verts, pose, self.size)
        visible = np.flatnonzero(signed_areas(pts, self._tri) > 1e-3)    # cull back faces
        order = visible[np.argsort(z[self._tri[visible]].mean(axis=1), kind="stable")]

        x0, y0 = np.maximum(np.floor(pts.min(axis=0)).astype(int) - 1, 0)
        x1, y1 = np.minimum(np.ceil(pts.max(axis=0)).astype(int) + 2, (w, h))
        n_tri = len(self._tri)
        ids = rasterise(pts, self._tri, (y1 - y0, x1 - x0), order, origin=(x0, y0))
        m = self._affines(pts, controls[len(EXPRESSIONS):len(EXPRESSIONS) + 2])
        map_x, map_y = pixel_maps(ids, m, origin=(x0, y0))
        sample = lambda img: cv2.remap(img, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        albedo, normals = sample(self._albedo255), sample(self.atlas.normals)
        light = (rot.T @ _LIGHT).astype(np.float32)[None]      # the light in head coordinates
        depth = np.minimum(controls[: len(EXPRESSIONS)] @ self._wrinkle_gain, 1).astype(np.float32)[None]
        shade = _AMBIENT + _DIFFUSE * np.maximum(cv2.transform(normals, light), 0)
        if depth.any():   # no wrinkle-driving expression (most frames): the factor is exactly 1
            shade *= 1 - cv2.transform(sample(self.atlas.wrinkles), depth)
        # OpenCV's product of equal shapes: numpy's, broadcasting the shade, takes twice as long
        face = cv2.multiply(albedo, cv2.merge((shade, shade, shade)), dst=albedo)

        frame = self._background255.copy()
        # OpenCV's masked copy: np.copyto with a broadcast mask takes eight times as long
        cv2.copyTo(face, (ids < n_tri).view(np.uint8), frame[y0:y1, x0:x1])   # into the frame's view
        # lens blur, softening the mesh edges; the background is blurred already
        bx0, by0, bx1, by1 = max(x0 - 3, 0), max(y0 - 3, 0), min(x1 + 3, w), min(y1 + 3, h)
        region = frame[by0:by1, bx0:bx1]
        cv2.GaussianBlur(region, (0, 0), 0.6, dst=region)
        k = (index * 2654435761 + self._noise_seed) & 0xFFFFFFFF  # a hash of the frame index
        dy, dx = (k >> 8) % 16, (k >> 16) % 16
        frame = cv2.add(frame, self._noise[k % 16, dy:dy + h, dx:dx + w], dtype=cv2.CV_8U)
        return frame, pts[:68].astype(np.float32)
