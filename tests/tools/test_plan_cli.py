"""``activepick plan``: a pick planned from a truth JSON and a parse JSON, executed on the
simulated arm and on the emulated Dynamixel bus."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tools.cli import main


def _truth(radius_m: float = 0.01) -> dict:
    """A box on a table with one straight pipe on its floor, in the simulator's truth schema."""
    T_box = np.eye(4)
    T_box[:3, 3] = (0.3, 0.0, -0.06)
    T_table = T_box.copy()
    T_table[2, 3] -= 0.01
    centre = [0.3, 0.02, -0.06 + radius_m + 0.0005]
    return {
        "config": {
            "box_inner_m": [0.3, 0.3, 0.06],
            "wall_thickness_m": 0.01,
            "floor_thickness_m": 0.01,
            "table_size_m": [1.0, 1.0],
        },
        "T_base_box": T_box.tolist(),
        "T_base_table": T_table.tolist(),
        "objects": [
            {
                "type": "straight",
                "name": "straight",
                "cylinders_base": [{"radius_m": radius_m, "length_m": 0.16, "center": centre, "axis": [0.0, 1.0, 0.0]}],
            }
        ],
    }


def test_plan_and_execute_on_the_simulated_arm(tmp_path):
    scene = tmp_path / "truth.json"
    scene.write_text(json.dumps(_truth()))
    out = tmp_path / "plan.json"
    assert (
        main(["plan", "--scene", str(scene), "--target", "straight", "--arm", "sim", "--execute", "--json", str(out)])
        == 0
    )
    report = json.loads(out.read_text())
    assert report["target"] == "straight_0" and report["scene_kind"] == "truth"
    ex = report["execution"]
    assert ex["final_error_rad"] < 1e-6 and ex["tracking_error_rad"] < 1e-6
    t = np.array(report["approach"]["t_s"])
    assert t[0] == 0 and np.all(np.diff(t) > 0)


def test_plan_from_a_parse_json(tmp_path):
    truth = _truth()
    c = truth["objects"][0]["cylinders_base"][0]
    parsed = {
        "planes": [{"normal": [0.0, 0.0, 1.0], "d": 0.06, "inliers": 5000}],
        "cylinders": [
            {
                "id": 0,
                "object": 0,
                "center": c["center"],
                "axis": c["axis"],
                "radius_m": c["radius_m"],
                "length_m": c["length_m"],
                "inliers": 800,
            }
        ],
        "objects": [{"id": 0, "points": 900, "cylinders": [0], "edges": []}],
        "detections": [
            {
                "template": "straight",
                "object": 0,
                "pose": np.eye(4).tolist(),
                "score": 0.9,
                "completeness": 1.0,
                "matches": [[0, 0]],
            }
        ],
    }
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(parsed))
    out = tmp_path / "plan.json"
    assert main(["plan", "--scene", str(scene), "--target", "straight", "--arm", "sim", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["scene_kind"] == "parse" and report["target"] == "0"


def test_unknown_target_is_a_plain_error(tmp_path, capsys):
    scene = tmp_path / "truth.json"
    scene.write_text(json.dumps(_truth()))
    assert main(["plan", "--scene", str(scene), "--target", "teapot", "--json", str(tmp_path / "p.json")]) == 1
    assert "teapot" in capsys.readouterr().err


@pytest.mark.slow
def test_execute_on_the_emulated_dynamixel_bus(tmp_path):
    from robot.dynamixel import DynamixelConfig
    from robot.dynamixel_emulator import EmulatedBus

    scene = tmp_path / "truth.json"
    scene.write_text(json.dumps(_truth()))
    out = tmp_path / "plan.json"
    config = DynamixelConfig.from_yaml()
    with EmulatedBus.matching(config) as bus:
        code = main(
            [
                "plan",
                "--scene",
                str(scene),
                "--target",
                "straight",
                "--arm",
                "dynamixel",
                "--port",
                bus.port_name,
                "--execute",
                "--json",
                str(out),
            ]
        )
    assert code == 0
    report = json.loads(out.read_text())
    # The servos' 4096-tick resolution: the arm ends within a few ticks of the planned lift.
    assert report["execution"]["final_error_rad"] < 0.01


def test_a_failed_execution_keeps_the_plan(tmp_path, monkeypatch):
    import tools.plan
    from robot.errors import DriverError

    def stalls(arm, trajectory):
        raise DriverError("servo 3 stalled")

    monkeypatch.setattr(tools.plan, "_execute", stalls)
    scene = tmp_path / "truth.json"
    scene.write_text(json.dumps(_truth()))
    out = tmp_path / "plan.json"
    argv = ["plan", "--scene", str(scene), "--target", "straight", "--arm", "sim", "--execute", "--json", str(out)]
    assert main(argv) == 1  # the driver's error is reported
    report = json.loads(out.read_text())
    assert report["target"] == "straight_0" and len(report["approach"]["q"]) >= 2
    assert report["execution"]["error"] == "did not finish"


def _parsed_in_the_example_cell(radius_m: float = 0.011) -> dict:
    """A parse JSON of one pipe on the example cell's box floor, with the floor and one wall as planes."""
    from tools.cell import EXAMPLE, load_cell

    cell = load_cell(EXAMPLE)
    floor_z, c = float(cell.T_base_box[2, 3]), cell.box_center_base
    x_wall = float(c[0] + cell.box_inner_m[0] / 2)
    return {
        "planes": [
            {"normal": [0.0, 0.0, 1.0], "d": -floor_z, "inliers": 5000},
            {"normal": [1.0, 0.0, 0.0], "d": -x_wall, "inliers": 800},  # the plane search found one wall of four
        ],
        "cylinders": [
            {
                "id": 0,
                "object": 0,
                "center": [float(c[0]), float(c[1]), floor_z + radius_m],
                "axis": [0.0, 1.0, 0.0],
                "radius_m": radius_m,
                "length_m": 0.16,
                "inliers": 300,
            }
        ],
        "objects": [{"id": 0, "points": 300, "cylinders": [0], "edges": []}],
        "detections": [],
    }


def test_a_cell_puts_the_known_bin_and_table_in_place_of_the_parsed_planes(tmp_path):
    """Without a cell, walls the plane search missed are no obstacles; with it, all four are, and
    the plan's approach re-checked densely with a fresh checker against them is collision-free."""
    import argparse

    from planning.collision import CollisionChecker
    from planning.grasp_planner import dense_check
    from planning.motion import EdgeResolution
    from robot import load_robot
    from robot.trajectory import JointTrajectory
    from tools.cell import EXAMPLE, load_cell
    from tools.plan import _world

    parsed = _parsed_in_the_example_cell()
    args = argparse.Namespace(scene="scene.json", plane_margin=0.15, seed=0)
    slabs, _ = _world(parsed, args)
    boxed, _ = _world(parsed, args, load_cell(EXAMPLE))
    assert sorted(o.name for o in slabs.obstacles if o.role != "pipe") == ["plane_0", "plane_1"]
    names = {o.name for o in boxed.obstacles}
    assert {"box/wall_x+", "box/wall_x-", "box/wall_y+", "box/wall_y-", "table"} <= names
    assert not any(n.startswith("plane_") for n in names)

    scene, out = tmp_path / "scene.json", tmp_path / "plan.json"
    scene.write_text(json.dumps(parsed))
    assert main(["plan", "--scene", str(scene), "--cell", str(EXAMPLE), "--target", "0", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    robot = load_robot("cyton")
    bin_and_table = boxed.without(o.name for o in boxed.obstacles if o.role == "pipe")
    approach = JointTrajectory(np.asarray(report["approach"]["t_s"]), np.asarray(report["approach"]["q"]))
    dense_check(CollisionChecker(robot, bin_and_table), EdgeResolution(robot, 0.005, 0.02), approach)


def test_a_cell_is_refused_with_the_simulators_truth(tmp_path, capsys):
    from tools.cell import EXAMPLE

    scene = tmp_path / "truth.json"
    scene.write_text(json.dumps(_truth()))
    argv = ["plan", "--scene", str(scene), "--cell", str(EXAMPLE), "--target", "0", "--json", str(tmp_path / "p.json")]
    assert main(argv) == 1
    assert "holds its own bin and table" in capsys.readouterr().err
