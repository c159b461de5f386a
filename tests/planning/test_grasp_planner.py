"""plan_grasp end to end: a pick on a table, the dense re-check, execution on the simulated arm."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionChecker
from planning.errors import GraspDoesNotFit, NoReachableGrasp, StartInCollision, TrajectoryCheckError
from planning.grasp_planner import GraspPlanConfig, dense_check, plan_grasp
from planning.motion import EdgeResolution
from planning.world import Obstacle, World, bin_obstacles, box, pose_from_axis
from tests.planning.conftest import pipe_on_table


@pytest.fixture(scope="module")
def pick(cyton, table_world):
    return plan_grasp(cyton, table_world, "pipe")


def test_pick_on_a_table(cyton, table_world, pick):
    approach, retreat = pick.approach, pick.retreat
    assert np.allclose(approach.q[0], pick.q_start) and np.allclose(approach.q[-1], pick.q_grasp, atol=1e-9)
    assert np.allclose(retreat.q[0], pick.q_grasp, atol=1e-9)
    T = cyton.fk(pick.q_grasp, "tcp")
    assert np.linalg.norm(T[:3, 3] - pick.grasp.T_base_grasp[:3, 3]) < 1e-3
    assert np.linalg.norm(cyton.fk(pick.q_pregrasp, "tcp")[:3, 3] - pick.grasp.T_base_pregrasp[:3, 3]) < 1e-3
    lift = cyton.fk(pick.q_lift, "tcp")[:3, 3] - T[:3, 3]
    # Straight up, 8 cm or as far as the arm can follow (at least 4 cm).
    assert 0.04 - 1e-3 <= lift[2] <= 0.08 + 1e-3 and np.linalg.norm(lift[:2]) < 1e-3
    assert abs(lift[2] - pick.stats["lift_m"]) < 1e-3  # IK tolerance
    # Independent re-check, twice as dense as the planner's, with a fresh checker.
    fresh = CollisionChecker(cyton, table_world)
    dense_check(fresh, EdgeResolution(cyton, 0.005, 0.02), approach)
    for traj in (approach, retreat):
        assert np.all(traj.max_velocity() <= cyton.velocity_limits * 1.001)
    assert {"total_s", "ik_s", "motion_s", "timing_s", "check_s"} <= set(pick.timings_s)


def test_dense_recheck_catches_a_path_made_invalid(cyton, table_world, pick):
    # An obstacle dropped onto the middle of the planned motion: the re-check must find it.
    traj = pick.approach
    P = cyton.fk_batch(traj.q, "tcp")[:, :3, 3]
    far = np.minimum(np.linalg.norm(P - P[0], axis=1), np.linalg.norm(P - P[-1], axis=1))
    p = P[np.argmax(far)]  # the point of the motion farthest from both of its ends
    assert far.max() > 0.05
    world = table_world.with_obstacles([box("intruder", (0.03, 0.03, 0.03), p)])
    checker = CollisionChecker(cyton, world)
    assert checker.valid(traj.q[[0, -1]]).all()
    with pytest.raises(TrajectoryCheckError) as e:
        dense_check(checker, EdgeResolution(cyton, 0.01, 0.05), traj)
    assert "world/intruder" in str(e.value)
    # A thin plate between two samples: missed by checking the samples, caught by the dense re-check.
    from robot import JointTrajectory

    q0, q1 = pick.q_start, pick.q_start.copy()
    q1[1] += 0.6
    p0, p1 = cyton.fk(q0, "tcp")[:3, 3], cyton.fk(q1, "tcp")[:3, 3]
    plate = box("plate", (0.002, 0.2, 0.2), (p0 + p1) / 2, R=_facing(p1 - p0))
    checker = CollisionChecker(cyton, table_world.with_obstacles([plate]))
    two = JointTrajectory(np.array([0.0, 1.0]), np.stack([q0, q1]))
    assert checker.valid(two.q).all()
    with pytest.raises(TrajectoryCheckError):
        dense_check(checker, EdgeResolution(cyton, 0.01, 0.05), two)


def _facing(n):
    n = np.asarray(n, float) / np.linalg.norm(n)
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, n)
    y /= np.linalg.norm(y)
    return np.column_stack([n, y, np.cross(n, y)])


def test_execution_on_the_simulated_arm(cyton, pick):
    from robot import SimulatedArm

    arm = SimulatedArm(cyton, q0=pick.q_start)
    arm.gripper_open()
    arm.execute(pick.approach)
    arm.gripper_close()
    arm.execute(pick.retreat)
    assert np.max(np.abs(arm.read_q() - pick.q_lift)) < 1e-6
    t, q = arm.history()
    # The arm followed the approach: its positions stay on the trajectory at every control step.
    n = np.searchsorted(t, pick.approach.duration_s, side="right")
    assert np.max(np.abs(q[:n] - pick.approach.sample(t[:n]))) < 1e-6


def test_typed_errors(cyton, table_world):
    with pytest.raises(GraspDoesNotFit, match=r"radii \[0.02\] m, the open gripper grasps radii up to 0.0130 m"):
        plan_grasp(cyton, pipe_on_table(radius_m=0.02), "pipe")
    with pytest.raises(NoReachableGrasp):
        plan_grasp(cyton, pipe_on_table(x_m=1.5), "pipe")  # beyond the arm's reach
    q = cyton.neutral_q()
    blocked = table_world.with_obstacles([box("block", (0.05, 0.05, 0.05), cyton.fk(q, "tcp")[:3, 3])])
    with pytest.raises(StartInCollision):
        plan_grasp(cyton, blocked, "pipe", q_start=q)


# The demo's bin: floor 22.5 cm below the Cyton's base, on a table 1 cm lower.
_BOX_FLOOR_Z = -0.225


def _pipe_in_box(parts: list[tuple[float, tuple, tuple]], name: str = "tee") -> World:
    """Cylinders (length_m, centre, axis) of radius 12 mm lying on the box floor, and the box."""
    r = 0.012
    T_box = np.eye(4)
    T_box[:3, 3] = (0.30, 0.0, _BOX_FLOOR_Z)
    obstacles = [
        Obstacle(f"{name}/{k}", "cylinder", (r, length), pose_from_axis((x, y, _BOX_FLOOR_Z + r), axis), name, "pipe")
        for k, (length, (x, y), axis) in enumerate(parts)
    ]
    obstacles += bin_obstacles(T_box, (0.36, 0.28, 0.12), 0.01, 0.01)
    obstacles.append(box("table", (1.2, 1.0, 0.04), (0.3, 0.0, _BOX_FLOOR_Z - 0.01 - 0.02), role="table"))
    return World(tuple(obstacles), {name: name})


@pytest.mark.parametrize(
    "parts",
    [
        [(0.12, (0.28, 0.0), (1.0, 0.0, 0.0))],  # a straight pipe along the box
        # The demo's shortest T: run 8 cm, branch 4 cm from the run's axis (grasps fit between
        # the junction and the run's ends only).
        [(0.08, (0.28, 0.0), (1.0, 0.0, 0.0)), (0.04, (0.28, 0.02), (0.0, 1.0, 0.0))],
    ],
    ids=["straight", "short_tee"],
)
def test_pipe_on_the_box_floor_is_grasped_from_above(cyton, parts):
    world = _pipe_in_box(parts)
    plan = plan_grasp(cyton, world, "tee")
    assert plan.grasp.approach[2] < -0.95  # from above: nothing else fits between pipe and floor
    # The fingertips straddle the pipe without reaching the floor (1 mm: their corners' FK).
    tips = cyton.fk(plan.q_grasp, "fingertip")[2, 3]
    assert tips > _BOX_FLOOR_Z + 1e-3
    # Re-checked against the padded world the planner used, and the real one at half its step.
    padded = CollisionChecker(cyton, world, GraspPlanConfig().collision, exact=("tee/0", "tee/1")[: len(parts)])
    for checker, res in ((padded, EdgeResolution(cyton, 0.01, 0.05)), (CollisionChecker(cyton, world), None)):
        res = res or EdgeResolution(cyton, 0.005, 0.02)
        dense_check(checker, res, plan.approach)
    lift = CollisionChecker(
        cyton,
        world.without(o.name for o in world.target_parts("tee")),
        GraspPlanConfig().collision,
        attached=world.target_parts("tee"),
        attach_q=plan.q_grasp,
        attached_rest_m=GraspPlanConfig().rest_contact_m,
    )
    dense_check(lift, EdgeResolution(cyton, 0.01, 0.05), plan.retreat)


def test_a_pipe_too_short_to_grasp_is_not_called_too_thick(cyton):
    # 12 mm radius fits the 30 mm opening; 2 cm of length leaves no room for the 14 mm fingers.
    world = _pipe_in_box([(0.02, (0.28, 0.0), (1.0, 0.0, 0.0))])
    with pytest.raises(NoReachableGrasp, match="no grasp point") as e:
        plan_grasp(cyton, world, "tee")
    assert not isinstance(e.value, GraspDoesNotFit)


def test_a_pipe_lying_on_the_target_blocks_the_lift(cyton):
    # The target rests on the floor (touching it: that does not hold it) and another pipe rests
    # across its far end: the hand fits at the near end, but lifting would carry the other pipe.
    world = _pipe_in_box([(0.16, (0.26, 0.0), (1.0, 0.0, 0.0))])
    on_top = pose_from_axis((0.32, 0.0, _BOX_FLOOR_Z + 0.036), (0.0, 1.0, 0.0))
    world = world.with_obstacles([Obstacle("other/0", "cylinder", (0.012, 0.1), on_top, role="pipe")])
    with pytest.raises(NoReachableGrasp, match=r"[1-9]\d* without a free lift"):
        plan_grasp(cyton, world, "tee")
