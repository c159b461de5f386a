"""Saved hand-eye calibrations: read as ``activepick calibrate`` writes them, cached per rig."""

import json

import numpy as np
import pytest

from tools.cli import main
from tools.errors import ToolError
from tools.rig import load_calibration, make_rig, rig_calibration


def _pose(angle_rad: float, t) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = t
    return T


def test_a_calibrate_json_is_read_back(tmp_path):
    T = _pose(0.3, [0.01, -0.02, 0.05])
    cov = np.diag([1e-6] * 3 + [1e-8] * 3)
    path = tmp_path / "cal.json"
    path.write_text(json.dumps({"mode": "board", "T_flange_camera": T.tolist(), "cov": cov.tolist(), "iterations": 4}))
    cal = load_calibration(path)
    np.testing.assert_allclose(cal.T_flange_camera, T, atol=1e-15)
    np.testing.assert_allclose(cal.cov, cov, atol=1e-20)
    assert cal.source == "file" and cal.summary["mode"] == "board"
    assert cal.joint_offset_rad is None and cal.corrected("arm", "robot") == ("arm", "robot")  # nothing to correct


def test_calibrated_joint_offsets_are_read_in_radians(tmp_path):
    path = tmp_path / "cal.json"
    offsets_deg = [0.1, -0.2, 0.0, 0.05, 0.0, 0.3, 0.0]
    path.write_text(json.dumps({"T_flange_camera": np.eye(4).tolist(), "joint_offsets_deg": offsets_deg}))
    np.testing.assert_allclose(load_calibration(path).joint_offset_rad, np.radians(offsets_deg), rtol=1e-15)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("not json", "not JSON"),
        (json.dumps({"mode": "board"}), "no 'T_flange_camera'"),
        (json.dumps({"T_flange_camera": (2 * np.eye(4)).tolist()}), "rigid transform"),
        (json.dumps({"T_flange_camera": "abc"}), "rigid transform, got abc"),
        (json.dumps({"T_flange_camera": np.eye(4).tolist(), "cov": "x"}), "6x6"),
        (json.dumps({"T_flange_camera": np.eye(4).tolist(), "cov": np.eye(3).tolist()}), "6x6"),
        (json.dumps({"T_flange_camera": np.eye(4).tolist(), "joint_offsets_deg": [0.1, None]}), "joint_offsets_deg"),
        (json.dumps({"T_flange_camera": np.eye(4).tolist(), "joint_offsets_deg": [0.1, "a"]}), "joint_offsets_deg"),
    ],
)
def test_a_bad_calibration_file_is_refused(tmp_path, content, match):
    path = tmp_path / "cal.json"
    path.write_text(content)
    with pytest.raises(ToolError, match=match):
        load_calibration(path)


def test_demo_refuses_a_missing_calibration_file(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--calibration", str(tmp_path / "none.json")]) == 1
    assert "calibration file not found" in capsys.readouterr().err


@pytest.mark.slow
def test_the_rig_is_calibrated_once_then_read_from_the_cache(tmp_path, monkeypatch):
    import tools.rig

    rig = make_rig(4)
    stale = tmp_path / "cache" / f"sim-{rig.robot.name}-seed4-views6-calib4-0123456789ab.json"  # other code's
    stale.parent.mkdir()
    stale.write_text("{}")
    first = rig_calibration(rig, tmp_path / "rec", tmp_path / "cache", views=6, seed=4, progress=lambda s: None)
    assert first.source == "board" and first.path.is_file()
    assert [p.name for p in stale.parent.iterdir()] == [first.path.name]  # the stale one went
    # the board calibration is within a few mm / tenths of a degree of the truth (5 mm / 2 deg nominal error)
    assert np.linalg.norm(first.T_flange_camera[:3, 3] - rig.X_true[:3, 3]) < 0.003

    def no_board(*args, **kwargs):
        raise AssertionError("calibrated again although the rig's calibration is cached")

    monkeypatch.setattr(tools.rig, "calibrate_on_board", no_board)
    again = rig_calibration(make_rig(4), tmp_path / "rec2", tmp_path / "cache", views=6, seed=4)
    assert again.source == "cache"
    np.testing.assert_allclose(again.T_flange_camera, first.T_flange_camera, atol=1e-12)
    np.testing.assert_allclose(again.cov, first.cov, rtol=1e-9)
    # another rig (another seed: another true hand-eye) is not served this one's calibration
    with pytest.raises(AssertionError, match="calibrated again"):
        rig_calibration(make_rig(5), tmp_path / "rec3", tmp_path / "cache", views=6, seed=4)
    # nor one made by other code
    monkeypatch.setattr(tools.rig, "code_digest", lambda: "other code")
    with pytest.raises(AssertionError, match="calibrated again"):
        rig_calibration(make_rig(4), tmp_path / "rec4", tmp_path / "cache", views=6, seed=4)


def test_joint_offsets_for_another_arm_are_refused(tmp_path, cyton):
    path = tmp_path / "cal.json"
    path.write_text(json.dumps({"T_flange_camera": np.eye(4).tolist(), "joint_offsets_deg": [0.1] * 6}))
    with pytest.raises(ToolError, match="holds 6 values, the cyton has 7 joints"):
        load_calibration(path).check_joints(cyton)
