"""Plane removal: a table stays a plane, a fat pipe's top (a coplanar-looking strip) does not."""

import numpy as np

from perception.planes import _convexity, remove_planes

CELL = 0.012  # the coarse grid planes are found on


def _grid(xs, ys):
    X, Y = np.meshgrid(xs, ys)
    return X.ravel(), Y.ravel()


def _table():
    """A 40 x 40 cm table at z = 0, normals up."""
    x, y = _grid(np.arange(-0.2, 0.2, CELL), np.arange(-0.2, 0.2, CELL))
    return np.column_stack([x, y, np.zeros_like(x)]), np.tile([0.0, 0.0, 1.0], (len(x), 1))


def _pipe_top(radius, half_angle_deg, length, z0):
    """The top strip (within ``half_angle_deg`` of straight up) of a pipe along x, its exact normals."""
    phi = np.radians(np.arange(-half_angle_deg, half_angle_deg + 1e-9, np.degrees(CELL / radius)))
    x, p = _grid(np.arange(0.3, 0.3 + length, CELL), phi)
    n = np.column_stack([np.zeros_like(x), np.sin(p), np.cos(p)])
    return np.column_stack([x, radius * np.sin(p), z0 + radius * (np.cos(p) - 1)]), n


def test_convexity_is_zero_on_a_plane_and_half_the_inverse_radius_on_a_cylinder():
    pts, nrm = _table()
    rays = np.tile([0.0, 0.0, -1.0], (len(pts), 1))  # a sensor above
    assert abs(_convexity(pts, nrm, rays, np.array([0.0, 0, 1]), 1.5 * CELL)) < 1e-9
    r = 0.04
    pts, nrm = _pipe_top(r, 60, 0.3, 0.1)
    k = _convexity(pts, nrm, np.tile([0.0, 0.0, -1.0], (len(pts), 1)), np.array([0.0, 0, 1]), 1.5 * CELL)
    assert abs(k - 1 / (2 * r)) < 0.25 / (2 * r)  # the pairs' mix of directions: within 25 %
    # seen from below, the same strip is concave
    k = _convexity(pts, -nrm, np.tile([0.0, 0.0, 1.0], (len(pts), 1)), np.array([0.0, 0, 1]), 1.5 * CELL)
    assert k < 0


def test_a_fat_pipe_top_is_not_taken_as_a_plane():
    """A 4.5 cm pipe's top strip within the 20-degree normal check and a 5 mm band holds ~100 cells
    along 40 cm: enough for a plane of 100 inliers; its convexity (about 1/(2r) = 11 /m) rejects it, the
    table's (0) does not."""
    table, tn = _table()
    top, topn = _pipe_top(0.045, 20, 0.4, 0.2)
    pts, nrm = np.vstack([table, top]), np.vstack([tn, topn])
    rays = pts - [0.0, 0.0, 1.0]
    rays /= np.linalg.norm(rays, axis=1)[:, None]
    kw = dict(distance_m=0.005, normal_angle_deg=20, min_inliers=100, max_planes=4, hypotheses=200, sample_size=1500)
    kw["connect_m"] = 1.5 * CELL
    planes, labels = remove_planes(pts, nrm, rng=np.random.default_rng(0), **kw)
    assert len(planes) == 2  # without the check: the table and the pipe's top
    planes, labels = remove_planes(pts, nrm, rng=np.random.default_rng(0), rays=rays, max_convexity_per_m=3.0, **kw)
    assert len(planes) == 1 and abs(planes[0].normal[2]) > 0.999 and abs(planes[0].d) < 1e-6
    assert (labels[len(table) :] == -1).all()  # the pipe's points stay for the clusters
