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

DEG = np.pi / 180.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=20, help="calibration trials (alignment: half as many, >= 2)")
    parser.add_argument("--robot", default="cyton", help="robot name (load_robot)")
    parser.add_argument(
        "--projected", action="store_true", help="board corners projected + noise, not rendered + detected"
    )
    parser.add_argument(
        "--joint-offset-deg", type=float, default=0.1, help="alignment: std of the arm's joint zero offsets, degrees"
    )
    parser.add_argument("--skip-real", action="store_true", help="leave out the real data sets")
    parser.add_argument("--skip-sim", action="store_true", help="leave out the simulated sessions")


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


def alignment(robot, trials: int, seed: int, joint_offset_deg: float = 0.1) -> dict:
    from tqdm import tqdm

    from estimation.align import align_scans, fuse
    from estimation.baselines import multiway_registration
    from estimation.config import AlignmentConfig
    from estimation.icp import ScanSet
    from estimation.kinematics import flange_poses
    from estimation.poses import exp_se3, inv, pose_error
    from tools.sim_estimation import scan_session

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
            "nsig",
        )
    }
    T_err = exp_se3(np.r_[0, 0, 0, 0.05, 0, 0])  # 5 cm along x
    for k in tqdm(range(trials), desc="alignment", leave=False):
        s = scan_session(robot, n_views=5, sigma_px=0.1, joint_offset_sigma_rad=joint_offset_deg * DEG, seed=seed + k)
        T, cov = flange_poses(robot, s.Q_measured, sigma_q)
        T_true_f = robot.fk_batch(s.Q_true, "flange")
        rows["kin"] += [pose_error(a, b) for a, b in zip(T, T_true_f, strict=True)]
        seeds = [t @ s.T_flange_camera_nominal for t in T]
        rows["seed"] += [pose_error(a, b) for a, b in zip(seeds, s.T_base_camera_true, strict=True)]
        res = align_scans(s.clouds_camera, T, cov, s.T_flange_camera_nominal, cfg, intrinsics=s.intrinsics)
        rows["total_s"].append(res.total_s)
        rows["solve_s"].append(res.solve_s)
        rows["icp_s"].append(res.icp_s)
        rows["cam"].append(
            max(
                (pose_error(a, b) for a, b in zip(res.T_base_camera, s.T_base_camera_true, strict=True)),
                key=lambda e: e[0],
            )
        )
        rows["rel"] += [
            pose_error(inv(res.T_base_camera[0]) @ a, inv(s.T_base_camera_true[0]) @ b)
            for a, b in zip(res.T_base_camera[1:], s.T_base_camera_true[1:], strict=True)
        ]
        rows["he"].append(pose_error(res.T_flange_camera, s.T_flange_camera_true))
        d_true = _surface_distance(s.scene, fuse(s.clouds_camera, s.T_base_camera_true, cfg.fused_voxel_m))
        d_est = _surface_distance(s.scene, res.fused)
        rows["d_true"].append(d_true)
        rows["d_est"].append(d_est)
        rows["d_seed"].append(_surface_distance(s.scene, fuse(s.clouds_camera, seeds, cfg.fused_voxel_m)))
        rows["ratio"].append(d_est / d_true)
        # robustness: the same scans, one edge corrupted by 5 cm
        scans = ScanSet(s.clouds_camera, cfg.icp, s.intrinsics)
        base = align_scans(s.clouds_camera, T, cov, s.T_flange_camera_nominal, cfg, scans=scans)
        bad = align_scans(
            s.clouds_camera, T, cov, s.T_flange_camera_nominal, cfg, scans=scans, corrupt_edge=(0, 1, T_err)
        )
        rows["robust"].append(
            max(pose_error(a, b)[0] for a, b in zip(base.T_base_camera, bad.T_base_camera, strict=True))
        )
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
        "kinematic_error_per_view": _stats(rows["kin"]),
        "seed_camera_error_per_view": _stats(rows["seed"]),
        "camera_error_worst_view": cam,
        "camera_error_relative_to_view0": _stats(rows["rel"]),
        "targetless_hand_eye_error": he,
        "fused_distance_mm": {
            "estimated_median": 1e3 * med("d_est"),
            "true_poses_median": 1e3 * med("d_true"),
            "fk_seed_median": 1e3 * med("d_seed"),
            "ratio_median": med("ratio"),
            "ratio_max": float(np.max(rows["ratio"])),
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
    from estimation.baselines import opencv_all
    from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig
    from estimation.graph import pnp
    from estimation.handeye import BoardObservations, solve_hand_eye
    from estimation.poses import pose_error
    from perception.sim.board import Checkerboard, find_corners
    from tools.handeye_datasets import read_visp

    v = read_visp()
    cols, rows = v.inner_corners
    cb = Checkerboard(rows=rows + 1, cols=cols + 1, square_m=v.square_m)
    pts = cb.object_points()
    corners = [find_corners(im, cb) for im in v.images]
    seen = [i for i, c in enumerate(corners) if c is not None]
    T_bf = v.T_base_flange[seen]
    uv = tuple(corners[i] for i in seen)
    T_cb = np.array([pnp(pts, c, v.intrinsics) for c in uv])
    cv = opencv_all(T_bf, T_cb)
    consensus = _mean_pose(np.array(list(cv.values())))
    # the Franka's absolute pose accuracy, assumed: 1 mm and 0.1 deg (no joint data in the set)
    cov = np.array([np.diag(np.r_[[(0.1 * DEG) ** 2] * 3, [0.001**2] * 3])] * len(seen))
    cfg = CalibrationConfig(graph=GraphConfig(noise=NoiseConfig(corner_sigma_px=0.3)))
    res = solve_hand_eye(T_bf, cov, cv["park"], board=BoardObservations(pts, v.intrinsics, uv), config=cfg)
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
        "consensus": "chordal mean rotation and median translation of the 7 OpenCV methods",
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
        out["calibration"] = calibration(robot, args.trials, args.seed, rendered=not args.projected)
        out["alignment"] = alignment(robot, max(2, args.trials // 2), args.seed, args.joint_offset_deg)
    if not args.skip_real:
        real = {}
        for name, fn in (("visp_franka", visp), ("eth_robot_arm", lambda: eth(args.seed))):
            try:
                real[name] = fn()
            except FileNotFoundError as e:
                real[name] = {"skipped": str(e)}
        out["real"] = real
    return out
