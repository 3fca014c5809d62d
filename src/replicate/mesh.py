"""Triangle meshes over landmarks: triangulation, rasterisation and piecewise-affine maps.

Points are ``(n_points, 2)`` arrays in (x, y) pixel order; pixel centres sit at integer
coordinates, as in OpenCV. A piecewise-affine warp is drawn by rasterising triangle indices into
the destination frame (painter's order, so overlapping triangles resolve by drawing order), then
mapping each destination pixel through its triangle's affine map into the source image and
sampling there with one ``cv2.remap``.
"""

from __future__ import annotations

import cv2
import numpy as np

from .errors import InputError

__all__ = ["triangulate", "signed_areas", "triangle_affines", "rasterise", "pixel_maps", "warp_mesh"]


def triangulate(points: np.ndarray) -> np.ndarray:
    """Delaunay triangles of ``points`` ``(n_points, 2)``, ``(n_triangles, 3)`` int, all with positive area.

    Orientation is made consistent: every triangle has positive :func:`signed_areas` for these
    points (counter-clockwise with y pointing down, as on screen).
    """
    points = np.asarray(points, float)
    from scipy.spatial import Delaunay

    tri = Delaunay(points).simplices.astype(np.int64)
    flip = signed_areas(points, tri) < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri


def signed_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle, ``(n_triangles,)``; negative when flipped."""
    a, b, c = (np.asarray(points, float)[triangles[:, k]] for k in range(3))
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def triangle_affines(src: np.ndarray, dst: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The affine map of each triangle taking ``src`` vertices to ``dst`` vertices.

    Parameters
    ----------
    src, dst : (n_points, 2) ndarray
        Corresponding points.
    triangles : (n_triangles, 3) int ndarray

    Returns
    -------
    (n_triangles, 2, 3) ndarray
        ``M`` such that ``dst = M @ [x, y, 1]`` for points of the triangle. Degenerate source
        triangles get a finite but meaningless map; callers do not draw them.
    """
    q = np.asarray(src, float)[triangles]
    a = np.asarray(dst, float)[triangles]
    e = q[:, 1:] - q[:, :1]                  # (n, edge, xy): the edge vectors of the source
    f = np.ascontiguousarray((a[:, 1:] - a[:, :1]).transpose(0, 2, 1))   # ... of dst, as columns
    det = e[:, 0, 0] * e[:, 1, 1] - e[:, 1, 0] * e[:, 0, 1]
    det = np.where(np.abs(det) < 1e-12, 1.0, det)
    inv = np.empty((len(q), 2, 2))           # the adjugate of the source's edge columns
    inv[:, 0, 0], inv[:, 0, 1] = e[:, 1, 1], -e[:, 1, 0]
    inv[:, 1, 0], inv[:, 1, 1] = -e[:, 0, 1], e[:, 0, 0]
    out = np.empty((len(q), 2, 3))
    out[:, :, :2] = lin = f @ (inv / det[:, None, None])
    out[:, :, 2] = a[:, 0] - np.einsum("nij,nj->ni", lin, q[:, 0])
    return out


def rasterise(points: np.ndarray, triangles: np.ndarray, shape: tuple[int, int],
              order: np.ndarray | None = None, origin: tuple[int, int] = (0, 0)) -> np.ndarray:
    """Draw triangle indices into an image.

    Parameters
    ----------
    points : (n_points, 2) ndarray
        Vertices in (x, y) pixels of the full frame.
    triangles : (n_triangles, 3) int ndarray
    shape : (int, int)
        ``(height, width)`` of the raster.
    order : (k,) int ndarray, optional
        Triangles to draw, back to front (default: all, in index order).
    origin : (int, int)
        ``(x0, y0)`` of the raster's top-left pixel in the frame, to raster a crop.

    Returns
    -------
    (height, width) int16 ndarray
        The index of the triangle covering each pixel; ``n_triangles`` where none does.
    """
    n = len(triangles)
    if n >= np.iinfo(np.int16).max:
        raise InputError(f"{n} triangles: at most {np.iinfo(np.int16).max - 1} can be rasterised")
    ids = np.full(shape, n, np.int16)
    order = np.arange(n) if order is None else np.asarray(order)
    # only the drawn triangles, in drawing order, iterated as Python ints and (3, 2) arrays
    fixed = np.round((np.asarray(points, float)[triangles[order]] - origin) * 16).astype(np.int32)  # 4 sub-pixel bits
    fill = cv2.fillConvexPoly
    for t, corners in zip(order.tolist(), fixed):
        fill(ids, corners, t, cv2.LINE_8, 4)
    return ids


def pixel_maps(ids: np.ndarray, affines: np.ndarray, origin: tuple[int, int] = (0, 0)) -> tuple[np.ndarray, np.ndarray]:
    """Source coordinates of every raster pixel through its triangle's affine map.

    Parameters
    ----------
    ids : (height, width) int ndarray
        From :func:`rasterise`; ``len(affines)`` marks pixels outside the mesh.
    affines : (n_triangles, 2, 3) ndarray
        Destination-to-source maps (:func:`triangle_affines` with ``src`` the destination).
    origin : (int, int)
        ``(x0, y0)`` of the raster in the frame.

    Returns
    -------
    map_x, map_y : (height, width) float32 ndarray
        For ``cv2.remap``; pixels outside the mesh map far outside any image.
    """
    n = len(affines)
    coef = np.zeros((6, max(n + 1, 256)), np.float32)
    coef[:, :n] = affines.reshape(n, 6).T
    coef[[2, 5], n] = -1e5
    # gathered into six (height, width) planes, so the products below read contiguous memory;
    # OpenCV's table look-up gathers faster than np.take where the indices fit in a byte
    if n < 256:
        ids8 = ids.astype(np.uint8)
        c = [cv2.LUT(ids8, coef[k]) for k in range(6)]
    else:
        c = np.take(coef, ids, axis=1)
    h, w = ids.shape
    gx = np.arange(origin[0], origin[0] + w, dtype=np.float32)[None, :]
    gy = np.arange(origin[1], origin[1] + h, dtype=np.float32)[:, None]
    maps = []
    for k in (0, 3):                   # (c0 x + c1 y) + c2, in place
        m = np.multiply(c[k], gx)
        m += c[k + 1] * gy
        m += c[k + 2]
        maps.append(m)
    return maps[0], maps[1]


def warp_mesh(src_image: np.ndarray, src_points: np.ndarray, dst_points: np.ndarray,
              triangles: np.ndarray, shape: tuple[int, int], order: np.ndarray | None = None,
              interpolation: int = cv2.INTER_LINEAR, origin: tuple[int, int] = (0, 0)) -> tuple[np.ndarray, np.ndarray]:
    """Warp an image piecewise-affinely from one placement of a mesh to another.

    Parameters
    ----------
    src_image : (H, W) or (H, W, C) ndarray
        The image the mesh sits on at ``src_points``.
    src_points, dst_points : (n_points, 2) ndarray
        The mesh vertices in the source and the destination, (x, y) pixels.
    triangles : (n_triangles, 3) int ndarray
    shape : (int, int)
        ``(height, width)`` of the destination image.
    order : (k,) int ndarray, optional
        Triangles to draw, back to front (default: those with positive area at ``dst_points``).
    interpolation : int
        OpenCV interpolation flag.
    origin : (int, int)
        ``(x0, y0)`` of the destination's top-left pixel in the frame of ``dst_points``: a crop
        of the frame, the same pixels as the frame's there.

    Returns
    -------
    image : (height, width[, C]) ndarray
        The warped image, 0 outside the mesh.
    mask : (height, width) bool ndarray
        Pixels covered by the mesh.
    """
    if order is None:
        order = np.flatnonzero(signed_areas(dst_points, triangles) > 0)
    ids = rasterise(dst_points, triangles, shape, order, origin=origin)
    map_x, map_y = pixel_maps(ids, triangle_affines(dst_points, src_points, triangles), origin=origin)
    out = cv2.remap(src_image, map_x, map_y, interpolation, borderMode=cv2.BORDER_CONSTANT)
    return out, ids < len(triangles)
