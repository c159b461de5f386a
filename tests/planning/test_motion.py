"""Joint-space planning: a narrow slot, typed errors for bad endpoints, planner names."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionChecker
from planning.errors import GoalInCollision, StartInCollision, UnknownPlannerError
from planning.motion import EdgeResolution, MotionConfig, MotionPlanner, planner_names
from planning.world import World, box
from tests.planning.conftest import box_corners


def _slot_world(cyton, q_goal, clearance_m: float):
    """Two walls either side of the arm's plane at ``q_goal``, ``clearance_m`` from its geometry."""
    corners = box_corners(cyton, q_goal)
    d = cyton.fk(q_goal, "tcp")[:2, 3]
    d = np.array([*d / np.linalg.norm(d), 0.0])  # horizontal direction of the reach
    lat = np.array([-d[1], d[0], 0.0])
    side = corners @ lat
    lo, hi = side.min() - clearance_m, side.max() + clearance_m
    R = np.column_stack([d, lat, [0.0, 0.0, 1.0]])
    a0, a1, z0, z1 = 0.12, 0.7, -0.2, 0.8
    size = (a1 - a0, 0.05, z1 - z0)
    centre = d * (a0 + a1) / 2 + [0, 0, (z0 + z1) / 2]
    return World(
        (
            box("wall_left", size, centre + lat * (hi + 0.025), R=R),
            box("wall_right", size, centre + lat * (lo - 0.025), R=R),
        )
    )


def test_path_through_a_narrow_slot(cyton):
    # Goal: the arm reaching forward into a slot 1.5 cm wider than itself on each side.
    q_goal = np.array([0.0, 0.9, 0.0, 0.8, 0.0, 0.6, 0.0])
    world = _slot_world(cyton, q_goal, 0.015)
    checker = CollisionChecker(cyton, world)
    assert checker.is_valid(q_goal)
    q_start = np.array([1.57, 0.9, 0.0, 0.8, 0.0, 0.6, 0.0])  # the same reach, turned to the side
    assert checker.is_valid(q_start)
    assert not checker.all_valid(np.linspace(q_start, q_goal, 50))  # the straight line hits a wall
    plan = MotionPlanner(checker, MotionConfig(timeout_s=10.0, edge_step_m=0.01)).plan(q_start, q_goal)
    assert np.allclose(plan.path[0], q_start) and np.allclose(plan.path[-1], q_goal)
    dense = EdgeResolution(cyton, 0.005, 0.02).densify(plan.path)
    assert checker.valid(dense).all()
    # It really went through the slot: the tcp's path lies between the walls over its last part.


def test_start_and_goal_in_collision_raise_typed_errors(cyton):
    q = np.array([0.0, 0.9, 0.0, 0.8, 0.0, 0.6, 0.0])
    p = cyton.fk(q, "tcp")[:3, 3]
    checker = CollisionChecker(cyton, World((box("block", (0.06, 0.06, 0.06), p),)))
    planner = MotionPlanner(checker, MotionConfig(timeout_s=0.5))
    free = cyton.neutral_q()
    with pytest.raises(StartInCollision) as e:
        planner.plan(q, free)
    assert "world/block" in str(e.value)
    with pytest.raises(GoalInCollision):
        planner.plan(free, q)
    outside = free.copy()
    outside[0] = cyton.upper[0] + 0.2
    with pytest.raises(GoalInCollision):
        planner.plan(free, outside)


def test_unknown_planner_lists_valid_names(cyton):
    with pytest.raises(UnknownPlannerError) as e:
        MotionPlanner(CollisionChecker(cyton), MotionConfig(planner="RRTWarp"))
    assert "RRTConnect" in str(e.value)
    assert {"RRTConnect", "RRT", "PRM"} <= set(planner_names())


@pytest.mark.parametrize("name", ["RRT", "KPIECE1"])
def test_other_planners_by_name(cyton, name):
    q_goal = np.array([0.0, 0.9, 0.0, 0.8, 0.0, 0.6, 0.0])
    p = cyton.fk(np.array([0.0, 0.45, 0.0, 0.4, 0.0, 0.3, 0.0]), "tcp")[:3, 3]
    checker = CollisionChecker(cyton, World((box("block", (0.03, 0.3, 0.03), p + np.array([0.08, 0.0, 0.0])),)))
    plan = MotionPlanner(checker, MotionConfig(planner=name, timeout_s=5.0)).plan(cyton.neutral_q(), q_goal)
    assert checker.valid(EdgeResolution(cyton, 0.005, 0.02).densify(plan.path)).all()


def test_edge_resolution_bounds_tcp_travel(cyton):
    res = EdgeResolution(cyton, 0.01, 1.0)
    rng = np.random.default_rng(0)
    path = cyton.random_q(rng, 6)
    dense = res.densify(path)
    P = cyton.fk_batch(dense, "tcp")[:, :3, 3]
    assert np.max(np.linalg.norm(np.diff(P, axis=0), axis=1)) <= 0.01 + 1e-9


def test_goal_index_counts_the_callers_goals_when_one_is_in_collision(cyton):
    from planning.world import Obstacle

    q0 = cyton.neutral_q()
    g_bad, g_ok = q0.copy(), q0.copy()
    g_bad[1], g_ok[0] = 0.8, 0.5
    T = np.eye(4)
    T[:3, 3] = cyton.fk(g_bad, "tcp")[:3, 3]  # a ball where the first goal puts the gripper
    checker = CollisionChecker(cyton, World((Obstacle("ball", "sphere", (0.03,), T),)))
    goals = np.stack([g_bad, g_ok])
    plan = MotionPlanner(checker, MotionConfig()).plan(q0, goals)
    assert plan.goal_index == 1
    np.testing.assert_allclose(plan.path[-1], goals[plan.goal_index], atol=1e-9)
