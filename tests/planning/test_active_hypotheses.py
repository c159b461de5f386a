"""Where the rest of a partly seen T may be: part hypotheses pruned by seen-free space and the box.

And a detection tested against the depth images: the true T stays, one in the air goes.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from perception.camera import Intrinsics
from perception.graph import CylinderGraph, Node
from planning.active import ActiveConfig, ActivePerception, Workcell

FLOOR_Z = -0.2
R = 0.012


@pytest.fixture(scope="module")
def cyton():
    from robot import load_robot

    return load_robot("cyton")


def _loop(cyton) -> ActivePerception:
    """A loop over a 30 x 25 cm box; arm and camera stand-ins (nothing is captured here)."""
    T_box = np.eye(4)
    T_box[:3, 3] = (0.3, 0.0, FLOOR_Z)
    T_table = np.eye(4)
    T_table[:3, 3] = (0.3, 0.0, FLOOR_Z - 0.01)
    workcell = Workcell(T_box, (0.3, 0.25, 0.1), 0.01, T_table, (0.8, 0.8))
    run = Node(0, R, 0.16, np.zeros(3), np.array([1.0, 0, 0]))
    branch = Node(1, R, 0.08, np.array([0, 0.04, 0]), np.array([0, 1.0, 0]))
    template = SimpleNamespace(name="tee", graph=CylinderGraph((run, branch), ((0, 1, 0.04),)))
    arm = SimpleNamespace(joint_names=cyton.joint_names, read_q=lambda: cyton.neutral_q())
    camera = SimpleNamespace(intrinsics=Intrinsics.preset("xtion"))
    return ActivePerception(cyton, arm, camera, np.eye(4), template, workcell, ActiveConfig(grid_voxel_m=0.01))


def test_only_the_hypotheses_in_unseen_space_survive(cyton):
    """A T on the floor, its run seen from above, its branch (+y) in a shadow: where can the branch be?"""
    loop = _loop(cyton)
    z_axis = FLOOR_Z + R
    # seen: the floor around the T, except the branch's shadow (x 0.27..0.33, y 0..0.09), and the run's top
    g = np.arange(-0.14, 0.14, 0.004)
    x, y = np.meshgrid(0.3 + g, g * 0.85)
    floor = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, FLOOR_Z)])
    shadow = (np.abs(floor[:, 0] - 0.3) < 0.03) & (floor[:, 1] > -0.005) & (floor[:, 1] < 0.09)
    under_run = (np.abs(floor[:, 0] - 0.3) < 0.08) & (np.abs(floor[:, 1]) < R)
    s, phi = np.meshgrid(np.arange(-0.08, 0.08, 0.004), np.linspace(0.2, np.pi - 0.2, 12))
    run_top = np.column_stack([0.3 + s.ravel(), R * np.cos(phi.ravel()), z_axis + R * np.sin(phi.ravel())])
    loop.grid.integrate(np.vstack([floor[~shadow & ~under_run], run_top]), origin_base=np.array([0.3, 0.0, 0.35]))
    seen_run = SimpleNamespace(
        center=np.array([0.3, 0.0, z_axis]), axis=np.array([1.0, 0, 0]), length_m=0.16, radius_m=R
    )
    loop._last_scene = SimpleNamespace(cylinders=[seen_run])

    parts = loop._part_hypotheses(loop.grid.states())
    assert len(parts) == 1
    pts, _ = parts[0]
    # 12 turns about the run, each either way round the axis, were tried (24 poses); the branch up,
    # sideways into -y and into the floor are dropped: at most 3 turns (6 poses) are left
    assert 2 <= len(pts) <= 6
    branch = pts[:, -8 * 9 :, :]  # the branch's 8 x 9 samples come last (the template's node order)
    centres = branch.mean(axis=1)
    # every survivor puts its branch over the shadow (+y; the space above it was never seen), none
    # into the floor; the true one (flat along +y) is among them
    assert np.all(centres[:, 1] > 0.015)
    assert np.all(centres[:, 2] > z_axis - 0.005)
    assert np.min(np.linalg.norm(centres - [0.3, 0.04, z_axis], axis=1)) < 1e-6


@pytest.mark.parametrize("mirror_seen", [True, False])
def test_a_complete_tee_ends_the_search_only_once_a_crosss_fourth_arm_is_ruled_out(cyton, mirror_seen):
    """A T on the floor seen whole from above; the place beside its run where a cross's fourth arm
    would lie (-y) is either seen through to the floor, or hidden (its floor never seen)."""
    loop = _loop(cyton)
    z_axis = FLOOR_Z + R
    g = np.arange(-0.14, 0.14, 0.004)
    x, y = np.meshgrid(0.3 + g, g * 0.85)
    floor = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, FLOOR_Z)])
    under_tee = ((np.abs(floor[:, 0] - 0.3) < 0.08) & (np.abs(floor[:, 1]) < R)) | (
        (np.abs(floor[:, 0] - 0.3) < R) & (floor[:, 1] > 0) & (floor[:, 1] < 0.08)
    )
    fourth_arm = (np.abs(floor[:, 0] - 0.3) < 0.03) & (floor[:, 1] < 0) & (floor[:, 1] > -0.09)
    keep = ~under_tee & (mirror_seen | ~fourth_arm)
    loop.grid.integrate(floor[keep], origin_base=np.array([0.3, 0.0, 0.35]))
    T = np.eye(4)
    T[:3, 3] = (0.3, 0.0, z_axis)
    tee = SimpleNamespace(pose=T, completeness=1.0)

    assert loop._complete(tee, looked=False) == mirror_seen
    assert loop._complete(tee, looked=True)  # one view went to see that place: taken as it is
    if not mirror_seen:  # the next view is scored for that place, on the run's other side
        scorer, centres = loop._scorer(tee, loop._seen_states())
        assert len(scorer._pts) >= 4 and np.all(scorer._pts[:, 1] < -R)
        assert centres[0][1] < -R


def _depth_views(origins, T_tee):
    """Depth images of the test T (``tee_pipe``'s mesh at ``T_tee``) on a floor, from cameras at
    ``origins`` looking at it: [(depth, intrinsics)], [T_base_camera]."""
    import open3d as o3d

    from perception.sim.pipes import tee_pipe
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import NamedMesh
    from perception.views import look_at

    tee = tee_pipe(radius_m=R, length_m=0.16, branch_length_m=0.08)
    floor = o3d.geometry.TriangleMesh.create_box(0.6, 0.6, 0.02)
    floor_v = np.asarray(floor.vertices) + np.array([0.0, -0.3, FLOOR_Z - 0.02])
    meshes = [
        NamedMesh("floor", 1, floor_v, np.asarray(floor.triangles, np.int32)),
        NamedMesh(
            "tee", 2, np.asarray(tee.vertices) @ T_tee[:3, :3].T + T_tee[:3, 3], np.asarray(tee.triangles, np.int32)
        ),
    ]
    k = Intrinsics.preset("xtion")
    renderer = DepthRenderer(meshes, k)
    cameras = [look_at(np.asarray(o, float), T_tee[:3, 3]) for o in origins]
    return [(renderer.render(T).depth, k) for T in cameras], tuple(cameras)


def test_a_true_tee_seen_at_grazing_angles_is_not_taken_for_free_space(cyton):
    """Seen from above and at grazing angles (rays along its flanks pass a millimetre of pose
    error beside it), the true T's template surface is seen through on well under
    max_seen_through of the rays that reach it (measured: 1 %), while the same T lifted 4 cm into
    the air the cameras saw through goes."""
    loop = _loop(cyton)
    T = np.eye(4)
    T[:3, 3] = (0.3, 0.0, FLOOR_Z + R)
    origins = ((0.31, -0.03, 0.35), (0.3, -0.35, -0.05), (-0.05, 0.1, 0.0), (0.65, 0.2, 0.05))
    loop._depths, cameras = _depth_views(origins, T)
    off = T.copy()
    off[:3, 3] += (0.001, -0.001, 0.001)  # a detection's pose error
    for pose in (T, off):
        assert loop._consistent_with_free_space(SimpleNamespace(pose=pose), cameras)
    lifted = T.copy()
    lifted[2, 3] += 0.04  # where the cameras saw through to the floor
    assert not loop._consistent_with_free_space(SimpleNamespace(pose=lifted), cameras)


@pytest.mark.parametrize("covered", [True, False])
def test_the_next_best_view_does_not_go_to_see_a_crosss_fourth_arm_no_view_can_show(cyton, covered):
    """The complete T above, the place of a cross's fourth arm never seen: under a pile (a shell
    of seen surface over and around it) no reachable view can show it, and the next best view
    does not move (the loop then takes the T as it is); open above, it goes there."""
    loop = _loop(cyton)
    moves = []
    loop.arm.execute = moves.append
    z_axis = FLOOR_Z + R
    g = np.arange(-0.14, 0.14, 0.004)
    x, y = np.meshgrid(0.3 + g, g * 0.85)
    floor = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, FLOOR_Z)])
    under = (np.abs(floor[:, 0] - 0.3) < 0.08) & (np.abs(floor[:, 1]) < R)
    under |= (np.abs(floor[:, 0] - 0.3) < R) & (floor[:, 1] > 0) & (floor[:, 1] < 0.08)
    place = (np.abs(floor[:, 0] - 0.3) < 0.05) & (floor[:, 1] < -0.005) & (floor[:, 1] > -0.11)
    above = np.array([0.3, 0.0, 0.35])
    loop.grid.integrate(floor[~under & ~place], origin_base=above)
    if covered:  # the pile's surface: a lid 6 cm up and its four sides down to the floor
        s = np.arange(0.0, 1.0001, 0.04)
        u, v = np.meshgrid(s, s)
        u, v = u.ravel(), v.ravel()
        lo, hi = np.array([0.24, -0.125, FLOOR_Z]), np.array([0.36, -0.005, FLOOR_Z + 0.06])
        size = hi - lo
        # each face seen from outside it: (the axis across it, its low or high end, the camera)
        faces = (
            (2, 1, above), (0, 0, (0.0, -0.06, 0.1)), (0, 1, (0.6, -0.06, 0.1)), (1, 0, (0.3, -0.4, 0.1)),
            (1, 1, (0.3, 0.3, 0.1)),
        )  # fmt: skip
        for axis, end, origin in faces:
            face = np.tile(lo, (u.size, 1))
            face[:, axis] += end * size[axis]
            across = [k for k in range(3) if k != axis]
            face[:, across] += np.column_stack([u, v]) * size[across]
            loop.grid.integrate(face, origin_base=np.array(origin))
    T = np.eye(4)
    T[:3, 3] = (0.3, 0.0, z_axis)
    tee = SimpleNamespace(pose=T, completeness=1.0)
    assert not loop._complete(tee, looked=False)  # the fourth arm's place is not seen

    score = loop._next_view(tee)
    if covered:
        assert score is None and moves == []
    else:
        assert score is not None and len(moves) == 1
