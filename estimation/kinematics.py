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


def hand_eye_at_encoder_zero(
    robot, T_flange_camera: np.ndarray, joint_offset_rad: np.ndarray, frame: str = FLANGE_FRAME
) -> np.ndarray:
    """The hand-eye relative to ``frame`` placed where the LAST joint's encoder reads zero.

    Turning the last joint turns ``frame`` about an axis fixed in ``frame``:
    ``FK(q + d e_last) = FK(q) Z(d)`` with ``Z`` the same for every ``q``. A zero offset ``d`` of
    that joint (reading minus truth) therefore moves every camera observation exactly as the
    hand-eye ``Z(d)^-1 T_flange_camera`` would: no data from a camera (or marker) on the flange
    separates the two, and the graph holds that offset at zero (:func:`estimation.graph.add_base`).
    This is the true hand-eye in that convention, what a calibration from joint readings
    determines, and what ``FK(reading) @ hand_eye`` needs.

    Args:
        robot: the ``robot.load_robot`` model (``fk``, ``nq``).
        T_flange_camera: (4, 4) the hand-eye relative to the true ``frame``.
        joint_offset_rad: (n,) the encoders' zero offsets (reading minus truth); only the last is used.
        frame: the frame the hand-eye is relative to.

    Raises:
        InputError: wrong sizes, or ``frame`` does not turn rigidly with the last joint (a frame the
            last joint does not move gets ``T_flange_camera`` back).
    """
    d = np.asarray(joint_offset_rad, dtype=np.float64).reshape(-1)
    if d.size != robot.nq or not np.all(np.isfinite(d)):
        raise InputError(f"joint_offset_rad must be {robot.nq} finite values, got {d.shape}")
    Z = []
    for q in (np.zeros(robot.nq), 0.5 * (np.asarray(robot.lower) + np.asarray(robot.upper)) + 0.3):
        q_turned = q.copy()
        q_turned[-1] -= d[-1]
        Z.append(np.linalg.inv(robot.fk(q, frame)) @ robot.fk(q_turned, frame))
    if not np.allclose(Z[0], Z[1], atol=1e-9):
        raise InputError(f"frame {frame!r} does not turn rigidly with the last joint: no encoder-zero hand-eye")
    return Z[0] @ np.asarray(T_flange_camera, dtype=np.float64)
