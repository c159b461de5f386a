"""Seen-through tests on a known layout: a camera at the origin looking down +z at a wall (points or depth image)."""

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


def _depth_frames(wall_z, T_frame_camera=None, hole=False):
    """One view of a wall across the whole image (or of nothing: ``hole``), as (depth, intrinsics, T_frame_camera)."""
    from perception.camera import Intrinsics

    k = Intrinsics.preset("kinect")
    depth = np.full((k.height, k.width), 0.0 if hole else wall_z, np.float32)  # 0: no return
    return [(depth, k, np.eye(4) if T_frame_camera is None else T_frame_camera)]


def test_depth_images_see_through_a_surface_in_front_of_the_wall_see_one_on_it_and_not_one_behind():
    from perception.visibility import depth_evidence

    for z, field in ((0.5, "seen_through"), (1.0, "seen_at"), (1.4, "hidden")):
        pts, n = _patch(z)
        ev = depth_evidence(pts, n, _depth_frames(1.0), depth_margin_m=0.02)
        assert getattr(ev, field) == len(pts), (z, ev)
        assert ev.seen_through + ev.seen_at + ev.hidden == len(pts)


def test_depth_images_follow_the_camera_pose():
    from perception.visibility import depth_evidence

    T = np.eye(4)
    T[:3, 3] = [0.3, -0.2, 0.1]  # the camera moved: the wall 1 m in front of it, the patch 0.5 m
    pts, n = _patch(0.5)
    ev = depth_evidence(pts + T[:3, 3], n, _depth_frames(1.0, T), depth_margin_m=0.02)
    assert ev.seen_through == len(pts)
    ev = depth_evidence(pts + T[:3, 3], n, _depth_frames(0.51, T), depth_margin_m=0.02)
    assert ev.seen_at == len(pts)  # the returns 1 cm beyond the patch: within the margin


def test_depth_images_say_nothing_of_back_faces_grazing_samples_pixels_without_return_or_outside_the_image():
    from perception.visibility import depth_evidence

    pts, n = _patch(0.5, facing=+1.0)
    assert depth_evidence(pts, n, _depth_frames(1.0), depth_margin_m=0.02).decided == 0
    pts, n = _patch(0.5)
    grazing = np.tile([0.0, 0.95, -0.31], (len(pts), 1))  # 72 degrees off the ray: below min_facing 0.5
    assert depth_evidence(pts, grazing, _depth_frames(1.0), depth_margin_m=0.02, min_facing=0.5).decided == 0
    ev = depth_evidence(pts, n, _depth_frames(1.0, hole=True), depth_margin_m=0.02)
    assert ev.decided == 0 and ev.hidden == 0
    ev = depth_evidence(pts + np.array([2.0, 0, 0]), n, _depth_frames(1.0), depth_margin_m=0.02)  # beside the image
    assert ev.decided == 0 and ev.hidden == 0
