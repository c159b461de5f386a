"""``activepick pick`` (the real rig): the cell file, and clear errors before any hardware moves."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from tools.cell import EXAMPLE, load_cell
from tools.cli import main
from tools.errors import ToolError


def test_the_example_cell_is_the_simulated_one():
    from perception.sim.scene import generate_scene
    from tools.rig import workcell_of

    cell, sim = load_cell(EXAMPLE), workcell_of(generate_scene(seed=0))
    np.testing.assert_allclose(cell.T_base_box, sim.T_base_box, atol=1e-12)
    np.testing.assert_allclose(cell.T_base_table, sim.T_base_table, atol=1e-12)
    assert cell.box_inner_m == sim.box_inner_m and cell.wall_m == sim.wall_m and cell.table_size_m == sim.table_size_m


def test_a_rotated_box_gets_its_rotation(tmp_path):
    d = yaml.safe_load(EXAMPLE.read_text())
    d["box"]["rpy_deg"] = [0.0, 0.0, 90.0]
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(d))
    R = load_cell(tmp_path / "cell.yaml").T_base_box[:3, :3]
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("edit", "named"),
    [
        (lambda d: d["box"].update(inner_size_m=[0.3, -0.2, 0.1]), "inner_size_m"),
        (lambda d: d["table"].pop("size_m"), "size_m"),
        (lambda d: d["box"].update(colour="red"), "colour"),
        (lambda d: d["table"].update(xyz_m=[float("nan"), 0.0, -0.2]), "xyz_m"),
        (lambda d: d["box"].update(wall_m=float("inf")), "wall_m"),
    ],
)
def test_a_bad_cell_file_names_the_field(tmp_path, edit, named):
    d = yaml.safe_load(EXAMPLE.read_text())
    edit(d)
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(ToolError, match=named):
        load_cell(tmp_path / "cell.yaml")


def test_no_camera_stops_the_pick_before_the_arm_is_touched(tmp_path, capsys, cyton):
    import open3d as o3d

    if o3d.t.io.RealSenseSensor.enumerate_devices():
        pytest.skip("a RealSense camera is connected: this test needs none")
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"T_flange_camera": cyton.T_flange_camera_nominal.tolist()}))
    argv = ["pick", "--port", "/dev/does-not-exist", "--calibration", str(cal), "--cell", str(EXAMPLE)]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 1
    assert "RealSense camera is not connected" in capsys.readouterr().err


def test_a_bad_loop_setting_stops_the_pick_before_the_hardware_is_opened(tmp_path, capsys, cyton):
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"T_flange_camera": cyton.T_flange_camera_nominal.tolist()}))
    argv = ["pick", "--port", "/dev/does-not-exist", "--calibration", str(cal), "--cell", str(EXAMPLE)]
    assert main([*argv, "--out", str(tmp_path / "out"), "--depth-edge-jump", "1.5"]) == 1
    err = capsys.readouterr().err
    assert "depth_edge_jump" in err and "less than 1" in err and "RealSense" not in err


def test_a_loop_stopped_by_an_error_still_reports_its_views(tmp_path, monkeypatch, cyton):
    """The real rig's pick with the hardware replaced by the simulated rig: a failure after one view."""
    from contextlib import nullcontext

    import perception.realsense
    import planning.active
    import robot.dynamixel
    from perception.sim.scene import generate_scene
    from tools.rig import make_rig

    rig = make_rig(0)
    camera = rig.camera(generate_scene(seed=0).meshes())
    monkeypatch.setattr(perception.realsense, "RealSenseCamera", lambda serial=None: nullcontext(camera))
    monkeypatch.setattr(robot.dynamixel, "DynamixelArm", lambda *a, **k: nullcontext(rig.arm))

    def one_view_then_a_stall(self, pick=True):
        self._look(None)
        raise RuntimeError("servo 3 stalled")

    monkeypatch.setattr(planning.active.ActivePerception, "run", one_view_then_a_stall)
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"T_flange_camera": rig.X_nominal.tolist()}))
    argv = ["pick", "--port", "/dev/null", "--calibration", str(cal), "--cell", str(EXAMPLE)]
    with pytest.raises(RuntimeError, match="stalled"):  # not a user's error: it is raised, not printed
        main([*argv, "--out", str(tmp_path / "out")])
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["error"] == "RuntimeError: servo 3 stalled" and len(report["views"]) == 1
    np.testing.assert_allclose(report["views"][0]["q"], rig.arm.read_q(), atol=0.01)


@pytest.mark.parametrize(
    "edit, named",
    [
        (lambda t: t.replace("name: shoulder_roll", "name: shoulder_rol", 1), "do not match"),
        (lambda t: t + "\nbogus: 1\n", "bogus: Extra inputs are not permitted"),
    ],
)
def test_a_bad_servo_table_stops_the_pick_before_the_hardware_is_opened(tmp_path, capsys, cyton, edit, named):
    import importlib.resources

    shipped = importlib.resources.files("robot").joinpath("config", "cyton_dynamixel.yaml").read_text()
    table = tmp_path / "arm.yaml"
    table.write_text(edit(shipped))
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"T_flange_camera": cyton.T_flange_camera_nominal.tolist()}))
    argv = ["pick", "--port", "/dev/does-not-exist", "--calibration", str(cal), "--cell", str(EXAMPLE)]
    assert main([*argv, "--arm-config", str(table), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert named in err and "RealSense" not in err and err.count("\n") == 0


def test_the_default_target_fits_the_gripper_and_a_fat_one_is_refused_before_the_hardware(tmp_path, capsys, cyton):
    """The pipe kinds' default 20 mm radius is more than the Cyton's gripper takes (13 mm): a pick
    of one could never grasp; the default target is the demo's 12 mm T."""
    import open3d as o3d

    from perception.templates import template_from_name
    from planning.grasps import gripper_geometry, max_graspable_radius
    from tools.rig import TEE_SPEC

    widest = max_graspable_radius(gripper_geometry(cyton))
    nodes = template_from_name(TEE_SPEC).graph.nodes
    assert len(nodes) == 2 and all(abs(n.radius_m - 0.012) < 0.001 and n.radius_m <= widest for n in nodes)

    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"T_flange_camera": cyton.T_flange_camera_nominal.tolist()}))
    argv = ["pick", "--port", "/dev/does-not-exist", "--calibration", str(cal), "--cell", str(EXAMPLE)]
    argv += ["--out", str(tmp_path / "out"), "--template", "tee"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert re.search(r"--template tee: its cylinders' radii are (19|20)\.\d, (19|20)\.\d mm", err), err
    assert "the cyton gripper takes at most 13.0 mm" in err
    assert "RealSense" not in err
    if not o3d.t.io.RealSenseSensor.enumerate_devices():  # looking needs no grasp: it goes on to the camera
        assert main([*argv, "--look-only"]) == 1
        assert "RealSense camera is not connected" in capsys.readouterr().err


def test_a_bin_out_of_reach_is_refused_before_the_hardware(tmp_path, capsys, cyton):
    d = yaml.safe_load(EXAMPLE.read_text())
    d["box"]["xyz_m"] = [1000 * v for v in d["box"]["xyz_m"]]  # measured in millimetres
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(d))
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"T_flange_camera": cyton.T_flange_camera_nominal.tolist()}))
    argv = ["pick", "--port", "/dev/does-not-exist", "--calibration", str(cal), "--cell", str(tmp_path / "cell.yaml")]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "the bin's nearest point is" in err and "is the cell in metres" in err and "RealSense" not in err
