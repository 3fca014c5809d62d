"""Tests of triangulation, rasterisation and piecewise-affine warps."""

import numpy as np

from replicate.mesh import rasterise, signed_areas, triangle_affines, triangulate, warp_mesh


def grid_points():
    x, y = np.meshgrid(np.linspace(10, 90, 5), np.linspace(10, 70, 4))
    return np.c_[x.ravel(), y.ravel()] + np.random.default_rng(0).uniform(-3, 3, (20, 2))


def test_triangulation_is_consistently_oriented():
    pts = grid_points()
    tri = triangulate(pts)
    assert (signed_areas(pts, tri) > 0).all()
    # the triangles tile the convex hull: their areas add up to the hull's
    from scipy.spatial import ConvexHull
    assert np.isclose(signed_areas(pts, tri).sum() / 2, ConvexHull(pts).volume)


def test_triangle_affines_map_vertices_exactly():
    pts = grid_points()
    tri = triangulate(pts)
    A = np.array([[1.3, 0.2], [-0.1, 0.9]])
    dst = pts @ A.T + [5, -2]
    M = triangle_affines(pts, dst, tri)
    for t, (i, j, k) in enumerate(tri):
        for v in (i, j, k):
            np.testing.assert_allclose(M[t] @ np.r_[pts[v], 1], dst[v], atol=1e-9)
    # a global affine gives the same map for every triangle
    np.testing.assert_allclose(M, np.broadcast_to(np.c_[A, [5, -2]], M.shape), atol=1e-9)


def test_rasterise_covers_the_mesh_once():
    pts = grid_points()
    tri = triangulate(pts)
    ids = rasterise(pts, tri, (80, 100))
    inside = ids < len(tri)
    assert abs(inside.sum() - signed_areas(pts, tri).sum() / 2) < 0.05 * inside.sum()
    assert set(np.unique(ids[inside])) == set(range(len(tri)))


def test_warp_by_a_translation_moves_the_image():
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 255, (80, 100)).astype(np.float32)
    pts = grid_points()
    tri = triangulate(pts)
    out, mask = warp_mesh(img, pts, pts + [3, 2], tri, (80, 100))
    ys, xs = np.nonzero(mask)
    keep = (ys >= 2) & (xs >= 3)
    np.testing.assert_allclose(out[ys[keep], xs[keep]], img[ys[keep] - 2, xs[keep] - 3], atol=1e-3)
