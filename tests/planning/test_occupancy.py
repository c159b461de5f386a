"""The occupancy grid on a known scene: a wall seen from one side."""

import numpy as np
import pytest

from planning.errors import PlanningInputError
from planning.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid


def _wall(x_m=0.5, half=0.2, spacing=0.004):
    """Points on the plane x = x_m, |y|, |z| <= half."""
    g = np.arange(-half, half + 1e-9, spacing)
    y, z = np.meshgrid(g, g)
    return np.column_stack([np.full(y.size, x_m), y.ravel(), z.ravel()])


@pytest.fixture
def grid_after_wall():
    grid = OccupancyGrid((-0.1, -0.3, -0.3), (0.9, 0.3, 0.3), voxel_m=0.02)
    grid.integrate(_wall(), origin_base=np.zeros(3))
    return grid


def test_free_before_the_wall_occupied_on_it_unknown_behind(grid_after_wall):
    grid = grid_after_wall
    probe = np.array([[0.25, 0.0, 0.0], [0.51, 0.0, 0.0], [0.7, 0.0, 0.0], [0.25, 0.0, 0.28]])
    # 0.25, 0, 0.28 lies outside the cone of rays from the origin through the wall: never seen
    np.testing.assert_array_equal(grid.state_at(probe), [FREE, OCCUPIED, UNKNOWN, UNKNOWN])
    states = grid.states()
    assert (states == OCCUPIED).sum() == pytest.approx(21 * 21, rel=0.15)  # the 0.4 m x 0.4 m wall at 2 cm


def test_a_view_that_sees_the_hidden_side_sees_it(grid_after_wall):
    grid = grid_after_wall
    behind = np.array([[0.7, y, z] for y in (-0.05, 0.0, 0.05) for z in (-0.05, 0.0, 0.05)])
    assert not grid.visible(behind, origin_base=np.zeros(3)).any()  # the wall is in the way
    assert grid.visible(behind, origin_base=np.array([0.85, 0.0, 0.25])).all()  # from beyond it


def test_later_frames_overturn_earlier_ones():
    grid = OccupancyGrid((-0.1, -0.3, -0.3), (0.9, 0.3, 0.3), voxel_m=0.02)
    grid.integrate(_wall(0.5), np.zeros(3))
    for _ in range(10):  # the wall was moved away: rays now pass through where it stood
        grid.integrate(_wall(0.8, half=0.25), np.zeros(3))
    assert grid.state_at(np.array([[0.51, 0.0, 0.0]]))[0] == FREE


def test_bad_bounds_are_refused():
    with pytest.raises(PlanningInputError, match="lower < upper"):
        OccupancyGrid((0, 0, 0), (1, 1, 0))
    with pytest.raises(PlanningInputError, match="voxel_m"):
        OccupancyGrid((0, 0, 0), (1, 1, 1), voxel_m=0)


def test_line_of_sight_counts_the_unknown_it_crosses(grid_after_wall):
    grid = grid_after_wall
    target, eye = np.array([[0.7, 0.0, 0.0]]), np.array([0.88, 0.0, 0.0])
    clear, unknown = grid.line_of_sight(target, eye)
    # from beyond the wall nothing was seen: 18 cm of unknown less the 1.5-voxel margin, in 2 cm voxels
    assert clear[0] and unknown[0] == pytest.approx((0.18 - 0.03) / 0.02, abs=1.0)
    none = np.zeros(grid.shape, bool)
    assert grid.line_of_sight(target, eye, counted=none)[1][0] == 0
    # through the free space before the wall, then the wall itself: blocked
    clear, unknown = grid.line_of_sight(np.array([[0.7, 0.0, 0.0]]), np.zeros(3))
    assert not clear[0]
