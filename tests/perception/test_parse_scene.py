"""parse_scene end to end: planes kept, cylinders found, graphs, JSON schema; detect() on a rendered T."""

import json

import numpy as np
import pytest
from parse_synth import view_cylinder, view_plane

from perception.errors import CloudError
from perception.parse import parse_scene
from perception.parse_config import ParseConfig


def _angle_deg(a, b):
    return float(np.degrees(np.arccos(np.clip(abs(float(np.dot(a, b))), 0, 1))))


@pytest.fixture(scope="module")
def table_scene():
    """A camera 0.8 m above a table (z = 0.8 in the camera frame) with two pipes lying on it."""
    rng = np.random.default_rng(0)
    table = view_plane([0, 0, -1.0], 0.8, 0.3, 0.001, rng)
    a1 = np.array([1.0, 0.3, 0])
    a1 /= np.linalg.norm(a1)
    p1, _ = view_cylinder([0.0, -0.08, 0.8 - 0.02], a1, 0.02, 0.25, 0.001, rng)
    p2, _ = view_cylinder([0.02, 0.12, 0.8 - 0.035], [0.2, -1.0, 0], 0.035, 0.18, 0.001, rng)
    # the table behind the pipes is hidden: keep only table points not behind a pipe (roughly)
    pts = np.vstack([table, p1, p2])
    return pts, [(0.02, a1), (0.035, np.array([0.2, -1.0, 0]) / np.linalg.norm([0.2, -1.0, 0]))]


def test_table_and_both_pipes_are_found(table_scene):
    pts, truth = table_scene
    sm = parse_scene(pts, viewpoint=np.zeros(3))
    assert len(sm.planes) >= 1
    assert _angle_deg(sm.planes[0].normal, [0, 0, 1]) < 1.0 and abs(abs(sm.planes[0].d) - 0.8) < 0.003
    assert len(sm.cylinders) == 2
    for r, a in truth:
        best = min(sm.cylinders, key=lambda c: abs(c.radius_m - r))
        assert abs(best.radius_m - r) < 0.001
        assert _angle_deg(best.axis, a) < 0.5
    assert set(sm.timings_s) >= {"voxel", "planes", "normals", "clusters", "cylinders", "graph", "total"}


def test_points_beyond_the_working_range_are_left_out(table_scene):
    pts, _ = table_scene
    rng = np.random.default_rng(1)
    far_pipe, _ = view_cylinder([0.0, 0.0, 2.2], [1.0, 0.0, 0.0], 0.03, 0.3, 0.001, rng)  # 2.2 m away
    cloud = np.vstack([pts, far_pipe])
    sm = parse_scene(cloud, viewpoint=np.zeros(3))
    assert len(sm.cylinders) == 2 and np.all(sm.voxel_of_input[len(pts) :] == -1)
    kept = parse_scene(cloud, ParseConfig(voxel={"max_range_m": None}), viewpoint=np.zeros(3))
    assert len(kept.cylinders) == 3  # the far pipe too, when asked (0.03 m within 1 mm)
    assert min(abs(c.radius_m - 0.03) for c in kept.cylinders) < 0.001


def test_json_has_exactly_the_documented_schema(table_scene):
    pts, _ = table_scene
    doc = json.loads(json.dumps(parse_scene(pts, viewpoint=np.zeros(3)).to_json()))
    assert set(doc) == {"planes", "cylinders", "objects", "detections", "timings_s"}
    assert set(doc["planes"][0]) == {"normal", "d", "inliers"}
    assert set(doc["cylinders"][0]) == {"id", "object", "center", "axis", "radius_m", "length_m", "inliers"}
    assert set(doc["objects"][0]) == {"id", "points", "cylinders", "edges"}
    assert "total" in doc["timings_s"]
    ids = {c["id"] for c in doc["cylinders"]}
    for o in doc["objects"]:
        for i, j, d in o["edges"]:
            assert i in ids and j in ids and d >= 0


def test_same_seed_same_scene_model(table_scene):
    pts, _ = table_scene
    a = parse_scene(pts, ParseConfig(seed=3), viewpoint=np.zeros(3)).to_json()
    b = parse_scene(pts, ParseConfig(seed=3), viewpoint=np.zeros(3)).to_json()
    a.pop("timings_s"), b.pop("timings_s")
    assert a == b


def test_bad_inputs_raise_perception_errors():
    with pytest.raises(CloudError):
        parse_scene(np.zeros((10, 2)))
    with pytest.raises(CloudError):
        parse_scene(np.zeros((10, 3)), viewpoint=np.zeros((5, 3)))
    with pytest.raises(ValueError):
        ParseConfig(cylinders={"radius_min_m": 0.05, "radius_max_m": 0.01})


@pytest.mark.parametrize("viewpoint", [None, np.zeros(3)])
def test_a_cloud_with_no_point_left_is_an_empty_scene(viewpoint):
    far = np.full((5, 3), 3.0)  # beyond the 1.5 m range of a viewpoint at the origin
    for points in (np.zeros((0, 3)), np.full((5, 3), np.nan), far):
        sm = parse_scene(points, viewpoint=viewpoint)
        assert not sm.planes and not sm.cylinders and not sm.objects
        assert len(sm.voxel_of_input) == len(points)


@pytest.mark.slow
def test_pipes_touching_are_two_objects_and_a_tees_parts_one():
    """Touching pipes fall into one cluster (measured: one object of both before cylinders that
    do not meet were told apart); the parts of a T meet at its junction, and are of one size."""
    rng = np.random.default_rng(0)
    r = 0.02
    table = view_plane([0, 0, -1.0], 0.8, 0.3, 0.001, rng)
    left, _ = view_cylinder([0.0, -r, 0.8 - r], [1.0, 0, 0], r, 0.25, 0.001, rng)
    right, _ = view_cylinder([0.0, r, 0.8 - r], [1.0, 0, 0], r, 0.25, 0.001, rng)
    sm = parse_scene(np.vstack([table, left, right]), viewpoint=np.zeros(3))
    assert len(sm.cylinders) == 2
    a, b = sm.cylinders
    assert a.object != b.object
    for c in sm.cylinders:  # each object's points are its pipe's: its side of where they touch (a voxel's 4 mm)
        y = sm.points[sm.point_object == c.object, 1] * np.sign(c.center[1])
        assert len(y) >= c.inliers and y.min() > -0.004

    run, _ = view_cylinder([0.0, 0.0, 0.8 - r], [1.0, 0, 0], r, 0.25, 0.001, rng)
    branch, _ = view_cylinder([0.0, r + 0.05, 0.8 - r], [0, 1.0, 0], r, 0.1, 0.001, rng)
    sm = parse_scene(np.vstack([table, run, branch]), viewpoint=np.zeros(3))
    assert len(sm.cylinders) == 2 and len({c.object for c in sm.cylinders}) == 1

    # a thinner pipe whose end lies against the pipe's side meets it like a branch, but is not a part of it
    thin, _ = view_cylinder([0.0, r + 0.05, 0.8 - 0.012], [0, 1.0, 0], 0.012, 0.1, 0.001, rng)
    sm = parse_scene(np.vstack([table, run, thin]), viewpoint=np.zeros(3))
    assert sorted(round(c.radius_m, 3) for c in sm.cylinders) == [0.012, 0.02]
    assert len({c.object for c in sm.cylinders}) == 2


_TOPS_AS_A_PLANE = pytest.mark.xfail(
    strict=True,
    reason="known: the tops of two touching pipes of one size pass as a plane (their coarse normals' "
    "convexity 2.9 per m, 3.0 refused; the table and box planes reach 1.8) and the flanks left are too narrow",
)


@pytest.mark.parametrize(
    ("seed", "gap_m"),
    [
        pytest.param(seed, gap, marks=_TOPS_AS_A_PLANE if (seed, gap) == (1, 0.0) else ())
        for seed in range(4)
        for gap in (0.0, 0.002, 0.005)
    ],
)
def test_pipes_side_by_side_are_both_found(seed, gap_m):
    """A cylinder laid across the tops of two pipes side by side (r 49 mm, 40 degrees of arc)
    can outscore each pipe; it fails the arc check, and the pipes must still be found (measured
    before the next best hypotheses were tried: one or both pipes lost on 5 of these 12 clouds)."""
    rng = np.random.default_rng(seed)
    r = 0.02
    table = view_plane([0, 0, -1.0], 0.8, 0.3, 0.001, rng)
    pipes = [
        view_cylinder([0.0, side * (r + gap_m / 2), 0.8 - r], [1.0, 0, 0], r, 0.25, 0.001, rng)[0] for side in (-1, 1)
    ]
    sm = parse_scene(np.vstack([table, *pipes]), viewpoint=np.zeros(3))
    assert len(sm.cylinders) == 2
    for side in (-1, 1):
        c = min(sm.cylinders, key=lambda c: abs(c.center[1] - side * (r + gap_m / 2)))
        assert abs(c.radius_m - r) < 0.001 and _angle_deg(c.axis, [1.0, 0, 0]) < 1.0
        assert abs(c.center[1] - side * (r + gap_m / 2)) < 0.002


def test_rendered_tee_is_detected_at_its_pose():
    from perception.camera import Intrinsics
    from perception.depth import depth_to_cloud
    from perception.sim.pipes import elbow_pipe, straight_pipe, tee_pipe
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import SceneConfig, generate_scene
    from perception.templates import detect, template_from_model
    from perception.views import look_at

    tee = tee_pipe(radius_m=0.025, length_m=0.22, branch_length_m=0.11)
    cfg = SceneConfig(box_inner_m=(0.5, 0.4, 0.14))
    scene = generate_scene(cfg, seed=4, models=[tee, straight_pipe(0.025, 0.2), elbow_pipe(0.025, 0.11)])
    intr = Intrinsics.preset("kinect")
    renderer = DepthRenderer(scene.meshes(), intr)
    pts, origins = [], []
    for eye in ([0.2, 0.3, 0.7], [0.6, -0.3, 0.7]):
        T = look_at(np.array(eye), scene.box_center_base)
        p = depth_to_cloud(renderer.render(T).depth, intr, T_frame_camera=T)
        pts.append(p)
        origins.append(np.broadcast_to(T[:3, 3], p.shape))
    sm = parse_scene(np.vstack(pts), viewpoint=np.vstack(origins))
    template = template_from_model(tee, cache_dir=False)
    dets = detect(template, sm)
    assert len(dets) == 1  # on the T, not on the straight pipe or the elbow
    T_true = scene.objects[0].T_base_object
    errs = []
    # the T is the same after a half turn about its branch: either pose is right
    for Tt in (T_true, T_true @ np.diag([-1.0, 1.0, -1.0, 1.0])):
        for T in [dets[0].pose, *dets[0].symmetric_poses]:
            dr = np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ Tt[:3, :3]) - 1) / 2, -1, 1)))
            errs.append((np.linalg.norm(T[:3, 3] - Tt[:3, 3]), dr))
    dt, dr = min(errs, key=lambda e: e[0] + e[1] / 1000)
    assert dt < 0.005 and dr < 3.0


def test_cylinders_need_more_inliers_on_a_noisier_cloud():
    """The inliers a cylinder needs grow with the inlier band (noise_sigmas x noise over the
    floor distance_m): a short pipe with 148 inliers at 0.5 mm noise stands, one with 266 at
    5 mm noise (band 13 mm, 2.7 x the floor: 110 -> ~290 needed) does not."""
    cfg = ParseConfig(cylinders={"min_inliers": 110})
    found = []
    for sigma in (0.001, 0.008):
        rng = np.random.default_rng(0)
        table = view_plane([0, 0, -1.0], 0.8, 0.3, sigma, rng)
        pipe, _ = view_cylinder([0.0, 0.0, 0.78], [1.0, 0.3, 0], 0.02, 0.03, sigma, rng)
        found.append(parse_scene(np.vstack([table, pipe]), cfg, viewpoint=np.zeros(3)).cylinders)
    assert len(found[0]) == 1 and abs(found[0][0].radius_m - 0.02) < 0.001
    assert found[1] == ()
    # the default (80 at the floor) keeps the noisy one: ~210 needed
    rng = np.random.default_rng(0)
    table = view_plane([0, 0, -1.0], 0.8, 0.3, 0.008, rng)
    pipe, _ = view_cylinder([0.0, 0.0, 0.78], [1.0, 0.3, 0], 0.02, 0.03, 0.008, rng)
    assert len(parse_scene(np.vstack([table, pipe]), viewpoint=np.zeros(3)).cylinders) == 1


@pytest.fixture(scope="module")
def rendered_elbow():
    """An elbow (r = 3 cm, arms 12 cm) in a box, two noise-free views 0.8 m away, and its truth."""
    from perception.camera import Intrinsics
    from perception.sim.pipes import elbow_pipe
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import SceneConfig, generate_scene
    from perception.views import look_at

    scene = generate_scene(SceneConfig(box_inner_m=(0.5, 0.4, 0.14)), seed=0, models=[elbow_pipe(0.03, 0.12)])
    intr = Intrinsics.preset("kinect")
    renderer = DepthRenderer(scene.meshes(), intr)
    depths = []
    for eye in ([0.3, 0.3, 0.8], [0.5, -0.3, 0.8]):
        T = look_at(np.array(eye), scene.box_center_base)
        depths.append((T, renderer.render(T).depth))
    return intr, depths, scene.objects[0].model.cylinders_in(scene.objects[0].T_base_object)


def _parse_views(intr, depths, sigma_px, config=None):
    from perception.depth import depth_to_cloud
    from perception.sim.noise import NoiseConfig, apply_noise

    rng = np.random.default_rng(0)
    pts, origins = [], []
    for T, depth in depths:
        d = depth if sigma_px == 0 else apply_noise(depth, NoiseConfig(model="blensor", sigma_px=sigma_px), rng)
        p = depth_to_cloud(d, intr, T_frame_camera=T)
        pts.append(p)
        origins.append(np.broadcast_to(T[:3, 3], p.shape))
    return parse_scene(np.vstack(pts), config, viewpoint=np.vstack(origins))


@pytest.mark.parametrize(("sigma_px", "tol_deg"), [(0.0, 0.1), (0.19, 1.0)])
def test_elbow_arms_do_not_lean_toward_each_other(rendered_elbow, sigma_px, tol_deg):
    """Each arm's fit takes in the other arm's wall and end cap at the bend; refitted without the
    points inside the other arm's volume it does not lean (measured without the refit: 0.37 and
    0.72 degrees noise-free, 1.7 and 1.6 at 0.19 px; with it 0.004 / 0.001 and 0.44 / 0.34)."""
    intr, depths, truth = rendered_elbow
    sm = _parse_views(intr, depths, sigma_px)
    assert len(sm.cylinders) == 2
    for t in truth:
        err = min(_angle_deg(c.axis, t.axis) for c in sm.cylinders)
        assert err < tol_deg
        best = min(sm.cylinders, key=lambda c: _angle_deg(c.axis, t.axis))
        assert abs(best.radius_m - t.radius_m) < 0.001


@pytest.mark.slow
def test_rendered_pipes_of_one_size_side_by_side_are_each_found():
    """Three 20 mm pipes 3 mm apart on the box floor, two Kinect views at Blensor 0.19 px: a
    60 mm cylinder laid over the tops of two of them took both (measured) until fits bending
    faster than their radius were refused. Each is found, radius within 1 mm, axis within 2 deg."""
    from perception.camera import Intrinsics
    from perception.depth import depth_to_cloud
    from perception.sim.noise import NoiseConfig, apply_noise
    from perception.sim.pipes import straight_pipe
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import PlacedObject, Scene, SceneConfig, generate_scene
    from perception.views import look_at

    cfg = SceneConfig(box_inner_m=(0.5, 0.4, 0.14))
    empty = generate_scene(cfg.model_copy(update={"n_objects": 0}))
    rng = np.random.default_rng([20, 3, 3, 19, 0])
    r, yaw = 0.02, rng.uniform(-0.3, 0.3)
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    placed = []
    for k in (-1, 0, 1):
        T_box_pipe = np.eye(4)
        T_box_pipe[:3, :3] = R
        T_box_pipe[:3, 3] = R @ [0.0, k * (2 * r + 0.003), 0.0] + [0, 0, r + 5e-4]
        placed.append(PlacedObject(straight_pipe(r, 0.2), empty.T_base_box @ T_box_pipe))
    scene = Scene(cfg, None, empty.T_base_table, empty.T_base_box, tuple(placed))
    intr = Intrinsics.preset("kinect")
    renderer = DepthRenderer(scene.meshes(), intr)
    cameras = []
    for _ in range(2):
        az, el, dist = rng.uniform(-np.pi, np.pi), np.radians(rng.uniform(55, 80)), rng.uniform(0.7, 1.1)
        eye = scene.box_center_base + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        cameras.append(look_at(eye, scene.box_center_base))
    pts, origins = [], []
    for T in cameras:
        depth = apply_noise(renderer.render(T).depth, NoiseConfig(model="blensor", sigma_px=0.19), rng)
        p = depth_to_cloud(depth, intr, T_frame_camera=T)
        local = (p - scene.T_base_box[:3, 3]) @ scene.T_base_box[:3, :3]  # the box and 5 cm around it
        keep = np.all(np.abs(local[:, :2]) < np.array(cfg.box_inner_m[:2]) / 2 + cfg.wall_thickness_m + 0.05, axis=1)
        keep &= local[:, 2] > -0.05
        pts.append(p[keep])
        origins.append(np.broadcast_to(T[:3, 3], p[keep].shape))
    sm = parse_scene(np.vstack(pts), viewpoint=np.vstack(origins))
    for o in scene.objects:
        axis, centre = o.T_base_object[:3, 0], o.T_base_object[:3, 3]
        near = [
            c
            for c in sm.cylinders
            if np.linalg.norm(np.cross(c.center - centre, axis)) < 0.01 and _angle_deg(c.axis, axis) < 2.0
        ]
        assert len(near) == 1 and abs(near[0].radius_m - r) < 0.001
