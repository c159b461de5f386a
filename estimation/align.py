"""Multi-view alignment: every view's camera pose in the base frame, and the fused cloud.

Seeded by forward kinematics through the hand-eye, refined by scan-to-scan edges (KISS-ICP then
Open3D) in the one graph of :mod:`estimation.graph`, where the hand-eye stays an unknown: the
scans calibrate it as they are aligned. The edges are re-run from the graph's estimate and the
graph solved again (``config.relinearize_edges`` times).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimation.config import AlignmentConfig, CalibrationConfig
from estimation.errors import InputError, NotEnoughViewsError
from estimation.graph import Problem, View, check_covariance, solve
from estimation.icp import ScanSet, scan_edges
from estimation.observability import Observability, check_hand_eye
from estimation.poses import check_pose


@dataclass(frozen=True)
class AlignmentResult:
    """Aligned views.

    Attributes:
        T_base_camera: per view (4, 4) camera pose in the base frame.
        cov_camera: per view (6, 6) marginal covariance (GTSAM tangent order).
        T_flange_camera: the hand-eye after alignment; ``cov_hand_eye`` its marginal.
        observability: whether the scans determined the hand-eye (targetless calibration).
        edges: (i, j) of the scan edges used; ``edge_residual`` (m, rad) and ``edge_weight`` per edge.
        dropped_pairs: pairs whose registration failed the overlap check.
        fk_residual: per view how far the flange moved from its FK prior (m, rad).
        fused: (N, 3) all views' points in the base frame (voxel-downsampled).
        icp_s, solve_s, total_s: times.
        joint_offsets: (n,) the arm's estimated zero offsets (reading minus truth), rad, when estimated.
        fused_sensors: (N, 3) the position of the camera that saw each fused point, when asked
            (``AlignmentConfig.fused_sensors``): what a parse of the cloud needs for its viewing rays.
    """

    T_base_camera: tuple[np.ndarray, ...]
    cov_camera: tuple[np.ndarray, ...]
    T_flange_camera: np.ndarray
    cov_hand_eye: np.ndarray
    observability: Observability
    edges: tuple[tuple[int, int], ...]
    edge_residual: tuple[tuple[float, float], ...]
    edge_weight: tuple[float, ...]
    dropped_pairs: tuple[tuple[int, int], ...]
    fk_residual: tuple[tuple[float, float], ...]
    fused: np.ndarray
    icp_s: float
    solve_s: float
    total_s: float
    joint_offsets: np.ndarray | None = None
    fused_sensors: np.ndarray | None = None

    def to_dict(self) -> dict:
        """A JSON-ready summary (without the cloud)."""
        return {
            "T_base_camera": [T.tolist() for T in self.T_base_camera],
            "std_camera_mm_deg": [
                (1e3 * np.sqrt(np.diag(c)[3:]).max(), float(np.degrees(np.sqrt(np.diag(c)[:3]).max())))
                for c in self.cov_camera
            ],
            "T_flange_camera": self.T_flange_camera.tolist(),
            "std_hand_eye_rot_deg": np.degrees(np.sqrt(np.diag(self.cov_hand_eye)[:3])).tolist(),
            "std_hand_eye_trans_mm": (1e3 * np.sqrt(np.diag(self.cov_hand_eye)[3:])).tolist(),
            "hand_eye_observable": self.observability.observable,
            "observability": self.observability.message,
            "edges": [list(e) for e in self.edges],
            "edge_residual_mm_deg": [(1e3 * t, float(np.degrees(r))) for t, r in self.edge_residual],
            "edge_weight": list(self.edge_weight),
            "dropped_pairs": [list(p) for p in self.dropped_pairs],
            "fk_residual_mm_deg": [(1e3 * t, float(np.degrees(r))) for t, r in self.fk_residual],
            "fused_points": len(self.fused),
            "icp_s": self.icp_s,
            "solve_s": self.solve_s,
            "total_s": self.total_s,
            "joint_offsets_deg": None if self.joint_offsets is None else np.degrees(self.joint_offsets).tolist(),
        }


# an edge the robust kernel weighs below this disagrees with the rest: it is registered again, and
# an alignment without any edge above it rests on the kinematics alone
AGREEING_WEIGHT = 0.5


def _in_base(clouds_camera: Sequence[np.ndarray], T_base_camera: Sequence[np.ndarray]) -> np.ndarray:
    # einsum, not matmul: a (N, 3) @ (3, 3) product gains nothing from BLAS threads on a busy machine
    return np.concatenate(
        [
            np.einsum("ij,nj->ni", T[:3, :3], np.asarray(c, dtype=np.float64)) + T[:3, 3]
            for c, T in zip(clouds_camera, T_base_camera, strict=True)
        ]
    )


def fuse(clouds_camera: Sequence[np.ndarray], T_base_camera: Sequence[np.ndarray], voxel_m: float) -> np.ndarray:
    """All views' points in the base frame, voxel-downsampled (``voxel_m`` = 0: kept as they are)."""
    pts = _in_base(clouds_camera, T_base_camera)
    if voxel_m <= 0:
        return pts
    from kiss_icp.voxelization import voxel_down_sample

    return np.asarray(voxel_down_sample(pts, voxel_m))


def fuse_with_sensors(
    clouds_camera: Sequence[np.ndarray], T_base_camera: Sequence[np.ndarray], voxel_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fuse`'s points, and for each the position of the camera that saw it (base frame).

    The same points as KISS-ICP's voxel filter keeps in :func:`fuse` (the first of each voxel, in
    view order; tested), chosen here with numpy to know each one's view: 0.2-0.35 s more on three
    views (measured), so only when asked (``AlignmentConfig.fused_sensors``).
    """
    pts = _in_base(clouds_camera, T_base_camera)
    eyes = np.repeat(np.array([T[:3, 3] for T in T_base_camera]), [len(c) for c in clouds_camera], axis=0)
    if voxel_m <= 0 or len(pts) == 0:
        return pts, eyes
    cell = np.floor(pts / voxel_m).astype(np.int64)
    cell -= cell.min(axis=0)
    if cell.max() < 1 << 21:  # three 21-bit cell indices in one int64: a 1-D unique, 5x faster
        cell = (cell[:, 0] << 42) | (cell[:, 1] << 21) | cell[:, 2]
    _, first = np.unique(cell, axis=0 if cell.ndim == 2 else None, return_index=True)
    return pts[first], eyes[first]


def align_scans(
    clouds_camera: Sequence[np.ndarray],
    T_base_flange: Sequence[np.ndarray],
    cov_flange: Sequence[np.ndarray],
    T_flange_camera: np.ndarray,
    config: AlignmentConfig | None = None,
    scans: ScanSet | None = None,
    hand_eye_cov: np.ndarray | None = None,
    placement: Sequence[int] | None = None,
    T_base_placement: Sequence[np.ndarray] = (),
    intrinsics: Sequence[float] | None = None,
    joint_readings: np.ndarray | None = None,
    kinematics=None,
) -> AlignmentResult:
    """Align depth views from their FK flange poses, a hand-eye guess and scan-to-scan edges.

    Args:
        clouds_camera: per view (N_i, 3) points in the camera frame, metres.
        T_base_flange: (K, 4, 4) FK flange poses of the measured joints.
        cov_flange: (K, 6, 6) their covariances (GTSAM tangent order).
        T_flange_camera: the hand-eye: the prior's centre and the seed.
        config: graph, ICP, fused-cloud settings.
        scans: preprocessed scans to reuse (built from ``clouds_camera`` when None): anything with
            the :class:`estimation.icp.ScanSet` interface (``config``, ``register``).
        hand_eye_cov: (6, 6) covariance of ``T_flange_camera`` (e.g. from a calibration); default
            the config's wide prior.
        placement, T_base_placement: base placement of each view and the placements' first guesses
            (``T_base0_basek``, k >= 1, e.g. from odometry) when the mobile base moved.
        intrinsics: (fx, fy, cx, cy, width, height): lets each scan pair use only what both
            cameras could see (recommended; see :class:`estimation.icp.ScanSet`).
        joint_readings, kinematics: (K, n) the joint readings behind ``T_base_flange`` and the robot
            model (``fk``, ``jacobian``) they went through: with both, the graph estimates the
            arm's per-joint zero offsets (``config.graph.noise.joint_offset_rad`` prior) rather than
            treating their systematic error as independent noise.

    Raises:
        NotEnoughViewsError: fewer than 2 views.
    """
    config = config or AlignmentConfig()
    t_start = time.perf_counter()
    n = len(clouds_camera)
    if n < 2:
        raise NotEnoughViewsError("alignment", n, 2)
    if len(T_base_flange) != n or len(cov_flange) != n:
        raise InputError(f"{n} clouds but {len(T_base_flange)} flange poses and {len(cov_flange)} covariances")
    X0 = check_pose(T_flange_camera, "T_flange_camera")
    placement = np.zeros(n, dtype=int) if placement is None else np.asarray(placement, dtype=int)
    places = [np.eye(4), *(check_pose(T, "T_base_placement") for T in T_base_placement)]
    if (joint_readings is None) != (kinematics is None):
        raise InputError("joint_readings and kinematics go together (both or neither)")
    Q = None if joint_readings is None else np.asarray(joint_readings, dtype=np.float64)
    if Q is not None and (Q.ndim != 2 or len(Q) != n or not np.all(np.isfinite(Q))):
        raise InputError(f"joint_readings must be finite (K={n}, n), got {Q.shape}")
    views = tuple(
        View(
            T_base_flange=check_pose(T, f"T_base_flange[{i}]"),
            cov_flange=np.asarray(c, dtype=np.float64),
            placement=int(placement[i]),
            q_measured=None if Q is None else Q[i],
        )
        for i, (T, c) in enumerate(zip(T_base_flange, cov_flange, strict=True))
    )
    t0 = time.perf_counter()
    scans = scans or ScanSet(clouds_camera, config.icp, intrinsics)
    icp_s = time.perf_counter() - t0
    solve_s = 0.0
    T_cam = [places[v.placement] @ v.T_base_flange @ X0 for v in views]
    X_init = X0
    edges: tuple = ()
    dropped: tuple = ()
    sol = None
    for _ in range(config.relinearize_edges + 1):
        t0 = time.perf_counter()
        if sol is None:
            edges, _, dropped = scan_edges(scans, T_cam, config.graph.noise.edge_information_scale)
        else:
            # re-register, from the graph's estimate, only the pairs the first pass got wrong (robust
            # weight below one half) or could not register: a seed a centimetre off can fall into
            # another basin; the estimate is a millimetre off. Good edges are kept as they are.
            redo = [(e.i, e.j) for e, w in zip(edges, sol.edge_weight, strict=True) if w < AGREEING_WEIGHT]
            redo += list(dropped)
            if not redo:
                break
            keep = tuple(e for e, w in zip(edges, sol.edge_weight, strict=True) if w >= AGREEING_WEIGHT)
            new, _, dropped = scan_edges(scans, T_cam, config.graph.noise.edge_information_scale, pairs=redo)
            edges = keep + new
        icp_s += time.perf_counter() - t0
        problem = Problem(
            views=views,
            T_flange_camera_nominal=X0,
            edges=edges,
            T_flange_camera_init=X_init,
            estimate_hand_eye=config.estimate_hand_eye,
            hand_eye_prior_cov=hand_eye_cov,
            T_base_placement_init=tuple(places[1:]),
            kinematics=kinematics,
        )
        sol = solve(problem, config.graph)
        solve_s += sol.solve_s
        T_cam = list(sol.T_base_camera)
        X_init = sol.T_flange_camera
    obs = check_hand_eye(
        sol.cov_hand_eye,
        sol.hand_eye_prior_cov,
        [v.T_base_flange for v in views],
        config.graph.observability,
        calibrated_prior=hand_eye_cov is not None or not config.estimate_hand_eye,
    )
    if config.fused_sensors:
        fused, sensors = fuse_with_sensors(clouds_camera, T_cam, config.fused_voxel_m)
    else:
        fused, sensors = fuse(clouds_camera, T_cam, config.fused_voxel_m), None
    return AlignmentResult(
        T_base_camera=tuple(T_cam),
        cov_camera=sol.cov_camera,
        T_flange_camera=sol.T_flange_camera,
        cov_hand_eye=sol.cov_hand_eye,
        observability=obs,
        edges=tuple((e.i, e.j) for e in edges),
        edge_residual=sol.edge_residual,
        edge_weight=sol.edge_weight,
        dropped_pairs=dropped,
        fk_residual=sol.fk_residual,
        fused=fused,
        fused_sensors=sensors,
        icp_s=icp_s,
        solve_s=solve_s,
        total_s=time.perf_counter() - t_start,
        joint_offsets=sol.joint_offsets,
    )


def align_views(
    recording, robot, hand_eye=None, config: AlignmentConfig | None = None, joint_offset_rad: np.ndarray | None = None
) -> AlignmentResult:
    """Align the depth views of a recording.

    Args:
        recording: a ``perception.recording.Recording``.
        robot: the ``robot.load_robot`` model the recording was made with.
        hand_eye: a :class:`estimation.handeye.HandEyeResult` (its estimate and covariance become the
            prior), a (4, 4) ``T_flange_camera``, or None for the recording's nominal hand-eye.
        config: graph, ICP and fused-cloud settings.
        joint_offset_rad: (n,) encoder zero offsets calibrated with the hand-eye, taken off the
            readings (default: the ``joint_offsets`` of ``hand_eye`` when it has them); the graph's
            own joint-offset unknowns are then what is left.
    """
    from estimation.session import load_session

    config = config or AlignmentConfig()
    if joint_offset_rad is None:
        joint_offset_rad = getattr(hand_eye, "joint_offsets", None)
    s = load_session(
        recording,
        robot,
        config.graph.noise.encoder_sigma_rad,
        board=False,
        clouds=True,
        joint_offset_rad=joint_offset_rad,
    )
    X, cov = s.T_flange_camera_nominal, None
    if hand_eye is not None:
        X = getattr(hand_eye, "T_flange_camera", hand_eye)
        cov = getattr(hand_eye, "cov", None)
    return align_scans(
        s.clouds_camera,
        s.T_base_flange,
        s.cov_flange,
        np.asarray(X, dtype=np.float64),
        config,
        hand_eye_cov=cov,
        placement=s.placement,
        T_base_placement=s.T_base_placement,
        intrinsics=s.intrinsics + s.image_size,
        **s.joint_model(robot, config.estimate_joint_offsets),
    )


def targetless_config(config: CalibrationConfig) -> AlignmentConfig:
    """The alignment settings a targetless calibration runs with."""
    return AlignmentConfig(graph=config.graph, icp=config.icp, estimate_hand_eye=True)


class IncrementalAlignment:
    """:func:`align_scans` for views that arrive one by one (the active-perception loop).

    Each new scan is registered onto the earlier scans near it, seeded by the current estimate
    (FK through the current hand-eye for the new view), and the graph takes the view and its edges
    in one iSAM2 update (:class:`estimation.incremental.IncrementalGraph`) instead of a new batch
    solve. Scans are preprocessed once, when added.

    Args:
        T_flange_camera: the hand-eye: the prior's centre and the first guess.
        config: graph, ICP and fused-cloud settings (``relinearize_edges`` does not apply: edges are
            registered once, from the estimate when their view arrives).
        hand_eye_cov: (6, 6) covariance of ``T_flange_camera``; default the config's wide prior.
        intrinsics: (fx, fy, cx, cy, width, height) of the depth camera (see :func:`align_scans`).
        kinematics: the robot model when the views carry their joint readings (joint offsets estimated).
    """

    def __init__(
        self,
        T_flange_camera: np.ndarray,
        config: AlignmentConfig | None = None,
        hand_eye_cov: np.ndarray | None = None,
        intrinsics: Sequence[float] | None = None,
        kinematics=None,
    ):
        from estimation.incremental import IncrementalGraph

        self.config = config or AlignmentConfig()
        X0 = check_pose(T_flange_camera, "T_flange_camera")
        prior = hand_eye_cov if self.config.estimate_hand_eye else np.eye(6) * 1e-14
        self._graph = IncrementalGraph(X0, self.config.graph, prior, kinematics)
        self._kinematics = kinematics
        self._scans = ScanSet([], self.config.icp, intrinsics)
        self._clouds: list[np.ndarray] = []
        self._estimate = None
        self.edges: list[tuple[int, int]] = []
        self.dropped_pairs: list[tuple[int, int]] = []

    def __len__(self) -> int:
        return len(self._clouds)

    @property
    def estimate(self):
        """The :class:`estimation.incremental.IncrementalEstimate` after the last view (None before the first)."""
        return self._estimate

    def add_view(
        self,
        cloud_camera: np.ndarray,
        T_base_flange: np.ndarray,
        cov_flange: np.ndarray,
        q_measured: np.ndarray | None = None,
    ):
        """Add one view; returns the :class:`estimation.incremental.IncrementalEstimate` of all views so far.

        Raises:
            RegistrationError: the cloud has too few points in range.
            InputError: a bad pose, or no joint reading while the joint offsets are estimated.
        """
        T_f = check_pose(T_base_flange, "T_base_flange")
        cov = check_covariance(cov_flange, "cov_flange")
        if (q_measured is None) != (self._kinematics is None):
            raise InputError("q_measured is needed exactly when the alignment was made with a kinematic model")
        k = self._scans.add(cloud_camera)
        if self._estimate is None:
            X, T_cam = self._graph.T_flange_camera_nominal, []
        else:
            X, T_cam = self._estimate.T_flange_camera, list(self._estimate.T_base_camera)
        T_cam.append(T_f @ X)
        d = self.config.icp.max_pairs_distance_m
        pairs = [(i, k) for i in range(k) if np.linalg.norm(T_cam[i][:3, 3] - T_cam[k][:3, 3]) <= d]
        try:
            edges, _, dropped = scan_edges(self._scans, T_cam, self.config.graph.noise.edge_information_scale, pairs)
            view = View(T_base_flange=T_f, cov_flange=cov, q_measured=q_measured)
            self._estimate = self._graph.add_view(view, edges)
        except BaseException:
            self._scans.pop()  # the view is not in the graph: keep scans and graph in step
            raise
        self._clouds.append(np.asarray(cloud_camera, dtype=np.float64))
        self.edges += [(e.i, e.j) for e in edges]
        self.dropped_pairs += list(dropped)
        return self._estimate

    def fused(self, voxel_m: float | None = None) -> np.ndarray:
        """All views so far in the base frame at the current estimate (``config.fused_voxel_m`` by default)."""
        if self._estimate is None:
            raise InputError("no view added yet")
        v = self.config.fused_voxel_m if voxel_m is None else voxel_m
        return fuse(self._clouds, self._estimate.T_base_camera, v)
