"""MotionBenchMaker loader and a few problems solved with the Panda (skips without the data)."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionChecker
from planning.errors import PlanningInputError
from planning.mbm import load_mbm, mbm_panda
from planning.motion import EdgeResolution, MotionConfig, MotionPlanner


@pytest.fixture(scope="module")
def problems(shared_data):
    folder = shared_data / "planning" / "mbm_panda"
    if not (folder / "problems.json").is_file():
        pytest.skip(f"MotionBenchMaker problems absent at {folder}")
    return load_mbm(folder)


def test_loader_counts_and_shapes(problems, shared_data):
    assert len(problems) == 699  # the valid ones, as the data's README says
    sets = {p.set_name for p in problems}
    assert len(sets) == 7
    p = problems[0]
    assert p.start.shape == (7,) and all(g.shape == (7,) for g in p.goals)
    boxes = [o for o in p.world.obstacles if o.kind == "box"]
    assert boxes and all(np.all(np.asarray(o.size_m) > 0) for o in boxes)
    with pytest.raises(PlanningInputError, match="valid"):
        load_mbm(shared_data / "planning" / "mbm_panda", sets=["kitchen"])


def test_starts_and_goals_valid_with_the_mbm_panda(problems):
    robot = mbm_panda()
    bad = 0
    for p in problems[::25]:
        lo = np.minimum(robot.lower, np.minimum(p.start, p.goals[0]))
        hi = np.maximum(robot.upper, np.maximum(p.start, p.goals[0]))
        checker = CollisionChecker(robot, p.world, limits=(lo, hi))
        bad += int(not checker.valid(np.stack([p.start, *p.goals])).all())
    assert bad == 0


@pytest.mark.slow
@pytest.mark.parametrize("index", [0, 250, 500])
def test_a_few_problems_solved(problems, index):
    robot = mbm_panda()
    p = problems[index]
    lo = np.minimum(robot.lower, np.minimum(p.start, p.goals[0]))
    hi = np.maximum(robot.upper, np.maximum(p.start, p.goals[0]))
    checker = CollisionChecker(robot, p.world, limits=(lo, hi))
    plan = MotionPlanner(checker, MotionConfig(timeout_s=10.0, range_rad=0.5)).plan(p.start, p.goals)
    assert np.allclose(plan.path[0], p.start) and np.allclose(plan.path[-1], p.goals[plan.goal_index])
    dense = EdgeResolution(robot, 0.01, 0.05, "panda_hand_tcp").densify(plan.path)
    assert checker.valid(dense).all()
