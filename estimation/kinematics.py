"""Flange poses and their covariances from the arm's measured joints (FK + J Sigma_q J^T)."""

from __future__ import annotations

import numpy as np

from estimation.errors import InputError
from estimation.factors import fk_pose_covariance

FLANGE_FRAME = "flange"


def flange_poses(robot, Q: np.ndarray, sigma_q_rad: float | np.ndarray, frame: str = FLANGE_FRAME):
    """FK poses (K, 4, 4) of ``frame`` and their covariances (K, 6, 6), GTSAM tangent order.

    Args:
        robot: a ``robot.load_robot`` model (``fk_batch``, ``jacobian``).
        Q: (K, n) measured joint positions, radians.
        sigma_q_rad: joint-encoder noise (scalar or (n,)), radians.
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
    if Q.shape[1] != robot.nq or not np.all(np.isfinite(Q)):
        raise InputError(f"joint positions must be finite (K, {robot.nq}), got {Q.shape}")
    T = np.asarray(robot.fk_batch(Q, frame), dtype=np.float64)
    cov = np.stack([fk_pose_covariance(robot.jacobian(q, frame, reference="local"), sigma_q_rad) for q in Q])
    return T, cov
