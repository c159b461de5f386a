"""SE(3) helpers shared by the estimation modules: 4x4 <-> gtsam.Pose3, errors, adjoints."""

from __future__ import annotations

import gtsam
import numpy as np

from estimation.errors import InputError


def check_pose(T: np.ndarray, name: str) -> np.ndarray:
    """Return ``T`` as a (4, 4) float64 rigid transform or raise :class:`InputError` naming it."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{name} must be a finite (4, 4) pose, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0 or np.any(T[3] != [0, 0, 0, 1]):
        raise InputError(f"{name} is not a rigid transform (rotation not orthonormal or last row not 0 0 0 1)")
    return T


def to_pose3(T: np.ndarray) -> gtsam.Pose3:
    """A gtsam.Pose3 from a 4x4 pose (re-orthonormalised so GTSAM accepts float noise)."""
    T = np.asarray(T, dtype=np.float64)
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    return gtsam.Pose3(gtsam.Rot3(R), gtsam.Point3(*T[:3, 3]))


def from_pose3(pose: gtsam.Pose3) -> np.ndarray:
    """The 4x4 float64 matrix of a gtsam.Pose3."""
    return np.array(pose.matrix(), dtype=np.float64)


def inv(T: np.ndarray) -> np.ndarray:
    """Inverse of one (4, 4) or a stack (..., 4, 4) of rigid transforms."""
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def skew(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrices (..., 3, 3) of vectors (..., 3): skew(a) @ b = a x b."""
    v = np.asarray(v, dtype=np.float64)
    S = np.zeros((*v.shape[:-1], 3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def adjoint(T: np.ndarray) -> np.ndarray:
    """GTSAM-ordered ([rotation; translation]) 6x6 adjoint of a 4x4 pose."""
    R = T[:3, :3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = skew(T[:3, 3]) @ R
    return A


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Rotation angle(s) in radians of (..., 3, 3) rotation matrices, robust near 0 and pi."""
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.linalg.norm(w, axis=-1) / 2.0
    return np.arctan2(s, np.clip(c, -1.0, 1.0))


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(translation error m, rotation error rad) between two 4x4 poses."""
    D = inv(T_true) @ T_est
    return float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])), float(rotation_angle(D[:3, :3]))


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """4x4 pose of a GTSAM tangent vector [omega; v] (right perturbation: T @ exp_se3(xi))."""
    return from_pose3(gtsam.Pose3.Expmap(np.asarray(xi, dtype=np.float64)))


def log_se3(T: np.ndarray) -> np.ndarray:
    """GTSAM tangent vector [omega; v] of a 4x4 pose."""
    return np.asarray(gtsam.Pose3.Logmap(to_pose3(T)), dtype=np.float64).ravel()
