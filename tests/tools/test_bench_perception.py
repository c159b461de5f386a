"""``activepick bench perception``: the T's detections split by how much of it was in sight; how objects group pipes."""

from types import SimpleNamespace

import numpy as np
import pytest

from tools.bench_perception import _by_sight, _object_grouping


def test_t_detections_are_split_into_scenes_with_the_t_in_sight_and_the_rest():
    in_sight = [True, True, False, True, False]
    # 3 detections, 2 of them in scenes with every part at least half in sight
    s = _by_sight(hits_in_sight=2, hits=3, in_sight=in_sight)
    assert s["in_sight"] == {"scenes": 3, "rate": pytest.approx(2 / 3)}
    assert s["partly_hidden"] == {"scenes": 2, "rate": pytest.approx(1 / 2)}


def test_a_kind_of_scene_that_did_not_occur_has_no_rate():
    s = _by_sight(hits_in_sight=1, hits=1, in_sight=[True, True])
    assert s["partly_hidden"] == {"scenes": 0, "rate": None}


def test_objects_are_scored_by_the_pipes_their_cylinders_hold():
    # pipe A (label 3) fitted as cylinders 0 and 1 in objects 0 and 1; pipe B (label 4) as cylinder 2 in object 1
    labels = np.array([3, 3, 3, 3, 4, 4, 1])  # the last input point is the table's, on no cylinder
    model = SimpleNamespace(
        voxel_of_input=np.array([0, 1, 2, 3, 4, 5, -1]),
        point_cylinder=np.array([0, 0, 1, 1, 2, 2]),
        cylinders=[SimpleNamespace(id=0, object=0), SimpleNamespace(id=1, object=1), SimpleNamespace(id=2, object=1)],
        objects=[SimpleNamespace(cylinders=(0,)), SimpleNamespace(cylinders=(1, 2)), SimpleNamespace(cylinders=())],
    )
    # 2 objects with cylinders, 1 of them one pipe's; 2 pipes, 1 of them (B) in one object
    assert _object_grouping(model, labels) == (2, 1, 2, 1)
