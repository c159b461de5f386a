"""``activepick bench perception``'s split of the T's detections by how much of it was in sight."""

import pytest

from tools.bench_perception import _by_sight


def test_t_detections_are_split_into_scenes_with_the_t_in_sight_and_the_rest():
    in_sight = [True, True, False, True, False]
    # 3 detections, 2 of them in scenes with every part at least half in sight
    s = _by_sight(hits_in_sight=2, hits=3, in_sight=in_sight)
    assert s["in_sight"] == {"scenes": 3, "rate": pytest.approx(2 / 3)}
    assert s["partly_hidden"] == {"scenes": 2, "rate": pytest.approx(1 / 2)}


def test_a_kind_of_scene_that_did_not_occur_has_no_rate():
    s = _by_sight(hits_in_sight=1, hits=1, in_sight=[True, True])
    assert s["partly_hidden"] == {"scenes": 0, "rate": None}
