"""End to end on simulated Cyton sessions: calibration from a recording, alignment of five views."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from estimation.poses import inv, pose_error

robot_mod = pytest.importorskip("robot")


@pytest.fixture(scope="module")
def cyton():
    return robot_mod.load_robot("cyton")


@pytest.mark.slow
def test_calibrate_cli_on_a_board_recording(tmp_path) -> None:
    from tools.cli import main

    rec = tmp_path / "rec"
    assert main(["scan", "--sim", "--board", "--tracker", "--views", "10", "--out", str(rec), "--seed", "3"]) == 0
    out = tmp_path / "cal.json"
    assert main(["calibrate", str(rec), "--json", str(out)]) == 0
    cal = json.loads(out.read_text())
    truth = json.loads((rec / "truth.json").read_text())
    t, r = pose_error(np.array(cal["T_flange_camera"]), np.array(truth["T_flange_camera"]))
    # the nominal hand-eye is 5 mm / 2 deg off; the calibration within 1 mm / 0.3 deg
    assert t < 1e-3 and math.degrees(r) < 0.3
    assert cal["observable"] and cal["mode"] == "board+tracker"


@pytest.mark.slow
def test_align_five_views_seeded_by_kinematics(cyton) -> None:
    from estimation.align import align_scans
    from estimation.kinematics import flange_poses
    from tools.sim_estimation import scan_session

    s = scan_session(cyton, n_views=5, seed=2)
    T, cov = flange_poses(cyton, s.Q_measured, math.radians(0.1))
    res = align_scans(s.clouds_camera, T, cov, s.T_flange_camera_nominal, intrinsics=s.intrinsics)
    seed_err = max(
        pose_error(t @ s.T_flange_camera_nominal, tt)[0] for t, tt in zip(T, s.T_base_camera_true, strict=True)
    )
    err = [pose_error(a, b) for a, b in zip(res.T_base_camera, s.T_base_camera_true, strict=True)]
    assert seed_err > 4e-3  # the nominal hand-eye puts the seeds ~5 mm off
    assert max(e[0] for e in err) < 2e-3 and math.degrees(max(e[1] for e in err)) < 0.3
    rel = [
        pose_error(inv(res.T_base_camera[0]) @ a, inv(s.T_base_camera_true[0]) @ b)
        for a, b in zip(res.T_base_camera[1:], s.T_base_camera_true[1:], strict=True)
    ]
    assert max(e[0] for e in rel) < 1.5e-3
    t, _ = pose_error(res.T_flange_camera, s.T_flange_camera_true)
    assert t < 3e-3 and res.observability.observable
