"""``activepick bench estimation``: hand-eye calibration and multi-view alignment against the truth.

Simulated Cyton sessions (tools.sim_estimation) and the public real data sets, side by side with
OpenCV's hand-eye methods and Open3D's multiway registration on the same data:

* calibration: 15 board views, encoder noise 0.1 deg: hand-eye error median / p90, graph vs every
  OpenCV method;
* alignment: 5 views, Blensor noise 0.1 px, kinematic errors, nominal hand-eye 5 mm / 2 deg off:
  camera pose errors, fused-cloud distance to the true surface against the same frames fused with
  the true poses, the targetless hand-eye, one edge corrupted by 5 cm, times;
* real: ViSP's Franka set against the OpenCV consensus; ETH's robot-arm set (time offset, scatter
  of the implied target pose against OpenCV's Park method on held-out samples).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tools.argtypes import non_negative, non_negative_number, positive

DEG = np.pi / 180.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--trials", type=positive, default=20, help="calibration trials (alignment: half as many, >= 2)"
    )
    parser.add_argument("--robot", default="cyton", help="robot name (load_robot)")
    parser.add_argument(
        "--projected", action="store_true", help="board corners projected + noise, not rendered + detected"
    )
    parser.add_argument(
        "--joint-offset-deg",
        type=non_negative_number,
        default=0.06,
        help="alignment: std of the arm's joint zero offsets, deg",
    )
    parser.add_argument("--encoder-deg", type=non_negative_number, default=0.05, help="alignment: encoder noise, deg")
    parser.add_argument(
        "--link-mm",
        type=non_negative_number,
        default=0.4,
        help="alignment: std of the true arm's joint-origin displacements, mm",
    )
    parser.add_argument(
        "--link-tilt-deg",
        type=non_negative_number,
        default=0.03,
        help="alignment: std of the true arm's joint-origin tilts, deg",
    )
    parser.add_argument("--skip-real", action="store_true", help="leave out the real data sets")
    parser.add_argument("--skip-sim", action="store_true", help="leave out the simulated sessions")
    parser.add_argument("--skip-calibration", action="store_true", help="leave out the simulated board calibration")
    parser.add_argument("--tracker-trials", type=non_negative, default=5, help="simulated tracker recordings (0: none)")


def _stats(errors: list[tuple[float, float]]) -> dict:
    t = np.array([e[0] for e in errors]) * 1e3
    r = np.degrees(np.array([e[1] for e in errors]))
    return {
        "trans_mm_median": float(np.median(t)),
        "trans_mm_p90": float(np.percentile(t, 90)),
        "rot_deg_median": float(np.median(r)),
        "rot_deg_p90": float(np.percentile(r, 90)),
    }


def calibration(robot, trials: int, seed: int, rendered: bool) -> dict:
    from tqdm import tqdm

    from estimation.baselines import opencv_all
    from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig
    from estimation.graph import pnp
    from estimation.handeye import BoardObservations, solve_hand_eye
    from estimation.kinematics import flange_poses
    from estimation.poses import pose_error
    from tools.sim_estimation import board_session

    sigma_q = 0.1 * DEG
    cfg = CalibrationConfig(graph=GraphConfig(noise=NoiseConfig(encoder_sigma_rad=sigma_q, corner_sigma_px=0.2)))
    errs: dict[str, list] = {}
    solve_s, rms, nsig = [], [], []
    for k in tqdm(range(trials), desc="calibration", leave=False):
        s = board_session(robot, n_views=15, encoder_noise_rad=sigma_q, seed=seed + k, rendered=rendered)
        T, cov = flange_poses(robot, s.Q_measured, sigma_q)
        board = BoardObservations(s.points_board, s.intrinsics, s.corners_uv)
        res = solve_hand_eye(T, cov, s.T_flange_camera_nominal, board=board, config=cfg)
        errs.setdefault("graph", []).append(pose_error(res.T_flange_camera, s.T_flange_camera_true))
        solve_s.append(res.solve_s)
        rms.append(float(np.mean(res.corner_rms_px)))
        # error normalised by the reported marginal (calibrated uncertainty: ~1 if honest)
        from estimation.poses import inv, log_se3

        xi = log_se3(inv(s.T_flange_camera_true) @ res.T_flange_camera)
        nsig.append(float(np.sqrt(xi @ np.linalg.solve(res.cov, xi) / 6)))
        T_cb = np.array([pnp(s.points_board, uv, s.intrinsics) for uv in s.corners_uv])
        for m, X in opencv_all(T, T_cb).items():
            errs.setdefault(m, []).append(pose_error(X, s.T_flange_camera_true))
    stats = {m: _stats(e) for m, e in errs.items()}
    opencv = {m: v for m, v in stats.items() if m != "graph"}
    best_t = min(opencv, key=lambda m: opencv[m]["trans_mm_median"])
    best_r = min(opencv, key=lambda m: opencv[m]["rot_deg_median"])
    g = stats["graph"]
    return {
        "trials": trials,
        "views": 15,
        "encoder_noise_deg": 0.1,
        "corners": "rendered+detected" if rendered else "projected+0.2px",
        "methods": stats,
        "best_opencv_trans": best_t,
        "best_opencv_rot": best_r,
        "graph_solve_s_median": float(np.median(solve_s)),
        "corner_rms_px_median": float(np.median(rms)),
        "error_over_marginal_rms_median": float(np.median(nsig)),
        "targets": {
            "median_trans_le_1.5mm": g["trans_mm_median"] <= 1.5,
            "median_rot_le_0.15deg": g["rot_deg_median"] <= 0.15,
            "p90_trans_le_2.5mm": g["trans_mm_p90"] <= 2.5,
            "p90_rot_le_0.3deg": g["rot_deg_p90"] <= 0.3,
            "beats_best_opencv_trans": g["trans_mm_median"] < opencv[best_t]["trans_mm_median"],
            "beats_best_opencv_rot": g["rot_deg_median"] < opencv[best_r]["rot_deg_median"],
        },
    }


def _surface_distance(scene, points: np.ndarray) -> float:
    import open3d as o3d

    rc = o3d.t.geometry.RaycastingScene()
    for m in scene.meshes():
        rc.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(m.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(m.triangles, dtype=np.uint32)),
        )
    d = rc.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()
    return float(np.mean(d))


def alignment(robot, trials: int, seed: int, errors=None) -> dict:
    from tqdm import tqdm

    from estimation.align import IncrementalAlignment, align_scans, fuse
    from estimation.baselines import multiway_registration
    from estimation.config import AlignmentConfig
    from estimation.icp import ScanSet
    from estimation.kinematics import flange_poses, hand_eye_at_encoder_zero
    from estimation.poses import exp_se3, inv, pose_error
    from tools.sim_estimation import FaultyScans, KinematicErrors, scan_session

    errors = errors or KinematicErrors()
    cfg = AlignmentConfig()
    sigma_q = cfg.graph.noise.encoder_sigma_rad
    rows: dict[str, list] = {
        k: []
        for k in (
            "kin",
            "seed",
            "cam",
            "rel",
            "he",
            "ratio",
            "d_est",
            "d_true",
            "d_seed",
            "robust",
            "total_s",
            "solve_s",
            "icp_s",
            "mw_cam",
            "mw_rel",
            "mw_ratio",
            "mw_s",
            "weight_corrupt",
            "ratio_shape",
            "plain_cam",
            "plain_ratio",
            "oracle_cam",
            "oracle_ratio",
            "inc_s",
            "inc_update_s",
            "inc_cam",
            "inc_vs_batch",
        )
    }
    T_err = exp_se3(np.r_[0, 0, 0, 0.05, 0, 0])  # 5 cm along x

    def worst(T_est, T_true) -> tuple[float, float]:
        e = [pose_error(a, b) for a, b in zip(T_est, T_true, strict=True)]
        return max(x[0] for x in e), max(x[1] for x in e)

    for k in tqdm(range(trials), desc="alignment", leave=False):
        s = scan_session(robot, n_views=5, sigma_px=0.1, errors=errors, seed=seed + k)
        T, cov = flange_poses(robot, s.Q_measured, sigma_q)
        rows["kin"] += [pose_error(a, b) for a, b in zip(T, s.T_base_flange_true, strict=True)]
        seeds = [t @ s.T_flange_camera_nominal for t in T]
        rows["seed"] += [pose_error(a, b) for a, b in zip(seeds, s.T_base_camera_true, strict=True)]
        t0 = time.perf_counter()
        scans = ScanSet(s.clouds_camera, cfg.icp, s.intrinsics)
        prep_s = time.perf_counter() - t0
        kw = dict(scans=scans, intrinsics=s.intrinsics, joint_readings=s.Q_measured, kinematics=robot)
        res = align_scans(s.clouds_camera, T, cov, s.T_flange_camera_nominal, cfg, **kw)
        rows["total_s"].append(prep_s + res.total_s)
        rows["solve_s"].append(res.solve_s)
        rows["icp_s"].append(prep_s + res.icp_s)
        rows["cam"].append(worst(res.T_base_camera, s.T_base_camera_true))
        rows["rel"] += [
            pose_error(inv(res.T_base_camera[0]) @ a, inv(s.T_base_camera_true[0]) @ b)
            for a, b in zip(res.T_base_camera[1:], s.T_base_camera_true[1:], strict=True)
        ]
        # against what joint readings can determine: the hand-eye at the wrist roll's encoder zero
        X_observable = hand_eye_at_encoder_zero(robot, s.T_flange_camera_true, s.joint_offset_rad)
        rows["he"].append(pose_error(res.T_flange_camera, X_observable))
        d_true = _surface_distance(s.scene, fuse(s.clouds_camera, s.T_base_camera_true, cfg.fused_voxel_m))
        d_est = _surface_distance(s.scene, res.fused)
        rows["d_true"].append(d_true)
        rows["d_est"].append(d_est)
        rows["d_seed"].append(_surface_distance(s.scene, fuse(s.clouds_camera, seeds, cfg.fused_voxel_m)))
        rows["ratio"].append(d_est / d_true)
        # what the alignment itself controls: the fused cloud after one global rigid correction
        G = _mean_pose(np.array([a @ inv(b) for a, b in zip(s.T_base_camera_true, res.T_base_camera, strict=True)]))
        rows["ratio_shape"].append(
            _surface_distance(s.scene, fuse(s.clouds_camera, [G @ t for t in res.T_base_camera], cfg.fused_voxel_m))
            / d_true
        )
        # the same graph with the joint offsets left out (kinematic errors treated as independent noise)
        plain = align_scans(
            s.clouds_camera, T, cov, s.T_flange_camera_nominal, cfg, scans=scans, intrinsics=s.intrinsics
        )
        rows["plain_cam"].append(worst(plain.T_base_camera, s.T_base_camera_true))
        rows["plain_ratio"].append(_surface_distance(s.scene, plain.fused) / d_true)
        # the floor: perfect scan edges (the true relative poses), the same kinematics
        oracle = _oracle(robot, s, T, cov, cfg)
        rows["oracle_cam"].append(worst(oracle, s.T_base_camera_true))
        rows["oracle_ratio"].append(
            _surface_distance(s.scene, fuse(s.clouds_camera, oracle, cfg.fused_voxel_m)) / d_true
        )
        # views one by one (iSAM2) against the batch solve
        t0 = time.perf_counter()
        inc = IncrementalAlignment(s.T_flange_camera_nominal, cfg, intrinsics=s.intrinsics, kinematics=robot)
        upd = [inc.add_view(s.clouds_camera[i], T[i], cov[i], s.Q_measured[i]).update_s for i in range(len(T))]
        rows["inc_s"].append(time.perf_counter() - t0)
        rows["inc_update_s"] += upd
        rows["inc_cam"].append(worst(inc.estimate.T_base_camera, s.T_base_camera_true))
        rows["inc_vs_batch"].append(worst(inc.estimate.T_base_camera, res.T_base_camera))
        # robustness: the same scans, one edge corrupted by 5 cm
        bad = align_scans(
            s.clouds_camera,
            T,
            cov,
            s.T_flange_camera_nominal,
            cfg,
            **{**kw, "scans": FaultyScans(scans, (0, 1), T_err)},
        )
        rows["robust"].append(worst(res.T_base_camera, bad.T_base_camera)[0])
        if (0, 1) in bad.edges:
            rows["weight_corrupt"].append(bad.edge_weight[bad.edges.index((0, 1))])
        # Open3D multiway registration from the same seeds (its first camera stays at its seed)
        t0 = time.perf_counter()
        mw = multiway_registration(s.clouds_camera, seeds, cfg.icp.refine_voxel_m, cfg.icp.refine_max_distance_m)
        rows["mw_s"].append(time.perf_counter() - t0)
        rows["mw_cam"].append(
            max((pose_error(a, b) for a, b in zip(mw, s.T_base_camera_true, strict=True)), key=lambda e: e[0])
        )
        rows["mw_rel"] += [
            pose_error(inv(mw[0]) @ a, inv(s.T_base_camera_true[0]) @ b)
            for a, b in zip(mw[1:], s.T_base_camera_true[1:], strict=True)
        ]
        rows["mw_ratio"].append(_surface_distance(s.scene, fuse(s.clouds_camera, mw, cfg.fused_voxel_m)) / d_true)
    cam, he = _stats(rows["cam"]), _stats(rows["he"])
    med = lambda k: float(np.median(rows[k]))  # noqa: E731
    return {
        "trials": trials,
        "views": 5,
        "blensor_sigma_px": 0.1,
        "simulated_kinematic_errors": {
            "joint_offset_deg": float(np.degrees(errors.joint_offset_sigma_rad)),
            "encoder_noise_deg": float(np.degrees(errors.encoder_noise_rad)),
            "link_displacement_mm": 1e3 * errors.link_trans_sigma_m,
            "link_tilt_deg": float(np.degrees(errors.link_rot_sigma_rad)),
        },
        "kinematic_error_per_view": _stats(rows["kin"]),
        "seed_camera_error_per_view": _stats(rows["seed"]),
        "camera_error_worst_view": cam,
        "camera_error_note": "worst view's translation and worst view's rotation (each the max over the 5 views)",
        "camera_error_relative_to_view0": _stats(rows["rel"]),
        "targetless_hand_eye_error": he,
        "targetless_hand_eye_truth": "the true hand-eye at the wrist roll's encoder zero (what readings determine)",
        "fused_distance_mm": {
            "estimated_median": 1e3 * med("d_est"),
            "true_poses_median": 1e3 * med("d_true"),
            "fk_seed_median": 1e3 * med("d_seed"),
            "ratio_median": med("ratio"),
            "ratio_max": float(np.max(rows["ratio"])),
            "ratio_after_one_global_rigid_correction_median": med("ratio_shape"),
        },
        "without_joint_offsets": {
            "camera_error_worst_view": _stats(rows["plain_cam"]),
            "fused_ratio_median": med("plain_ratio"),
        },
        "floor_true_relative_poses": {
            "what": "the same graph and kinematics with perfect scan edges (the true relative camera poses): "
            "the absolute error no scan alignment can remove, the kinematics' common error",
            "camera_error_worst_view": _stats(rows["oracle_cam"]),
            "fused_ratio_median": med("oracle_ratio"),
        },
        "incremental_isam2": {
            "camera_error_worst_view": _stats(rows["inc_cam"]),
            "vs_batch_worst_view": _stats(rows["inc_vs_batch"]),
            "time_s_median": med("inc_s"),
            "update_s_median": med("inc_update_s"),
        },
        "corrupted_edge_5cm": {
            "max_camera_shift_mm_median": 1e3 * med("robust"),
            "max_camera_shift_mm_max": 1e3 * float(np.max(rows["robust"])),
            "robust_weight_median": float(np.median(rows["weight_corrupt"])) if rows["weight_corrupt"] else None,
        },
        "time_s": {
            "alignment_median": med("total_s"),
            "icp_median": med("icp_s"),
            "graph_solve_median": med("solve_s"),
        },
        "open3d_multiway": {
            "camera_error_worst_view": _stats(rows["mw_cam"]),
            "camera_error_relative_to_view0": _stats(rows["mw_rel"]),
            "fused_ratio_median": med("mw_ratio"),
            "time_s_median": med("mw_s"),
        },
        "targets": {
            "camera_trans_le_2mm": cam["trans_mm_median"] <= 2.0,
            "camera_rot_le_0.15deg": cam["rot_deg_median"] <= 0.15,
            "fused_ratio_le_1.6": med("ratio") <= 1.6,
            "targetless_trans_le_3mm": he["trans_mm_median"] <= 3.0,
            "targetless_rot_le_0.3deg": he["rot_deg_median"] <= 0.3,
            "corrupt_edge_shift_lt_0.5mm": 1e3 * float(np.max(rows["robust"])) < 0.5,
            "alignment_le_3s": med("total_s") <= 3.0,
            "graph_solve_le_0.2s": med("solve_s") <= 0.2,
        },
    }


def tracker(robot, trials: int, seed: int, joint_offset_deg: float = 0.2) -> dict:
    """The paper's set-up end to end: ``activepick scan --sim --board --tracker``, then ``activepick
    calibrate REC`` (board corners + tracked flange-marker and board poses), against the truth; and
    the same recordings calibrated from the board alone.

    The truth is the hand-eye at the wrist roll's encoder zero (``truth.json``'s
    ``T_flange_camera_encoder_zero``): that joint's zero offset turns the flange exactly as a turn of
    the hand-eye would, so no recording determines the hand-eye relative to the TRUE flange better
    than that offset (the error against it is reported too)."""
    import contextlib
    import io
    import json
    import tempfile
    from pathlib import Path

    from tqdm import tqdm

    from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig
    from estimation.handeye import BoardObservations, solve_hand_eye
    from estimation.poses import pose_error
    from estimation.session import load_session
    from perception.recording import read_recording, read_truth
    from tools.cli import main

    rows: dict[str, list] = {"tracker": [], "board": [], "board_plain": [], "cal_s": [], "kin": [], "raw": []}
    cfg = CalibrationConfig(graph=GraphConfig(noise=NoiseConfig(corner_sigma_px=0.2)))
    for k in tqdm(range(trials), desc="tracker", leave=False):
        with tempfile.TemporaryDirectory() as d:
            rec_dir, out = Path(d) / "rec", Path(d) / "cal.json"
            scan = ["scan", "--sim", "--board", "--tracker", "--views", "12", "--out", str(rec_dir)]
            scan += ["--seed", str(seed + k), "--joint-offset-deg", str(joint_offset_deg)]
            with contextlib.redirect_stdout(io.StringIO()):
                if main(scan) != 0:
                    raise RuntimeError(f"activepick {' '.join(scan)} failed")
                t0 = time.perf_counter()
                if main(["calibrate", str(rec_dir), "--json", str(out)]) != 0:
                    raise RuntimeError(f"activepick calibrate {rec_dir} failed")
                rows["cal_s"].append(time.perf_counter() - t0)
            cal = json.loads(out.read_text())
            truth = read_truth(rec_dir)
            X_true = np.array(truth["T_flange_camera_encoder_zero"])
            if cal["mode"] != "board+tracker":
                raise RuntimeError(f"calibrate used mode {cal['mode']!r} on a board+tracker recording")
            rows["tracker"].append(pose_error(np.array(cal["T_flange_camera"]), X_true))
            rows["raw"].append(pose_error(np.array(cal["T_flange_camera"]), np.array(truth["T_flange_camera"])))
            rec = read_recording(rec_dir)
            s = load_session(rec, robot, cfg.graph.noise.encoder_sigma_rad, board=True)
            rows["kin"] += [
                pose_error(a, np.array(f["T_base_flange"]))
                for a, f in zip(s.T_base_flange, truth["frames"], strict=True)
            ]
            board = BoardObservations(s.board_points, s.intrinsics, s.corners_uv)
            args = (s.T_base_flange, s.cov_flange, s.T_flange_camera_nominal)
            res = solve_hand_eye(*args, board=board, config=cfg, **s.joint_model(robot, True))
            rows["board"].append(pose_error(res.T_flange_camera, X_true))
            res = solve_hand_eye(*args, board=board, config=cfg)
            rows["board_plain"].append(pose_error(res.T_flange_camera, X_true))
    return {
        "trials": trials,
        "views": 12,
        "recording": f"activepick scan --sim --board --tracker --views 12 --joint-offset-deg {joint_offset_deg}",
        "kinematic_error_per_view": _stats(rows["kin"]),
        "board_and_tracker_via_cli": _stats(rows["tracker"]),
        "board_only_same_recordings": _stats(rows["board"]),
        "board_only_without_joint_offsets": _stats(rows["board_plain"]),
        "board_and_tracker_vs_true_flange": _stats(rows["raw"]),
        "note": "calibrate estimates the joint zero offsets (default); board-only runs the same graph without "
        "the tracker samples; errors are against the hand-eye at the wrist roll's encoder zero (vs_true_flange: "
        "against the true flange, off by that joint's unobservable zero offset)",
        "calibrate_cli_s_median": float(np.median(rows["cal_s"])),
    }


def _oracle(robot, s, T, cov, cfg) -> tuple[np.ndarray, ...]:
    """Camera poses of the graph given perfect scan edges (the true relative poses, very stiff)."""
    from estimation.graph import Edge, Problem, View, solve
    from estimation.poses import inv

    Tc = s.T_base_camera_true
    n = len(Tc)
    edges = tuple(Edge(i, j, inv(Tc[i]) @ Tc[j], np.eye(6) * 1e10) for i in range(n) for j in range(i + 1, n))
    views = tuple(View(T_base_flange=T[i], cov_flange=cov[i], q_measured=s.Q_measured[i]) for i in range(n))
    problem = Problem(views=views, T_flange_camera_nominal=s.T_flange_camera_nominal, edges=edges, kinematics=robot)
    return solve(problem, cfg.graph).T_base_camera


def _mean_pose(T: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(T[:, :3, :3].sum(axis=0))
    M = np.eye(4)
    M[:3, :3] = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    M[:3, 3] = np.median(T[:, :3, 3], axis=0)
    return M


def _scatter(T: np.ndarray) -> dict:
    from estimation.poses import rotation_angle

    m = T[:, :3, 3].mean(axis=0)
    M = _mean_pose(T)
    r = rotation_angle(np.swapaxes(T[:, :3, :3], 1, 2) @ M[:3, :3])
    return {
        "trans_rms_mm": 1e3 * float(np.sqrt(np.mean(np.sum((T[:, :3, 3] - m) ** 2, axis=1)))),
        "rot_rms_deg": float(np.degrees(np.sqrt(np.mean(r**2)))),
    }


def visp() -> dict:
    from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig
    from estimation.poses import pose_error
    from tools.calibrate import calibrate_posed_images
    from tools.handeye_datasets import read_visp

    v = read_visp()
    # the Franka's absolute pose accuracy, assumed: 1 mm and 0.1 deg (no joint data in the set)
    cfg = CalibrationConfig(graph=GraphConfig(noise=NoiseConfig(corner_sigma_px=0.3)))
    res, cv, seen = calibrate_posed_images(v, 0.001, 0.1 * DEG, cfg)
    consensus = _mean_pose(np.array([X for X in cv.values() if np.isfinite(X).all()]))  # of those that ran
    e = pose_error(res.T_flange_camera, consensus)
    return {
        "views_detected": f"{len(seen)}/{len(v.images)}",
        "T_flange_camera": res.T_flange_camera.tolist(),
        "std_trans_mm": (1e3 * res.std_trans_m).tolist(),
        "std_rot_deg": np.degrees(res.std_rot_rad).tolist(),
        "corner_rms_px": list(res.corner_rms_px),
        "vs_consensus_mm_deg": (1e3 * e[0], float(np.degrees(e[1]))),
        "vs_each_opencv_mm_deg": {
            m: (1e3 * pose_error(res.T_flange_camera, X)[0], float(np.degrees(pose_error(res.T_flange_camera, X)[1])))
            for m, X in cv.items()
        },
        "consensus": "chordal mean rotation and median translation of the OpenCV methods that ran (of 7)",
        "assumed_pose_sigma": "1 mm, 0.1 deg (Franka absolute accuracy); corners 0.3 px",
        "targets": {
            "consensus_within_2mm": 1e3 * e[0] <= 2.0,
            "consensus_within_0.3deg": float(np.degrees(e[1])) <= 0.3,
        },
    }


def eth(seed: int, n_fit: int = 400) -> dict:
    from estimation.baselines import opencv_hand_eye
    from estimation.config import GraphConfig, NoiseConfig
    from estimation.graph import Problem, View, solve
    from estimation.poses import inv
    from estimation.timesync import PoseStream, dedupe, estimate_time_offset, refine_time_offset
    from tools.handeye_datasets import read_eth

    e = read_eth()
    hand = dedupe(e.hand_t_s, e.T_base_hand)
    eye = dedupe(e.target_t_s, e.T_target_stream)  # the camera in the target frame
    t0 = time.perf_counter()
    coarse = estimate_time_offset(hand, eye, max_offset_s=1.0)
    offset = refine_time_offset(hand, PoseStream(eye.t_s, inv(eye.T)), coarse)
    offset_s = time.perf_counter() - t0
    t = eye.t_s + offset
    ok = (t > hand.t_s[1]) & (t < hand.t_s[-2])
    # slow samples only: interpolation and residual time errors matter least there
    tm, w = eye.angular_speed()
    speed = np.interp(eye.t_s, tm, w)
    ok &= speed < np.percentile(speed[ok], 50)
    idx = np.flatnonzero(ok)
    rng = np.random.default_rng(seed)
    fit = np.sort(rng.choice(idx, size=min(n_fit, len(idx) // 2), replace=False))
    held = np.setdiff1d(idx, fit)
    T_bh = np.tile(np.eye(4), (len(t), 1, 1))
    T_bh[ok] = hand.interpolate(t[ok])
    T_ct = inv(eye.T)  # target in the camera
    X_park = opencv_hand_eye(T_bh[fit], T_ct[fit], "park")
    # the graph: hand poses with an assumed 1 mm / 0.1 deg, target poses as whole-pose factors
    cov = np.diag(np.r_[[(0.1 * DEG) ** 2] * 3, [0.001**2] * 3])
    views = tuple(View(T_base_flange=T_bh[i], cov_flange=cov, T_camera_board=T_ct[i]) for i in fit)
    cfg = GraphConfig(noise=NoiseConfig(target_pose_rot_rad=0.2 * DEG, target_pose_trans_m=0.002))
    t1 = time.perf_counter()
    sol = solve(Problem(views=views, T_flange_camera_nominal=X_park), cfg)
    graph_s = time.perf_counter() - t1
    X = sol.T_flange_camera

    def implied(Xh, which):
        return T_bh[which] @ Xh @ T_ct[which]

    t_zero = eye.t_s
    ok0 = (t_zero > hand.t_s[1]) & (t_zero < hand.t_s[-2])
    T_bh0 = np.tile(np.eye(4), (len(t), 1, 1))
    T_bh0[ok0] = hand.interpolate(t_zero[ok0])
    fit0, held0 = fit[ok0[fit]], held[ok0[held]]
    X_park0 = opencv_hand_eye(T_bh0[fit0], T_ct[fit0], "park")

    def graph_x(which, rot_rad, trans_m):
        v = tuple(View(T_base_flange=T_bh[i], cov_flange=cov, T_camera_board=T_ct[i]) for i in which)
        c = GraphConfig(noise=NoiseConfig(target_pose_rot_rad=rot_rad, target_pose_trans_m=trans_m))
        return solve(Problem(views=v, T_flange_camera_nominal=X_park), c).T_flange_camera

    # target-pose noise chosen by 5-fold cross-validation on the FIT samples only (score: log of the
    # left-out fold's translation times rotation scatter, i.e. its generalised spread)
    folds = np.array_split(rng.permutation(fit), 5)
    scores = {}
    for rot_deg in (0.1, 0.2, 0.3):
        for trans_mm in (1.0, 2.0, 3.0):
            sc = []
            for f in folds:
                sf = _scatter(implied(graph_x(np.setdiff1d(fit, f), rot_deg * DEG, trans_mm * 1e-3), f))
                sc.append(np.log(sf["trans_rms_mm"]) + np.log(sf["rot_rms_deg"]))
            scores[(rot_deg, trans_mm)] = float(np.mean(sc))
    best = min(scores, key=scores.get)
    X_cv = graph_x(fit, best[0] * DEG, best[1] * 1e-3)
    # the floor: the hand-eye fitted to the held-out samples themselves (no method can spread them less)
    floor = {m: _scatter(implied(x, held)) for m, x in (("park", opencv_hand_eye(T_bh[held], T_ct[held], "park")),)}
    floor["graph"] = _scatter(implied(graph_x(held, 0.2 * DEG, 0.002), held))
    sens = {}
    for d_ms in (-3.0, 3.0):
        tt = t + d_ms * 1e-3
        okd = ok & (tt > hand.t_s[1]) & (tt < hand.t_s[-2])
        Td = np.tile(np.eye(4), (len(t), 1, 1))
        Td[okd] = hand.interpolate(tt[okd])
        fd, hd = fit[okd[fit]], held[okd[held]]
        sens[f"{d_ms:+.0f}ms"] = _scatter(Td[hd] @ opencv_hand_eye(Td[fd], T_ct[fd], "park") @ T_ct[hd])
    return {
        "samples": {"hand": len(hand.t_s), "target": len(eye.t_s), "fit": len(fit), "held_out": len(held)},
        "time_offset_s": offset,
        "time_offset_speed_correlation_s": coarse,
        "time_offset_estimate_s": offset_s,
        "graph_solve_s": graph_s,
        "T_flange_camera_graph": X.tolist(),
        "T_flange_camera_park": X_park.tolist(),
        "scatter_held_out": {"graph": _scatter(implied(X, held)), "park": _scatter(implied(X_park, held))},
        "scatter_fit": {"graph": _scatter(implied(X, fit)), "park": _scatter(implied(X_park, fit))},
        "park_without_time_offset_held_out": _scatter(T_bh0[held0] @ X_park0 @ T_ct[held0]),
        "park_held_out_with_time_offset_moved": sens,
        "graph_cross_validated_noise": {
            "target_pose_sigma_deg_mm": list(best),
            "scatter_held_out": _scatter(implied(X_cv, held)),
            "cv_scores": {f"{r}deg/{t_}mm": v for (r, t_), v in scores.items()},
        },
        "held_out_floor_fitted_on_held_out": floor,
        "assumed": "hand 1 mm / 0.1 deg, target pose 2 mm / 0.2 deg; samples at below-median rotation speed",
        "targets": {
            "graph_scatter_below_park_trans": _scatter(implied(X, held))["trans_rms_mm"]
            < _scatter(implied(X_park, held))["trans_rms_mm"],
            "graph_scatter_below_park_rot": _scatter(implied(X, held))["rot_rms_deg"]
            < _scatter(implied(X_park, held))["rot_rms_deg"],
        },
    }


def run(args: argparse.Namespace) -> dict:
    out: dict = {}
    if not args.skip_sim:
        from robot import load_robot

        robot = load_robot(args.robot)
        if not args.skip_calibration:
            out["calibration"] = calibration(robot, args.trials, args.seed, rendered=not args.projected)
        if args.tracker_trials > 0:
            out["tracker_calibration"] = tracker(robot, args.tracker_trials, args.seed)
        from tools.sim_estimation import KinematicErrors

        errors = KinematicErrors(
            joint_offset_sigma_rad=args.joint_offset_deg * DEG,
            encoder_noise_rad=args.encoder_deg * DEG,
            link_trans_sigma_m=args.link_mm * 1e-3,
            link_rot_sigma_rad=args.link_tilt_deg * DEG,
        )
        out["alignment"] = alignment(robot, max(2, args.trials // 2), args.seed, errors)
    if not args.skip_real:
        real = {}
        for name, fn in (("visp_franka", visp), ("eth_robot_arm", lambda: eth(args.seed))):
            try:
                real[name] = fn()
            except FileNotFoundError as e:
                real[name] = {"skipped": str(e)}
        out["real"] = real
    return out
