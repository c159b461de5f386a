"""The active-perception loop on a simulated rig: it stops on its budget, and the grid fills in."""

import numpy as np
import pytest

from perception.sim.occlusion import default_first_view
from perception.sim.pipes import cross_pipe
from perception.sim.scene import SceneConfig, generate_scene
from perception.templates import template_from_model
from planning.active import ActiveConfig, ActivePerception
from planning.occupancy import UNKNOWN


def _rig_at_the_first_view(n_straight_pipes: int, seed: int):
    """A rig looking at a box of straight pipes from the default first view, and a cross template."""
    from tools.rig import free_reach, make_rig, workcell_of
    from tools.scan import ik_reach

    scene = generate_scene(SceneConfig(n_objects=n_straight_pipes, kinds=("straight",)), seed=seed)
    rig = make_rig(seed)
    first = default_first_view(free_reach(rig.robot, ik_reach(rig.robot), scene.config), q_start=rig.robot.neutral_q())
    rig.arm.move_to(first.q)
    template = template_from_model(cross_pipe(radius_m=0.015, length_m=0.16), name="cross")  # not in the scene
    return rig, scene, workcell_of(scene), template


@pytest.mark.slow
def test_loop_ends_on_its_budget_when_the_target_is_absent():
    rig, scene, workcell, template = _rig_at_the_first_view(3, seed=3)
    camera = rig.camera(scene.meshes())
    lines = []
    loop = ActivePerception(
        rig.robot, rig.arm, camera, rig.X_true, template, workcell, ActiveConfig(max_views=2), progress=lines.append
    )
    unknown_before = int((loop.grid.states() == UNKNOWN).sum())
    result = loop.run(pick=False)
    assert result.stop_reason == "budget" and len(result.views) == 2
    assert result.detection is None
    # the second view was planned and executed: the arm is where the view was chosen
    assert not np.allclose(result.views[0].q, result.views[1].q)
    assert (result.grid.states() == UNKNOWN).sum() < 0.8 * unknown_before
    assert any(line.startswith("next view") for line in lines)


@pytest.mark.slow
def test_the_circle_baseline_walks_around_the_box_and_never_repeats_a_view():
    rig, scene, workcell, template = _rig_at_the_first_view(2, seed=5)
    cfg = ActiveConfig(strategy="circle", max_views=3, align=False)
    loop = ActivePerception(rig.robot, rig.arm, rig.camera(scene.meshes()), rig.X_true, template, workcell, cfg)
    result = loop.run(pick=False)
    assert result.stop_reason == "budget" and len(result.views) == 3
    c = workcell.box_center_base
    az = [np.arctan2(*(v.T_base_camera[:2, 3] - c[:2])[::-1]) for v in result.views]
    steps = np.diff(np.unwrap(az))
    # each view at a later azimuth of the circle: at least one 30-degree step on (5 degrees for the arm's errors)
    assert np.all(steps > np.radians(25)), np.degrees(steps)


def test_the_effective_config_reads_back_into_the_settings_the_loop_runs_with():
    import json

    from perception.parse_config import ParseConfig

    rig, scene, workcell, template = _rig_at_the_first_view(1, seed=3)
    cfg = ActiveConfig(max_views=3, seed=7, depth_edge_jump=0.02)
    loop = ActivePerception(rig.robot, rig.arm, rig.camera(scene.meshes()), rig.X_true, template, workcell, cfg)
    written = json.loads(json.dumps(loop.effective_config()))
    assert ActiveConfig.model_validate(written["loop"]) == cfg
    assert ParseConfig.model_validate(written["parse"]) == loop.parse_config != ParseConfig()
