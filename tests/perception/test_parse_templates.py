"""Templates of small pipe fittings: every part becomes a node, incomplete templates are refused,
and a T is not found on a straight pipe (the sizes of the active-perception demo: radius 12-20 mm,
run 8-16 cm, branch half the run)."""

import numpy as np
import pytest

from perception.errors import TemplateError
from perception.graph import Node, build_graph
from perception.matching import match_graph
from perception.parse_config import MatchConfig, ParseConfig
from perception.sim.pipes import cross_pipe, elbow_pipe, straight_pipe, tee_pipe
from perception.templates import detect, template_from_mesh, template_from_model

SIZES = [(0.012, 0.16), (0.012, 0.14), (0.012, 0.12), (0.014, 0.16), (0.02, 0.16), (0.012, 0.08)]
MODELS = {
    "tee": lambda r, L: tee_pipe(radius_m=r, length_m=L, branch_length_m=L / 2),
    "elbow": lambda r, L: elbow_pipe(radius_m=r, arm_length_m=L / 2),
    "cross": lambda r, L: cross_pipe(radius_m=r, length_m=L),
}
RADIUS_TOL_M = 0.001
LENGTH_TOL_M = 0.01  # measured worst here: 7.6 mm (a run whose ends fall mid-voxel)
AXIS_TOL_DEG = 3.0  # measured worst here: 2.5 degrees (an elbow arm of 4 cm on 12 mm)
LINE_TOL_M = 0.002  # node centre to the part's axis line


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(float(np.dot(a, b))), 0.0, 1.0))))


@pytest.mark.parametrize("kind", sorted(MODELS))
@pytest.mark.parametrize(("radius_m", "length_m"), SIZES)
def test_template_of_a_small_fitting_has_a_node_per_part(kind, radius_m, length_m):
    model = MODELS[kind](radius_m, length_m)
    template = template_from_model(model, cache_dir=False)
    nodes = list(template.graph.nodes)
    assert len(nodes) == len(model.cylinders)
    for part in model.cylinders:  # the parts of these fittings are perpendicular: the axis tells them apart
        node = min(nodes, key=lambda n: _angle_deg(n.axis, part.axis))
        nodes.remove(node)
        assert _angle_deg(node.axis, part.axis) < AXIS_TOL_DEG
        assert abs(node.radius_m - part.radius_m) < RADIUS_TOL_M
        assert abs(node.length_m - part.length_m) < LENGTH_TOL_M
        off = node.center - part.center
        assert np.linalg.norm(off - (off @ part.axis) * part.axis) < LINE_TOL_M


def test_a_template_missing_a_part_is_refused():
    one_cylinder = ParseConfig(planes={"max_planes": 0}, cylinders={"max_cylinders": 1})
    with pytest.raises(TemplateError, match=r"'tee'.*2 cylinders.*gave 1"):
        template_from_model(
            tee_pipe(radius_m=0.012, length_m=0.16, branch_length_m=0.08), config=one_cylinder, cache_dir=False
        )


def test_a_mesh_without_cylinder_parts_has_no_part_count_to_meet(tmp_path):
    import open3d as o3d

    tee = tee_pipe(radius_m=0.02, length_m=0.16, branch_length_m=0.08)
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.array(tee.vertices)), o3d.utility.Vector3iVector(np.array(tee.triangles))
    )
    path = tmp_path / "tee.ply"
    o3d.io.write_triangle_mesh(str(path), mesh)
    one_cylinder = ParseConfig(planes={"max_planes": 0}, cylinders={"max_cylinders": 1})
    assert len(template_from_mesh(path, config=one_cylinder, cache_dir=False).graph) == 1


@pytest.mark.parametrize("radius_m, height_m", [(0.04, 0.10), (0.045, 0.12)])
def test_a_fat_closed_can_is_one_node_not_a_second_one_across_its_flat_ends(tmp_path, radius_m, height_m):
    """The two end caps pass for the top and bottom strips of a larger cylinder laid across them
    (before the check: a second node of 52 / 63 mm radius, and a 41 mm mug never matched)."""
    import open3d as o3d

    path = tmp_path / "can.stl"
    mesh = o3d.geometry.TriangleMesh.create_cylinder(radius_m, height_m, 64, 4)
    mesh.compute_triangle_normals()
    o3d.io.write_triangle_mesh(str(path), mesh)
    nodes = template_from_mesh(path, cache_dir=False).graph.nodes
    assert len(nodes) == 1
    assert abs(nodes[0].radius_m - radius_m) < 1e-3  # mm
    assert abs(abs(nodes[0].axis[2]) - 1.0) < 1e-3  # open3d's cylinder stands on z


def test_a_two_node_template_is_never_matched_by_one_node_even_when_allowed():
    tee = build_graph(
        [
            Node(0, 0.012, 0.16, np.zeros(3), np.array([1.0, 0, 0])),
            Node(1, 0.012, 0.08, np.array([0, 0.04, 0]), np.array([0, 1.0, 0])),
        ]
    )
    straight = build_graph([Node(0, 0.012, 0.16, np.array([0.3, 0.1, 0.0]), np.array([0, 0, 1.0]))])
    lax = MatchConfig(min_matches=1, min_completeness=0.5)
    assert match_graph(tee, straight, lax, np.random.default_rng(0), "tee") == []


def _noisy_view(models, seed, distance_m):
    """One Xtion view (Blensor noise 0.1 px) of the models dropped in a box, from ``distance_m``."""
    from perception.camera import Intrinsics
    from perception.depth import depth_to_cloud
    from perception.sim.noise import NoiseConfig, apply_noise
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import generate_scene
    from perception.views import look_at

    scene = generate_scene(seed=seed, models=models)
    intr = Intrinsics.preset("xtion")
    eye = scene.box_center_base + distance_m * np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    T = look_at(eye, scene.box_center_base)
    clean = DepthRenderer(scene.meshes(), intr).render(T).depth
    depth = apply_noise(clean, NoiseConfig(model="blensor", sigma_px=0.1), np.random.default_rng(seed))
    return scene, depth_to_cloud(depth, intr, T_frame_camera=T), T[:3, 3]


def test_small_tee_is_found_in_a_noisy_view_and_not_on_a_straight_pipe():
    from perception.parse import parse_scene

    tee = tee_pipe(radius_m=0.012, length_m=0.16, branch_length_m=0.08)
    template = template_from_model(tee, cache_dir=False)
    scene, pts, eye = _noisy_view([tee, straight_pipe(radius_m=0.012, length_m=0.16)], seed=2, distance_m=0.45)
    sm = parse_scene(pts, viewpoint=eye)
    dets = detect(template, sm)
    assert len(dets) == 1  # on the T only
    T_true = scene.objects[0].T_base_object
    errs = []
    for Tt in (T_true, T_true @ np.diag([-1.0, 1.0, -1.0, 1.0])):  # the T's half-turn symmetry
        for T in [dets[0].pose, *dets[0].symmetric_poses]:
            dr = np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ Tt[:3, :3]) - 1) / 2, -1, 1)))
            errs.append((float(np.linalg.norm(T[:3, 3] - Tt[:3, 3])), dr))
    dt, dr = min(errs, key=lambda e: e[0] / 0.005 + e[1] / 3.0)
    assert dt < 0.005 and dr < 3.0
    # the straight pipe alone, seen the same way, is no T
    _, pts, eye = _noisy_view([straight_pipe(radius_m=0.012, length_m=0.16)], seed=2, distance_m=0.45)
    sm = parse_scene(pts, viewpoint=eye)
    assert any(abs(c.radius_m - 0.012) < 0.002 for c in sm.cylinders)  # the pipe is seen ...
    assert detect(template, sm) == []  # ... and is not a T


def test_a_template_made_by_other_code_is_not_served_and_its_file_goes(tmp_path):
    from perception.files import source_digest

    for name, text in (("a", "x = 1\n"), ("b", "x = 1\n"), ("c", "x = 2\n")):
        (tmp_path / name / "sub").mkdir(parents=True)
        (tmp_path / name / "sub" / "m.py").write_text(text)
    assert source_digest(tmp_path / "a") == source_digest(tmp_path / "b") != source_digest(tmp_path / "c")
    cache = tmp_path / "cache"
    model, other = straight_pipe(radius_m=0.02, length_m=0.1), straight_pipe(radius_m=0.03, length_m=0.1)
    template_from_model(other, cache_dir=cache, name="other")
    kept = set(cache.iterdir())
    template_from_model(model, cache_dir=cache)
    with pytest.MonkeyPatch.context() as m:
        m.setattr("perception.templates.source_digest", lambda _: "othercode")
        template_from_model(model, cache_dir=cache)
    # made again (a file of its own), and this code's file of the same template is gone; the
    # other template's stays
    made = set(cache.iterdir()) - kept
    assert len(made) == 1 and made.pop().name.endswith("-othercode.json") and kept <= set(cache.iterdir())
