"""A template placed by one seen cylinder: the part hypotheses, and the unfitted points on the rest."""

from types import SimpleNamespace

import numpy as np
import pytest

from perception.graph import CylinderGraph, Node
from perception.target import from_one_part, part_hypotheses
from perception.views import look_at

FLOOR_Z = -0.2
R = 0.012


def _tee():
    """A 12 mm T: run along x (16 cm), branch along +y (8 cm from the run's axis)."""
    run = Node(0, R, 0.16, np.zeros(3), np.array([1.0, 0, 0]))
    branch = Node(1, R, 0.08, np.array([0, 0.04, 0]), np.array([0, 1.0, 0]))
    return SimpleNamespace(name="tee", graph=CylinderGraph((run, branch), ((0, 1, 0.04),)))


def _strip(center, axis, side, radius_m, length_m, phis, spacing_m=0.004):
    """Points and outward normals on a cylinder's arc ``phis`` (radians from ``side``) over its length."""
    axis, side = np.asarray(axis, float), np.asarray(side, float)
    other = np.cross(axis, side)
    s, phi = np.meshgrid(np.arange(-length_m / 2, length_m / 2, spacing_m), phis)
    normals = np.cos(phi.ravel())[:, None] * side + np.sin(phi.ravel())[:, None] * other
    return np.asarray(center) + s.ravel()[:, None] * axis + radius_m * normals, normals


@pytest.mark.parametrize("branch_points", ["strip", "few", "thicker pipe"])
def test_a_tee_is_placed_by_its_fitted_run_and_the_unfitted_points_of_its_branch(branch_points):
    """The T's run (along x) is a fitted cylinder; its branch (+y) shows only a narrow strip of
    points no fit took (under another pipe): enough to place the T within 5 degrees and 5 mm of the
    truth. Too few points, or points of a pipe of another radius there, place nothing."""
    centre = np.array([0.3, 0.0, FLOOR_Z + R])
    x, y, z = np.eye(3)
    run_pts, run_n = _strip(centre, x, z, R, 0.16, np.linspace(-1.2, 1.2, 12))
    radius = 0.02 if branch_points == "thicker pipe" else R
    # the branch's top, from the run's surface out: 15 x 3 points (the strip), or 3 x 3
    n_along = 0.06 if branch_points != "few" else 0.012
    br_centre = centre + np.array([0, R + n_along / 2 + 0.002, radius - R])
    br_pts, br_n = _strip(br_centre, y, z, radius, n_along, [-0.3, 0.0, 0.3])
    pts, normals = np.vstack([run_pts, br_pts]), np.vstack([run_n, br_n])
    on_run = np.r_[np.zeros(len(run_pts), int), np.full(len(br_pts), -1)]
    run = SimpleNamespace(id=0, object=0, center=centre, axis=x, length_m=0.16, radius_m=R)
    scene = SimpleNamespace(
        cylinders=[run],
        points=pts,
        normals=normals,
        point_cylinder=on_run,
        point_plane=np.full(len(pts), -1),
        noise_sigma_m=0.001,
    )

    found = from_one_part(_tee(), scene, 30, radius_tol_m=0.002, review=lambda d: d)
    if branch_points != "strip":
        assert found == []
        return
    assert len(found) == 1 and found[0].completeness == 1.0 and found[0].matches == ((0, 0),)
    T = np.asarray(found[0].pose)
    # the template's run along its x, branch along its +y (``_tee``): posed onto the scene's
    assert np.degrees(np.arccos(abs(T[:3, 0] @ x))) < 5.0
    assert np.degrees(np.arccos(T[:3, 1] @ y)) < 5.0
    assert np.linalg.norm(T[:3, 3] - centre) < 0.005


def _true_pose() -> np.ndarray:
    T = look_at(np.array([0.3, 0.1, 0.2]), np.array([0.6, -0.2, 0.0]))  # any rigid pose
    return T


@pytest.mark.parametrize("seen_node", [0, 1])
def test_a_seen_part_hypotheses_hold_the_true_pose(seen_node):
    template, T = _tee(), _true_pose()
    node = template.graph.nodes[seen_node]
    # 60 % of the node seen, off-centre: the seen centre lies 0.2 of its length from the true one
    axis = T[:3, :3] @ node.axis
    seen_center = T[:3, :3] @ node.center + T[:3, 3] + 0.2 * node.length_m * axis
    poses = part_hypotheses(template, seen_center, axis, 0.6 * node.length_m, node.radius_m, angles=12)
    assert len(poses) >= 12

    def on_axis(P, n) -> bool:
        off = P[:3, :3] @ n.center + P[:3, 3] - seen_center
        parallel = abs(abs(float((P[:3, :3] @ n.axis) @ axis)) - 1) < 1e-9
        return parallel and np.linalg.norm(off - (off @ axis) * axis) < 1e-9

    # every pose puts one of the template's nodes (the seen one, or another long enough) on the seen axis
    assert all(any(on_axis(P, n) for n in template.graph.nodes) for P in poses)
    # the nearest hypothesis places every node within 1.5 cm of the truth (30 deg turns, 2 cm shifts)
    err = [
        max(np.linalg.norm((P[:3, :3] - T[:3, :3]) @ n.center + P[:3, 3] - T[:3, 3]) for n in template.graph.nodes)
        for P in poses
    ]
    assert min(err) < 0.015


def test_points_on_parts_counts_what_a_pose_by_pose_count_over_every_point_counts():
    """The count looks only at the points near each slice of each posed part (a KD-tree), so it
    must agree to the point with the plain count over every point at every pose: 3000 points
    near a fitted run, on and off the T's surfaces and across the slices' borders, 500 poses or more."""
    from perception.target import _off_axis, _on_surface, points_on_parts

    rng = np.random.default_rng(3)
    tee, centre = _tee(), np.array([0.3, 0.0, FLOOR_Z + R])
    x, y, z = np.eye(3)
    strips = [_strip(centre + np.array([0, 0.05, 0]), y, z, R, 0.1, np.linspace(-2, 2, 20), spacing_m=0.002)]
    strips.append(_strip(centre, x, z, R + 0.003, 0.2, np.linspace(-2, 2, 10), spacing_m=0.002))
    pts = np.vstack([p for p, _ in strips] + [centre + rng.uniform(-0.1, 0.1, (1000, 3))])
    normals = np.vstack([n for _, n in strips] + [rng.normal(size=(1000, 3))])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    pts += rng.normal(0, 0.002, pts.shape)
    run = SimpleNamespace(id=0, object=0, center=centre, axis=x, length_m=0.16, radius_m=R)
    cyl = np.where(rng.random(len(pts)) < 0.2, 0, np.where(rng.random(len(pts)) < 0.1, 1, -1))
    scene = SimpleNamespace(
        cylinders=[run], points=pts, normals=normals, point_cylinder=cyl, point_plane=np.full(len(pts), -1)
    )
    poses = part_hypotheses(tee, centre, x, 0.06, R, 0.002, angles=72, shift_step_m=0.005)  # 6 cm of it seen
    assert len(poses) >= 500
    band = 0.003
    got = points_on_parts(tee, poses, scene, 0, band)

    keep = (cyl < 0) | (cyl == 0)
    keep &= _off_axis(pts, centre, x, R, band) & (np.linalg.norm(pts - centre, axis=1) <= 2 * 0.16)
    want = np.zeros_like(got)
    for h, T in enumerate(poses):
        for j, n in enumerate(tee.graph.nodes):
            on, u = _on_surface(pts[keep], normals[keep], T[:3, :3] @ n.center + T[:3, 3], T[:3, :3] @ n.axis, R, band)
            want[h, j] = np.count_nonzero(on & (np.abs(u) < n.length_m / 2))
    assert want.max() > 50  # the poses on the strips see many points
    np.testing.assert_array_equal(got, want)
