"""Algorithm 1 on hand-made graphs: full, partial and wrong objects, and the pose it returns."""

import numpy as np
import pytest

from perception.graph import Node, build_graph
from perception.matching import match_graph, pose_from_matches
from perception.parse_config import MatchConfig

CFG = MatchConfig()


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _pose(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def _tee(r=0.025, run=0.22, branch=0.11, ids=(0, 1)):
    # as parsed: the branch's visible part starts at the run's surface
    return build_graph(
        [
            Node(ids[0], r, run, np.zeros(3), np.array([1.0, 0, 0])),
            Node(ids[1], r, branch - r, np.array([0, r + (branch - r) / 2, 0]), np.array([0, 1.0, 0])),
        ]
    )


def _transform_nodes(graph, T, flip=()):
    nodes = []
    for k, n in enumerate(graph.nodes):
        a = T[:3, :3] @ n.axis
        nodes.append(
            Node(n.cylinder_id + 10, n.radius_m, n.length_m, T[:3, :3] @ n.center + T[:3, 3], -a if k in flip else a)
        )
    return nodes


def _errors(T_est, T_true, symmetric=()):
    best = (np.inf, np.inf)
    for T in [T_est, *symmetric]:
        dt = np.linalg.norm(T[:3, 3] - T_true[:3, 3])
        dr = np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ T_true[:3, :3]) - 1) / 2, -1, 1)))
        if dt + dr / 100 < best[0] + best[1] / 100:
            best = (dt, dr)
    return best


def test_full_tee_is_found_with_its_pose_up_to_its_symmetry():
    tpl = _tee()
    T_true = _pose(_rot([0.2, 0.5, 0.8], 1.1), [0.4, -0.1, 0.2])
    scene = build_graph(_transform_nodes(tpl, T_true, flip=(0,)))  # axis signs are arbitrary
    dets = match_graph(tpl, scene, CFG, np.random.default_rng(0), "tee", 3)
    assert len(dets) == 1
    d = dets[0]
    assert d.completeness == 1.0 and d.object == 3
    assert sorted(d.matches) == [(0, 10), (1, 11)]
    dt, dr = _errors(d.pose, T_true, d.symmetric_poses)
    assert dt < 1e-6 and dr < 1e-4


def _shorten(node, hidden_m):
    """The node with ``hidden_m`` of its length hidden at its + end (centre moves back by half)."""
    return Node(
        node.cylinder_id, node.radius_m, node.length_m - hidden_m, node.center - hidden_m / 2 * node.axis, node.axis
    )


def test_partial_tee_with_a_shortened_run_is_still_found_at_the_right_pose():
    tpl = _tee()
    T_true = _pose(_rot([0, 0, 1], 0.7), [0.3, 0.1, -0.2])
    nodes = _transform_nodes(tpl, T_true)
    nodes[0] = _shorten(nodes[0], 0.06)  # 6 cm of the 22 cm run hidden: 5 cm still beyond the junction
    dets = match_graph(tpl, build_graph(nodes), CFG, np.random.default_rng(1), "tee")
    assert len(dets) == 1 and dets[0].completeness == 1.0
    dt, dr = _errors(dets[0].pose, T_true, dets[0].symmetric_poses)
    assert dt < 1e-3 and dr < 0.1  # the axis lines fix the junction, not the moved centre


def test_tee_seen_only_up_to_its_junction_is_not_taken_for_a_tee():
    # the run hidden up to the branch looks exactly like an elbow: not a T until seen better
    tpl = _tee()
    nodes = _transform_nodes(tpl, np.eye(4))
    nodes[0] = _shorten(nodes[0], 0.11 - 0.025)
    assert match_graph(tpl, build_graph(nodes), CFG, np.random.default_rng(0), "tee") == []


def test_half_a_template_seen_gives_a_partial_detection_only_when_allowed():
    # a three-node template (a cross-like run + two branches) of which the scene shows two nodes
    tpl = build_graph(
        [
            Node(0, 0.02, 0.2, np.zeros(3), np.array([1.0, 0, 0])),
            Node(1, 0.02, 0.08, np.array([0, 0.06, 0]), np.array([0, 1.0, 0])),
            Node(2, 0.02, 0.08, np.array([0, -0.06, 0]), np.array([0, 1.0, 0])),
        ]
    )
    scene = build_graph(_transform_nodes(build_graph(tpl.nodes[:2]), np.eye(4)))
    dets = match_graph(tpl, scene, CFG, np.random.default_rng(0), "x")
    assert len(dets) == 1 and dets[0].completeness == pytest.approx(2 / 3)
    strict = MatchConfig(min_completeness=0.9)
    assert match_graph(tpl, scene, strict, np.random.default_rng(0), "x") == []


def test_no_tee_on_a_straight_pipe_or_a_long_elbow():
    tpl = _tee()
    straight = build_graph([Node(0, 0.025, 0.22, np.zeros(3), np.array([1.0, 0, 0]))])
    assert match_graph(tpl, straight, CFG, np.random.default_rng(0), "tee") == []
    # the same pipe parsed in two collinear pieces is not a T either (wrong angle)
    pieces = build_graph(
        [
            Node(0, 0.025, 0.1, np.array([-0.06, 0, 0]), np.array([1.0, 0, 0])),
            Node(1, 0.025, 0.1, np.array([0.06, 0, 0]), np.array([1.0, 0, 0])),
        ]
    )
    assert match_graph(tpl, pieces, CFG, np.random.default_rng(0), "tee") == []
    # an elbow whose arms are both longer than the T's branch
    elbow = build_graph(
        [
            Node(0, 0.025, 0.2, np.array([0.1, 0, 0]), np.array([1.0, 0, 0])),
            Node(1, 0.025, 0.2, np.array([0, 0.1, 0]), np.array([0, 1.0, 0])),
        ]
    )
    assert match_graph(tpl, elbow, CFG, np.random.default_rng(0), "tee") == []


def test_wrong_radius_is_not_matched():
    tpl = _tee(r=0.025)
    fat = _tee(r=0.04)
    assert match_graph(tpl, fat, CFG, np.random.default_rng(0), "tee") == []


def test_two_tees_in_one_object_give_two_detections():
    tpl = _tee()
    T1 = _pose(np.eye(3), [0, 0, 0])
    T2 = _pose(_rot([0, 0, 1], 2.0), [0.5, 0.3, 0])
    nodes = _transform_nodes(tpl, T1) + [
        Node(n.cylinder_id + 10, n.radius_m, n.length_m, n.center, n.axis) for n in _transform_nodes(tpl, T2)
    ]
    dets = match_graph(tpl, build_graph(nodes), CFG, np.random.default_rng(0), "tee")
    assert len(dets) == 2
    ids = [sorted(s for _, s in d.matches) for d in dets]
    assert sorted(ids) == [[10, 11], [20, 21]]


def test_pose_from_matches_is_exact_on_noise_free_primitives():
    tpl = _tee()
    T = _pose(_rot([1, 1, 0], -0.4), [0.1, 0.2, 0.3])
    est, res, _ = pose_from_matches(list(tpl.nodes), _transform_nodes(tpl, T, flip=(1,)))
    assert res < 1e-7
    dt, dr = _errors(est, T, pose_from_matches(list(tpl.nodes), _transform_nodes(tpl, T, flip=(1,)))[2])
    assert dt < 1e-7 and dr < 1e-5
