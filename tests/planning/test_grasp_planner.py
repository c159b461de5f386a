"""plan_grasp end to end: a pick on a table, the dense re-check, execution on the simulated arm."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionChecker
from planning.errors import NoReachableGrasp, StartInCollision, TrajectoryCheckError
from planning.grasp_planner import dense_check, plan_grasp
from planning.motion import EdgeResolution
from planning.world import box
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
    with pytest.raises(NoReachableGrasp, match="fits the gripper"):
        plan_grasp(cyton, pipe_on_table(radius_m=0.02), "pipe")
    with pytest.raises(NoReachableGrasp):
        plan_grasp(cyton, pipe_on_table(x_m=1.5), "pipe")  # beyond the arm's reach
    q = cyton.neutral_q()
    blocked = table_world.with_obstacles([box("block", (0.05, 0.05, 0.05), cyton.fk(q, "tcp")[:3, 3])])
    with pytest.raises(StartInCollision):
        plan_grasp(cyton, blocked, "pipe", q_start=q)
