"""The cylinder graph follows the paper's rule: each new node joins the closest node already in it."""

import numpy as np

from perception.graph import CylinderGraph, Node, build_graph


def _node(i, center, axis=(1.0, 0, 0), r=0.02, length=0.1):
    return Node(i, r, length, np.asarray(center, float), np.asarray(axis, float))


def test_each_node_joins_the_closest_earlier_node():
    nodes = [_node(0, [0, 0, 0]), _node(1, [1.0, 0, 0]), _node(2, [0.9, 0.1, 0]), _node(3, [0.05, 0.5, 0])]
    g = build_graph(nodes)
    # node 1 -> 0 (only one); node 2 -> 1 (0.14 vs 0.91); node 3 -> 0 (0.50 vs 0.97 and 0.95)
    assert [(i, j) for i, j, _ in g.edges] == [(0, 1), (1, 2), (0, 3)]
    for i, j, d in g.edges:
        assert d == np.linalg.norm(nodes[i].center - nodes[j].center)


def test_random_graph_is_a_tree_built_by_the_rule():
    rng = np.random.default_rng(0)
    nodes = [_node(i, rng.uniform(-1, 1, 3)) for i in range(12)]
    g = build_graph(nodes)
    assert len(g.edges) == len(nodes) - 1
    for i, j, d in g.edges:  # j's edge goes to the closest of the nodes before it
        before = np.linalg.norm(np.array([n.center for n in nodes[:j]]) - nodes[j].center, axis=1)
        assert i < j and np.isclose(d, before.min())


def test_empty_and_single_node_graphs():
    assert build_graph([]).edges == ()
    assert build_graph([_node(0, [0, 0, 0])]).edges == ()


def test_round_trip_and_transform():
    g = build_graph([_node(0, [0, 0, 0]), _node(1, [0, 0.1, 0], axis=(0, 1, 0))])
    g2 = CylinderGraph.from_dict(g.to_dict())
    assert g2.edges == g.edges and g2.nodes[1].radius_m == g.nodes[1].radius_m
    T = np.eye(4)
    T[:3, 3] = [1, 2, 3]
    gt = g.transformed(T)
    np.testing.assert_allclose(gt.nodes[1].center, [1, 2.1, 3])
    assert g.neighbours(0) == [(1, g.edges[0][2])] and g.neighbours(1) == [(0, g.edges[0][2])]
