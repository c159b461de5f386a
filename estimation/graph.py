"""The one factor graph of hand-eye calibration and multi-view alignment.

Unknowns (GTSAM keys):

* ``X(0)`` the hand-eye ``T_flange_camera``;
* ``F(i)`` the flange pose of view ``i`` and ``C(i)`` its camera pose, both in the frame of the
  first base placement (called ``base``);
* ``B(0)`` the board ``T_base_board``; ``W(0)`` the tracker ``T_base_tracker``; ``M(0)`` the flange
  marker ``T_flange_marker``; ``G(0)`` the board's marker ``T_board_marker``;
* ``P(k)`` the base placement ``k >= 1`` (``T_base_basek``) when the mobile base moved;
* ``D(0)`` the arm's per-joint zero offsets (a vector), when the views carry their joint readings
  and the problem its kinematic model: the flange priors become ``F(i) = FK(q_i - D(0))``, so the
  systematic part of the kinematic error is estimated instead of averaged as if it were noise.

Factors, each only when the data holds it: forward-kinematics priors with covariance
``J Sigma_q J^T``; ``C(i) = F(i) X(0)``; the board corners of each view; tracked marker and board
poses; scan-to-scan edges between cameras under a robust kernel; base odometry; a weak prior on the
hand-eye around its nominal value (it makes "not observable" measurable rather than singular).
Solved with Levenberg-Marquardt; marginal covariances for every pose. The builders of the
unknowns every graph has, of one view and of one edge (:func:`add_base`, :func:`add_view`,
:func:`edge_factor`) also grow the iSAM2 graph of :mod:`estimation.incremental` view by view.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, C, D, F, G, M, P, W, X

from estimation.config import GraphConfig
from estimation.errors import InputError, NotEnoughViewsError, SolverError
from estimation.factors import (
    board_corners_factor,
    composed_pose_factor,
    gaussian,
    joint_offset_factor,
    pose_sigmas,
    project,
    robust,
)
from estimation.poses import check_pose, from_pose3, inv, log_se3, to_pose3

# camera = flange * hand-eye is exact; a stiff but finite sigma (0.1 mm, 1e-4 rad: far below any
# kinematic error) keeps the information matrix conditioned well enough for the marginals' Cholesky
# factorisation when a direction is known from the weak prior only (measured: 1e-5 fails there).
TIE_SIGMA = 1e-4
_TIE = gtsam.noiseModel.Isotropic.Sigma(6, TIE_SIGMA)
# A joint offset that is held rather than estimated (see add_base): stiff, not singular.
HELD_OFFSET_SIGMA_RAD = 1e-7


@dataclass(frozen=True)
class View:
    """What one view holds. Everything but the FK pose is optional.

    Attributes:
        T_base_flange: FK of the measured joints, in the frame of base placement ``placement``.
        cov_flange: (6, 6) covariance of that pose, GTSAM tangent order.
        placement: index of the base placement the arm stood at (0 = the reference base frame).
        corners_uv: (N, 2) detected checkerboard corners, pixels.
        corner_ids: (N,) indices of those corners into ``Problem.board_points``.
        T_camera_board: the board's pose measured by the camera as a whole (when corners are not
            available, e.g. a data set that gives target poses).
        T_tracker_marker: tracked pose of the flange marker.
        T_tracker_board: tracked pose of the board's marker.
        has_camera: the view has camera data (corners or a scan): gets a camera unknown.
        q_measured: (n,) the joint reading behind ``T_base_flange`` (lets the graph estimate the
            joint zero offsets when the problem has a kinematic model).
    """

    T_base_flange: np.ndarray
    cov_flange: np.ndarray
    placement: int = 0
    corners_uv: np.ndarray | None = None
    corner_ids: np.ndarray | None = None
    T_camera_board: np.ndarray | None = None
    T_tracker_marker: np.ndarray | None = None
    T_tracker_board: np.ndarray | None = None
    has_camera: bool = True
    q_measured: np.ndarray | None = None


@dataclass(frozen=True)
class Edge:
    """A relative camera pose ``T_ci_cj`` measured between views i and j (scan registration)."""

    i: int
    j: int
    T_ci_cj: np.ndarray
    information: np.ndarray  # (6, 6), GTSAM tangent order, in the frame of the measurement


@dataclass(frozen=True)
class Problem:
    """A graph's inputs: views, calibration target, edges, and the initial values."""

    views: tuple[View, ...]
    T_flange_camera_nominal: np.ndarray
    intrinsics: tuple[float, float, float, float] | None = None  # fx, fy, cx, cy
    board_points: np.ndarray | None = None  # (M, 3) in the board frame
    edges: tuple[Edge, ...] = ()
    T_base_placement_init: tuple[np.ndarray, ...] = ()  # placements 1.. (T_base_basek)
    T_flange_marker_nominal: np.ndarray | None = None
    T_board_marker_nominal: np.ndarray | None = None
    T_base_board_init: np.ndarray | None = None
    T_base_tracker_init: np.ndarray | None = None
    T_flange_camera_init: np.ndarray | None = None  # start of LM (defaults to the nominal)
    estimate_hand_eye: bool = True
    hand_eye_prior_cov: np.ndarray | None = None  # (6, 6); default from the noise config
    kinematics: object | None = None  # robot model (fk, jacobian): estimate joint offsets from q_measured
    flange_frame: str = "flange"


@dataclass(frozen=True)
class Solution:
    """Estimated poses, their marginal covariances (GTSAM tangent order) and residuals."""

    T_flange_camera: np.ndarray
    cov_hand_eye: np.ndarray
    T_base_camera: tuple[np.ndarray, ...]
    cov_camera: tuple[np.ndarray, ...]
    T_base_flange: tuple[np.ndarray, ...]
    T_base_board: np.ndarray | None
    cov_board: np.ndarray | None
    T_base_tracker: np.ndarray | None
    T_flange_marker: np.ndarray | None
    T_board_marker: np.ndarray | None
    T_base_placement: tuple[np.ndarray, ...]
    corner_rms_px: tuple[float, ...]  # per view, nan without corners
    edge_residual: tuple[tuple[float, float], ...]  # per edge: (translation m, rotation rad)
    edge_weight: tuple[float, ...]  # per edge: robust weight at the solution (1 = fully trusted)
    fk_residual: tuple[tuple[float, float], ...]  # per view: flange moved from its FK prior (m, rad)
    iterations: int
    final_error: float
    solve_s: float
    joint_offsets: np.ndarray | None = None  # (n,) rad, when estimated
    cov_joint_offsets: np.ndarray | None = None
    hand_eye_prior_cov: np.ndarray = field(repr=False, default_factory=lambda: np.eye(6))


def check_covariance(cov: np.ndarray, name: str, n: int = 6) -> np.ndarray:
    """``cov`` as an (n, n) float array, or an InputError unless it is finite, symmetric and positive definite."""
    c = np.asarray(cov, dtype=np.float64)
    ok = c.shape == (n, n) and bool(np.all(np.isfinite(c))) and np.allclose(c, c.T, rtol=1e-9, atol=1e-15)
    if ok:
        try:
            np.linalg.cholesky(c)
        except np.linalg.LinAlgError:
            ok = False
    if not ok:
        raise InputError(f"{name} must be a finite, symmetric, positive definite ({n}, {n}) matrix, got {c.shape}")
    return c


def _check_problem(problem: Problem) -> None:
    if len(problem.views) == 0:
        raise NotEnoughViewsError("graph", 0, 1)
    check_pose(problem.T_flange_camera_nominal, "T_flange_camera_nominal")
    n_place = 1 + len(problem.T_base_placement_init)
    for i, v in enumerate(problem.views):
        check_pose(v.T_base_flange, f"views[{i}].T_base_flange")
        check_covariance(v.cov_flange, f"views[{i}].cov_flange")
        if not 0 <= v.placement < n_place:
            raise InputError(f"views[{i}].placement = {v.placement}; valid: 0..{n_place - 1}")
        if v.corners_uv is not None and (problem.board_points is None or problem.intrinsics is None):
            raise InputError(f"views[{i}] has board corners but the problem has no board_points/intrinsics")
    if problem.kinematics is not None:
        nq = int(problem.kinematics.nq)
        for i, v in enumerate(problem.views):
            if v.q_measured is None or np.shape(v.q_measured) != (nq,) or not np.all(np.isfinite(v.q_measured)):
                raise InputError(f"views[{i}].q_measured must be a finite ({nq},) joint reading with a kinematic model")
    for e in problem.edges:
        if not (0 <= e.i < len(problem.views) and 0 <= e.j < len(problem.views)) or e.i == e.j:
            raise InputError(f"edge ({e.i}, {e.j}) does not join two different views of {len(problem.views)}")


def build_graph(problem: Problem, config: GraphConfig) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values, dict]:
    """The factor graph and initial values of ``problem``; also the factor indices per kind."""
    _check_problem(problem)
    nz = config.noise
    graph = gtsam.NonlinearFactorGraph()
    init = gtsam.Values()
    index: dict[str, list[int]] = {"corners": [], "edges": [], "fk": []}
    n = len(problem.views)

    X_init = add_base(graph, init, problem, config)
    placements = [np.eye(4), *(check_pose(T, "T_base_placement_init") for T in problem.T_base_placement_init)]

    # 3. Flange poses from forward kinematics; camera = flange * hand-eye.
    for i, v in enumerate(problem.views):
        index["fk"].append(graph.size())
        add_view(graph, init, i, v, problem, placements[v.placement], X_init)

    # 4. The board seen by the camera: all corners of a view in one vectorised factor.
    has_corners = [v.corners_uv is not None and len(v.corners_uv) > 0 for v in problem.views]
    has_board = any(has_corners) or any(
        v.T_tracker_board is not None or v.T_camera_board is not None for v in problem.views
    )
    if has_board:
        init.insert(B(0), to_pose3(_board_init(problem, from_pose3(X_init))))
    for i, v in enumerate(problem.views):
        if not has_corners[i]:
            index["corners"].append(-1)
            continue
        pts = np.asarray(problem.board_points)[np.asarray(v.corner_ids)]
        noise = gtsam.noiseModel.Isotropic.Sigma(2 * len(pts), nz.corner_sigma_px)
        index["corners"].append(graph.size())
        graph.add(board_corners_factor(C(i), B(0), pts, np.asarray(v.corners_uv), problem.intrinsics, noise))

    # 4b. Board poses measured by the camera as a whole: camera^-1 * board = measured.
    target_noise = pose_sigmas(nz.target_pose_rot_rad, nz.target_pose_trans_m)
    for i, v in enumerate(problem.views):
        if v.T_camera_board is not None:
            graph.add(gtsam.BetweenFactorPose3(C(i), B(0), to_pose3(v.T_camera_board), target_noise))

    # 5. The external tracker: board and flange-marker poses in the tracker frame.
    tracked = [v for v in problem.views if v.T_tracker_marker is not None or v.T_tracker_board is not None]
    if tracked:
        tracker_noise = pose_sigmas(nz.tracker_rot_rad, nz.tracker_trans_m)
        init.insert(W(0), to_pose3(_tracker_init(problem)))
        marker_prior = pose_sigmas(nz.marker_prior_rot_rad, nz.marker_prior_trans_m)
        for key, tracked_field, nominal_field, what in (
            (M(0), "T_tracker_marker", "T_flange_marker_nominal", "flange-marker"),
            (G(0), "T_tracker_board", "T_board_marker_nominal", "board-marker"),
        ):
            if any(getattr(v, tracked_field) is not None for v in problem.views):
                nominal = getattr(problem, nominal_field)
                if nominal is None:
                    raise InputError(f"tracked {what} poses need {nominal_field} (a first guess)")
                graph.add(gtsam.PriorFactorPose3(key, to_pose3(nominal), marker_prior))
                init.insert(key, to_pose3(nominal))
        for i, v in enumerate(problem.views):
            if v.T_tracker_board is not None:
                # board * board-marker = tracker * measured
                graph.add(composed_pose_factor(B(0), G(0), W(0), tracker_noise, v.T_tracker_board))
            if v.T_tracker_marker is not None:
                # flange * marker = tracker * measured
                graph.add(composed_pose_factor(F(i), M(0), W(0), tracker_noise, v.T_tracker_marker))

    # 6. Scan-to-scan edges under a robust kernel.
    for e in problem.edges:
        index["edges"].append(graph.size())
        graph.add(edge_factor(e, config))

    if n > 0 and not any(v.has_camera for v in problem.views):
        raise InputError("no view has camera data: nothing ties the hand-eye")
    return graph, init, index


def add_base(graph: gtsam.NonlinearFactorGraph, init: gtsam.Values, problem: Problem, config: GraphConfig):
    """The unknowns every graph has: hand-eye (weak prior), base placements (odometry), joint offsets.

    Returns the hand-eye's initial value (a Pose3).
    """
    nz = config.noise
    # 1. The hand-eye: a weak prior around its nominal value (or a tight one if it is held fixed).
    X_nominal = to_pose3(problem.T_flange_camera_nominal)
    graph.add(gtsam.PriorFactorPose3(X(0), X_nominal, gaussian(hand_eye_prior_cov(problem, config))))
    X_init = to_pose3(problem.T_flange_camera_init) if problem.T_flange_camera_init is not None else X_nominal
    init.insert(X(0), X_init)

    # 2. Base placements: the first is the reference frame; odometry between consecutive ones.
    odometry = pose_sigmas(nz.odometry_rot_rad, nz.odometry_trans_m)
    placements = [np.eye(4), *(check_pose(T, "T_base_placement_init") for T in problem.T_base_placement_init)]
    for k in range(1, len(placements)):
        init.insert(P(k), to_pose3(placements[k]))
        meas = to_pose3(inv(placements[k - 1]) @ placements[k])
        if k == 1:
            graph.add(gtsam.PriorFactorPose3(P(k), meas, odometry))
        else:
            graph.add(gtsam.BetweenFactorPose3(P(k - 1), P(k), meas, odometry))

    # 2b. The joint zero offsets, when the views carry their joint readings. The last joint's (the
    # flange's parent) turns the flange about an axis fixed in the flange frame: FK(q - d) = FK(q) Z(d)
    # with Z constant, which the hand-eye absorbs exactly. While the hand-eye is an unknown that
    # offset is held at zero (the hand-eye is then relative to the flange at that joint's encoder zero).
    if problem.kinematics is not None:
        nq = int(problem.kinematics.nq)
        sigmas = np.full(nq, nz.joint_offset_rad)
        if problem.estimate_hand_eye:
            sigmas[-1] = HELD_OFFSET_SIGMA_RAD
        graph.add(gtsam.PriorFactorVector(D(0), np.zeros(nq), gtsam.noiseModel.Diagonal.Sigmas(sigmas)))
        init.insert(D(0), np.zeros(nq))
    return X_init


def add_view(
    graph: gtsam.NonlinearFactorGraph,
    init: gtsam.Values,
    i: int,
    v: View,
    problem: Problem,
    T_base_placement: np.ndarray,
    X_init: gtsam.Pose3,
) -> None:
    """View ``i``'s flange from forward kinematics (through the joint offsets when estimated) and,
    when it has camera data, its camera tied to flange * hand-eye."""
    noise = gaussian(v.cov_flange)
    if problem.kinematics is not None:
        key_p = None if v.placement == 0 else P(v.placement)
        graph.add(joint_offset_factor(F(i), D(0), problem.kinematics, v.q_measured, noise, problem.flange_frame, key_p))
    elif v.placement == 0:
        graph.add(gtsam.PriorFactorPose3(F(i), to_pose3(v.T_base_flange), noise))
    else:
        graph.add(gtsam.BetweenFactorPose3(P(v.placement), F(i), to_pose3(v.T_base_flange), noise))
    T_flange0 = T_base_placement @ v.T_base_flange
    init.insert(F(i), to_pose3(T_flange0))
    if v.has_camera:
        graph.add(composed_pose_factor(F(i), X(0), C(i), _TIE))
        init.insert(C(i), to_pose3(T_flange0 @ from_pose3(X_init)))


def edge_factor(e: Edge, config: GraphConfig) -> gtsam.NonlinearFactor:
    """A scan-to-scan edge ``C(i)^-1 C(j) = T_ci_cj`` with its information, under the robust kernel."""
    nz = config.noise
    noise = robust(
        gtsam.noiseModel.Gaussian.Information(np.asarray(e.information, dtype=np.float64)),
        nz.edge_kernel,
        nz.edge_kernel_k,
    )
    return gtsam.BetweenFactorPose3(C(e.i), C(e.j), to_pose3(e.T_ci_cj), noise)


def hand_eye_prior_cov(problem: Problem, config: GraphConfig) -> np.ndarray:
    """Covariance of the prior on the hand-eye: the problem's, else the config's, tight when held fixed."""
    if not problem.estimate_hand_eye:
        return np.eye(6) * 1e-14
    if problem.hand_eye_prior_cov is not None:
        cov = np.asarray(problem.hand_eye_prior_cov, dtype=np.float64)
        if cov.shape != (6, 6) or not np.all(np.isfinite(cov)) or np.any(np.linalg.eigvalsh(cov) <= 0):
            raise InputError("hand_eye_prior_cov must be a finite, positive-definite (6, 6) matrix")
        return cov
    nz = config.noise
    return np.diag(np.r_[[nz.hand_eye_prior_rot_rad**2] * 3, [nz.hand_eye_prior_trans_m**2] * 3])


def _board_init(problem: Problem, T_flange_camera: np.ndarray) -> np.ndarray:
    """First guess of T_base_board: PnP in the first view with corners, or the given one."""
    if problem.T_base_board_init is not None:
        return check_pose(problem.T_base_board_init, "T_base_board_init")
    import cv2

    placements = [np.eye(4), *problem.T_base_placement_init]
    for v in problem.views:
        if v.corners_uv is not None and len(v.corners_uv) >= 4:
            T_camera_board = pnp(
                np.asarray(problem.board_points)[np.asarray(v.corner_ids)], v.corners_uv, problem.intrinsics, cv2
            )
            return placements[v.placement] @ v.T_base_flange @ T_flange_camera @ T_camera_board
    for v in problem.views:
        if v.T_camera_board is not None:
            return placements[v.placement] @ v.T_base_flange @ T_flange_camera @ v.T_camera_board
    raise InputError("no view with >= 4 corners or a measured board pose, and no T_base_board_init")


def _tracker_init(problem: Problem) -> np.ndarray:
    if problem.T_base_tracker_init is not None:
        return check_pose(problem.T_base_tracker_init, "T_base_tracker_init")
    placements = [np.eye(4), *problem.T_base_placement_init]
    for v in problem.views:
        if v.T_tracker_marker is not None and problem.T_flange_marker_nominal is not None:
            T_base_marker = placements[v.placement] @ v.T_base_flange @ problem.T_flange_marker_nominal
            return T_base_marker @ inv(v.T_tracker_marker)
    raise InputError("tracked board poses need a tracked flange marker or T_base_tracker_init")


def pnp(points_board: np.ndarray, uv: np.ndarray, K, cv2=None) -> np.ndarray:
    """T_camera_board from corners by OpenCV's solvePnP (iterative, from IPPE's planar solution)."""
    if cv2 is None:
        import cv2
    fx, fy, cx, cy = K
    Km = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    obj = np.ascontiguousarray(points_board, dtype=np.float64)
    img = np.ascontiguousarray(uv, dtype=np.float64)
    flag = cv2.SOLVEPNP_IPPE if np.ptp(obj[:, 2]) < 1e-9 else cv2.SOLVEPNP_ITERATIVE
    ok, rvec, tvec = cv2.solvePnP(obj, img, Km, None, flags=flag)
    if not ok:
        raise InputError("solvePnP failed on a view's corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, Km, None, rvec, tvec)
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    return T


def solve(problem: Problem, config: GraphConfig | None = None) -> Solution:
    """Build the graph of ``problem``, optimise it with Levenberg-Marquardt, and read the marginals.

    Raises:
        SolverError: when the optimisation or the marginals fail (an indeterminate system).
    """
    config = config or GraphConfig()
    graph, init, index = build_graph(problem, config)
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(config.solver.max_iterations)
    params.setRelativeErrorTol(config.solver.relative_error_tol)
    params.setAbsoluteErrorTol(config.solver.absolute_error_tol)
    t0 = time.perf_counter()
    try:
        optimizer = gtsam.LevenbergMarquardtOptimizer(graph, init, params)
        result = optimizer.optimize()
        marginals = gtsam.Marginals(graph, result)
    except RuntimeError as e:  # GTSAM reports an indeterminate system as RuntimeError
        raise SolverError(f"the graph could not be solved: {e}") from e
    solve_s = time.perf_counter() - t0
    return _read_solution(problem, config, graph, result, marginals, index, optimizer, solve_s)


def _read_solution(problem, config, graph, result, marginals, index, optimizer, solve_s) -> Solution:
    n = len(problem.views)
    cams = [i for i in range(n) if problem.views[i].has_camera]
    T_cam = tuple(from_pose3(result.atPose3(C(i))) if i in cams else None for i in range(n))
    cov_cam = tuple(marginals.marginalCovariance(C(i)) if i in cams else None for i in range(n))
    has_board = result.exists(B(0))
    T_base_board = from_pose3(result.atPose3(B(0))) if has_board else None

    corner_rms = []
    for i, v in enumerate(problem.views):
        if index["corners"][i] < 0:
            corner_rms.append(float("nan"))
            continue
        uv = project(
            inv(T_cam[i]) @ T_base_board, np.asarray(problem.board_points)[np.asarray(v.corner_ids)], problem.intrinsics
        )
        corner_rms.append(float(np.sqrt(np.mean(np.sum((uv - v.corners_uv) ** 2, axis=1)))))

    edge_res, edge_w = [], []
    for e in problem.edges:
        T_pred = inv(T_cam[e.i]) @ T_cam[e.j]
        dT = inv(e.T_ci_cj) @ T_pred
        xi = log_se3(dT)
        edge_res.append((float(np.linalg.norm(dT[:3, 3])), float(np.linalg.norm(xi[:3]))))
        # robust weight: the whitened error through the kernel
        w_err = float(np.sqrt(xi @ e.information @ xi))
        edge_w.append(_kernel_weight(config.noise.edge_kernel, config.noise.edge_kernel_k, w_err))

    fk_res = []
    placements = [np.eye(4)] + [
        from_pose3(result.atPose3(P(k))) for k in range(1, 1 + len(problem.T_base_placement_init))
    ]
    T_flange = tuple(from_pose3(result.atPose3(F(i))) for i in range(n))
    for i, v in enumerate(problem.views):
        dT = inv(placements[v.placement] @ v.T_base_flange) @ T_flange[i]
        fk_res.append((float(np.linalg.norm(dT[:3, 3])), float(np.linalg.norm(log_se3(dT)[:3]))))

    prior = hand_eye_prior_cov(problem, config)
    return Solution(
        T_flange_camera=from_pose3(result.atPose3(X(0))),
        cov_hand_eye=marginals.marginalCovariance(X(0)),
        T_base_camera=T_cam,
        cov_camera=cov_cam,
        T_base_flange=T_flange,
        T_base_board=T_base_board,
        cov_board=marginals.marginalCovariance(B(0)) if has_board else None,
        T_base_tracker=from_pose3(result.atPose3(W(0))) if result.exists(W(0)) else None,
        T_flange_marker=from_pose3(result.atPose3(M(0))) if result.exists(M(0)) else None,
        T_board_marker=from_pose3(result.atPose3(G(0))) if result.exists(G(0)) else None,
        T_base_placement=tuple(placements[1:]),
        corner_rms_px=tuple(corner_rms),
        edge_residual=tuple(edge_res),
        edge_weight=tuple(edge_w),
        fk_residual=tuple(fk_res),
        iterations=int(optimizer.iterations()),
        final_error=float(graph.error(result)),
        solve_s=solve_s,
        joint_offsets=result.atVector(D(0)) if result.exists(D(0)) else None,
        cov_joint_offsets=marginals.marginalCovariance(D(0)) if result.exists(D(0)) else None,
        hand_eye_prior_cov=prior,
    )


def _kernel_weight(kernel: str, k: float, e: float) -> float:
    if kernel == "huber":
        return 1.0 if e <= k else k / e
    if kernel == "cauchy":
        return 1.0 / (1.0 + (e / k) ** 2)
    return 1.0
