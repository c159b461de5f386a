"""Fixtures of the planning tests: robots and small worlds built once per module."""

from __future__ import annotations

import numpy as np
import pytest

from planning.world import Obstacle, World, box, pose_from_axis


@pytest.fixture(scope="session")
def panda():
    from robot import load_robot

    return load_robot("panda")


def pipe_on_table(radius_m: float = 0.01, x_m: float = 0.3, y_m: float = 0.0) -> World:
    """A straight pipe lying along y on a table top 5 cm below the Cyton's base."""
    table = box("table", (0.8, 0.8, 0.04), (0.3, 0.0, -0.07), role="table")
    T = pose_from_axis((x_m, y_m, -0.05 + radius_m), (0.0, 1.0, 0.0))
    pipe = Obstacle("pipe/0", "cylinder", (radius_m, 0.16), T, target="pipe", role="pipe")
    return World((table, pipe), {"pipe": "straight"})


@pytest.fixture(scope="session")
def table_world() -> World:
    return pipe_on_table()


def box_corners(robot, q) -> np.ndarray:
    """World corners (8 per box) of the robot's box-shaped collision geometry at ``q``."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, np.asarray(q, float))
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    out = []
    for g in robot.collision_model.geometryObjects:
        M = (data.oMi[g.parentJoint] * g.placement).homogeneous
        local = signs * np.asarray(g.geometry.halfSide)
        out.append(local @ M[:3, :3].T + M[:3, 3])
    return np.vstack(out)
