"""Next best view: a view that sees the hidden part of a hypothesis scores above one that does not."""

import numpy as np
import pytest

from perception.camera import Intrinsics
from perception.views import look_at
from planning.nbv import NBVConfig, ViewScore, cylinder_surface, rank_views, score_view, views_around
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


def test_the_score_over_hypotheses_is_their_mean_or_weighted_mean():
    from planning.errors import PlanningInputError
    from planning.nbv import ViewScorer

    grid, pts, normals = _scene()
    T = look_at(np.array([1.25, 0.0, 0.3]), np.array([0.7, 0.0, 0.0]))
    hidden = pts
    outside = pts + np.array([0.0, 0.0, 5.0])  # far out of view: never seen
    cfg = NBVConfig(unknown_voxel_weight=0.0)
    one = ViewScorer(grid, K, hidden, normals, cfg).score(T).hypothesis_unknown_seen
    two = ViewScorer(grid, K, np.stack([hidden, outside]), np.stack([normals, normals]), cfg).score(T)
    assert one > 0.3 * len(pts)
    assert two.hypothesis_unknown_seen == pytest.approx(one / 2)
    # weighted: one seen part's single pose against another part's three poses, each part as likely
    four = ViewScorer(
        grid,
        K,
        np.stack([hidden, outside, outside, outside]),
        np.stack([normals] * 4),
        cfg,
        hypothesis_weights=np.array([1.0, 1 / 3, 1 / 3, 1 / 3]),
    ).score(T)
    assert four.hypothesis_unknown_seen == pytest.approx(one / 2)
    with pytest.raises(PlanningInputError, match="hypothesis_weights must be 2 non-negative numbers"):
        ViewScorer(grid, K, np.stack([hidden, outside]), np.stack([normals] * 2), cfg, hypothesis_weights=[1.0])


def test_the_inside_of_a_seen_wall_is_not_counted_as_visible_gain():
    grid, _, _ = _scene()
    # the voxel just behind the wall (x = 0.53) stays unknown: seen from where the wall was seen, it is hidden
    behind = np.array([[0.53, 0.0, 0.0]])
    assert not grid.visible(behind, np.zeros(3), margin_voxels=0.75).any()
    s = score_view(grid, look_at(np.zeros(3), np.array([1.0, 0, 0])), K, np.zeros((0, 3)), None)
    from_far_side = score_view(
        grid, look_at(np.array([1.25, 0.0, 0.0]), np.array([0.5, 0, 0])), K, np.zeros((0, 3)), None
    )
    assert from_far_side.unknown_voxels_seen > 5 * max(s.unknown_voxels_seen, 1)


def test_unknown_space_where_things_may_lie_makes_a_view_less_sure():
    from planning.nbv import ViewScorer

    grid, pts, normals = _scene()
    T = look_at(np.array([1.25, 0.0, 0.3]), np.array([0.7, 0.0, 0.0]))  # looks across unknown space
    cfg = NBVConfig(unknown_voxel_weight=0.0, unknown_occlusion=0.1)
    sure = ViewScorer(grid, K, pts, normals, cfg).score(T).hypothesis_unknown_seen
    pile = np.ones(grid.shape, bool)  # unknown space anywhere may hold something
    unsure = ViewScorer(grid, K, pts, normals, cfg, may_hide=pile).score(T).hypothesis_unknown_seen
    # ~0.5 m of unknown (2 cm voxels) before the pipe: each sample is seen with 0.9^~25 (< 0.1)
    assert 0 < unsure < 0.1 * sure


def test_views_rank_by_score_until_no_hypothesis_would_gain_then_by_how_new_they_look():
    target = np.zeros(3)
    taken = [look_at(np.array([0.6, 0.0, 0.4]), target)]
    # the same view as the one taken, one 45 degrees round the target, one opposite
    candidates = [look_at(np.array([0.6 * np.cos(a), 0.6 * np.sin(a), 0.4]), target) for a in (0.0, np.pi / 4, np.pi)]
    cfg = NBVConfig(min_hypothesis_gain=3.0)

    def scores(gains):  # the highest score where the view is nearest the one taken (least motion)
        return [ViewScore(g - 0.5 * m, g, 0, m) for g, m in zip(gains, (0.1, 0.8, 2.0), strict=True)]

    assert rank_views(scores([2.0, 4.0, 3.5]), candidates, taken, cfg) == [1, 2, 0]
    # no view would see 3 unknown samples of the hypothesis: the most novel view first
    assert rank_views(scores([2.9, 1.0, 0.0]), candidates, taken, cfg) == [2, 1, 0]
    assert rank_views(scores([2.9, 1.0, 0.0]), candidates, taken, NBVConfig(min_hypothesis_gain=0.0)) == [0, 1, 2]
    assert rank_views([], [], taken, cfg) == []
