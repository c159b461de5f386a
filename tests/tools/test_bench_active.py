"""``activepick bench active``'s figures, on hand-made runs."""

import pytest

from tools.bench_active import summarise


def _run(views: int, complete: bool, at_target: bool, best_part_visible: list[float]) -> dict:
    return {
        "views": views,
        "complete": complete,
        "found_at_target": at_target,
        "best_part_visible": best_part_visible,
        "timings_s": {"parse": 1.0},
        "cause": "ok" if complete and at_target else "seen, not detected",
    }


def test_runs_that_never_complete_count_as_the_budget_plus_one_and_scenes_are_split_by_visibility():
    runs = [
        _run(2, True, True, [0.9, 0.6]),
        _run(3, True, False, [0.8, 1.0]),  # complete, but at a wrong place
        _run(6, False, False, [0.3, 1.0]),  # a part never half in sight from any view
        _run(5, True, True, [0.7, 0.45]),
    ]
    s = summarise(runs, budget=6)
    assert s["views_needed_mean"] == pytest.approx((2 + 3 + 7 + 5) / 4)
    assert s["views_needed_at_target_mean"] == pytest.approx((2 + 7 + 7 + 5) / 4)
    assert s["found_within_4_views"] == pytest.approx(1 / 4)
    assert s["causes"] == {"ok": 2, "seen, not detected": 2}
    easy = s["by_scene"]["every part at least half in sight from some view"]
    hard = s["by_scene"]["a part less than half in sight from every view"]
    assert (easy["scenes"], hard["scenes"]) == (2, 2)
    assert easy["found_within_4_views"] == pytest.approx(1 / 2) and hard["found_within_4_views"] == 0.0
    assert hard["views_needed_mean"] == pytest.approx((7 + 5) / 2)
