"""Hand-eye calibration: ``T_flange_camera`` from arm poses and a checkerboard, a tracker, or scans.

All three are the one graph of :mod:`estimation.graph`; this module gathers the observations,
starts Levenberg-Marquardt from a closed-form solution (OpenCV's Park) when a board is seen, and
judges observability from the hand-eye's marginal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimation.baselines import opencv_hand_eye
from estimation.config import CalibrationConfig
from estimation.errors import InputError, NotEnoughViewsError, NotObservableError
from estimation.graph import Edge, Problem, Solution, View, pnp, solve
from estimation.observability import Observability, check_hand_eye
from estimation.poses import check_pose, inv


@dataclass(frozen=True)
class BoardObservations:
    """A checkerboard seen by the camera.

    Attributes:
        points_board: (M, 3) corner coordinates in the board frame, metres.
        intrinsics: (fx, fy, cx, cy), pixels; pixel convention of OpenCV (first pixel centre at 0).
        corners_uv: per view (N_i, 2) detected corners, or None where the board was not found.
        corner_ids: per view (N_i,) indices into ``points_board`` (None: all, in order).
    """

    points_board: np.ndarray
    intrinsics: tuple[float, float, float, float]
    corners_uv: tuple[np.ndarray | None, ...]
    corner_ids: tuple[np.ndarray | None, ...] = ()


@dataclass(frozen=True)
class TrackerObservations:
    """An external tracker's poses of a marker on the flange and of the board, per view (None: not seen)."""

    T_tracker_marker: tuple[np.ndarray | None, ...]
    T_tracker_board: tuple[np.ndarray | None, ...]
    T_flange_marker_nominal: np.ndarray | None = None  # None: from a closed-form solution
    T_board_marker_nominal: np.ndarray | None = None


@dataclass(frozen=True)
class HandEyeResult:
    """The calibrated hand-eye, its uncertainty, and how well each view agrees.

    Attributes:
        T_flange_camera: (4, 4) the estimate, relative to the flange where the last joint's ENCODER reads
            zero: that joint's zero offset turns the flange exactly as a turn of the hand-eye would, so
            no data separates them (:func:`estimation.kinematics.hand_eye_at_encoder_zero`).
        cov: (6, 6) marginal covariance, GTSAM tangent order [rotation; translation] (right perturbation).
        std_rot_rad, std_trans_m: (3,) standard deviations of that covariance.
        mode: "board", "tracker", "board+tracker" or "targetless".
        observability: the verdict from the marginals.
        T_base_board: the board's pose, when a board was used.
        T_base_camera: per view camera poses (None for views without camera data).
        corner_rms_px: per view corner reprojection RMS (nan without corners).
        fk_residual: per view how far the flange moved from its FK prior (m, rad).
        edge_residual, edge_weight: per scan edge (targetless): residual (m, rad) and robust weight.
        solve_s, iterations: the graph solve.
        joint_offsets: (n,) the arm's estimated zero offsets (reading minus truth), rad, when estimated.
    """

    T_flange_camera: np.ndarray
    cov: np.ndarray
    std_rot_rad: np.ndarray
    std_trans_m: np.ndarray
    mode: str
    observability: Observability
    T_base_board: np.ndarray | None
    T_base_camera: tuple[np.ndarray | None, ...]
    corner_rms_px: tuple[float, ...]
    fk_residual: tuple[tuple[float, float], ...]
    edge_residual: tuple[tuple[float, float], ...]
    edge_weight: tuple[float, ...]
    solve_s: float
    iterations: int
    joint_offsets: np.ndarray | None = None

    def to_dict(self) -> dict:
        """A JSON-ready summary."""
        return {
            "mode": self.mode,
            "T_flange_camera": self.T_flange_camera.tolist(),
            "std_rot_deg": np.degrees(self.std_rot_rad).tolist(),
            "std_trans_mm": (1e3 * self.std_trans_m).tolist(),
            "cov": self.cov.tolist(),
            "observable": self.observability.observable,
            "observability": self.observability.message,
            "T_base_board": None if self.T_base_board is None else self.T_base_board.tolist(),
            "corner_rms_px": [None if np.isnan(r) else r for r in self.corner_rms_px],
            "fk_residual_mm_deg": [(1e3 * t, float(np.degrees(r))) for t, r in self.fk_residual],
            "edge_residual_mm_deg": [(1e3 * t, float(np.degrees(r))) for t, r in self.edge_residual],
            "edge_weight": list(self.edge_weight),
            "solve_s": self.solve_s,
            "iterations": self.iterations,
            "joint_offsets_deg": None if self.joint_offsets is None else np.degrees(self.joint_offsets).tolist(),
        }


def _views(T_base_flange, cov_flange, board, tracker, has_camera, placement, Q=None) -> tuple[View, ...]:
    n = len(T_base_flange)
    if Q is not None:
        Q = np.asarray(Q, dtype=np.float64)
        if Q.ndim != 2 or len(Q) != n:
            raise InputError(f"joint_readings must be (K={n}, n), got {Q.shape}")
    per_view = {"cov_flange": cov_flange, "has_camera": has_camera, "placement": placement}
    if board is not None:
        per_view["board.corners_uv"] = board.corners_uv
        if board.corner_ids:
            per_view["board.corner_ids"] = board.corner_ids
    if tracker is not None:
        per_view |= {
            "tracker.T_tracker_marker": tracker.T_tracker_marker,
            "tracker.T_tracker_board": tracker.T_tracker_board,
        }
    for name, values in per_view.items():
        if len(values) != n:
            raise InputError(f"{name} holds {len(values)} entries, one per view is needed: {n}")
    views = []
    for i in range(n):
        uv = ids = None
        if board is not None and board.corners_uv[i] is not None and len(board.corners_uv[i]) > 0:
            uv = np.asarray(board.corners_uv[i], dtype=np.float64)
            ids = (
                np.asarray(board.corner_ids[i])
                if board.corner_ids and board.corner_ids[i] is not None
                else np.arange(len(uv))
            )
            if uv.ndim != 2 or uv.shape[1] != 2 or len(ids) != len(uv):
                raise InputError(f"view {i}: corners must be (N, 2) with N ids, got {uv.shape}, {len(ids)} ids")
            m = len(board.points_board)
            if ids.dtype.kind not in "iu" or ids.min() < 0 or ids.max() >= m:
                raise InputError(f"view {i}: corner ids must be integers in 0..{m - 1} (the board's corners)")
        views.append(
            View(
                T_base_flange=check_pose(T_base_flange[i], f"T_base_flange[{i}]"),
                cov_flange=np.asarray(cov_flange[i], dtype=np.float64),
                corners_uv=uv,
                corner_ids=ids,
                T_tracker_marker=_tracked(tracker, "T_tracker_marker", i),
                T_tracker_board=_tracked(tracker, "T_tracker_board", i),
                has_camera=has_camera[i] or uv is not None,
                placement=int(placement[i]),
                q_measured=None if Q is None else Q[i],
            )
        )
    return tuple(views)


def _tracked(tracker, name: str, i: int) -> np.ndarray | None:
    T = None if tracker is None else getattr(tracker, name)[i]
    return None if T is None else check_pose(T, f"tracker.{name}[{i}]")


def closed_form_init(views: Sequence[View], board: BoardObservations, method: str = "park") -> np.ndarray | None:
    """OpenCV's closed-form hand-eye on the PnP board poses of the views that see the board (None if it fails).

    Only the views of one base placement (the one with most such views) take part: the methods
    assume one fixed base, and each placement's flange poses are in their own base frame.
    """
    seen = [v for v in views if v.corners_uv is not None and len(v.corners_uv) >= 4]
    if seen:
        most = int(np.bincount([v.placement for v in seen]).argmax())
        seen = [v for v in seen if v.placement == most]
    if len(seen) < 3:
        return None
    T_cb = np.array([pnp(board.points_board[v.corner_ids], v.corners_uv, board.intrinsics) for v in seen])
    T = opencv_hand_eye(np.array([v.T_base_flange for v in seen]), T_cb, method)
    return T if np.all(np.isfinite(T)) else None


def solve_hand_eye(
    T_base_flange: Sequence[np.ndarray],
    cov_flange: Sequence[np.ndarray],
    T_flange_camera_nominal: np.ndarray,
    board: BoardObservations | None = None,
    tracker: TrackerObservations | None = None,
    edges: Sequence[Edge] = (),
    has_camera: Sequence[bool] | None = None,
    placement: Sequence[int] | None = None,
    T_base_placement: Sequence[np.ndarray] = (),
    config: CalibrationConfig | None = None,
    joint_readings: np.ndarray | None = None,
    kinematics=None,
) -> HandEyeResult:
    """Calibrate the hand-eye from flange poses and whatever observations there are.

    Args:
        T_base_flange: (K, 4, 4) FK flange poses of the measured joints.
        cov_flange: (K, 6, 6) their covariances (GTSAM tangent order), e.g. from
            :func:`estimation.kinematics.flange_poses`.
        T_flange_camera_nominal: the hand-eye from the design (the prior's centre).
        board, tracker: the observations, when present.
        edges: scan-to-scan camera edges (targetless calibration).
        has_camera: per view whether the camera took part (default: the views with corners or edges).
        placement, T_base_placement: base placement of each view and the placements' poses
            (``T_base0_basek``, k >= 1) when the mobile base moved; default: one placement.
        config: the graph and the observability verdict.
        joint_readings, kinematics: (K, n) the joint readings behind ``T_base_flange`` and the robot
            model they went through: with both, the per-joint zero offsets are unknowns of the graph
            (``config.graph.noise.joint_offset_rad`` prior) instead of error the views average out.

    Raises:
        NotEnoughViewsError: fewer than 3 views.
        NotObservableError: the views cannot determine the hand-eye (and ``config.raise_if_not_observable``).
    """
    config = config or CalibrationConfig()
    n = len(T_base_flange)
    if n < 3:
        raise NotEnoughViewsError("hand-eye calibration", n, 3)
    if len(cov_flange) != n:
        raise InputError(f"{len(cov_flange)} flange covariances for {n} views")
    if board is None and tracker is None and not edges:
        raise InputError("hand-eye calibration needs board corners, tracker poses or scan edges")
    if has_camera is None:
        in_edge = {k for e in edges for k in (e.i, e.j)}
        has_camera = [i in in_edge for i in range(n)]
    placement = np.zeros(n, dtype=int) if placement is None else np.asarray(placement, dtype=int)
    if (joint_readings is None) != (kinematics is None):
        raise InputError("joint_readings and kinematics go together (both or neither)")
    views = _views(T_base_flange, cov_flange, board, tracker, has_camera, placement, joint_readings)
    X_init = closed_form_init(views, board) if board is not None else None
    markers = _marker_init(views, tracker, board, X_init) if tracker is not None else (None, None)
    problem = Problem(
        views=views,
        T_flange_camera_nominal=check_pose(T_flange_camera_nominal, "T_flange_camera_nominal"),
        intrinsics=None if board is None else tuple(float(k) for k in board.intrinsics),
        board_points=None if board is None else np.asarray(board.points_board, dtype=np.float64),
        edges=tuple(edges),
        T_flange_marker_nominal=markers[0],
        T_board_marker_nominal=markers[1],
        T_flange_camera_init=X_init,
        T_base_placement_init=tuple(T_base_placement),
        kinematics=kinematics,
    )
    sol = solve(problem, config.graph)
    mode = "+".join(
        m for m, on in (("board", board is not None), ("tracker", tracker is not None), ("scans", bool(edges))) if on
    )
    return _result(sol, views, config, "targetless" if mode == "scans" else mode)


def _marker_init(views, tracker: TrackerObservations, board, X_init) -> tuple:
    """First guesses of the flange and board markers: given, or closed form (flange marker: OpenCV
    hand-eye of the tracked marker; board marker: through the first view that sees both)."""
    M0, G0 = tracker.T_flange_marker_nominal, tracker.T_board_marker_nominal
    tracked = [v for v in views if v.T_tracker_marker is not None and v.placement == 0]
    if M0 is None:
        if len(tracked) < 3:
            raise NotEnoughViewsError("tracker calibration (flange marker)", len(tracked), 3)
        M0 = opencv_hand_eye(
            np.array([v.T_base_flange for v in tracked]),
            np.array([inv(v.T_tracker_marker) for v in tracked]),
            "park",
        )
    if G0 is None and board is not None and X_init is not None:
        for v in tracked:
            if v.T_tracker_board is not None and v.corners_uv is not None and len(v.corners_uv) >= 4:
                T_cb = pnp(board.points_board[v.corner_ids], v.corners_uv, board.intrinsics)
                T_base_board = v.T_base_flange @ X_init @ T_cb
                T_base_tracker = v.T_base_flange @ M0 @ inv(v.T_tracker_marker)
                G0 = inv(T_base_board) @ T_base_tracker @ v.T_tracker_board
                break
    if G0 is None and any(v.T_tracker_board is not None for v in views):
        raise InputError("tracked board-marker poses need T_board_marker_nominal or a view that sees the board")
    return M0, G0


def calibrate_hand_eye(recording, robot, config: CalibrationConfig | None = None) -> HandEyeResult:
    """Calibrate the hand-eye from a recording: board, tracker, or targetless, by what it holds.

    Args:
        recording: a ``perception.recording.Recording`` (``read_recording(path)``).
        robot: the ``robot.load_robot`` model the recording was made with.
        config: graph noise, ICP and observability settings.

    Raises:
        NotEnoughViewsError, NotObservableError, InputError: see :func:`solve_hand_eye`; InputError
            also when the recording declares a board and holds board images but the board is found
            in none of them (rather than calibrating from the scans instead).
    """
    from estimation.align import align_scans, targetless_config
    from estimation.session import load_session

    config = config or CalibrationConfig()
    s = load_session(recording, robot, config.graph.noise.encoder_sigma_rad, board=True, clouds=False)
    kin = s.joint_model(robot, config.estimate_joint_offsets)
    images = sum(f.board_file is not None for f in recording.frames)
    if recording.meta.board is not None and images and not s.has_board:
        # a board recording whose board is never found would otherwise quietly become targetless
        b = recording.meta.board
        raise InputError(
            f"the recording's board ({b.get('rows')} x {b.get('cols')} squares of {b.get('square_m')} m, meta.json) "
            f"was found in none of its {images} board images: check meta.json's board against the board "
            "(squares, not inner corners) and the images; remove the board from meta.json to calibrate from "
            "the scans alone"
        )
    if s.has_board:
        board = BoardObservations(s.board_points, s.intrinsics, s.corners_uv)
        tracker = TrackerObservations(s.T_tracker_marker, s.T_tracker_board) if s.has_tracker else None
        return solve_hand_eye(
            s.T_base_flange,
            s.cov_flange,
            s.T_flange_camera_nominal,
            board=board,
            tracker=tracker,
            placement=s.placement,
            T_base_placement=s.T_base_placement,
            config=config,
            **kin,
        )
    s = load_session(recording, robot, config.graph.noise.encoder_sigma_rad, board=False, clouds=True)
    a = align_scans(
        s.clouds_camera,
        s.T_base_flange,
        s.cov_flange,
        s.T_flange_camera_nominal,
        targetless_config(config),
        placement=s.placement,
        T_base_placement=s.T_base_placement,
        intrinsics=s.intrinsics + s.image_size,
        **kin,
    )
    return targetless_result(a, s.T_base_flange, config)


def targetless_result(a, T_base_flange, config: CalibrationConfig) -> HandEyeResult:
    """The hand-eye of an alignment (scans only) as a calibration result, with the observability verdict."""
    if not a.observability.observable and config.raise_if_not_observable:
        raise NotObservableError(a.observability.message, a.observability.std_ratio)
    std = np.sqrt(np.diag(a.cov_hand_eye))
    return HandEyeResult(
        T_flange_camera=a.T_flange_camera,
        cov=a.cov_hand_eye,
        std_rot_rad=std[:3],
        std_trans_m=std[3:],
        mode="targetless",
        observability=a.observability,
        T_base_board=None,
        T_base_camera=a.T_base_camera,
        corner_rms_px=tuple(float("nan") for _ in a.T_base_camera),
        fk_residual=a.fk_residual,
        edge_residual=a.edge_residual,
        edge_weight=a.edge_weight,
        solve_s=a.solve_s,
        iterations=-1,
        joint_offsets=a.joint_offsets,
    )


def _result(sol: Solution, views: Sequence[View], config: CalibrationConfig, mode: str) -> HandEyeResult:
    obs = check_hand_eye(
        sol.cov_hand_eye, sol.hand_eye_prior_cov, [v.T_base_flange for v in views], config.graph.observability
    )
    if not obs.observable and config.raise_if_not_observable:
        raise NotObservableError(obs.message, obs.std_ratio)
    std = np.sqrt(np.diag(sol.cov_hand_eye))
    return HandEyeResult(
        T_flange_camera=sol.T_flange_camera,
        cov=sol.cov_hand_eye,
        std_rot_rad=std[:3],
        std_trans_m=std[3:],
        mode=mode,
        observability=obs,
        T_base_board=sol.T_base_board,
        T_base_camera=sol.T_base_camera,
        corner_rms_px=sol.corner_rms_px,
        fk_residual=sol.fk_residual,
        edge_residual=sol.edge_residual,
        edge_weight=sol.edge_weight,
        solve_s=sol.solve_s,
        iterations=sol.iterations,
        joint_offsets=sol.joint_offsets,
    )
