"""Tests of triangulation, rasterisation and piecewise-affine warps."""

import numpy as np

from replicate.mesh import pixel_maps, rasterise, signed_areas, triangle_affines, triangulate, warp_mesh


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


def test_pixel_maps_are_each_pixels_affine_map_whatever_the_mesh_size():
    """The table look-up of small meshes and np.take of large ones give the same maps: each
    pixel's (c0 x + c1 y) + c2 in float32, and far outside any image off the mesh."""
    pts = grid_points()
    tri = triangulate(pts)
    ids = rasterise(pts, tri, (40, 50), origin=(30, 20))
    affines = triangle_affines(pts, pts * 1.7 + [4, -3], tri)
    # the same triangles among 300: the extra ones cover no pixel
    padded = np.concatenate([affines, np.random.default_rng(2).normal(size=(300 - len(tri), 2, 3))])
    big_ids = np.where(ids == len(tri), 300, ids).astype(np.int16)
    small, large = pixel_maps(ids, affines, origin=(30, 20)), pixel_maps(big_ids, padded, origin=(30, 20))
    c = np.concatenate([affines.reshape(-1, 6), [[0, 0, -1e5, 0, 0, -1e5]]]).astype(np.float32)[ids]
    y, x = np.mgrid[20:60, 30:80].astype(np.float32)
    for k, (a, b) in enumerate(zip(small, large)):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c[..., 3 * k] * x + c[..., 3 * k + 1] * y + c[..., 3 * k + 2])
    assert (small[0][ids == len(tri)] < -1e4).all()
