"""The alignment graph grown one view at a time and solved by iSAM2 (views arriving one by one).

The same unknowns and factors as the batch graph of :mod:`estimation.graph` (its builders add
them): the hand-eye under its prior, the joint offsets when the views carry their readings, per
view the flange from forward kinematics and the camera tied to flange * hand-eye, and scan-to-scan
edges under the robust kernel. Each new view costs one iSAM2 update, not a new batch solve: what
an active-perception loop needs after every capture.

Only what a scan session holds is supported here (no board, tracker or moved base): calibration
data arrive all at once and go to the batch solve.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import gtsam
import numpy as np
from gtsam.symbol_shorthand import C, D, X

from estimation.config import GraphConfig
from estimation.errors import InputError, SolverError
from estimation.graph import Edge, Problem, View, add_base, add_view, check_covariance, edge_factor
from estimation.poses import check_pose, from_pose3


@dataclass(frozen=True)
class IncrementalEstimate:
    """The current estimate after the views added so far (marginals from iSAM2's Bayes tree).

    Attributes:
        T_flange_camera: (4, 4) the hand-eye; ``cov_hand_eye`` its (6, 6) marginal.
        T_base_camera: per view (4, 4) camera pose; ``cov_camera`` the marginals.
        joint_offsets: (n,) estimated joint zero offsets, rad (None when not estimated).
        update_s: time of the last update.
    """

    T_flange_camera: np.ndarray
    cov_hand_eye: np.ndarray
    T_base_camera: tuple[np.ndarray, ...]
    cov_camera: tuple[np.ndarray, ...]
    joint_offsets: np.ndarray | None
    update_s: float


class IncrementalGraph:
    """Hand-eye and camera poses of a growing set of views, by iSAM2.

    Args:
        T_flange_camera_nominal: the hand-eye prior's centre and first guess (4, 4).
        config: the graph's noise models and the solver's iSAM2 settings.
        hand_eye_prior_cov: (6, 6) prior covariance of the hand-eye (default: the config's wide one).
        kinematics: the robot model (``fk``, ``jacobian``, ``nq``) when the views carry their joint
            readings: the joint zero offsets become an unknown.
        flange_frame: the frame the views' flange poses are of.
    """

    def __init__(
        self,
        T_flange_camera_nominal: np.ndarray,
        config: GraphConfig | None = None,
        hand_eye_prior_cov: np.ndarray | None = None,
        kinematics=None,
        flange_frame: str = "flange",
    ):
        self.config = config or GraphConfig()
        self._problem = Problem(
            views=(),
            T_flange_camera_nominal=check_pose(T_flange_camera_nominal, "T_flange_camera_nominal"),
            hand_eye_prior_cov=hand_eye_prior_cov,
            kinematics=kinematics,
            flange_frame=flange_frame,
        )
        s = self.config.solver
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(s.isam_relinearize_threshold)
        params.relinearizeSkip = 1
        # back-substitute every change (the default wildfire threshold, 1e-3, leaves sub-millimetre
        # updates unapplied: the estimate then stalls away from the batch minimum)
        params.setOptimizationParams(gtsam.ISAM2GaussNewtonParams(0.0))
        self._isam = gtsam.ISAM2(params)
        self._graph = gtsam.NonlinearFactorGraph()
        self._init = gtsam.Values()
        add_base(self._graph, self._init, self._problem, self.config)
        self._n = 0
        self._estimate: gtsam.Values | None = None
        self._failed: str | None = None  # iSAM2's state after a failed update is not to be trusted

    def __len__(self) -> int:
        return self._n

    @property
    def T_flange_camera_nominal(self) -> np.ndarray:
        return self._problem.T_flange_camera_nominal

    def add_view(self, view: View, edges: Sequence[Edge] = ()) -> IncrementalEstimate:
        """Add view ``len(self)`` and its edges to earlier views, update, and return the estimate.

        Raises:
            InputError: the view holds data this mode does not take (board, tracker, a moved base),
                lacks its joint reading while joint offsets are estimated, or an edge does not join
                the new view to an earlier one.
            SolverError: iSAM2 fails (an indeterminate system), or failed on an earlier view.
        """
        i = self._n
        if self._failed is not None:
            raise SolverError(f"iSAM2 failed on an earlier view ({self._failed}): start a new graph")
        check_pose(view.T_base_flange, f"view {i}: T_base_flange")
        check_covariance(view.cov_flange, f"view {i}: cov_flange")
        if (
            view.corners_uv is not None
            or view.T_camera_board is not None
            or view.T_tracker_marker is not None
            or view.T_tracker_board is not None
            or view.placement != 0
        ):
            raise InputError(f"view {i}: the incremental graph takes FK and scans only (no board, tracker, base move)")
        if not view.has_camera:
            raise InputError(f"view {i}: the incremental graph needs camera views (it aligns scans)")
        kin = self._problem.kinematics
        if kin is not None and (view.q_measured is None or np.shape(view.q_measured) != (int(kin.nq),)):
            raise InputError(f"view {i}: q_measured must be a ({kin.nq},) joint reading (joint offsets are estimated)")
        for e in edges:
            if i not in (e.i, e.j) or not (0 <= e.i <= i and 0 <= e.j <= i) or e.i == e.j:
                raise InputError(f"edge ({e.i}, {e.j}) must join the new view {i} to an earlier one")
        X_now = self._init.atPose3(X(0)) if self._estimate is None else self._estimate.atPose3(X(0))
        add_view(self._graph, self._init, i, view, self._problem, np.eye(4), X_now)
        for e in edges:
            self._graph.add(edge_factor(e, self.config))
        t0 = time.perf_counter()
        try:
            self._isam.update(self._graph, self._init)
            for _ in range(self.config.solver.isam_extra_updates):
                self._isam.update()
            self._estimate = self._isam.calculateEstimate()
        except RuntimeError as err:  # GTSAM reports an indeterminate system as RuntimeError
            self._failed = f"view {i}: {err}"
            raise SolverError(f"iSAM2 could not add view {i}: {err}") from err
        self._graph = gtsam.NonlinearFactorGraph()
        self._init = gtsam.Values()
        self._n += 1
        return self._read(time.perf_counter() - t0)

    def estimate(self) -> IncrementalEstimate:
        """The estimate after the last update (raises InputError before the first view)."""
        if self._estimate is None:
            raise InputError("no view added yet")
        return self._read(0.0)

    def _read(self, update_s: float) -> IncrementalEstimate:
        est, isam = self._estimate, self._isam
        return IncrementalEstimate(
            T_flange_camera=from_pose3(est.atPose3(X(0))),
            cov_hand_eye=isam.marginalCovariance(X(0)),
            T_base_camera=tuple(from_pose3(est.atPose3(C(k))) for k in range(self._n)),
            cov_camera=tuple(isam.marginalCovariance(C(k)) for k in range(self._n)),
            joint_offsets=est.atVector(D(0)) if est.exists(D(0)) else None,
            update_s=update_s,
        )
