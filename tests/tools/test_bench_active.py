"""``activepick bench active``'s figures, on hand-made runs."""

import pytest

from tools.bench_active import summarise


def _run(views: int, complete: bool, at_target: bool, best_part_visible: list[float]) -> dict:
    return {
        "views": views,
        "joint_travel_rad": 0.5 * (views - 1),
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
    assert s["joint_travel_rad_mean"] == pytest.approx(0.5 * (1 + 2 + 5 + 4) / 4)
    easy = s["by_scene"]["every part at least half in sight from some view"]
    hard = s["by_scene"]["a part less than half in sight from every view"]
    assert (easy["scenes"], hard["scenes"]) == (2, 2)
    assert easy["found_within_4_views"] == pytest.approx(1 / 2) and hard["found_within_4_views"] == 0.0
    assert hard["views_needed_mean"] == pytest.approx((7 + 5) / 2)


def test_the_fewest_views_any_strategy_could_need_are_one_where_a_run_ends_with_the_first_view_two_elsewhere():
    from tools.bench_active import fewest_views

    runs = [_run(1, True, True, [1.0, 1.0]), _run(4, True, True, [0.9, 0.6]), _run(6, False, False, [0.3, 1.0])]
    for seed, r in enumerate(runs):
        r["seed"] = seed
    assert fewest_views(runs) == pytest.approx((1 + 2 + 2) / 3)
    # scene 1 again, by a strategy that ends it with the first view
    assert fewest_views([*runs, {**_run(1, True, True, [0.9, 0.6]), "seed": 1}]) == pytest.approx((1 + 1 + 2) / 3)


def test_the_oracle_scores_a_view_by_how_much_more_of_the_target_it_shows():
    """The bench's oracle (the simulator's truth): a view that shows a pipe hidden behind the
    near wall scores its whole rise in sight (~1), the hiding view again scores ~0."""
    import math
    from types import SimpleNamespace

    import numpy as np

    from perception.camera import Intrinsics
    from perception.sim.occlusion import VisibilityConfig
    from perception.sim.pipes import straight_pipe
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import PlacedObject, Scene, SceneConfig, generate_scene
    from perception.views import look_at
    from tools.bench_active import _Truth, _TruthScorer

    k, cfg = Intrinsics.preset("xtion"), SceneConfig()
    empty = generate_scene(cfg.model_copy(update={"n_objects": 0}))
    T_box_pipe = np.eye(4)
    T_box_pipe[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # along the box's y, 4 cm from its near wall
    T_box_pipe[:3, 3] = [-cfg.box_inner_m[0] / 2 + 0.04, 0.0, 0.0155]
    T = empty.T_base_box @ T_box_pipe
    scene = Scene(cfg, None, empty.T_base_table, empty.T_base_box, (PlacedObject(straight_pipe(0.015, 0.2), T),))
    c, el = T[:3, 3], math.radians(15)
    low = look_at(c + 0.5 * np.array([-math.cos(el), 0.0, math.sin(el)]), c)  # the wall hides the pipe
    above = look_at(c + np.array([0.0, 0.0, 0.5]), c, up=(1.0, 0.0, 0.0))
    truth = _Truth(SimpleNamespace(intrinsics=k), scene, 0)
    truth.visible_per_part = [[0.0]]  # the views so far: the pipe never in sight
    vc = VisibilityConfig()
    scorer = _TruthScorer(truth, DepthRenderer(scene.meshes(), k, vc.baseline_m, vc.min_range_m, vc.max_range_m))
    assert scorer.score(low).hypothesis_unknown_seen < 0.01
    seen = scorer.score(above).hypothesis_unknown_seen
    assert seen > 0.95
    truth.visible_per_part.append([seen])  # once seen from above, looking there again gains nothing
    assert _TruthScorer(truth, scorer.renderer).score(above).hypothesis_unknown_seen == 0.0
