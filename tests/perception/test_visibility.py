"""Seen-through tests on a known layout: a camera at the origin looking down +z at a wall."""

import numpy as np

from perception.visibility import ray_evidence

VOXEL_M = 0.004


def _wall(z_m: float, half_m: float = 0.3) -> np.ndarray:
    g = np.arange(-half_m, half_m, VOXEL_M)
    X, Y = np.meshgrid(g, g)
    return np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z_m)])


def _patch(z_m: float, facing: float = -1.0):
    """A 4 x 4 cm patch of surface points at depth ``z_m``, normals toward (-1) or away from (+1) the camera."""
    g = np.arange(-0.02, 0.02, 0.01)
    X, Y = np.meshgrid(g, g)
    pts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z_m)])
    return pts, np.tile([0.0, 0.0, facing], (len(pts), 1))


def _evidence(pts, normals, wall_z):
    views = [(np.zeros(3), _wall(wall_z))]
    return ray_evidence(pts, normals, views, ray_radius_m=1.5 * VOXEL_M, depth_margin_m=0.02)


def test_a_surface_in_front_of_the_seen_wall_is_seen_through():
    pts, n = _patch(0.5)
    ev = _evidence(pts, n, 1.0)
    assert ev.seen_through == len(pts) and ev.free_fraction == 1.0


def test_a_surface_on_the_wall_is_seen_and_one_behind_it_is_hidden():
    pts, n = _patch(1.0)
    ev = _evidence(pts, n, 1.0)
    assert ev.seen_at == len(pts) and ev.free_fraction == 0.0
    pts, n = _patch(1.4)
    ev = _evidence(pts, n, 1.0)
    assert ev.hidden == len(pts) and ev.decided == 0


def test_back_faces_and_rays_without_return_say_nothing():
    pts, n = _patch(0.5, facing=+1.0)
    assert _evidence(pts, n, 1.0).decided == 0
    pts, n = _patch(0.5)
    far = pts + np.array([2.0, 0, 0])  # outside the wall's extent: no return along those rays
    ev = _evidence(far, n, 1.0)
    assert ev.decided == 0 and ev.hidden == 0


def test_a_fused_cloud_is_split_into_the_voxels_each_sensor_saw():
    from perception.visibility import views_of_cloud

    voxels = np.arange(12.0).reshape(4, 3)
    voxel_of_input = np.array([0, 1, 1, -1, 2, 3, 1])  # voxel 1 seen from both, one input point non-finite
    a, b = np.array([0.0, 0, 1]), np.array([0.5, 0, 1])
    viewpoint = np.array([a, a, a, a, b, b, b])
    views = views_of_cloud(voxels, voxel_of_input, viewpoint)
    got = {tuple(o): {int(p[0]) // 3 for p in pts} for o, pts in views}
    assert got == {tuple(a): {0, 1}, tuple(b): {1, 2, 3}}
    assert len(views_of_cloud(voxels, voxel_of_input, a)) == 1  # one sensor: every voxel
