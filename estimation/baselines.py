"""Reference methods on the same data: OpenCV's hand-eye solvers and Open3D's multiway registration.

OpenCV's argument order is a classic trap, handled here once:

* ``calibrateHandEye(R_gripper2base, t_gripper2base, R_target2cam, t_target2cam)`` takes
  ``T_base_flange`` and ``T_camera_board`` and returns ``T_flange_camera`` ("cam2gripper");
* ``calibrateRobotWorldHandEye(R_world2cam, t_world2cam, R_base2gripper, t_base2gripper)`` takes
  ``T_camera_board`` and ``T_flange_base`` and returns ``T_board_base`` ("base2world") and
  ``T_camera_flange`` ("gripper2cam"): the inverse of the hand-eye.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from estimation.errors import InputError, NotEnoughViewsError
from estimation.poses import inv

HAND_EYE_METHODS = ("tsai", "park", "horaud", "andreff", "daniilidis")
ROBOT_WORLD_METHODS = ("shah", "li")


def _split(T: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    return [np.ascontiguousarray(t[:3, :3]) for t in T], [np.ascontiguousarray(t[:3, 3:4]) for t in T]


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t).ravel()
    return T


def _check(T_base_flange, T_camera_board) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(T_base_flange, dtype=np.float64)
    Bm = np.asarray(T_camera_board, dtype=np.float64)
    if A.ndim != 3 or A.shape[1:] != (4, 4) or Bm.shape != A.shape:
        raise InputError(f"need (K, 4, 4) flange and board poses of the same K, got {A.shape} and {Bm.shape}")
    if len(A) < 3:
        raise NotEnoughViewsError("OpenCV hand-eye", len(A), 3)
    return A, Bm


def opencv_hand_eye(
    T_base_flange: Sequence[np.ndarray], T_camera_board: Sequence[np.ndarray], method: str
) -> np.ndarray:
    """``T_flange_camera`` by one of OpenCV's methods.

    Args:
        T_base_flange: (K, 4, 4) flange poses (FK).
        T_camera_board: (K, 4, 4) board poses in the camera (PnP).
        method: one of :data:`HAND_EYE_METHODS` (``calibrateHandEye``) or :data:`ROBOT_WORLD_METHODS`
            (``calibrateRobotWorldHandEye``).

    Returns:
        (4, 4) ``T_flange_camera``; all NaN when OpenCV fails, silently (degenerate motions) or
        with an error (Li's method on ten near noise-free views: "Rotation normalization issue").
    """
    import cv2

    A, Bm = _check(T_base_flange, T_camera_board)
    try:
        return _opencv(cv2, A, Bm, method)
    except cv2.error:
        return np.full((4, 4), np.nan)


def _opencv(cv2, A: np.ndarray, Bm: np.ndarray, method: str) -> np.ndarray:
    if method in HAND_EYE_METHODS:
        flag = getattr(cv2, f"CALIB_HAND_EYE_{method.upper()}")
        Rg, tg = _split(A)
        Rt, tt = _split(Bm)
        R, t = cv2.calibrateHandEye(Rg, tg, Rt, tt, method=flag)
        return _pose(R, t)
    if method in ROBOT_WORLD_METHODS:
        flag = getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{method.upper()}")
        Rw, tw = _split(Bm)  # world (board) -> camera
        Rb, tb = _split(inv(A))  # base -> gripper
        _, _, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(Rw, tw, Rb, tb, method=flag)
        return inv(_pose(R_g2c, t_g2c))
    raise InputError(f"unknown method {method!r}; valid: {', '.join(HAND_EYE_METHODS + ROBOT_WORLD_METHODS)}")


def opencv_all(T_base_flange, T_camera_board) -> dict[str, np.ndarray]:
    """Every OpenCV method's ``T_flange_camera`` on the same data (name -> pose)."""
    return {m: opencv_hand_eye(T_base_flange, T_camera_board, m) for m in HAND_EYE_METHODS + ROBOT_WORLD_METHODS}


def multiway_registration(
    clouds: Sequence[np.ndarray],
    T_base_camera_init: Sequence[np.ndarray],
    voxel_m: float = 0.004,
    max_distance_m: float = 0.01,
    normal_radius_m: float = 0.015,
) -> tuple[np.ndarray, ...]:
    """Open3D's multiway registration (its tutorial's pose graph), seeded by the given camera poses.

    Pairwise point-to-plane ICP between all pairs, information from the correspondences, a pose
    graph with odometry and loop-closure edges, global optimisation (Levenberg-Marquardt, line
    process pruning). The first camera is held at its seed.

    Returns:
        The camera poses (4, 4) in the base frame.
    """
    import open3d as o3d

    pcds = []
    for pts in clouds:
        p = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(pts, dtype=np.float64)))
        p = p.voxel_down_sample(voxel_m)
        p.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=normal_radius_m, max_nn=30))
        pcds.append(p)
    T0 = [np.asarray(T) for T in T_base_camera_init]
    reg = o3d.pipelines.registration
    graph = reg.PoseGraph()
    graph.nodes.append(reg.PoseGraphNode(np.eye(4)))
    ref = inv(T0[0])
    for i in range(1, len(pcds)):
        graph.nodes.append(reg.PoseGraphNode(ref @ T0[i]))
    for s in range(len(pcds)):
        for t in range(s + 1, len(pcds)):
            init = inv(T0[t]) @ T0[s]  # T_ct_cs: source s into target t
            icp = reg.registration_icp(
                pcds[s], pcds[t], max_distance_m, init, reg.TransformationEstimationPointToPlane()
            )
            info = reg.get_information_matrix_from_point_clouds(pcds[s], pcds[t], max_distance_m, icp.transformation)
            graph.edges.append(reg.PoseGraphEdge(s, t, icp.transformation, info, uncertain=t != s + 1))
    option = reg.GlobalOptimizationOption(
        max_correspondence_distance=max_distance_m, edge_prune_threshold=0.25, reference_node=0
    )
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        reg.global_optimization(
            graph, reg.GlobalOptimizationLevenbergMarquardt(), reg.GlobalOptimizationConvergenceCriteria(), option
        )
    return tuple(T0[0] @ np.asarray(node.pose) for node in graph.nodes)
