import numpy as np
import pytest

from perception.errors import SceneError
from perception.sim.pipes import (
    PIPE_KINDS,
    Cylinder,
    cross_pipe,
    elbow_pipe,
    load_mesh,
    pipe,
    pipe_from_spec,
    straight_pipe,
    tee_pipe,
)


def _inside_some_cylinder(points, cylinders, tol):
    """Per point: within ``tol`` of the solid of at least one cylinder."""
    ok = np.zeros(len(points), dtype=bool)
    for c in cylinders:
        d = points - c.center
        along = d @ c.axis
        radial = np.linalg.norm(d - np.outer(along, c.axis), axis=1)
        ok |= (np.abs(along) <= c.length_m / 2 + tol) & (radial <= c.radius_m + tol)
    return ok


@pytest.mark.parametrize("kind", PIPE_KINDS)
def test_mesh_lies_on_its_cylinders(kind):
    m = pipe(kind, radius_m=0.02)
    assert m.kind == kind and len(m.cylinders) == (1 if kind == "straight" else 2)
    assert np.all(_inside_some_cylinder(m.vertices, m.cylinders, 1e-9))
    # and the mesh has both end caps of every cylinder (no part missing)
    for c in m.cylinders:
        for end in (-1, 1):
            cap = c.center + end * c.length_m / 2 * c.axis
            assert np.min(np.linalg.norm(m.vertices - cap, axis=1)) < 1e-9


def test_fitting_geometry():
    e = elbow_pipe(0.02, 0.1)
    a, b = e.cylinders
    assert abs(a.axis @ b.axis) < 1e-12  # 90 degrees
    assert np.max(e.vertices[:, 0]) == pytest.approx(0.1, abs=1e-9)  # the arm ends arm_length_m from the corner
    assert np.min(e.vertices[:, 0]) == pytest.approx(-0.02, abs=1e-9)  # the bend is closed
    t = tee_pipe(0.02, 0.2, 0.1)
    assert t.cylinders[1].center @ t.cylinders[1].axis == pytest.approx(0.05)
    c = cross_pipe(0.015, 0.16)
    np.testing.assert_allclose(c.center_of_mass, 0, atol=1e-12)
    s = straight_pipe(0.02, 0.2)
    assert s.cylinders[0].volume_m3 == pytest.approx(np.pi * 0.02**2 * 0.2)


def test_cylinders_transform_with_the_object():
    m = elbow_pipe()
    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [1, 0, 0], [0, 1, 0]]
    T[:3, 3] = [0.3, -0.1, 0.05]
    for c_obj, c_base in zip(m.cylinders, m.cylinders_in(T), strict=True):
        np.testing.assert_allclose(c_base.center, T[:3, :3] @ c_obj.center + T[:3, 3])
        np.testing.assert_allclose(c_base.axis, T[:3, :3] @ c_obj.axis)
        pose = c_base.pose()
        np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(pose[:3, 2], c_base.axis)


def test_bad_sizes_and_kinds():
    with pytest.raises(SceneError, match="radius_m"):
        straight_pipe(radius_m=-0.01)
    with pytest.raises(SceneError, match="kinds"):
        pipe("bend45")
    with pytest.raises(SceneError):
        Cylinder(0.01, 0.1, (0, 0, 0), (0, 0, 0))


def test_a_pipe_from_text_has_the_sizes_it_names_and_the_defaults_for_the_rest():
    t = pipe_from_spec("tee:radius_m=0.012,length_m=0.16")
    assert [c.radius_m for c in t.cylinders] == [0.012, 0.012]
    assert [c.length_m for c in t.cylinders] == [0.16, 0.10]  # the branch keeps tee_pipe's default
    assert [c.radius_m for c in pipe_from_spec("elbow").cylinders] == [0.02, 0.02]


@pytest.mark.parametrize(
    ("spec", "named"),
    [
        ("tee:radius=0.012", "'radius=0.012' is not one of the tee's sizes in metres .radius_m=.*branch_length_m="),
        ("elbow:length_m=0.2", "elbow's sizes.*arm_length_m"),
        ("tee:radius_m", "not one of"),
        ("tee:radius_m=12mm", "radius_m must be a number of metres, got '12mm'"),
        ("tee:radius_m=-0.01", "finite and > 0"),
        ("bend:radius_m=0.01", "unknown pipe kind 'bend'"),
    ],
)
def test_a_bad_pipe_text_names_what_is_wrong(spec, named):
    with pytest.raises(SceneError, match=named):
        pipe_from_spec(spec)


def test_mesh_file_round_trip(tmp_path):
    import open3d as o3d

    box = o3d.geometry.TriangleMesh.create_box(100.0, 50.0, 20.0)  # millimetres
    box.compute_triangle_normals()
    path = tmp_path / "part.stl"
    o3d.io.write_triangle_mesh(str(path), box)
    m = load_mesh(path, scale=0.001)
    assert m.kind == "mesh" and m.name == "part" and not m.cylinders
    np.testing.assert_allclose(m.vertices.max(axis=0) - m.vertices.min(axis=0), [0.1, 0.05, 0.02], atol=1e-9)
    np.testing.assert_allclose(m.center_of_mass, [0.05, 0.025, 0.01], atol=1e-9)
    with pytest.raises(FileNotFoundError):
        load_mesh(tmp_path / "missing.ply")
