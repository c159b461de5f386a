"""The graph's factors that GTSAM has no native form for, and the noise models built from sensors.

* :func:`composed_pose_factor` -- ``A * B = C * Z`` on three Pose3 keys, e.g. camera = flange * hand-eye
  (``Z`` = identity) or flange * marker = tracker * measured-marker-pose;
* :func:`board_corners_factor` -- all checkerboard corners of one view, reprojected through a pinhole
  camera whose pose and the board's pose are both unknown (one vectorised factor per view, not one
  Python factor per corner: Python factors hold the GIL);
* :func:`fk_pose_noise` -- the forward-kinematics pose covariance ``J Sigma_q J^T``.

Tangent vectors follow GTSAM: ``[rotation; translation]``, right perturbation ``T * Exp(xi)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import gtsam
import numpy as np

from estimation.errors import InputError
from estimation.poses import skew, to_pose3

# Smallest standard deviations a noise model gets, so that a near-singular arm configuration or a
# noise-free simulation cannot make the information matrix infinite.
MIN_SIGMA_ROT_RAD = 1e-6
MIN_SIGMA_TRANS_M = 1e-6
# Points closer to the image plane than this are treated as being at it (keeps the Jacobian finite).
MIN_DEPTH_M = 1e-3


def composed_pose_factor(
    key_a: int,
    key_b: int,
    key_c: int,
    noise: gtsam.noiseModel.Base,
    T_z: np.ndarray | None = None,
) -> gtsam.CustomFactor:
    """A three-key factor that says ``A * B = C * Z`` (error ``Log((C Z)^-1 A B)``, 6-vector).

    With ``Z`` the identity it ties a camera pose to the flange pose and the hand-eye:
    ``T_base_camera = T_base_flange * T_flange_camera``. Jacobians are analytic, from the chain of
    GTSAM's own Pose3 derivatives.

    Args:
        key_a, key_b, key_c: keys of the three Pose3 variables.
        noise: 6-dimensional noise model on the error ([rotation; translation]).
        T_z: constant right factor ``Z`` (4, 4); identity when None.
    """
    Z = gtsam.Pose3() if T_z is None else to_pose3(T_z)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list[np.ndarray] | None) -> np.ndarray:
        A = values.atPose3(this.keys()[0])
        B = values.atPose3(this.keys()[1])
        C = values.atPose3(this.keys()[2])
        if H is None:
            return C.compose(Z).localCoordinates(A.compose(B))
        HA = np.zeros((6, 6), order="F")
        HB = np.zeros((6, 6), order="F")
        HC = np.zeros((6, 6), order="F")
        HZ = np.zeros((6, 6), order="F")
        HQ = np.zeros((6, 6), order="F")
        HP = np.zeros((6, 6), order="F")
        P = A.compose(B, HA, HB)
        Q = C.compose(Z, HC, HZ)
        e = Q.localCoordinates(P, HQ, HP)
        H[0] = HP @ HA
        H[1] = HP @ HB
        H[2] = HQ @ HC
        return e

    return gtsam.CustomFactor(noise, gtsam.KeyVector([key_a, key_b, key_c]), error)


def project(T_camera_board: np.ndarray, points_board: np.ndarray, K: Sequence[float]) -> np.ndarray:
    """Pixel coordinates (N, 2) of board points (N, 3) seen by a pinhole camera (fx, fy, cx, cy).

    Pixel convention: OpenCV's (u = fx x / z + cx, the centre of the first pixel at 0).
    """
    fx, fy, cx, cy = K
    p = points_board @ T_camera_board[:3, :3].T + T_camera_board[:3, 3]
    z = np.maximum(p[:, 2], MIN_DEPTH_M)
    return np.stack([fx * p[:, 0] / z + cx, fy * p[:, 1] / z + cy], axis=1)


def board_corners_factor(
    key_camera: int,
    key_board: int,
    points_board: np.ndarray,
    uv: np.ndarray,
    K: Sequence[float],
    noise: gtsam.noiseModel.Base,
) -> gtsam.CustomFactor:
    """Reprojection of all board corners seen in one view, with camera and board poses unknown.

    Error (2N,): ``project(T_base_camera^-1 T_base_board p_j) - uv_j`` stacked ``[u0, v0, u1, v1, ...]``.

    Args:
        key_camera: Pose3 key of ``T_base_camera`` of the view.
        key_board: Pose3 key of ``T_base_board``.
        points_board: (N, 3) corner coordinates in the board frame, metres.
        uv: (N, 2) detected pixel coordinates (OpenCV convention).
        K: intrinsics (fx, fy, cx, cy) in pixels.
        noise: 2N-dimensional noise model (isotropic in pixels, robust if wanted).
    """
    points_board = np.ascontiguousarray(points_board, dtype=np.float64)
    uv = np.ascontiguousarray(uv, dtype=np.float64)
    if points_board.ndim != 2 or points_board.shape[1] != 3 or uv.shape != (len(points_board), 2):
        raise InputError(
            f"board corners: points_board must be (N, 3) and uv (N, 2), got {points_board.shape} and {uv.shape}"
        )
    if noise.dim() != 2 * len(uv):
        raise InputError(f"board corners: noise model has dimension {noise.dim()}, need {2 * len(uv)}")
    fx, fy, cx, cy = (float(k) for k in K)
    target = uv.ravel()
    n = len(uv)
    skew_pb = skew(points_board)  # (N, 3, 3), constant

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list[np.ndarray] | None) -> np.ndarray:
        C = values.atPose3(this.keys()[0])
        B = values.atPose3(this.keys()[1])
        T_cb = C.between(B)
        R = T_cb.rotation().matrix()
        p = points_board @ R.T + T_cb.translation()
        z = np.maximum(p[:, 2], MIN_DEPTH_M)
        iz = 1.0 / z
        u = fx * p[:, 0] * iz + cx
        v = fy * p[:, 1] * iz + cy
        e = np.stack([u, v], axis=1).ravel() - target
        if H is not None:
            # d(uv)/d(p_camera), (N, 2, 3)
            Dp = np.zeros((n, 2, 3))
            Dp[:, 0, 0] = fx * iz
            Dp[:, 0, 2] = -fx * p[:, 0] * iz * iz
            Dp[:, 1, 1] = fy * iz
            Dp[:, 1, 2] = -fy * p[:, 1] * iz * iz
            # p_camera = C^-1 B p: right perturbation of B -> R [-skew(p_b), I]; of C -> [skew(p_c), -I]
            JB = np.empty((n, 3, 6))
            JB[:, :, :3] = -R @ skew_pb
            JB[:, :, 3:] = R
            JC = np.empty((n, 3, 6))
            JC[:, :, :3] = skew(p)
            JC[:, :, 3:] = -np.eye(3)
            H[0] = np.ascontiguousarray(np.matmul(Dp, JC).reshape(2 * n, 6))
            H[1] = np.ascontiguousarray(np.matmul(Dp, JB).reshape(2 * n, 6))
        return e

    return gtsam.CustomFactor(noise, gtsam.KeyVector([key_camera, key_board]), error)


def fk_pose_covariance(J_local: np.ndarray, sigma_q_rad: np.ndarray | float) -> np.ndarray:
    """Covariance (6, 6) of an FK pose in GTSAM's tangent order from joint noise.

    Args:
        J_local: (6, n) Pinocchio LOCAL frame Jacobian, rows [linear; angular].
        sigma_q_rad: joint standard deviations, scalar or (n,), radians.

    Returns:
        ``J Sigma_q J^T`` with rows/columns reordered to GTSAM's [rotation; translation], plus the
        floor ``MIN_SIGMA_*`` squared on the diagonal.
    """
    J_local = np.asarray(J_local, dtype=np.float64)
    if J_local.ndim != 2 or J_local.shape[0] != 6:
        raise InputError(f"J_local must be (6, n), got {J_local.shape}")
    sq = np.broadcast_to(np.asarray(sigma_q_rad, dtype=np.float64), (J_local.shape[1],))
    if np.any(~np.isfinite(sq)) or np.any(sq < 0):
        raise InputError(f"sigma_q_rad must be finite and >= 0, got {sq}")
    J = np.vstack([J_local[3:], J_local[:3]])
    cov = (J * sq**2) @ J.T
    cov[np.diag_indices(6)] += np.r_[[MIN_SIGMA_ROT_RAD**2] * 3, [MIN_SIGMA_TRANS_M**2] * 3]
    return 0.5 * (cov + cov.T)


def gaussian(cov: np.ndarray) -> gtsam.noiseModel.Base:
    """A Gaussian noise model from a 6x6 (or any square) covariance."""
    return gtsam.noiseModel.Gaussian.Covariance(np.asarray(cov, dtype=np.float64))


def pose_sigmas(rot_rad: float, trans_m: float) -> gtsam.noiseModel.Base:
    """Diagonal 6-dim noise: ``rot_rad`` on the rotation, ``trans_m`` on the translation."""
    return gtsam.noiseModel.Diagonal.Sigmas(np.r_[[rot_rad] * 3, [trans_m] * 3])


def robust(noise: gtsam.noiseModel.Base, kernel: str, k: float) -> gtsam.noiseModel.Base:
    """Wrap ``noise`` in a robust M-estimator: ``kernel`` in {"huber", "cauchy", "none"}, threshold ``k``."""
    if kernel == "none":
        return noise
    est = {"huber": gtsam.noiseModel.mEstimator.Huber, "cauchy": gtsam.noiseModel.mEstimator.Cauchy}
    if kernel not in est:
        raise InputError(f"robust kernel {kernel!r} unknown; valid: huber, cauchy, none")
    return gtsam.noiseModel.Robust.Create(est[kernel].Create(k), noise)


def joint_offset_factor(
    key_flange: int,
    key_offsets: int,
    robot,
    q_measured: np.ndarray,
    noise: gtsam.noiseModel.Base,
    frame: str = "flange",
    key_placement: int | None = None,
) -> gtsam.CustomFactor:
    """Forward kinematics of a joint reading whose zero offsets are unknown.

    The arm reads ``q = q_true + delta`` (a miscalibrated zero per joint, the same in every view), so
    the flange is at ``FK(q - delta)``. Error ``Log(FK(q - delta)^-1 F)`` (6-vector), or with a base
    placement ``P`` (the view taken after the mobile base moved) ``Log((P FK(q - delta))^-1 F)``.
    The Jacobian in ``delta`` is the robot's LOCAL frame Jacobian: ``FK(q - delta - d) =
    FK(q - delta) Exp(-J d)``.

    Args:
        key_flange: Pose3 key of the view's flange pose.
        key_offsets: Vector key of the (n,) joint offsets ``delta``, radians.
        robot: the kinematic model (``fk``, ``jacobian``: :class:`robot.RobotModel`).
        q_measured: (n,) the joint reading of the view, radians.
        noise: 6-dimensional noise model (the encoder noise through ``J Sigma_q J^T``).
        frame: the frame the factor is about.
        key_placement: Pose3 key of the view's base placement ``T_base0_basek`` (None: placement 0).
    """
    q_measured = np.asarray(q_measured, dtype=np.float64).copy()
    keys = [key_flange, key_offsets] + ([] if key_placement is None else [key_placement])

    def kinematics(values: gtsam.Values) -> tuple[gtsam.Pose3, np.ndarray]:
        q = q_measured - values.atVector(key_offsets)
        J = robot.jacobian(q, frame, reference="local")
        return to_pose3(robot.fk(q, frame)), np.vstack([J[3:], J[:3]])

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list[np.ndarray] | None) -> np.ndarray:
        Fi = values.atPose3(key_flange)
        K, J = kinematics(values)
        if H is None:
            Pk = K if key_placement is None else values.atPose3(key_placement).compose(K)
            return Pk.localCoordinates(Fi)
        HP = np.zeros((6, 6), order="F")
        HK = np.zeros((6, 6), order="F")
        HQ = np.zeros((6, 6), order="F")
        HF = np.zeros((6, 6), order="F")
        if key_placement is None:
            e = K.localCoordinates(Fi, HQ, HF)
            H[0] = HF
            H[1] = -HQ @ J
            return e
        Pk = values.atPose3(key_placement).compose(K, HP, HK)
        e = Pk.localCoordinates(Fi, HQ, HF)
        H[0] = HF
        H[1] = -HQ @ HK @ J
        H[2] = HQ @ HP
        return e

    return gtsam.CustomFactor(noise, gtsam.KeyVector(keys), error)
