import numpy as np
import pytest

from perception.camera import Intrinsics
from perception.depth import depth_to_cloud
from perception.sim.camera_sim import SimulatedCamera
from perception.sim.noise import NoiseConfig, depth_sigma_m
from perception.sim.render import DepthRenderer
from perception.sim.scene import NamedMesh, SceneConfig, generate_scene

K = Intrinsics.preset("xtion")


def _quad(size_m: float, z: float, label: int, T=None) -> NamedMesh:
    """A square facing the camera (normal -z) at depth z in the camera frame (T maps it elsewhere)."""
    h = size_m / 2
    v = np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]], dtype=np.float64)
    if T is not None:
        v = v @ T[:3, :3].T + T[:3, 3]
    return NamedMesh(f"quad{label}", label, v, np.array([[0, 1, 2], [0, 2, 3]]))


def test_fronto_parallel_plane_renders_its_distance_exactly():
    r = DepthRenderer([_quad(10.0, 1.0, 7)], K).render(np.eye(4))
    assert r.depth.dtype == np.float32 and r.depth.shape == (480, 640)
    assert np.all(r.labels == 7)
    np.testing.assert_allclose(r.depth, 1.0, atol=1e-6)
    np.testing.assert_allclose(r.incidence_rad()[240, 320], 0.0, atol=2e-3)


def test_tilted_plane_matches_the_pixel_centre_rays():
    """Depth of plane n.p = d along each pixel's ray (u - cx)/fx: checks the pixel convention."""
    a = np.radians(35)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [0, 0, 1.2]
    r = DepthRenderer([_quad(10.0, 0.0, 1, T)], K).render(np.eye(4))
    n = R[:, 2]
    u, v = np.meshgrid((np.arange(640) - K.cx) / K.fx, (np.arange(480) - K.cy) / K.fy)
    expected = (n @ T[:3, 3]) / (n[0] * u + n[1] * v + n[2])
    np.testing.assert_allclose(r.depth, expected, rtol=2e-6)
    # back-projected points lie on the plane
    pts = depth_to_cloud(r.depth, K)
    np.testing.assert_allclose(pts @ n - n @ T[:3, 3], 0.0, atol=5e-6)
    np.testing.assert_allclose(np.nanmedian(r.incidence_rad()), a, atol=0.15)


def test_projector_shadow_is_on_the_far_side_with_the_right_width():
    z1, z2, b = 0.6, 1.0, 0.075
    near = NamedMesh(
        "bar",
        2,
        np.array([[-0.02, -0.3, z1], [0.02, -0.3, z1], [0.02, 0.3, z1], [-0.02, 0.3, z1]]),
        np.array([[0, 1, 2], [0, 2, 3]]),
    )
    scene = [_quad(10.0, z2, 1), near]
    lit = DepthRenderer(scene, K, baseline_m=0.0).render(np.eye(4))
    shadowed = DepthRenderer(scene, K, baseline_m=b).render(np.eye(4))
    row = 240
    lost = (lit.depth[row] > 0) & (shadowed.depth[row] == 0)
    cols = np.flatnonzero(lost)
    bar_cols = np.flatnonzero(lit.labels[row] == 2)
    # the projector sits at +x: the shadow falls on the background just left (-x) of the bar
    assert cols.max() < bar_cols.min()
    width_px = K.fx * b * (1 / z1 - 1 / z2)
    assert abs(len(cols) - width_px) <= 2
    assert np.all(shadowed.labels[row, cols] == 0)


def test_plane_at_known_distance_renders_within_the_noise():
    """A noisy frame of a plane at 1 m: unbiased, and within the model's spread."""
    cfg = NoiseConfig(model="blensor", sigma_px=0.19)
    cam = SimulatedCamera([_quad(10.0, 1.0, 1)], np.eye(4), lambda: np.eye(4), noise=cfg, seed=3)
    d = cam.capture().depth
    sigma = float(depth_sigma_m(1.0, cfg))
    err = d[d > 0].astype(np.float64) - 1.0
    assert (d > 0).mean() > 0.999
    assert abs(err.mean()) < 5 * sigma / np.sqrt(err.size) + 2e-4  # + the 1/Z bias of disparity noise
    assert np.abs(err).max() < 6 * sigma


def test_scene_render_labels_every_object():
    scene = generate_scene(SceneConfig(n_objects=4), seed=5)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    T[:3, 3] = scene.box_center_base + np.array([0, 0, 0.5])
    cam = SimulatedCamera(scene, np.eye(4), lambda: T, noise=NoiseConfig(model="none"))
    f = cam.capture()
    labels = cam.last_truth.render.labels
    seen = set(np.unique(labels[f.depth > 0]))
    assert {1, 2} <= seen and all(scene.label_of(i) in seen for i in range(4))
    # the label image and the truth agree: object pixels back-project onto that object's cylinders
    pts = depth_to_cloud(np.where(labels == scene.label_of(0), f.depth, 0), K, T_frame_camera=T)
    cyl = scene.objects[0].model.cylinders_in(scene.objects[0].T_base_object)
    dist = np.full(len(pts), np.inf)
    for c in cyl:
        d = pts - c.center
        along = d @ c.axis
        radial = np.linalg.norm(d - np.outer(along, c.axis), axis=1)
        on_side = np.abs(radial - c.radius_m)
        on_cap = np.where(radial <= c.radius_m, np.abs(np.abs(along) - c.length_m / 2), np.inf)
        dist = np.minimum(dist, np.where(np.abs(along) <= c.length_m / 2 + 1e-4, np.minimum(on_side, on_cap), np.inf))
    assert np.percentile(dist, 99) < 5e-4  # mesh facets: < 0.05 mm; float32 rays


def test_rendering_some_pixels_gives_what_the_whole_image_has_there():
    """Projector shadows included: the pixel rays are the image's, cast alone."""
    scene = generate_scene(SceneConfig(n_objects=4), seed=5)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = scene.box_center_base + np.array([0.05, 0, 0.5])
    renderer = DepthRenderer(scene.meshes(), K, baseline_m=0.075)
    whole = renderer.render(T)
    rng = np.random.default_rng(0)
    u, v = rng.integers(0, K.width, 5000), rng.integers(0, K.height, 5000)
    depth, labels = renderer.render_pixels(T, u, v)
    assert (whole.depth[v, u] == 0).any() and (whole.depth[v, u] > 0).any()
    np.testing.assert_array_equal(depth, whole.depth[v, u])
    np.testing.assert_array_equal(labels, whole.labels[v, u])


@pytest.mark.parametrize("seed", [0, 1])
def test_capture_is_reproducible(seed):
    scene = [_quad(10.0, 1.0, 1)]
    a = SimulatedCamera(scene, np.eye(4), lambda: np.eye(4), seed=seed).capture().depth
    b = SimulatedCamera(scene, np.eye(4), lambda: np.eye(4), seed=seed).capture().depth
    c = SimulatedCamera(scene, np.eye(4), lambda: np.eye(4), seed=seed + 10).capture().depth
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_camera_renders_through_the_true_hand_eye():
    """Moving the flange and the hand-eye so the camera stays put gives the same image."""
    scene = generate_scene(SceneConfig(n_objects=2), seed=1)
    T_cam = np.eye(4)
    T_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T_cam[:3, 3] = scene.box_center_base + np.array([0.02, 0.01, 0.45])
    X = np.eye(4)
    X[:3, 3] = [0.05, 0.0, 0.03]
    a = SimulatedCamera(scene, X, lambda: T_cam @ np.linalg.inv(X), noise=NoiseConfig(model="none")).capture()
    b = SimulatedCamera(scene, np.eye(4), lambda: T_cam, noise=NoiseConfig(model="none")).capture()
    np.testing.assert_allclose(a.depth, b.depth, atol=1e-5)
