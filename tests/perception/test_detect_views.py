"""detect() with the views: a T hidden beyond its junction is told from look-alikes by what the camera saw.

Rendered, noise-free scenes on a floor: an elbow, two straight pipes in the shape of a T whose
run ends just past the branch, and a T whose run is hidden past its branch by a block held
between it and the camera (and the same with the end face of its hidden side in sight). The
second and third give the same two parsed cylinders.
"""

import numpy as np
import pytest

from perception.sim.pipes import elbow_pipe, straight_pipe, tee_pipe
from perception.templates import detect, template_from_model

R_M, RUN_M, BRANCH_M = 0.025, 0.22, 0.11
EYE = np.array([0.05, -0.35, 0.8])  # above and to one side of the origin, where the pipes lie
POSE_TOL_M, POSE_TOL_DEG = 0.005, 3.0  # the bench's T criterion


def _box(lo, hi):
    import open3d as o3d

    m = o3d.geometry.TriangleMesh.create_box(*(np.subtract(hi, lo)))
    return np.asarray(m.vertices) + lo, np.asarray(m.triangles)


def _on_floor(model, yaw: float):
    """The model lying on the floor (z = 0), turned by ``yaw`` about z: T_base_object."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[2, 3] = R_M
    return T


def _parse(meshes):
    from perception.camera import Intrinsics
    from perception.depth import depth_to_cloud
    from perception.parse import parse_scene
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import NamedMesh
    from perception.views import look_at

    intr = Intrinsics.preset("kinect")
    named = [
        NamedMesh(f"m{k}", k + 1, np.asarray(v, float), np.asarray(t, np.int32)) for k, (v, t) in enumerate(meshes)
    ]
    T = look_at(EYE, np.array([0.0, 0.0, 0.0]))
    pts = depth_to_cloud(DepthRenderer(named, intr).render(T).depth, intr, T_frame_camera=T)
    return parse_scene(pts, viewpoint=T[:3, 3]), T[:3, 3]


def _posed(model, T):
    v = np.asarray(model.vertices) @ T[:3, :3].T + T[:3, 3]
    return v, np.asarray(model.triangles)


@pytest.fixture(scope="module")
def template():
    return template_from_model(tee_pipe(radius_m=R_M, length_m=RUN_M, branch_length_m=BRANCH_M), cache_dir=False)


FLOOR = _box([-0.5, -0.5, -0.02], [0.5, 0.5, 0.0])


@pytest.mark.slow
def test_elbow_on_the_floor_is_no_tee_even_one_sided_its_arms_cover_the_corner(template):
    # each arm's cylinder reaches a radius past the other's axis; a T's branch stops at its run's
    elbow = elbow_pipe(radius_m=R_M, arm_length_m=BRANCH_M)
    sm, eye = _parse([FLOOR, _posed(elbow, _on_floor(elbow, 0.4))])
    assert len(sm.cylinders) == 2
    assert detect(template, sm) == []
    assert detect(template, sm, one_sided=True) == []
    assert detect(template, sm, viewpoint=eye) == []


@pytest.mark.slow
def test_two_pipes_in_the_shape_of_a_one_sided_tee_are_no_tee_the_floor_is_seen_beyond(template):
    # a pipe ending a radius past where a second one abuts it: a T hidden beyond its junction
    # would look the same, but here the camera sees the floor where the rest of the run would be
    end = 0.02
    run = straight_pipe(radius_m=R_M, length_m=RUN_M / 2 + end)
    branch = straight_pipe(radius_m=R_M, length_m=BRANCH_M - R_M)
    T_run = _on_floor(run, 0.4) @ _shift(-(RUN_M / 2 - end) / 2, 0.0)
    T_branch = _on_floor(branch, 0.4) @ _shift(0.0, R_M + (BRANCH_M - R_M) / 2) @ _turn_z(np.pi / 2)
    sm, eye = _parse([FLOOR, _posed(run, T_run), _posed(branch, T_branch)])
    assert detect(template, sm) == []  # one-sided: not reported without the views ...
    assert len(detect(template, sm, one_sided=True)) == 1  # ... a T hidden beyond its junction fits ...
    assert detect(template, sm, viewpoint=eye) == []  # ... but the views show nothing there


def _shift(x, y):
    T = np.eye(4)
    T[:2, 3] = x, y
    return T


def _turn_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


@pytest.mark.slow
def test_tee_hidden_past_its_junction_by_an_occluder_is_found_at_its_pose_with_the_views(template):
    tee = tee_pipe(radius_m=R_M, length_m=RUN_M, branch_length_m=BRANCH_M)
    T_true = _on_floor(tee, 0.4)
    # a block a third of the way from the run's +x end to the camera: its shadow hides the run from
    # 4 cm past the branch's axis to its end
    hidden = T_true[:3, 3] + T_true[:3, 0] * (0.04 + (RUN_M / 2 - 0.04) / 2)
    at = hidden + (EYE - hidden) / 3
    slab = _box(at - 0.035, at + 0.035)
    sm, eye = _parse([FLOOR, _posed(tee, T_true), slab])
    assert detect(template, sm) == []  # one-sided: an elbow would look the same from here ...
    dets = detect(template, sm, viewpoint=eye)  # ... but the camera did not see beyond the corner
    assert len(dets) == 1
    d = dets[0]
    assert d.one_sided == (0,) and d.completeness == pytest.approx(0.75)
    dt, dr = _pose_error(d, T_true)
    assert dt < POSE_TOL_M and dr < POSE_TOL_DEG


def _pose_error(d, T_true) -> tuple[float, float]:
    """(metres, degrees) from the truth, the nearest of the T's symmetric poses (the bench's rule)."""
    errs = []
    for Tt in (T_true, T_true @ np.diag([-1.0, 1.0, -1.0, 1.0])):  # the T's half-turn symmetry
        for T in [d.pose, *d.symmetric_poses]:
            dr = np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ Tt[:3, :3]) - 1) / 2, -1, 1)))
            errs.append((float(np.linalg.norm(T[:3, 3] - Tt[:3, 3])), dr))
    return min(errs, key=lambda e: e[0] / POSE_TOL_M + e[1] / POSE_TOL_DEG)


@pytest.mark.slow
def test_tee_whose_hidden_side_shows_its_end_face_is_found_the_face_is_its_own():
    # the run hidden from 3 cm past the branch to just short of its end, whose face the camera
    # sees; a template 4 mm longer than the pipe (a parsed template's length, or the pose's error
    # along the run) reaches past that face, which must not count as something inside the T
    tee = tee_pipe(radius_m=R_M, length_m=RUN_M, branch_length_m=BRANCH_M)
    longer = template_from_model(
        tee_pipe(radius_m=R_M, length_m=RUN_M + 0.004, branch_length_m=BRANCH_M), cache_dir=False
    )
    T_true = _on_floor(tee, -1.43)  # the run's +x end faces the camera
    hidden = T_true[:3, 3] + T_true[:3, 0] * 0.055
    at = hidden + (EYE - hidden) / 3
    sm, eye = _parse([FLOOR, _posed(tee, T_true), _box(at - 0.025, at + 0.025)])
    v = sm.points - T_true[:3, 3]
    along = v @ T_true[:3, 0]
    off = np.linalg.norm(v - along[:, None] * T_true[:3, 0], axis=1)
    assert ((along > RUN_M / 2 - 0.005) & (off < R_M - 0.01)).sum() > 20  # the end face is seen
    dets = detect(longer, sm, viewpoint=eye)
    assert len(dets) == 1 and dets[0].one_sided == (0,)
    dt, dr = _pose_error(dets[0], T_true)
    assert dt < POSE_TOL_M and dr < POSE_TOL_DEG


@pytest.mark.slow
@pytest.mark.parametrize("pipe", ["tee", "straight"])
def test_tee_whose_branch_shows_too_little_for_a_fit_is_placed_by_its_run_with_the_views(template, pipe):
    # a block between the camera and the branch's outer part: what shows of the branch is too
    # little for a cylinder of its own, so only the run is fitted; its points on the branch's place
    # and the views place the T. A straight pipe there (no branch) is no T.
    tee = tee_pipe(radius_m=R_M, length_m=RUN_M, branch_length_m=BRANCH_M)
    model = tee if pipe == "tee" else straight_pipe(radius_m=R_M, length_m=RUN_M)
    T_true = _on_floor(tee, 2.0)
    hidden = T_true[:3, 3] + T_true[:3, 1] * (R_M + 0.7 * (BRANCH_M - R_M))
    at = hidden + (EYE - hidden) / 3
    sm, eye = _parse([FLOOR, _posed(model, T_true), _box(at - 0.03, at + 0.03)])
    assert detect(template, sm) == []  # one run: the matcher cannot place a T
    dets = detect(template, sm, viewpoint=eye)
    if pipe == "straight":
        assert dets == []
        return
    assert len(dets) == 1 and dets[0].completeness == 1.0 and len(dets[0].matches) == 1
    dt, dr = _pose_error(dets[0], T_true)
    assert dt < POSE_TOL_M and dr < POSE_TOL_DEG


def test_a_viewpoint_that_fits_neither_one_sensor_nor_the_points_is_refused(template):
    from perception.errors import TemplateError

    sm, _ = _parse([FLOOR])
    with pytest.raises(TemplateError, match=r"viewpoint must be \(3,\) or one row per input point"):
        detect(template, sm, viewpoint=np.zeros((5, 3)))
