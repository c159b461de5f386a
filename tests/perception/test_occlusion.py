import math

import numpy as np
import pytest

from perception.camera import Intrinsics
from perception.errors import NoHiddenSceneError, OcclusionError, PerceptionError
from perception.sim.occlusion import (
    HiddenTargetConfig,
    default_first_view,
    first_view_candidates,
    first_views,
    hidden_target_scene,
    target_visibility,
)
from perception.sim.pipes import straight_pipe
from perception.sim.render import DepthRenderer
from perception.sim.scene import PlacedObject, Scene, SceneConfig, generate_scene
from perception.views import look_at

K = Intrinsics.preset("xtion")
CFG = SceneConfig()
UP_05 = np.array([0.0, 0.0, 0.5])  # half a metre above


def _pipe_at(x_box: float, radius_m: float = 0.015, length_m: float = 0.2) -> tuple[Scene, np.ndarray]:
    """A scene with one straight pipe along the box's y axis lying on the floor at box x = ``x_box``."""
    empty = generate_scene(CFG.model_copy(update={"n_objects": 0}))
    T_box_obj = np.eye(4)
    T_box_obj[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # object x (the axis) along box y
    T_box_obj[:3, 3] = [x_box, 0.0, radius_m + 5e-4]
    T = empty.T_base_box @ T_box_obj
    return Scene(
        CFG, None, empty.T_base_table, empty.T_base_box, (PlacedObject(straight_pipe(radius_m, length_m), T),)
    ), T


def test_unoccluded_pipe_from_above_is_all_visible_and_facing_area_is_geometric():
    r, L = 0.015, 0.2
    scene, T_obj = _pipe_at(0.0, r, L)
    c = T_obj[:3, 3]
    T_cam = look_at(c + UP_05, c, up=(1.0, 0.0, 0.0))
    vis = target_visibility(scene, 0, T_cam, K)
    assert vis.total > 0.95 and vis.per_part[0] > 0.95
    # from far above, the side faces the camera within 75 deg over 150 of its 360 deg; the caps
    # are edge-on: facing area ~ 2 pi r L * 150 / 360 (perspective adds < 2 %)
    expected = 2 * math.pi * r * L * 150 / 360
    assert vis.facing_area_m2[0] == pytest.approx(expected, rel=0.04)


def test_pipe_behind_the_near_wall_is_hidden_but_seen_from_above():
    lx = CFG.box_inner_m[0]
    scene, T_obj = _pipe_at(-lx / 2 + 0.04)  # 4 cm from the near wall (the one facing the arm)
    c = T_obj[:3, 3]
    el = math.radians(15)  # low over the wall: it hides the floor up to h / tan(15 deg) ~ 0.45 m behind it
    eye = c + 0.5 * np.array([-math.cos(el), 0.0, math.sin(el)])
    assert target_visibility(scene, 0, look_at(eye, c), K).total < 0.01
    above = target_visibility(scene, 0, look_at(c + UP_05, c, up=(1.0, 0.0, 0.0)), K)
    assert above.total > 0.95


def test_given_render_and_renderer_agree_with_a_fresh_one():
    scene = generate_scene(CFG.model_copy(update={"n_objects": 4}), seed=3)
    T_cam = first_view_candidates(scene.box_center_base)[0]
    renderer = DepthRenderer(scene.meshes(), K)
    fresh = target_visibility(scene, 1, T_cam, K)
    assert target_visibility(scene, 1, T_cam, K, renderer=renderer) == fresh
    assert target_visibility(scene, 1, T_cam, K, render=renderer.render(T_cam)) == fresh


@pytest.fixture(scope="module")
def first_view() -> np.ndarray:
    return first_view_candidates(generate_scene(CFG.model_copy(update={"n_objects": 0})).box_center_base)[0]


@pytest.mark.parametrize(("seed", "visible_range"), [(13, (0.15, 0.6)), (8, (0.3, 0.55))])
def test_hidden_target_scene_hides_one_t_as_asked_and_is_reproducible(first_view, seed, visible_range):
    cfg = HiddenTargetConfig(visible_range=visible_range)
    h = hidden_target_scene(seed, first_view, cfg)
    kinds = [o.model.kind for o in h.scene.objects]
    assert kinds.count("tee") == 1 and kinds[h.target_index] == "tee"
    assert 3 <= len(kinds) <= 6
    lo, hi = visible_range
    assert lo <= h.visible_fraction <= hi
    assert min(h.visible_per_part) <= cfg.max_hidden_part_visible
    assert max(h.visible_per_part) >= cfg.min_seen_part_visible
    # the stored figures are the scene's, measured afresh
    assert target_visibility(h.scene, h.target_index, first_view, K) == h.visibility
    again = hidden_target_scene(seed, first_view, cfg)
    assert again.scene_seed == h.scene_seed and again.visibility == h.visibility
    for a, b in zip(again.scene.objects, h.scene.objects, strict=True):
        np.testing.assert_array_equal(a.T_base_object, b.T_base_object)


@pytest.mark.parametrize(
    "bad",
    [
        {"visible_range": (0.6, 0.2)},
        {"visible_range": (0.0, 0.5)},
        {"visible_range": (0.2, 1.5)},
        {"visible_range": (0.1, 0.2), "max_hidden_part_visible": 0.25},
        {"max_hidden_part_visible": -0.1},
        {"n_objects_range": (4, 2)},
        {"other_kinds": ("straight", "tee")},
    ],
)
def test_bad_settings_are_refused_with_an_occlusion_error(bad):
    with pytest.raises(OcclusionError) as e:
        HiddenTargetConfig(**bad)
    assert isinstance(e.value, PerceptionError)
    assert next(iter(bad)) in str(e.value)


def test_unreachable_visibility_gives_a_clear_error(first_view):
    cfg = HiddenTargetConfig(visible_range=(0.995, 1.0), max_tries=2)  # nearly all seen AND a part hidden
    with pytest.raises(NoHiddenSceneError, match="none of 2 scenes"):
        hidden_target_scene(0, first_view, cfg)


def test_bad_target_index_and_pose_are_refused():
    scene, _ = _pipe_at(0.0)
    with pytest.raises(OcclusionError, match="target_index 1"):
        target_visibility(scene, 1, np.eye(4), K)
    with pytest.raises(OcclusionError, match="rotation"):
        target_visibility(scene, 0, np.diag([1.0, 1.0, 2.0, 1.0]), K)


def test_default_first_view_takes_the_first_reachable_candidate():
    box = generate_scene(CFG.model_copy(update={"n_objects": 0})).box_center_base
    candidates = first_view_candidates(box)
    calls = []

    def reach(T, q_seed):
        calls.append(T)
        return None if len(calls) <= 3 else np.zeros(7)

    view = default_first_view(reach)
    np.testing.assert_allclose(view.T_base_camera, candidates[3])
    # the preferred view: from the arm's side (camera at smaller x than the box), 45 deg down
    T0 = candidates[0]
    assert T0[0, 3] < box[0] and T0[1, 3] == pytest.approx(box[1])
    assert math.degrees(math.asin(-T0[2, 2])) == pytest.approx(45.0, abs=1e-6)
    with pytest.raises(OcclusionError, match="reachable"):
        default_first_view(lambda T, q: None)


def test_the_preferred_first_view_is_reachable_by_the_cyton(cyton):
    T = first_view_candidates(generate_scene(CFG.model_copy(update={"n_objects": 0})).box_center_base)[0]
    res = cyton.ik(T, "camera_optical", q_seed=cyton.neutral_q(), position_tol_m=2e-3, max_restarts=20)
    assert res.success and cyton.within_limits(res.q)


def test_a_scene_is_taken_from_whichever_first_view_hides_its_t_and_a_t_dropped_last_lies_on_top():
    box = generate_scene(CFG.model_copy(update={"n_objects": 0})).box_center_base
    views = first_views(lambda T, q: np.zeros(7))  # every candidate reachable
    assert len(views) == 6  # 2 elevations x 3 azimuths, all more than 10 degrees apart
    np.testing.assert_array_equal(views[0].T_base_camera, first_view_candidates(box)[0])
    starts = np.array([v.T_base_camera for v in views])
    cfg = HiddenTargetConfig(target_dropped="last")
    h = hidden_target_scene(2, starts, cfg)
    assert h.target_index == len(h.scene.objects) - 1  # dropped after the others
    assert h.first_view > 0  # seed 2's first scene that passes does so from the third view
    np.testing.assert_array_equal(h.T_base_camera_first, starts[h.first_view])
    assert target_visibility(h.scene, h.target_index, starts[h.first_view], K) == h.visibility
    # from the views before it, the same scene did not hide its T as asked: it would have been taken
    for T in starts[: h.first_view]:
        vis = target_visibility(h.scene, h.target_index, T, K)
        assert not (
            cfg.visible_range[0] <= vis.total <= cfg.visible_range[1]
            and min(vis.per_part) <= cfg.max_hidden_part_visible
            and max(vis.per_part) >= cfg.min_seen_part_visible
        )
    # one first view given: the scene is found as before, from that view
    one = hidden_target_scene(2, starts[0], cfg)
    assert one.first_view == 0 and one.tries >= h.tries
    with pytest.raises(OcclusionError, match="reachable"):
        first_views(lambda T, q: None)
