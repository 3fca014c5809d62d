"""The 3-D geometry of the synthetic face: landmarks, mesh, blend shapes, pose and projection.

Face units: x to the image right, y down, z towards the camera; the outer eye corners are about
2 units apart. The 68 landmarks follow the iBUG layout (0-based: jaw 0-16, brows 17-26, nose
27-35, eyes 36-47, outer lips 48-59, inner lips 60-67). Extra vertices (forehead, hairline, head
outline, cheeks, chin) only serve the rendering mesh.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from replicate.mesh import signed_areas

__all__ = ["EXPRESSIONS", "CONTROLS", "POSE_COLUMNS", "N_LANDMARKS", "FaceGeometry"]

N_LANDMARKS = 68
#: Blend-shape channels, each weight nominally in [0, 1].
EXPRESSIONS = ("jaw_open", "lips_round", "lips_wide", "lips_press", "smile", "sad", "surprise",
               "brow_raise", "anger", "blink")
#: Per-frame controls: the blend-shape weights, then the gaze in face units (iris offset).
CONTROLS = EXPRESSIONS + ("gaze_x", "gaze_y")
#: Per-frame pose: angles in degrees, translation of the head in pixels, scale relative to 1.
POSE_COLUMNS = ("yaw_deg", "pitch_deg", "roll_deg", "tx_px", "ty_px", "scale")

_CAMERA_DISTANCE = 12.0          # face units from the head origin: mild perspective
_PIVOT = np.array([0.0, 0.35, -1.1])  # neck pivot of head rotations


def _neutral_landmarks() -> np.ndarray:
    """Frontal neutral (x, y) of the 68 iBUG landmarks, in face units."""
    pts = np.zeros((68, 2))
    t = np.linspace(0, np.pi, 17)
    c, s = np.cos(t), np.sin(t)
    p = 2.6  # superellipse exponent: a squarer jaw than an ellipse
    pts[0:17, 0] = -1.45 * np.sign(c) * np.abs(c) ** (2 / p)
    pts[0:17, 1] = 0.05 + 1.95 * np.abs(s) ** (2 / p)
    right = {  # the image-left half; the other half is its mirror
        17: (-1.2, -0.38), 18: (-1.0, -0.52), 19: (-0.78, -0.58), 20: (-0.55, -0.56),
        21: (-0.3, -0.48),
        31: (-0.3, 0.86), 32: (-0.15, 0.92),
        36: (-0.98, 0.02), 37: (-0.8, -0.1), 38: (-0.58, -0.1), 39: (-0.4, 0.03),
        40: (-0.58, 0.1), 41: (-0.8, 0.1),
        48: (-0.52, 1.38), 49: (-0.34, 1.27), 50: (-0.14, 1.22), 59: (-0.34, 1.5),
        58: (-0.15, 1.56), 60: (-0.42, 1.38), 61: (-0.15, 1.345), 67: (-0.15, 1.385),
    }
    mirror = {17: 26, 18: 25, 19: 24, 20: 23, 21: 22, 31: 35, 32: 34, 36: 45, 37: 44, 38: 43,
              39: 42, 40: 47, 41: 46, 48: 54, 49: 53, 50: 52, 59: 55, 58: 56, 60: 64, 61: 63,
              67: 65}
    for i, (x, y) in right.items():
        pts[i] = (x, y)
        pts[mirror[i]] = (-x, y)
    centre = {27: -0.1, 28: 0.18, 29: 0.45, 30: 0.72, 33: 0.95, 51: 1.25, 57: 1.57, 62: 1.35,
              66: 1.39}
    for i, y in centre.items():
        pts[i] = (0.0, y)
    return pts


def _extra_vertices() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Mesh vertices that are not landmarks, and their index groups (offset by 68)."""
    groups, rows = {}, []

    def add(name, xy):
        start = N_LANDMARKS + sum(len(r) for r in rows)
        rows.append(np.asarray(xy, float))
        groups[name] = np.arange(start, start + len(xy))

    x = np.linspace(-1.05, 1.05, 7)
    add("forehead", np.c_[x, -0.95 - 0.22 * (1 - (x / 1.2) ** 2)])
    x = np.linspace(-1.4, 1.4, 7)
    add("hairline", np.c_[x, -1.35 - 0.35 * (1 - (x / 1.5) ** 2)])
    t = np.linspace(-0.1, np.pi + 0.1, 15)
    add("outline", np.c_[-1.78 * np.cos(t), 0.1 - 2.45 * np.sin(t)])
    add("cheek", [(-1.0, 0.55), (-0.7, 0.95), (-0.42, 0.55), (0.42, 0.55), (0.7, 0.95), (1.0, 0.55)])
    add("temple", [(-1.3, -0.35), (1.3, -0.35)])
    add("chin", [(-0.35, 1.8), (0.0, 1.78), (0.35, 1.8)])
    return np.concatenate(rows), groups


def depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of the head surface towards the camera at frontal position (x, y), face units."""
    base = 1.3 * np.sqrt(np.clip(1 - (x / 1.85) ** 2 - ((y - 0.05) / 2.5) ** 2, 0, 1))
    along = np.clip((y + 0.1) / 0.82, 0, 1)                      # 0 at the bridge, 1 at the tip
    width = 0.1 + 0.12 * along
    start = 1 / (1 + np.exp(-(y + 0.05) / 0.06))                 # the ridge starts at the bridge
    nose = (0.06 + 0.42 * along ** 1.5) * start * np.exp(-(x / width) ** 2) * \
        np.exp(-np.clip(y - 0.78, 0, None) ** 2 / 0.01)
    eyes = -0.14 * (np.exp(-((x + 0.68) ** 2 + y ** 2) / 0.06) +
                    np.exp(-((x - 0.68) ** 2 + y ** 2) / 0.06))
    brow = 0.06 * np.exp(-((y + 0.45) / 0.15) ** 2) * (np.abs(x) < 1.2)
    lips = 0.08 * np.exp(-(x / 0.45) ** 2 - ((y - 1.4) / 0.16) ** 2)
    chin = 0.1 * np.exp(-(x / 0.4) ** 2 - ((y - 1.85) / 0.2) ** 2)
    return base + nose + eyes + brow + lips + chin


def _blend_shapes(v0: np.ndarray, groups: dict[str, np.ndarray]) -> np.ndarray:
    """Per-expression vertex displacements, ``(len(EXPRESSIONS), n_vertices, 3)``."""
    n = len(v0)
    side = np.sign(v0[:, 0])  # -1 on the image left, +1 on the right
    d = {name: np.zeros((n, 3)) for name in EXPRESSIONS}
    jaw = np.arange(17)
    upper_in, lower_in = [61, 62, 63], [65, 66, 67]
    upper_out, lower_out = [49, 50, 51, 52, 53], [55, 56, 57, 58, 59]
    corners = [48, 54, 60, 64]
    lips = list(range(48, 68))
    upper_lids, lower_lids = [37, 38, 43, 44], [40, 41, 46, 47]
    inner_brows, outer_brows = [20, 21, 22, 23], [17, 18, 25, 26]
    brows = list(range(17, 27))

    j = d["jaw_open"]
    w = np.sin(np.pi * jaw / 16) ** 1.5
    j[jaw, 1], j[jaw, 2] = 0.45 * w, -0.1 * w
    j[lower_out, 1] = j[lower_in, 1] = 0.42
    j[corners, 1] = 0.18
    j[corners, 0] = -0.04 * side[corners]
    j[upper_in, 1] = -0.03
    j[upper_out, 1] = -0.02
    j[groups["chin"], 1] = 0.45
    j[groups["cheek"][[1, 4]], 1] = 0.18

    r = d["lips_round"]
    r[corners, 0] = -0.16 * side[corners]
    r[[49, 53, 59, 55], 0] = -0.07 * side[[49, 53, 59, 55]]
    r[lips, 2] = 0.12
    r[upper_in, 1], r[lower_in, 1] = -0.03, 0.06
    r[lower_out, 1] = 0.03

    wide = d["lips_wide"]
    wide[corners, 0] = 0.1 * side[corners]
    wide[corners, 1] = -0.02
    wide[upper_in, 1], wide[lower_in, 1] = -0.02, 0.04
    wide[lips, 2] = -0.02

    p = d["lips_press"]
    p[upper_in, 1], p[lower_in, 1] = 0.018, -0.018
    p[upper_out, 1], p[lower_out, 1] = 0.04, -0.04

    s = d["smile"]
    s[corners, 0], s[corners, 1] = 0.12 * side[corners], -0.14
    s[[49, 53], 0], s[[49, 53], 1] = 0.04 * side[[49, 53]], -0.06
    s[[59, 55], 0], s[[59, 55], 1] = 0.04 * side[[59, 55]], -0.05
    s[upper_in, 1], s[lower_in, 1] = -0.035, 0.03  # parted lips: the teeth show
    s[groups["cheek"], 1], s[groups["cheek"], 2] = -0.1, 0.05
    s[lower_lids, 1] = -0.04

    sad = d["sad"]
    sad[corners, 1] = 0.08
    sad[inner_brows, 1], sad[outer_brows[::3], 1] = -0.12, 0.05
    sad[[21, 22], 0] = -0.02 * side[[21, 22]]
    sad[upper_lids, 1] = 0.03
    sad[[56, 57, 58], 1] = -0.02

    br = d["brow_raise"]
    br[brows, 1] = -0.18
    br[inner_brows, 1] = -0.22
    br[upper_lids, 1] = -0.05
    br[groups["forehead"], 1] = -0.05
    d["surprise"] = br + 0.5 * j

    a = d["anger"]
    a[inner_brows, 1] = 0.1
    a[inner_brows, 0] = -0.07 * side[inner_brows]
    a[[19, 24], 1] = 0.06
    a[upper_lids, 1] = 0.04
    a[[31, 35], 0] = 0.04 * side[[31, 35]]
    a += 0.6 * p

    b = d["blink"]
    b[[37, 38, 43, 44], 1] = v0[[41, 40, 47, 46], 1] - v0[[37, 38, 43, 44], 1] - 0.01
    b[lower_lids, 1] = -0.01
    return np.stack([d[name] for name in EXPRESSIONS])


def _inside(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Whether each of ``points`` ``(n, 2)`` lies inside the closed ``polygon`` ``(k, 2)``, ``(n,)`` bool.

    The even-odd rule: a horizontal ray from the point crosses the outline an odd number of
    times. (Here rather than matplotlib's, whose import cost each rendering process 0.7 s of CPU.)
    """
    a, b = polygon, np.roll(polygon, -1, axis=0)            # the edges a -> b
    x, y = points[:, :1], points[:, 1:]
    spans = (a[:, 1] > y) != (b[:, 1] > y)                  # (n, k): the edge spans the ray's height
    with np.errstate(divide="ignore", invalid="ignore"):   # horizontal edges never span it
        cross_x = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (spans & (x < cross_x)).sum(axis=1) % 2 == 1


def rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """Rotation matrix ``R = Rz(roll) Rx(pitch) Ry(yaw)``, angles in degrees.

    Positive yaw turns the face towards the image right; positive pitch tilts the chin down.
    """
    y, p, r = np.radians([yaw, pitch, roll])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ rx @ ry


class FaceGeometry:
    """Vertices, mesh and blend shapes of the synthetic head, and its camera.

    Attributes
    ----------
    neutral : (n_vertices, 3) ndarray
        Frontal neutral vertices in face units; the first 68 are the iBUG landmarks.
    blend : (n_expressions, n_vertices, 3) ndarray
        Displacement per unit weight of each channel of :data:`EXPRESSIONS`.
    triangles : (n_triangles, 3) int ndarray
        Mesh triangles, counter-clockwise on screen when they face the camera.
    kind : (n_triangles,) ndarray of str
        ``"skin"`` (textured from the atlas by its own vertices), ``"eye"`` or ``"mouth"`` (holes
        through which the eyeball and the mouth interior are seen).
    groups : dict of str to int ndarray
        Index groups of the extra vertices.
    """

    def __init__(self):
        lm = _neutral_landmarks()
        extra, self.groups = _extra_vertices()
        xy = np.concatenate([lm, extra])
        self.neutral = np.c_[xy, depth(xy[:, 0], xy[:, 1])]
        self.neutral[self.groups["outline"], 2] = 0.25   # the silhouette lies behind the face
        self.blend = _blend_shapes(self.neutral, self.groups)
        self.triangles, self.kind = self._mesh()

    def _mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Delaunay mesh of an open-mouthed face, so the lip and eye holes are clean polygons."""
        open_face = self.deform({"jaw_open": 0.7, "surprise": 0.3})[:, :2]
        tri = Delaunay(open_face).simplices
        centroid = open_face[tri].mean(axis=1)
        silhouette = open_face[np.r_[self.groups["outline"], np.arange(16, -1, -1)]]
        kind = np.full(len(tri), "skin", dtype=object)
        kind[~_inside(silhouette, centroid)] = "none"
        for name, ring in (("eye", range(36, 42)), ("eye", range(42, 48)), ("mouth", range(60, 68))):
            kind[_inside(open_face[list(ring)], centroid)] = name
        keep = kind != "none"
        tri, kind = tri[keep], kind[keep].astype(str)
        # orient every triangle counter-clockwise in the frontal view (y down: positive area)
        flip = signed_areas(self.neutral[:, :2], tri) < 0
        tri[flip] = tri[flip][:, [0, 2, 1]]
        return tri, kind

    def deform(self, weights) -> np.ndarray:
        """Vertices with blend shapes applied.

        Parameters
        ----------
        weights : dict of str to float, or (n_expressions,) array_like
            Blend-shape weights by name, or in the order of :data:`EXPRESSIONS`.

        Returns
        -------
        (n_vertices, 3) ndarray
        """
        if isinstance(weights, dict):
            weights = [weights.get(name, 0.0) for name in EXPRESSIONS]
        w = np.asarray(weights, float)[: len(EXPRESSIONS)]
        # np.tensordot(w, self.blend, axes=1)'s product, without its bookkeeping
        return self.neutral + np.dot(w.reshape(1, -1), self.blend.reshape(len(w), -1)).reshape(self.neutral.shape)

    def project(self, vertices: np.ndarray, pose, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rotate the head about the neck pivot and project it with a pinhole camera.

        Parameters
        ----------
        vertices : (n_vertices, 3) ndarray
            Face-unit vertices (from :meth:`deform`).
        pose : (6,) array_like
            ``yaw_deg, pitch_deg, roll_deg, tx_px, ty_px, scale`` (:data:`POSE_COLUMNS`).
        size : (int, int)
            Frame ``(width, height)``; the scale fits the head to the frame height.

        Returns
        -------
        points : (n_vertices, 2) ndarray
            Image (x, y) in pixels.
        z : (n_vertices,) ndarray
            Depth towards the camera after rotation (larger is nearer).
        rot : (3, 3) ndarray
            The rotation, for shading.
        """
        yaw, pitch, roll, tx, ty, scale = pose
        rot = rotation(yaw, pitch, roll)
        v = (vertices - _PIVOT) @ rot.T + _PIVOT
        w, h = size
        s = scale * 0.19 * h  # pixels per face unit at the head origin
        persp = _CAMERA_DISTANCE / (_CAMERA_DISTANCE - v[:, 2])
        pts = np.column_stack((w / 2 + tx + s * v[:, 0] * persp, h * 0.5 + ty + s * (v[:, 1] - 0.1) * persp))
        return pts, v[:, 2], rot
