"""Worlds: the simulator's truth, parsed scenes, occupancy grids merged into boxes."""

from __future__ import annotations

import numpy as np
import pytest

from planning.errors import UnknownTargetError
from planning.grasps import point_obstacle_distance
from planning.world import occupancy_obstacles, unknown_space_obstacles, world_from_parse, world_from_truth


def test_truth_world_holds_box_table_and_targets():
    from perception.sim.scene import SceneConfig, generate_scene

    scene = generate_scene(SceneConfig(n_objects=3), seed=4)
    world = world_from_truth(scene.truth_dict())
    roles = [o.role for o in world.obstacles]
    assert roles.count("box") == 5 and roles.count("table") == 1
    assert len(world.target_ids) == 3
    assert sum(len(o.model.cylinders) for o in scene.objects) == roles.count("pipe")
    kind = scene.objects[0].model.kind
    assert world.resolve_target(kind) in world.target_ids  # a template name picks its object
    with pytest.raises(UnknownTargetError):
        world.resolve_target("no-such-thing")
    # Every pipe lies inside the box's inner volume.
    floor = next(o for o in world.obstacles if o.name == "box/floor")
    for o in world.obstacles:
        if o.role == "pipe":
            assert o.center[2] > floor.center[2]


def test_parse_world_marks_detected_objects_as_targets():
    scene = {
        "cylinders": [
            {"id": 0, "object": 0, "center": [0.3, 0, 0], "axis": [0, 1, 0], "radius_m": 0.01, "length_m": 0.1},
            {"id": 1, "object": 1, "center": [0.4, 0, 0], "axis": [1, 0, 0], "radius_m": 0.02, "length_m": 0.1},
        ],
        "detections": [{"template": "straight", "object": 0, "score": 0.9}],
    }
    world = world_from_parse(scene)
    assert world.target_ids == ("0",)
    assert world.resolve_target("straight") == "0"
    assert [o.role for o in world.obstacles] == ["pipe", "unrecognised"]


def test_only_the_cylinders_a_detection_matched_are_its_target():
    """A T's run and branch in one cluster with a straight pipe lying against them: the pipe's
    cylinder is an obstacle, not a place to grasp the T; a part of the T clustered apart is the T's."""
    cyl = {"axis": [1, 0, 0], "radius_m": 0.012, "length_m": 0.1}
    scene = {
        "cylinders": [
            {**cyl, "id": 0, "object": 0, "center": [0.3, 0.0, 0.0]},  # the T's run
            {**cyl, "id": 1, "object": 0, "center": [0.3, 0.03, 0.0], "axis": [0, 1, 0]},  # its branch
            {**cyl, "id": 2, "object": 0, "center": [0.3, -0.03, 0.0]},  # the pipe against the run
            {**cyl, "id": 3, "object": 1, "center": [0.45, 0.0, 0.0]},  # the run's far end, occluded apart
        ],
        "detections": [{"template": "tee", "object": 0, "score": 0.9, "matches": [[0, 0], [1, 1], [0, 3]]}],
    }
    world = world_from_parse(scene)
    assert world.target_ids == ("0",)
    assert sorted(o.name for o in world.target_parts("tee")) == ["cyl_0", "cyl_1", "cyl_3"]
    assert next(o for o in world.obstacles if o.name == "cyl_2").role == "unrecognised"


def test_occupancy_boxes_cover_exactly_the_unknown_voxels():
    rng = np.random.default_rng(0)
    grid = rng.random((12, 9, 5)) < 0.3
    grid[2:8, 1:6, 2] = True  # a block that merges into few boxes
    origin, voxel = np.array([0.1, -0.2, 0.0]), 0.02
    boxes = occupancy_obstacles(grid, origin, voxel)
    assert len(boxes) < grid.sum()
    volume = sum(np.prod(b.size_m) for b in boxes)
    assert abs(volume - grid.sum() * voxel**3) < 1e-12
    centres = origin + (np.argwhere(np.ones_like(grid)) + 0.5) * voxel
    inside = np.zeros(len(centres), dtype=bool)
    for b in boxes:
        inside |= point_obstacle_distance(centres, b) == 0
    assert np.array_equal(inside, grid.reshape(-1))


def test_unknown_space_from_an_occupancy_grid():
    from planning.occupancy import OccupancyGrid

    grid = OccupancyGrid((0.0, -0.2, -0.2), (0.4, 0.2, 0.2), voxel_m=0.05)
    boxes = unknown_space_obstacles(grid)  # nothing observed yet: all of it is unknown
    assert abs(sum(np.prod(b.size_m) for b in boxes) - 0.4 * 0.4 * 0.4) < 1e-9
    assert len(boxes) <= grid.shape[2]  # whole layers merge
    inner = unknown_space_obstacles(grid, lower_m=(0.1, -0.1, -0.1), upper_m=(0.3, 0.1, 0.1))
    assert abs(sum(np.prod(b.size_m) for b in inner) - 0.2 * 0.2 * 0.2) < 1e-9
