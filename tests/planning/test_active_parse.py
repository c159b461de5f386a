"""What the loop parses: only the box's inside, with settings a thin target's short parts can meet."""

import numpy as np
import pytest

from perception.sim.pipes import pipe
from perception.target import facing_points, parse_config_for
from perception.templates import template_from_model
from planning.active import ActiveConfig

RADIUS_M, RUN_M = 0.012, 0.092  # the bench's T: a 1.2 cm pipe whose branch reaches 4.6 cm from the run's axis


def _thin_tee():
    return pipe("tee", radius_m=RADIUS_M, length_m=RUN_M, branch_length_m=RUN_M / 2)


def test_a_thin_tees_branch_gets_point_minimums_it_can_meet():
    template = template_from_model(_thin_tee(), name="tee")
    cfg = parse_config_for(template)
    # the branch's camera-facing side beyond the run: half its circumference times 4.6 - 1.2 cm, in 4 mm voxels
    expected = np.pi * RADIUS_M * (RUN_M / 2 - RADIUS_M) / 0.004**2
    # (the template's nodes are fitted to the model's surface: a few mm shorter than its cylinders)
    assert facing_points(template, 0.004) == pytest.approx(expected, rel=0.08)
    assert cfg.cylinders.min_inliers <= 0.5 * expected and cfg.clusters.min_points <= 0.5 * expected
    assert cfg.cylinders.distance_m <= 0.3 * RADIUS_M + 1e-9
    # a thick template keeps the parser's defaults (its parts meet them)
    thick = parse_config_for(template_from_model(pipe("tee", radius_m=0.03, length_m=0.2), name="tee"))
    assert thick.cylinders.min_inliers == 80 and thick.clusters.min_points == 80 and thick.cylinders.distance_m == 0.005


@pytest.mark.slow
def test_the_loops_parse_finds_both_parts_of_a_thin_tee_in_one_view():
    """A 1.2 cm T on the box floor, seen from 0.45 m with Blensor noise: both its cylinders are found.

    From this view (65 degrees up, 45 degrees about the vertical) the parser's defaults miss
    the branch, and the T is not found complete.
    """
    from perception.depth import depth_to_cloud
    from perception.parse import parse_scene
    from perception.sim.camera_sim import SimulatedCamera
    from perception.sim.noise import NoiseConfig
    from perception.sim.scene import SceneConfig, generate_scene
    from perception.templates import detect
    from perception.views import look_at

    model = _thin_tee()
    scene = generate_scene(SceneConfig(), seed=1, models=[model])
    T_bo = scene.objects[0].T_base_object
    centre = T_bo[:3, 3]
    az, el = np.radians(45.0), np.radians(65.0)
    T_bc = look_at(centre + 0.45 * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]), centre)
    camera = SimulatedCamera(scene, np.eye(4), lambda: T_bc, noise=NoiseConfig(model="blensor", sigma_px=0.1), seed=3)
    frame = camera.capture()
    cloud = depth_to_cloud(frame.depth, frame.intrinsics)
    cloud = cloud[np.isfinite(cloud).all(axis=1)] @ T_bc[:3, :3].T + T_bc[:3, 3]
    template = template_from_model(model, name="tee")
    parsed = parse_scene(cloud, parse_config_for(template))
    for part in model.cylinders:
        truth = part.transformed(T_bo)
        fits = [
            c
            for c in parsed.cylinders
            if abs(c.radius_m - RADIUS_M) < 0.0015
            and np.degrees(np.arccos(min(1.0, abs(float(c.axis @ truth.axis))))) < 10.0  # the matcher's tolerance
            and np.linalg.norm(np.cross(c.center - truth.center, truth.axis)) < 0.004
        ]
        assert fits, f"no cylinder on the T's part of length {truth.length_m:.3f} m"
    best = detect(template, parsed, seed=0)[0]
    assert best.completeness >= 0.9 and np.linalg.norm(best.pose[:3, 3] - centre) < 0.01
    with_defaults = detect(template, parse_scene(cloud), seed=0)
    assert not any(d.completeness >= 0.9 for d in with_defaults)


@pytest.mark.slow
def test_a_tee_in_a_pile_that_is_one_cluster_is_found_in_three_fused_views():
    """The bench's scene 23: the T among five pipes that touch, fused from three views (true poses).

    With the loop's parse the T is complete at its pose. (The cluster broke into more pieces than
    12 cylinders before the T's branch was tried, hence the loop's higher cap; since fits laid over
    thinner pipes are refused, 12 suffice here too.)
    """
    from perception.depth import depth_to_cloud
    from perception.parse import parse_scene
    from perception.sim.camera_sim import SimulatedCamera
    from perception.sim.noise import NoiseConfig
    from perception.sim.occlusion import HiddenTargetConfig, default_first_view, hidden_target_scene
    from perception.sim.scene import SceneConfig
    from perception.templates import detect
    from perception.views import look_at
    from robot import load_robot
    from tools.rig import free_reach, workcell_of
    from tools.scan import ik_reach

    robot = load_robot("cyton")
    first = default_first_view(free_reach(robot, ik_reach(robot), SceneConfig()), q_start=robot.neutral_q())
    hidden = hidden_target_scene(23, first.T_base_camera, HiddenTargetConfig(target_radius_m=0.012))
    scene, tee = hidden.scene, hidden.scene.objects[hidden.target_index]
    workcell = workcell_of(scene)
    centre = workcell.box_center_base
    views = [first.T_base_camera]
    for az in np.radians([0.0, 90.0]):  # 65 degrees up, 0.45 m from the box's centre
        el = np.radians(65.0)
        views.append(
            look_at(centre + 0.45 * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]), centre)
        )
    clouds = []
    for k, T_bc in enumerate(views):
        camera = SimulatedCamera(
            scene, np.eye(4), lambda T=T_bc: T, noise=NoiseConfig(model="blensor", sigma_px=0.1), seed=k
        )
        cloud = depth_to_cloud(camera.capture().depth, camera.intrinsics)
        clouds.append(cloud[np.isfinite(cloud).all(axis=1)] @ T_bc[:3, :3].T + T_bc[:3, 3])
    fused = np.concatenate(clouds)
    fused = fused[workcell.inside(fused, 0.01)]
    template = template_from_model(tee.model, name="tee")

    def complete_at_tee(cfg) -> bool:
        found = detect(template, parse_scene(fused, cfg), seed=0)
        return any(
            d.completeness >= 0.9 and np.linalg.norm(d.pose[:3, 3] - tee.T_base_object[:3, 3]) < 0.01 for d in found
        )

    assert complete_at_tee(parse_config_for(template))


def test_the_parse_sees_the_box_inside_its_walls_only():
    from perception.sim.scene import SceneConfig, generate_scene
    from tools.rig import workcell_of

    scene = generate_scene(SceneConfig(n_objects=0))
    workcell = workcell_of(scene)
    T = workcell.T_base_box
    hx, hy, h = np.array(workcell.box_inner_m) / 2 * [1, 1, 2]
    rng = np.random.default_rng(0)
    # local box frame: inside (clear of the walls), on the inner walls, beyond them (the table)
    inside = rng.uniform([-hx + 0.01, -hy + 0.01, 0.0], [hx - 0.01, hy - 0.01, h], (500, 3))
    wall = np.column_stack([np.full(200, hx - 0.002), rng.uniform(-hy, hy, 200), rng.uniform(0, h, 200)])
    table = np.column_stack([rng.uniform(hx + 0.02, hx + 0.2, 200), rng.uniform(-hy, hy, 200), np.full(200, -0.01)])
    local = np.vstack([inside, wall, -wall, table])
    mask = workcell.inside(local @ T[:3, :3].T + T[:3, 3], ActiveConfig().wall_clearance_m)
    assert mask[:500].all() and not mask[500:].any()


def _surface_cloud(cylinders, spacing_m: float = 0.003):
    """The upper half (what a camera above sees) of some cylinders: a parsed scene's points and normals."""
    from types import SimpleNamespace

    from planning.nbv import cylinder_surface

    pts, normals = [], []
    for c in cylinders:
        p, n = cylinder_surface(c.center, c.axis, c.radius_m, c.length_m, spacing_m)
        inside = np.zeros(len(p), bool)
        for other in cylinders:  # a surface sample inside another part is no surface
            if other is not c:
                rel = p - other.center
                u = rel @ other.axis
                d = np.linalg.norm(rel - u[:, None] * other.axis, axis=1)
                inside |= (d < other.radius_m - 1e-4) & (np.abs(u) < other.length_m / 2)
        up = (n[:, 2] > 0) & ~inside
        pts.append(p[up])
        normals.append(n[up])
    pts, normals = np.vstack(pts), np.vstack(normals)
    return SimpleNamespace(points=pts, normals=normals, point_plane=np.full(len(pts), -1))


def test_a_cross_with_a_tees_radius_is_told_from_the_tee_by_its_points():
    from types import SimpleNamespace

    from perception.target import goes_on_through

    tee = _thin_tee()
    template = template_from_model(tee, name="tee")
    at_origin = SimpleNamespace(pose=np.eye(4))  # the template's frame is the model's
    assert not goes_on_through(template, at_origin, _surface_cloud(tee.cylinders))
    cross = pipe("cross", radius_m=RADIUS_M, length_m=RUN_M)
    assert goes_on_through(template, at_origin, _surface_cloud(cross.cylinders))
    # a pipe of the T's radius lying along the run right beside it, where a cross's fourth arm
    # would start: a T still (its surface is not the arm's)
    from perception.sim.pipes import Cylinder

    beside = Cylinder(RADIUS_M, RUN_M, np.array([0.0, -0.05, 0.0]), np.array([1.0, 0.0, 0.0]))
    assert not goes_on_through(template, at_origin, _surface_cloud((*tee.cylinders, beside)))


def test_a_run_seen_past_its_hidden_stretch_on_one_flank_counts_whole():
    from perception.matching import Detection
    from perception.target import seen_across_junctions

    tee = _thin_tee()
    template = template_from_model(tee, name="tee")
    run = max(range(len(template.graph.nodes)), key=lambda i: template.graph.nodes[i].length_m)
    branch = 1 - run
    scene = _surface_cloud(tee.cylinders)
    x, y = scene.points[:, 0], scene.points[:, 1]
    on_run = np.abs(y) <= RADIUS_M + 1e-6  # the run lies along x, the branch stands along +y
    # the far side of the run (x < 0) is hidden under another pipe but for a strip at its end,
    # seen on one flank only: too little for a fit of its own
    strip = on_run & (x < -0.03) & (scene.normals[:, 1] < -0.3)
    hidden = on_run & (x < 0) & ~strip
    keep = ~hidden
    scene.points, scene.normals = scene.points[keep], scene.normals[keep]
    scene.point_plane = scene.point_plane[keep]
    scene.point_cylinder = np.where(on_run[keep] & (x[keep] > 0), 0, -1)  # the run's fit: its near side
    strip = strip[keep]
    one_sided = Detection("tee", 0, np.eye(4), 0.9, 0.75, ((run, 0), (branch, 1)), np.zeros((0, 4, 4)), (run,))

    n_strip = int(strip.sum())
    assert 10 <= n_strip < 40  # a narrow strip, fewer than the cylinder fit asks for
    whole = seen_across_junctions(template, one_sided, scene, min_points=n_strip // 2)
    assert whole.completeness == pytest.approx(1.0) and whole.one_sided == ()
    # not enough points there: still half
    assert seen_across_junctions(template, one_sided, scene, min_points=n_strip + 1).completeness == 0.75
    # the strip's points belong to another fitted cylinder: not the run's surface
    scene.point_cylinder = np.where(strip, 7, scene.point_cylinder)
    assert seen_across_junctions(template, one_sided, scene, min_points=n_strip // 2).completeness == 0.75
    # nothing beyond the junction at all (an elbow's arm ends there): still half
    scene.points, scene.normals = scene.points[~strip], scene.normals[~strip]
    scene.point_plane, scene.point_cylinder = scene.point_plane[~strip], scene.point_cylinder[~strip]
    assert seen_across_junctions(template, one_sided, scene, min_points=1).completeness == 0.75
