"""Grasp candidates: geometry of each grasp relative to the cylinder, and the gripper's limits."""

from __future__ import annotations

import numpy as np

from planning.grasps import GraspConfig, grasp_candidates, gripper_geometry
from planning.world import Obstacle, World, pose_from_axis
from tests.planning.conftest import pipe_on_table


def test_gripper_geometry_from_the_urdf(cyton):
    g = gripper_geometry(cyton)
    assert abs(g.opening_m - 0.030) < 1e-9  # the URDF's finger limit, 0.015 each
    assert g.palm_z_m < 0 < g.tip_z_m
    assert 0.005 < g.finger_width_m < 0.03


def test_candidates_straddle_the_axis(cyton, table_world):
    g = gripper_geometry(cyton)
    cfg = GraspConfig()
    cands = grasp_candidates(table_world, "pipe", g, cfg)
    assert len(cands) > 10
    pipe = table_world.target_parts("pipe")[0]
    axis, c = pipe.axis, pipe.center
    r, length = pipe.size_m
    for k in cands:
        depth = k.depth_m
        assert r + cfg.clearance_m + g.palm_z_m - 1e-12 <= depth <= g.tip_z_m - cfg.min_overlap * r + 1e-12
        T = k.T_base_grasp
        assert abs(T[:3, 2] @ axis) < 1e-9  # approach perpendicular to the axis
        assert abs(abs(T[:3, 0] @ axis) - 1) < 1e-9  # tcp x along the axis, fingers close across it
        on_axis = T[:3, 3] + depth * T[:3, 2]  # the point between the pads
        rel = on_axis - c
        assert np.linalg.norm(rel - (rel @ axis) * axis) < 1e-9
        assert abs(rel @ axis) <= length / 2 - g.finger_width_m / 2 - cfg.end_margin_m + 1e-9
        pre = k.T_base_pregrasp[:3, 3]
        assert abs(np.linalg.norm(pre - T[:3, 3]) - cfg.pregrasp_m) < 1e-9
        assert np.arccos(np.clip(-T[2, 2], -1, 1)) <= cfg.max_from_vertical_rad + 1e-9
    scores = [k.score for k in cands]
    assert scores == sorted(scores, reverse=True)
    assert cands[0].approach[2] < -0.99  # best: straight down onto a pipe lying free


def test_too_thick_a_pipe_has_no_candidates(cyton):
    world = pipe_on_table(radius_m=0.02)
    assert grasp_candidates(world, "pipe", gripper_geometry(cyton)) == []


def test_junctions_are_avoided(cyton):
    # A T: the branch meets the run at its middle; no grasp point on the run near the junction.
    r = 0.01
    run = Obstacle("t/0", "cylinder", (r, 0.2), pose_from_axis((0.3, 0, 0), (0, 1, 0)), target="t")
    branch = Obstacle("t/1", "cylinder", (r, 0.1), pose_from_axis((0.35, 0, 0), (1, 0, 0)), target="t")
    world = World((run, branch))
    g = gripper_geometry(cyton)
    cands = [k for k in grasp_candidates(world, "t", g) if k.part == "t/0"]
    assert cands
    along = np.array([(k.T_base_grasp[:3, 3] - run.center) @ run.axis for k in cands])
    assert np.min(np.abs(along)) > r + g.finger_width_m / 2


def test_a_short_tee_keeps_grasps_between_junction_and_ends(cyton):
    # The demo's shortest T (radius 12 mm, run 8 cm, branch 4 cm from the run's axis): the pads
    # fit between the junction and the run's ends, end_margin_m off the branch.
    r, cfg = 0.012, GraspConfig()
    run = Obstacle("t/0", "cylinder", (r, 0.08), pose_from_axis((0.3, 0, 0), (1, 0, 0)), target="t")
    branch = Obstacle("t/1", "cylinder", (r, 0.04), pose_from_axis((0.3, 0.02, 0), (0, 1, 0)), target="t")
    g = gripper_geometry(cyton)
    cands = [k for k in grasp_candidates(World((run, branch)), "t", g, cfg) if k.part == "t/0"]
    assert cands
    along = np.array([(k.T_base_grasp[:3, 3] + k.depth_m * k.approach - run.center) @ run.axis for k in cands])
    # The branch's surface reaches r along the run's axis: the pads' edge stays end_margin_m off it.
    assert np.min(np.abs(along)) - g.finger_width_m / 2 - r >= cfg.end_margin_m - 1e-9
    assert np.max(np.abs(along)) <= 0.04 - g.finger_width_m / 2 - cfg.end_margin_m + 1e-9


def test_a_tilted_pipe_is_approached_straight_from_above(cyton):
    # An axis tilted 30 degrees up: the most vertical approach perpendicular to it is sampled.
    axis = np.array([np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6)])
    pipe = Obstacle("p/0", "cylinder", (0.01, 0.16), pose_from_axis((0.3, 0, 0), axis), target="p")
    cands = grasp_candidates(World((pipe,)), "p", gripper_geometry(cyton))
    best = -min(k.approach[2] for k in cands)
    assert best > np.cos(np.pi / 6) - 1e-9  # the down direction's component perpendicular to the axis
