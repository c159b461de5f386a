import json

import numpy as np
import pytest

from perception.errors import SceneError
from perception.sim.pipes import Cylinder, load_mesh
from perception.sim.scene import SceneConfig, generate_scene


def _fcl_object(c: Cylinder):
    import fcl

    T = c.pose()
    return fcl.CollisionObject(fcl.Cylinder(c.radius_m, c.length_m), fcl.Transform(T[:3, :3], T[:3, 3]))


def _cylinders_from_truth(truth):
    return [[Cylinder.from_dict(c) for c in o["cylinders_base"]] for o in truth["objects"]]


@pytest.fixture(scope="module")
def scenes():
    cfg = SceneConfig(n_objects=8)
    return [generate_scene(cfg, seed=s) for s in range(4)]


def test_same_seed_same_scene_other_seed_other_scene():
    cfg = SceneConfig(n_objects=5)
    a, b, c = generate_scene(cfg, seed=7), generate_scene(cfg, seed=7), generate_scene(cfg, seed=8)
    assert [o.model.kind for o in a.objects] == [o.model.kind for o in b.objects]
    for oa, ob in zip(a.objects, b.objects, strict=True):
        np.testing.assert_array_equal(oa.T_base_object, ob.T_base_object)
    assert not all(np.allclose(oa.T_base_object, oc.T_base_object) for oa, oc in zip(a.objects, c.objects, strict=True))


def test_objects_never_interpenetrate(scenes):
    """Pairwise exact FCL checks on the cylinders of the ground truth (not the generator's own objects)."""
    import fcl

    for scene in scenes:
        parts = _cylinders_from_truth(scene.truth_dict())
        assert len(parts) == 8
        for i in range(len(parts)):
            for j in range(i + 1, len(parts)):
                for ci in parts[i]:
                    for cj in parts[j]:
                        res = fcl.CollisionResult()
                        hit = fcl.collide(_fcl_object(ci), _fcl_object(cj), fcl.CollisionRequest(), res)
                        assert not hit, f"seed {scene.seed}: objects {i} and {j} interpenetrate"


def test_objects_are_inside_the_box_and_resting(scenes):
    for scene in scenes:
        cfg = scene.config
        T_box_base = np.linalg.inv(scene.T_base_box)
        lx, ly, _ = cfg.box_inner_m
        lows = []
        for o in scene.objects:
            v = o.vertices_base() @ T_box_base[:3, :3].T + T_box_base[:3, 3]
            assert np.all(np.abs(v[:, 0]) <= lx / 2) and np.all(np.abs(v[:, 1]) <= ly / 2)
            assert v[:, 2].min() > 0  # above the floor, never in it
            lows.append(v[:, 2].min())
        # at least the first object lies on the floor (within the stop gap and the mesh's facets)
        assert min(lows) < 2e-3
        # every object rests on something: the floor or another object within the support tolerance
        for i, o in enumerate(scene.objects):
            if lows[i] < cfg.support_tol_m + 1e-3:
                continue
            others = np.vstack([p.vertices_base() for k, p in enumerate(scene.objects) if k != i])
            v = o.vertices_base()
            from scipy.spatial import cKDTree

            d, _ = cKDTree(others).query(v)
            assert d.min() < 0.006, f"seed {scene.seed}: object {i} floats {d.min():.4f} m above the others"


def test_every_object_rests_with_its_centre_of_mass_over_its_supports(scenes):
    """Static equilibrium (no friction limit): the centre of mass lies over the convex hull of
    the points where the object touches the floor or the objects placed before it."""
    from scipy.spatial import ConvexHull, Delaunay

    for scene in scenes:
        floor_z = scene.T_base_box[2, 3]
        tol = scene.config.support_tol_m + 1e-3
        for i, o in enumerate(scene.objects):
            v = o.vertices_base()
            touching = v[:, 2] - floor_z < tol
            if i:
                from scipy.spatial import cKDTree

                below = np.vstack([p.vertices_base() for p in scene.objects[:i]])
                d, _ = cKDTree(below).query(v)
                touching |= d < tol + 4e-3  # vertex spacing of the meshes
            com = (o.T_base_object @ np.r_[o.model.center_of_mass, 1.0])[:2]
            s_xy = v[touching, :2]
            assert len(s_xy) >= 2, f"seed {scene.seed}: object {i} touches nothing"
            spread = np.linalg.svd(s_xy - s_xy.mean(axis=0), compute_uv=False)
            if spread[1] < 1e-4 * np.sqrt(len(s_xy)):  # a line of contact: the centre of mass is on it
                e = np.linalg.svd(s_xy - s_xy.mean(axis=0))[2][0]
                r = com - s_xy.mean(axis=0)
                assert abs(r @ np.array([-e[1], e[0]])) < 5e-3
            else:
                hull = ConvexHull(s_xy)
                inside = Delaunay(s_xy[hull.vertices]).find_simplex(com) >= 0
                dist_out = np.max(hull.equations[:, :2] @ com + hull.equations[:, 2])
                assert inside or dist_out < 5e-3, f"seed {scene.seed}: object {i} would tip ({dist_out:.4f} m out)"


def test_some_objects_lean_on_others():
    """Piles are not all flat: with 8 objects some lean (quasi-static tipping)."""
    tilts = []
    for seed in range(3):
        for o in generate_scene(SceneConfig(n_objects=8), seed=seed).objects:
            if o.model.kind == "straight":
                tilts.append(np.degrees(np.arcsin(min(1.0, abs(o.T_base_object[2, 0])))))
            else:
                tilts.append(np.degrees(np.arccos(min(1.0, abs(o.T_base_object[2, 2])))))
    assert max(tilts) > 10.0 and max(tilts) <= 60.0 + 1e-6


def test_truth_is_json_and_consistent(scenes):
    scene = scenes[0]
    truth = json.loads(json.dumps(scene.truth_dict()))
    assert truth["labels"]["1"] == "table" and truth["labels"]["2"] == "box"
    for o, t in zip(scene.objects, truth["objects"], strict=True):
        assert t["type"] == o.model.kind
        T = np.array(t["T_base_object"])
        for c_obj, c_base in zip(t["cylinders_object"], t["cylinders_base"], strict=True):
            np.testing.assert_allclose(T[:3, :3] @ c_obj["center"] + T[:3, 3], c_base["center"], atol=1e-12)


def test_mesh_objects_can_be_dropped(tmp_path):
    import open3d as o3d

    path = tmp_path / "block.ply"
    o3d.io.write_triangle_mesh(str(path), o3d.geometry.TriangleMesh.create_box(0.08, 0.05, 0.03))
    m = load_mesh(path)
    scene = generate_scene(SceneConfig(), seed=0, models=[m, m])
    lows = [o.vertices_base()[:, 2].min() - scene.T_base_box[2, 3] for o in scene.objects]
    assert lows[0] == pytest.approx(0.0, abs=1.5e-3)
    assert scene.objects[0].model.kind == "mesh"


def test_no_room_is_a_clear_error():
    cfg = SceneConfig(box_inner_m=(0.1, 0.1, 0.1), n_objects=1, length_range_m=(0.2, 0.25), max_attempts=5)
    with pytest.raises(SceneError, match="resting place"):
        generate_scene(cfg, seed=0)


def test_config_rejects_bad_values():
    with pytest.raises(ValueError):
        SceneConfig(box_inner_m=(0.3, -0.2, 0.1))
    with pytest.raises(ValueError):
        SceneConfig(kinds=("straight", "bend45"))
    with pytest.raises(ValueError):
        SceneConfig(radius_range_m=(0.03, 0.01))


def test_the_piles_support_query_agrees_with_the_full_distance_query(scenes):
    """The bounding-box shortcut must not change which points touch the pile: the same answer as
    Open3D's distance to every mesh, on points spread through the box and close around the pipes."""
    import open3d as o3d

    from perception.sim.scene import _Pile

    scene = scenes[0]
    pile = _Pile(scene.config, scene.T_base_table, scene.T_base_box)
    for obj in scene.objects:
        pile.add(obj, [])
    rng = np.random.default_rng(0)
    around = np.vstack([o.vertices_base() for o in scene.objects])
    points = np.vstack(
        [
            scene.box_center_base + rng.uniform(-0.25, 0.25, (3000, 3)),
            around[rng.integers(len(around), size=3000)] + rng.normal(scale=0.004, size=(3000, 3)),
        ]
    )
    full = o3d.t.geometry.RaycastingScene()
    for v, t in pile._meshes:
        full.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32)))
    tol_m = scene.config.support_tol_m
    expected = full.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy() < tol_m
    assert 100 < expected.sum() < len(points) - 100  # both answers are well represented
    np.testing.assert_array_equal(pile.near(points, tol_m), expected)


def test_progress_is_told_after_each_object_comes_to_rest():
    calls = []
    scene = generate_scene(SceneConfig(n_objects=4), seed=3, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)] and len(scene.objects) == 4
    assert generate_scene(SceneConfig(n_objects=4), seed=3).truth_dict() == scene.truth_dict()  # the same scene
