"""End to end on simulated Cyton sessions: calibration from a recording, alignment of five views."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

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


@pytest.fixture(scope="module")
def scan(cyton):
    """A five-view scan with the default simulated kinematic errors, and its batch alignment."""
    from estimation.align import align_scans
    from estimation.icp import ScanSet
    from estimation.kinematics import flange_poses
    from tools.sim_estimation import scan_session

    s = scan_session(cyton, n_views=5, seed=2)
    T, cov = flange_poses(cyton, s.Q_measured, math.radians(0.1))
    scans = ScanSet(s.clouds_camera, intrinsics=s.intrinsics)
    kw = dict(scans=scans, intrinsics=s.intrinsics, joint_readings=s.Q_measured, kinematics=cyton)
    res = align_scans(s.clouds_camera, T, cov, s.T_flange_camera_nominal, **kw)
    return SimpleNamespace(s=s, T=T, cov=cov, scans=scans, kw=kw, res=res)


@pytest.mark.slow
def test_simulated_kinematic_error_has_the_issue_size(scan) -> None:
    s, T = scan.s, scan.T
    err = np.array([pose_error(a, b) for a, b in zip(T, s.T_base_flange_true, strict=True)])
    # ~1.5 mm and 0.25 deg a view (joint offsets, encoder noise, link geometry of the true arm)
    assert 0.7e-3 < np.median(err[:, 0]) < 3e-3
    assert 0.1 < math.degrees(np.median(err[:, 1])) < 0.5


@pytest.mark.slow
def test_align_five_views_seeded_by_kinematics(scan) -> None:
    s, T, res = scan.s, scan.T, scan.res
    seed_err = max(
        pose_error(t @ s.T_flange_camera_nominal, tt)[0] for t, tt in zip(T, s.T_base_camera_true, strict=True)
    )
    err = [pose_error(a, b) for a, b in zip(res.T_base_camera, s.T_base_camera_true, strict=True)]
    assert seed_err > 4e-3  # the nominal hand-eye puts the seeds ~5 mm off
    # absolute poses: no better than the kinematics' common error allows (~2 mm, 0.3 deg here)
    assert max(e[0] for e in err) < 3e-3 and math.degrees(max(e[1] for e in err)) < 0.4
    rel = [
        pose_error(inv(res.T_base_camera[0]) @ a, inv(s.T_base_camera_true[0]) @ b)
        for a, b in zip(res.T_base_camera[1:], s.T_base_camera_true[1:], strict=True)
    ]
    assert max(e[0] for e in rel) < 1.5e-3 and math.degrees(max(e[1] for e in rel)) < 0.15
    t, _ = pose_error(res.T_flange_camera, s.T_flange_camera_true)
    assert t < 3e-3 and res.observability.observable


@pytest.mark.slow
def test_one_edge_corrupted_by_5cm_moves_little(scan) -> None:
    from estimation.align import align_scans
    from estimation.poses import exp_se3
    from tools.sim_estimation import FaultyScans

    s, T, cov, res = scan.s, scan.T, scan.cov, scan.res
    bad = align_scans(
        s.clouds_camera,
        T,
        cov,
        s.T_flange_camera_nominal,
        **{**scan.kw, "scans": FaultyScans(scan.scans, (0, 1), exp_se3(np.r_[0, 0, 0, 0.05, 0, 0]))},
    )
    shift = max(pose_error(a, b)[0] for a, b in zip(res.T_base_camera, bad.T_base_camera, strict=True))
    assert shift < 0.5e-3
    assert bad.edge_weight[bad.edges.index((0, 1))] < 0.01  # the robust kernel all but drops it


@pytest.mark.slow
def test_incremental_alignment_agrees_with_batch(scan, cyton) -> None:
    from estimation.align import IncrementalAlignment

    s, T, cov, res = scan.s, scan.T, scan.cov, scan.res
    inc = IncrementalAlignment(s.T_flange_camera_nominal, intrinsics=s.intrinsics, kinematics=cyton)
    for k in range(len(T)):
        est = inc.add_view(s.clouds_camera[k], T[k], cov[k], s.Q_measured[k])
    # the edges differ (each registered once, from the estimate when its view came) but not by much
    d = [pose_error(a, b) for a, b in zip(est.T_base_camera, res.T_base_camera, strict=True)]
    assert max(e[0] for e in d) < 0.3e-3 and math.degrees(max(e[1] for e in d)) < 0.03
    assert len(inc.fused()) > 1000


def test_a_view_the_incremental_alignment_refuses_leaves_it_as_it_was(scan, cyton) -> None:
    from estimation.align import IncrementalAlignment
    from estimation.errors import InputError

    s, T, cov = scan.s, scan.T, scan.cov
    inc = IncrementalAlignment(s.T_flange_camera_nominal, intrinsics=s.intrinsics, kinematics=cyton)
    inc.add_view(s.clouds_camera[0], T[0], cov[0], s.Q_measured[0])
    with pytest.raises(InputError, match="cov_flange"):
        inc.add_view(s.clouds_camera[1], T[1], -cov[1], s.Q_measured[1])
    with pytest.raises(InputError, match="q_measured"):  # refused by the graph, after the scan was taken in
        inc.add_view(s.clouds_camera[1], T[1], cov[1], s.Q_measured[1][:3])
    est = inc.add_view(s.clouds_camera[1], T[1], cov[1], s.Q_measured[1])
    assert len(inc) == 2 and len(est.T_base_camera) == 2 and inc.edges == [(0, 1)]
    assert len(inc.fused(0.0)) == len(s.clouds_camera[0]) + len(s.clouds_camera[1])


def test_the_fused_cloud_with_its_sensors_is_the_same_cloud_and_each_point_has_its_camera() -> None:
    from estimation.align import fuse, fuse_with_sensors

    rng = np.random.default_rng(0)
    clouds, Ts = [], []
    for k in range(3):  # overlapping views: most voxels hold points of several
        clouds.append(rng.uniform(-0.2, 0.2, (20000, 3)) + np.array([0.0, 0.0, 0.8]))
        T = np.eye(4)
        T[:3, 3] = [0.05 * k, -0.3, 0.4]
        Ts.append(T)
    plain = fuse(clouds, Ts, 0.01)
    points, sensors = fuse_with_sensors(clouds, Ts, 0.01)
    # exactly the points KISS-ICP's voxel filter keeps (the first of each voxel, in view order)
    np.testing.assert_array_equal(np.unique(points, axis=0), np.unique(plain, axis=0))
    # each point's sensor is the camera of the view it came from
    for c, T in zip(clouds, Ts, strict=True):
        mine = np.isin(points.view([("", points.dtype)] * 3), (c + T[:3, 3]).view([("", c.dtype)] * 3)).ravel()
        assert mine.any() and np.all(sensors[mine] == T[:3, 3])
