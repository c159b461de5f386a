"""Next best view: a view that sees the hidden part of a hypothesis scores above one that does not."""

import numpy as np
import pytest

from perception.camera import Intrinsics
from perception.views import look_at
from planning.nbv import NBVConfig, cylinder_surface, score_view, views_around
from planning.occupancy import OccupancyGrid

K = Intrinsics.preset("xtion")


def _scene():
    """A wall at x = 0.5 seen from the origin hides a pipe lying behind it at x = 0.7."""
    g = np.arange(-0.25, 0.25, 0.004)
    y, z = np.meshgrid(g, g)
    wall = np.column_stack([np.full(y.size, 0.5), y.ravel(), z.ravel()])
    grid = OccupancyGrid((-0.1, -0.5, -0.3), (1.3, 0.5, 0.6), voxel_m=0.02)
    grid.integrate(wall, origin_base=np.zeros(3))
    pts, normals = cylinder_surface(center=(0.7, 0.0, 0.0), axis=(0, 1, 0), radius_m=0.03, length_m=0.2)
    return grid, pts, normals


def test_view_of_the_hidden_side_scores_above_the_blocked_view():
    grid, pts, normals = _scene()
    target = np.array([0.7, 0.0, 0.0])
    blocked = look_at(np.array([0.0, 0.0, 0.0]), target)  # through the wall
    beyond = look_at(np.array([1.25, 0.0, 0.3]), target)  # from the far side
    s_blocked = score_view(grid, blocked, K, pts, normals)
    s_beyond = score_view(grid, beyond, K, pts, normals)
    assert s_blocked.hypothesis_unknown_seen == 0
    assert s_beyond.hypothesis_unknown_seen > 0.3 * len(pts)  # about half the pipe faces a view
    assert s_beyond.score > s_blocked.score


def test_motion_cost_breaks_ties():
    grid, pts, normals = _scene()
    T = look_at(np.array([1.25, 0.0, 0.3]), np.array([0.7, 0.0, 0.0]))
    cfg = NBVConfig(motion_weight=1.0)
    near = score_view(grid, T, K, pts, normals, motion_rad=0.1, config=cfg)
    far = score_view(grid, T, K, pts, normals, motion_rad=1.0, config=cfg)
    assert near.score - far.score == pytest.approx(0.9)


def test_views_around_look_at_the_target():
    poses = views_around(np.array([0.3, 0.0, 0.1]), [0.6], np.radians([30, 60]), np.radians([0, 90, 180]))
    assert poses.shape == (6, 4, 4)
    for T in poses:
        d = np.array([0.3, 0.0, 0.1]) - T[:3, 3]
        np.testing.assert_allclose(T[:3, 2], d / np.linalg.norm(d), atol=1e-12)
        assert np.linalg.norm(d) == pytest.approx(0.6)
