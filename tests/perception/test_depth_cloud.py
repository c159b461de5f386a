import numpy as np
import pytest

from perception.camera import Intrinsics
from perception.depth import cloud_to_depth, depth_to_cloud, pixel_rays, project_points
from perception.errors import DepthImageError

K = Intrinsics(500.0, 510.0, 159.5, 119.5, 320, 240)


def _random_depth(rng):
    d = rng.uniform(0.3, 2.0, K.shape).astype(np.float32)
    d[rng.random(K.shape) < 0.2] = 0.0
    return d


def test_rays_go_through_pixel_centres_opencv_convention():
    r = pixel_rays(K)
    assert r.shape == (240, 320, 3)
    assert r[0, 0, 0] == pytest.approx(-159.5 / 500.0) and r[0, 0, 1] == pytest.approx(-119.5 / 510.0)
    # with cx = (W - 1) / 2 the optical axis passes exactly between the two middle columns
    assert r[0, 159, 0] == pytest.approx(-r[0, 160, 0])
    assert not r.flags.writeable


def test_depth_cloud_depth_round_trip_is_exact():
    rng = np.random.default_rng(0)
    d = _random_depth(rng)
    pts = depth_to_cloud(d, K)
    assert pts.shape == ((d > 0).sum(), 3) and pts.dtype == np.float64
    back = cloud_to_depth(pts, K)
    np.testing.assert_allclose(back, d, rtol=1e-6, atol=0)


def test_organised_matches_unorganised_with_nan_holes():
    rng = np.random.default_rng(1)
    d = _random_depth(rng)
    org = depth_to_cloud(d, K, organized=True)
    assert org.shape == (240, 320, 3)
    assert np.all(np.isnan(org[d == 0])) and np.all(np.isfinite(org[d > 0]))
    np.testing.assert_array_equal(org[d > 0], depth_to_cloud(d, K))
    np.testing.assert_allclose(org[d > 0][:, 2], d[d > 0], rtol=1e-7)


def test_projection_lands_on_integer_pixels():
    rng = np.random.default_rng(2)
    d = _random_depth(rng)
    uv, _ = project_points(depth_to_cloud(d, K), K)
    v, u = np.nonzero(d > 0)
    np.testing.assert_allclose(uv[:, 0], u, atol=1e-6)
    np.testing.assert_allclose(uv[:, 1], v, atol=1e-6)


def test_transform_to_another_frame():
    rng = np.random.default_rng(3)
    d = _random_depth(rng)
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    T[:3, 3] = [0.1, 0.2, 0.3]
    a = depth_to_cloud(d, K)
    b = depth_to_cloud(d, K, T_frame_camera=T)
    np.testing.assert_allclose(b, a @ T[:3, :3].T + T[:3, 3])


def test_nearest_point_wins_a_pixel():
    p = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.5], [0.0, 0.0, 2.0]])
    d = cloud_to_depth(p, Intrinsics(500, 500, 2.0, 2.0, 5, 5))
    assert d[2, 2] == pytest.approx(0.5) and (d > 0).sum() == 1


def test_bad_inputs_are_rejected():
    with pytest.raises(DepthImageError, match="shape"):
        depth_to_cloud(np.zeros((10, 10), np.float32), K)
    with pytest.raises(DepthImageError, match="metres"):
        depth_to_cloud(np.zeros(K.shape, np.uint16), K)


def test_depth_edges_are_both_sides_of_a_jump_and_the_ring_round_a_hole():
    from perception.depth import depth_edges, drop_depth_edges

    depth = np.full((40, 50), 1.0, np.float32)
    depth[10:20, 20:30] = 0.8  # a square 20 cm before a wall
    depth[35, 10] = 0.0  # one pixel without a return
    rim = np.zeros(depth.shape, bool)
    rim[9:21, 19:31] = True
    rim[11:19, 21:29] = False  # one pixel in and one out of the square's border
    ring = np.zeros(depth.shape, bool)
    ring[34:37, 9:12] = True
    ring[35, 10] = False  # the hole itself has no point to drop
    np.testing.assert_array_equal(depth_edges(depth), rim | ring)  # the image's own border is no edge
    # a 20 % jump is no edge at rel_jump 0.5: only the hole's ring is
    np.testing.assert_array_equal(depth_edges(depth, rel_jump=0.5), ring)
    dropped = drop_depth_edges(depth)
    assert not dropped[rim | ring].any() and (dropped[~(rim | ring)] == depth[~(rim | ring)]).all()
    assert depth[10, 20] == np.float32(0.8)  # the input is left as it was
    with pytest.raises(ValueError, match="rel_jump"):
        depth_edges(depth, rel_jump=0.0)
    with pytest.raises(ValueError, match="2-D"):
        depth_edges(depth[None])
