"""Collision checker: pair filtering, world obstacles, batched checks agree with single ones."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from planning.collision import CollisionChecker, self_collision_pairs
from planning.errors import PlanningInputError
from planning.world import Obstacle, World, box


def test_self_pairs_drop_touching_adjacent_and_same_joint(cyton):
    pairs = self_collision_pairs(cyton)
    gm = cyton.collision_model
    joint = {g.name: g.parentJoint for g in gm.geometryObjects}
    for a, b in pairs.kept:
        assert joint[a] != joint[b]
    assert pairs.adjacent == cyton.nq  # each link box meets the next at its joint
    assert pairs.never > 0
    assert self_collision_pairs(cyton) is pairs  # cached


def test_a_payload_swinging_into_the_link_before_it_is_checked(cyton):
    """The camera is on the wrist-roll link, adjacent to the wrist-pitch link, yet can hit it."""
    lowered = cyton.collision_model.copy()
    camera = lowered.geometryObjects[lowered.getGeometryId("camera_link_0")]
    placement = camera.placement.copy()
    placement.translation = placement.translation - [0.0, 0.0, 0.008]  # 3 mm into the servo's box
    camera.placement = placement
    robot = SimpleNamespace(name=cyton.name, model=cyton.model, collision_model=lowered)
    pair = ("wrist_pitch_link_0", "camera_link_0")
    assert pair in self_collision_pairs(robot).kept  # also: the cache tells the two mounts apart
    assert pair not in self_collision_pairs(cyton).kept  # the real mount clears the servo by 5 mm


def test_box_at_the_tcp_collides_and_is_named(cyton):
    q = cyton.neutral_q()
    p = cyton.fk(q, "tcp")[:3, 3]
    hit = CollisionChecker(cyton, World((box("block", (0.05, 0.05, 0.05), p),)))
    assert not hit.is_valid(q)
    assert any(b == "world/block" for _, b in hit.colliding_pairs(q))
    far = CollisionChecker(cyton, World((box("block", (0.05, 0.05, 0.05), p + np.array([0.5, 0.5, 0.0])),)))
    assert far.is_valid(q)


def test_batch_matches_single_states(cyton, table_world):
    checker = CollisionChecker(cyton, table_world)
    Q = cyton.random_q(np.random.default_rng(3), 300)
    batch = checker.valid(Q)
    single = np.array([checker.is_valid(q) for q in Q])
    assert np.array_equal(batch, single)
    assert 0 < batch.mean() < 1  # the sample holds both kinds
    assert checker.all_valid(Q[batch]) and not checker.all_valid(Q)


def test_limits_are_part_of_validity(cyton):
    checker = CollisionChecker(cyton)
    q = cyton.neutral_q().copy()
    q[0] = cyton.upper[0] + 0.1
    assert not checker.valid(q)[0]


def test_attached_object_moves_with_the_hand(cyton):
    q = cyton.neutral_q()
    T = np.eye(4)
    T[:3, 3] = cyton.fk(q, "tcp")[:3, 3]
    held = Obstacle("held", "sphere", (0.01,), T)
    # A block 10 cm above the tcp: free with the arm alone, hit by the held object once lifted.
    above = cyton.fk(q, "tcp")[:3, 3] + [0, 0, 0.12]
    checker = CollisionChecker(cyton, World((box("block", (0.2, 0.2, 0.02), above),)), attached=(held,), attach_q=q)
    assert checker.is_valid(q)
    big = Obstacle("held", "box", (0.02, 0.02, 0.3), T)
    checker = CollisionChecker(cyton, World((box("block", (0.2, 0.2, 0.02), above),)), attached=(big,), attach_q=q)
    assert not checker.is_valid(q)


def test_a_reattached_checker_answers_as_one_built_at_the_new_grasp(cyton):
    rng = np.random.default_rng(0)
    blocks = World(tuple(box(f"b{i}", (0.04,) * 3, rng.uniform([0.1, -0.2, -0.1], [0.4, 0.2, 0.2])) for i in range(60)))
    held = box("held", (0.05, 0.05, 0.05), (0.3, 0.0, 0.05))
    q1, q2 = cyton.neutral_q(), cyton.neutral_q() + 0.3
    kw = dict(attached=(held,), attach_frame="tcp", attached_rest_m=0.01)
    built_at_q2 = CollisionChecker(cyton, blocks, **kw, attach_q=q2)
    moved = CollisionChecker(cyton, blocks, **kw, attach_q=q1)
    Q = rng.uniform(cyton.lower, cyton.upper, (2000, cyton.nq))
    before = moved.valid(Q)
    moved.reattach(q2)
    after = moved.valid(Q)
    assert (after == built_at_q2.valid(Q)).all()  # every state, the held block's collisions included
    assert (after != before).sum() > 50  # the held block did move
    with pytest.raises(PlanningInputError, match="attached"):
        CollisionChecker(cyton, blocks).reattach(q2)


def test_bad_shapes_rejected(cyton):
    checker = CollisionChecker(cyton)
    with pytest.raises(PlanningInputError):
        checker.valid(np.zeros((3, 5)))
    with pytest.raises(PlanningInputError):
        Obstacle("x", "box", (0.1, -0.1, 0.1), np.eye(4))


def test_hand_checker_agrees_with_the_full_arm(cyton):
    from planning.collision import HandChecker

    q = np.array([0.3, 0.8, 0.0, 0.7, 0.0, 0.6, 0.2])
    T = cyton.fk(q, "tcp")
    block = World((box("block", (0.03, 0.03, 0.03), T[:3, 3]),))
    hand = HandChecker(cyton, block)
    assert hand.n_hand >= 3  # gripper, fingers, camera, last link
    far = T.copy()
    far[:3, 3] += [0.3, 0.0, 0.0]
    assert list(hand.free(np.stack([T, far]))) == [False, True]
    assert not CollisionChecker(cyton, block).is_valid(q)


@pytest.mark.parametrize(
    "center, axis, match",
    [
        ((0.3, 0.02), (0, 0, 1), "center must be 3 finite numbers"),
        ((0.3, 0.0, float("nan")), (0, 0, 1), "center must be 3 finite numbers"),
        ((0.3, 0.0, 0.0), (0, 0), "axis must be a non-zero 3-vector"),
        ((0.3, 0.0, 0.0), "up", "center and axis must be 3 numbers each"),
    ],
)
def test_a_cylinder_pose_from_bad_numbers_is_refused(center, axis, match):
    from planning.world import pose_from_axis

    with pytest.raises(PlanningInputError, match=match):
        pose_from_axis(center, axis)
