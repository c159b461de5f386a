"""Algorithm 1 on hand-made graphs: full, partial and wrong objects, and the pose it returns."""

import numpy as np
import pytest

from perception.graph import Node, build_graph
from perception.matching import match_graph, match_objects, pose_from_matches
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
    nodes[0] = _shorten(nodes[0], 0.05)  # 5 cm of the 22 cm run hidden: 6 cm still beyond the junction (> 2 radii)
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


def test_a_part_4mm_fatter_than_the_template_is_not_matched():
    # a 29 mm elbow arm meeting a 25 mm pipe as a T's branch would (seen on the bench at 0.19 px):
    # the fits' radii err by under 1 mm (p90 at 0.3 px), so 4 mm is another pipe
    tpl = _tee(r=0.025)
    nodes = list(_tee(r=0.025).nodes)
    nodes[0] = Node(nodes[0].cylinder_id, 0.029, nodes[0].length_m, nodes[0].center, nodes[0].axis)
    scene = build_graph(nodes)
    assert match_graph(tpl, scene, CFG, np.random.default_rng(0), "tee") == []
    loose = MatchConfig(radius_tol_m=0.005)
    assert match_graph(tpl, scene, loose, np.random.default_rng(0), "tee") != []  # the case is real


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


# -- split parts, other objects, one-sided views, pose accuracy ---------------------------------

POSE_TOL_M = 1e-3  # noise-free primitives: the pose is exact up to solver precision, far below this
POSE_TOL_DEG = 0.1


def _split(node, gap_from, gap_to, ids):
    """Two collinear pieces of ``node``: the stretch (gap_from, gap_to) along its axis is hidden."""
    lo, hi = -node.length_m / 2, node.length_m / 2
    out = []
    for (a, b), i in zip(((lo, gap_from), (gap_to, hi)), ids, strict=True):
        out.append(Node(i, node.radius_m, b - a, node.center + (a + b) / 2 * node.axis, node.axis))
    return out


def test_run_split_in_two_pieces_either_side_of_the_branch_is_one_part():
    tpl = _tee()
    T_true = _pose(_rot([0.3, -0.2, 1], 2.2), [0.2, 0.3, -0.1])
    run, branch = _transform_nodes(tpl, T_true)
    pieces = _split(run, -0.03, 0.03, (20, 21))  # the branch's base hides the run beneath it
    dets = match_graph(tpl, build_graph([*pieces, branch]), CFG, np.random.default_rng(0), "tee")
    assert len(dets) == 1 and dets[0].completeness == 1.0
    assert sorted(dets[0].matches) == [(0, 20), (0, 21), (1, 11)]
    dt, dr = _errors(dets[0].pose, T_true, dets[0].symmetric_poses)
    assert dt < POSE_TOL_M and dr < POSE_TOL_DEG


def test_tee_cut_into_two_objects_is_found_across_them():
    tpl = _tee()
    T_true = _pose(_rot([1, 0.4, 0.2], -0.9), [-0.1, 0.2, 0.4])
    run, branch = _transform_nodes(tpl, T_true)
    branch_tip = _shorten(Node(branch.cylinder_id, branch.radius_m, branch.length_m, branch.center, -branch.axis), 0.04)
    a, b = build_graph([run]), build_graph([branch_tip])  # an occluder cut the branch's base away
    assert match_graph(tpl, a, CFG, np.random.default_rng(0)) == []
    assert match_graph(tpl, b, CFG, np.random.default_rng(0)) == []
    dets = match_objects(tpl, [(4, a), (7, b)], CFG, np.random.default_rng(0), "tee")
    assert len(dets) == 1 and dets[0].completeness == 1.0
    assert dets[0].object == 4  # the object holding most of it
    dt, dr = _errors(dets[0].pose, T_true, dets[0].symmetric_poses)
    assert dt < POSE_TOL_M and dr < POSE_TOL_DEG


def test_a_match_in_one_object_takes_in_a_piece_of_its_part_from_another():
    # the branch's tip in another object, its axis too noisy (8 degrees) to be grouped with the base
    tpl = _tee()
    run, branch = _transform_nodes(tpl, np.eye(4))
    base, tip = _split(branch, 0.0, 0.02, (30, 31))
    tilt = _rot([1.0, 0, 0], np.radians(8.0))
    tip = Node(tip.cylinder_id, tip.radius_m, tip.length_m, tip.center, tilt @ tip.axis)
    dets = match_objects(tpl, [(0, build_graph([run, base])), (1, build_graph([tip]))], CFG, np.random.default_rng(0))
    assert len(dets) == 1
    assert sorted(dets[0].matches) == [(0, 10), (1, 30), (1, 31)]


def test_pipes_of_other_objects_in_no_tee_arrangement_are_not_a_tee():
    tpl = _tee()
    r = 0.025
    straight = Node(0, r, 0.22, np.zeros(3), np.array([1.0, 0, 0]))
    # a perpendicular pipe crossing over the straight one (axes 2 radii apart, never meeting), at
    # the branch's centre distance: the graph's distances and angles agree, the geometry does not
    over = Node(1, r, 0.085, np.array([0.0, 0.03, 2 * r]), np.array([0, 1.0, 0]))
    # one beside the straight pipe's end, not on its middle
    beside = Node(2, r, 0.085, np.array([0.1, 0.07, 0.0]), np.array([0, 1.0, 0]))
    for other in (over, beside):
        graphs = [(0, build_graph([straight])), (1, build_graph([other]))]
        assert match_objects(tpl, graphs, CFG, np.random.default_rng(0)) == []
    # a straight pipe cut in two objects by an occluder is no T either
    halves = _split(straight, -0.02, 0.02, (5, 6))
    graphs = [(0, build_graph(halves[:1])), (1, build_graph(halves[1:]))]
    assert match_objects(tpl, graphs, CFG, np.random.default_rng(0)) == []


def _elbow(r=0.025, arm=0.11, reach_radii=1.0):
    """An elbow as parsed: each arm's cylinder covers the corner, ``reach_radii`` radii past the other's axis."""
    L = arm + reach_radii * r
    c = (arm - reach_radii * r) / 2
    return [
        Node(0, r, L, np.array([c, 0, 0]), np.array([1.0, 0, 0])),
        Node(1, r, L, np.array([0, c, 0]), np.array([0, 1.0, 0])),
    ]


def test_elbow_is_no_tee_even_when_its_noisy_arm_runs_on_past_the_corner():
    tpl = _tee()
    # at 1.6 radii an arm passes for a run seen across its junction (JUNCTION_REACH_RADII), but then
    # the other arm, as the branch, runs on past that run's axis, which a T's branch never does
    for reach in (1.0, 1.6):
        assert match_graph(tpl, build_graph(_elbow(reach_radii=reach)), CFG, np.random.default_rng(0)) == []


def test_tee_hidden_beyond_its_junction_is_a_one_sided_detection_at_its_pose_only_when_asked():
    tpl = _tee()
    T_true = _pose(_rot([0.1, 1, 0.3], 0.6), [0.1, -0.2, 0.3])
    run, branch = _transform_nodes(tpl, T_true)
    run = _shorten(run, 0.11 - 0.025)  # hidden from one radius past the branch's axis on
    scene = build_graph([run, branch])
    assert match_graph(tpl, scene, CFG, np.random.default_rng(0)) == []
    dets = match_graph(tpl, scene, CFG, np.random.default_rng(0), one_sided=True)
    assert len(dets) == 1
    d = dets[0]
    assert d.one_sided == (0,) and d.completeness == pytest.approx(0.75)  # the run counts half
    dt, dr = _errors(d.pose, T_true, d.symmetric_poses)
    assert dt < POSE_TOL_M and dr < POSE_TOL_DEG


@pytest.mark.parametrize("reach_radii, two_sided", [(1.3, False), (1.6, True)])
def test_a_run_seen_past_its_branch_by_more_than_an_elbows_corner_is_seen_across(reach_radii, two_sided):
    # an elbow's arm, its sparse tail cut, reaches up to 1.3 radii past the other arm's axis (bench
    # perception, 40 scenes, up to 0.3 px); a T's run hidden beyond its branch but for a strip was
    # seen 1.6 radii past it (bench active): the first is one-sided, the second a whole T
    tpl = _tee()
    T_true = _pose(_rot([0.1, 1, 0.3], 0.6), [0.1, -0.2, 0.3])
    run, branch = _transform_nodes(tpl, T_true)
    run = _shorten(run, 0.11 - reach_radii * 0.025)
    dets = match_graph(tpl, build_graph([run, branch]), CFG, np.random.default_rng(0))
    assert len(dets) == int(two_sided)
    if two_sided:
        assert dets[0].completeness == pytest.approx(1.0)


def test_pose_leans_on_the_long_run_when_the_short_branch_axis_is_noisy():
    # a 7 cm branch piece whose fitted axis tilts 6 degrees about its centre (which is right):
    # the run's 22 cm axis and the branch's centre fix the rotation far better than that tilt
    tpl = _tee()
    T_true = _pose(_rot([0.5, 0.5, -0.2], 1.3), [0.0, 0.1, 0.2])
    run, branch = _transform_nodes(tpl, T_true)
    tilt = T_true[:3, :3] @ _rot([1.0, 0, 0], np.radians(6.0)) @ T_true[:3, :3].T
    branch = Node(branch.cylinder_id, branch.radius_m, 0.07, branch.center, tilt @ branch.axis)
    dets = match_graph(tpl, build_graph([run, branch]), CFG, np.random.default_rng(0))
    assert len(dets) == 1
    dt, dr = _errors(dets[0].pose, T_true, dets[0].symmetric_poses)
    assert dr < 1.5 and dt < 0.002  # a fit of the axis directions alone errs by the full 6 degrees


def test_no_tee_on_a_cross_whose_second_run_goes_on_beyond_the_first():
    # a cross as parsed: the first run whole, the second in two pieces cut by the first; the T's
    # surface lies on the cross's, but the cross's second run goes on where the T's branch ends
    tpl = _tee()
    r = 0.025
    run = Node(0, r, 0.22, np.zeros(3), np.array([1.0, 0, 0]))
    tee_like = [run, Node(1, r, 0.085, np.array([0, r + 0.0425, 0]), np.array([0, 1.0, 0]))]
    assert len(match_graph(tpl, build_graph(tee_like), CFG, np.random.default_rng(0))) == 1
    opposite = Node(3, r, 0.085, np.array([0, -(r + 0.0425), 0]), np.array([0, 1.0, 0]))
    assert match_graph(tpl, build_graph([*tee_like, opposite]), CFG, np.random.default_rng(0)) == []
    # ... also when that piece is in another object (cut off by an occluder)
    graphs = [(0, build_graph(tee_like)), (1, build_graph([opposite]))]
    assert match_objects(tpl, graphs, CFG, np.random.default_rng(0)) == []


def test_a_branch_seen_reaching_past_its_runs_axis_is_no_tees_branch():
    tpl = _tee()
    r = 0.025
    run = Node(0, r, 0.22, np.zeros(3), np.array([1.0, 0, 0]))

    def branch(from_y):  # a branch piece from ``from_y`` (along y, from the run's axis) to 11 cm
        return Node(1, r, 0.11 - from_y, np.array([0, (0.11 + from_y) / 2, 0]), np.array([0, 1.0, 0]))

    # a T's branch is fitted down to the run's side (measured: at most half a radius past its axis)
    assert len(match_graph(tpl, build_graph([run, branch(-0.5 * r)]), CFG, np.random.default_rng(0))) == 1
    # a cross's second run seen a radius past the first, or an elbow's arm covering its corner
    assert match_graph(tpl, build_graph([run, branch(-1.0 * r)]), CFG, np.random.default_rng(0)) == []
    elbow = build_graph(_elbow(reach_radii=1.0))
    assert match_graph(tpl, elbow, CFG, np.random.default_rng(0), one_sided=True) == []


def test_the_callers_review_of_each_match_picks_between_look_alike_assignments():
    # the run seen from the junction out to one end, as long as the branch: either part may be
    # either template node; the caller's review (in the loop: space seen free, and points past
    # the junction) tells them apart, whichever the matcher would have preferred
    from dataclasses import replace

    tpl = _tee()
    T_true = _pose(_rot([0.3, 0.2, 0.9], 0.4), [0.3, 0.1, -0.2])
    nodes = _transform_nodes(tpl, T_true)
    run, seen = nodes[0], 0.085
    nodes[0] = Node(run.cylinder_id, run.radius_m, seen, run.center + (0.025 + seen / 2) * run.axis, run.axis)
    graph = [(0, build_graph(nodes))]
    right = [(0, 10), (1, 11)]

    def best(review):
        dets = match_objects(tpl, graph, CFG, np.random.default_rng(0), "tee", one_sided=True, review=review)
        assert len(dets) == 1
        return dets[0]

    # refuted: the other assignment wins, either way round
    assert sorted(best(lambda d: None if (0, 10) in d.matches else d).matches) == [(0, 11), (1, 10)]
    d = best(lambda d: None if (0, 11) in d.matches else d)
    assert sorted(d.matches) == right and d.completeness == 0.75
    dt, dr = _errors(d.pose, T_true, d.symmetric_poses)
    assert dt < 1e-6 and dr < 1e-4
    # revised: the right one's hidden side confirmed (counted whole) beats the other's score
    whole = best(lambda d: replace(d, completeness=1.0, one_sided=()) if sorted(d.matches) == right else d)
    assert sorted(whole.matches) == right and whole.completeness == 1.0


def _detection(template, matches, completeness=1.0, score=0.9):
    from perception.matching import Detection

    return Detection(template, 0, np.eye(4), score, completeness, tuple(matches), np.zeros((0, 4, 4)))


def test_templates_that_claim_the_same_cylinders_leave_them_to_the_one_that_explains_more():
    from perception.matching import exclusive_detections

    tee = _detection("tee", [(0, 10), (1, 11)], score=0.95)
    straight_on_run = _detection("straight", [(0, 10)], score=1.0)  # better score, one node
    straight_apart = _detection("straight", [(0, 12)], score=0.8)
    elbow_complete = _detection("elbow", [(0, 20), (1, 21)])  # a T seen on one side of its branch ...
    tee_one_sided = _detection("tee", [(0, 20), (1, 21)], completeness=0.75, score=0.99)  # ... or this
    kept = exclusive_detections([straight_on_run, tee, straight_apart, tee_one_sided, elbow_complete])
    assert [id(d) for d in kept] == [id(tee), id(elbow_complete), id(straight_apart)]  # completeness, then score
    assert exclusive_detections([]) == []


def test_a_tee_and_a_straight_template_on_a_tee_give_one_detection_the_tee():
    from perception.matching import exclusive_detections

    T = _pose(_rot([0.3, -0.2, 1.0], 0.7), [0.4, -0.1, 0.05])
    scene = build_graph(_transform_nodes(_tee(), T))
    straight = build_graph([Node(0, 0.025, 0.22, np.zeros(3), np.array([1.0, 0, 0]))])
    rng = np.random.default_rng(0)
    tees = match_objects(_tee(), [(0, scene)], CFG, rng, "tee")
    straights = match_objects(straight, [(0, scene)], CFG, rng, "straight")
    assert len(tees) == 1 and straights  # each template alone finds its match
    (kept,) = exclusive_detections(tees + straights)
    assert kept.template == "tee" and {c for _, c in kept.matches} == {10, 11}
