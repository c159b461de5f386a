"""``activepick bench perception``: the T's detections split by how much of it was in sight; how objects group pipes."""

from types import SimpleNamespace

import numpy as np
import pytest

from tools.bench_perception import _by_sight, _object_grouping, _on_part_alone, _refit_on, _voxel_rays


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


def _elbow_parts(r=0.03):
    from perception.sim.pipes import elbow_pipe

    return list(elbow_pipe(radius_m=r, arm_length_m=0.1).cylinders_in(np.eye(4)))


def test_a_point_is_on_a_part_alone_only_off_the_other_parts_surface_and_of_the_object():
    a, b = _elbow_parts(r=0.03)  # arms along x and y, both covering the corner
    on_a = [0.05, 0.0, 0.03]  # A's top, 5 cm along it
    on_both = [0.03 * np.cos(np.pi / 4), 0.03 * np.cos(np.pi / 4), 0.03 * np.sin(np.pi / 4)]  # where the walls meet
    past_a = [0.2, 0.0, 0.03]  # on A's surface extended, past its end
    P = np.array([on_a, on_both, past_a, on_a])
    of_object = np.array([True, True, True, False])  # the last one is another object's
    assert _on_part_alone(P, of_object, [a, b], 0).tolist() == [True, False, False, False]


def test_the_fit_on_a_perfect_segmentation_leaves_out_what_the_simulator_puts_elsewhere():
    # a pipe seen from above with depth noise along the rays, and a strip of floor by its end
    # that a segmentation might give it; the parse's fit starts 3 degrees off
    rng = np.random.default_rng(0)
    r, origin = 0.03, np.array([0.0, 0.0, 1.0])
    t, phi = rng.uniform(-0.1, 0.1, 3000), rng.uniform(np.pi / 6, 5 * np.pi / 6, 3000)
    pipe = np.column_stack([t, r * np.cos(phi), r * np.sin(phi)])
    floor = np.column_stack([rng.uniform(0.1, 0.16, 600), rng.uniform(-0.02, 0.02, 600), np.full(600, -r)])
    P = np.vstack([pipe, floor])
    rays = (P - origin) / np.linalg.norm(P - origin, axis=1)[:, None]
    P = P + rays * rng.normal(0, 0.003, len(P))[:, None]
    model = SimpleNamespace(points=P, voxel_of_input=np.arange(len(P)))
    tilt = np.radians(3.0)
    start = SimpleNamespace(center=np.zeros(3), axis=np.array([np.cos(tilt), 0.0, np.sin(tilt)]), radius_m=r)
    alone = np.arange(len(P)) < len(pipe)

    def err(mask):
        axis = _refit_on(model, _voxel_rays(model, P, origin), mask, start, 0.0075)
        return np.degrees(np.arccos(abs(axis[0])))

    assert err(alone) < 0.2  # degrees
    assert err(np.ones(len(P), bool)) > 0.5  # the floor strip, given to it, tilts it (0.68)
    assert _refit_on(model, _voxel_rays(model, P, origin), alone & (np.arange(len(P)) < 10), start, 0.0075) is None
