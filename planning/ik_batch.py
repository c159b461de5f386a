"""Inverse kinematics of many poses at once: damped least squares vectorised over the batch.

Grasp planning asks for IK of hundreds of candidate poses from several seeds each; one numpy
iteration over the whole batch costs about what one Python IK iteration costs for one pose.
Serial chains of revolute and prismatic joints (the arms this project plans for).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.errors import PlanningInputError


@dataclass(frozen=True)
class BatchIKResult:
    """Solutions (K, n), success mask (K,), position (m) and orientation (rad) errors (K,)."""

    q: np.ndarray
    success: np.ndarray
    position_error_m: np.ndarray
    orientation_error_rad: np.ndarray


def _skew_batch(v: np.ndarray) -> np.ndarray:
    S = np.zeros((*v.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


def log3_batch(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (K, 3) of rotations (K, 3, 3)."""
    cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    s = np.sin(angle)
    small = s < 1e-6
    factor = np.where(small, 0.5, angle / (2 * np.where(small, 1.0, s)))
    out = w * factor[:, None]
    near_pi = small & (angle > 1.0)
    if near_pi.any():  # R ~ 2 a a^T - I: the axis is the column of (R + I) / 2 with the largest diagonal
        M = (R[near_pi] + np.eye(3)) / 2
        k = np.argmax(np.diagonal(M, axis1=1, axis2=2), axis=1)
        rows = np.arange(len(M))
        axis = M[rows, :, k] / np.sqrt(np.maximum(M[rows, k, k], 1e-12))[:, None]
        # the sign the (tiny) skew part points to: below pi the rotation is about +axis only
        flip = np.einsum("ij,ij->i", axis, w[near_pi]) < 0
        axis[flip] *= -1
        out[near_pi] = axis * angle[near_pi, None]
    return out


class BatchIK:
    """Batched IK of one frame of a serial-chain robot (build once per robot and frame)."""

    def __init__(self, robot, frame: str = "tcp"):
        import pinocchio as pin

        model = robot.model
        if not model.existFrame(frame):
            raise PlanningInputError(f"robot {robot.name!r} has no frame {frame!r}")
        f = model.frames[model.getFrameId(frame)]
        chain = []
        j = f.parentJoint
        while j > 0:
            chain.append(j)
            j = model.parents[j]
        chain.reverse()
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        self.steps = []
        for j in chain:
            M = model.jointPlacements[j]
            S = np.array(data.joints[j].S).reshape(6)
            revolute = np.linalg.norm(S[3:]) > 0.5
            axis = S[3:] if revolute else S[:3]
            axis = axis / np.linalg.norm(axis)
            A = _skew_batch(axis)
            # Rodrigues: R(x) = I + sin(x) A + (1 - cos(x)) A^2, folded into the joint placement.
            RM = np.array(M.rotation)
            self.steps.append((model.joints[j].idx_q, revolute, RM, np.array(M.translation), axis, RM @ A, RM @ A @ A))
        self.tail_R = np.array(f.placement.rotation)
        self.tail_t = np.array(f.placement.translation)
        self.nq = model.nq
        self.lower = np.asarray(robot.lower, dtype=float)
        self.upper = np.asarray(robot.upper, dtype=float)

    def fk_and_jacobian(self, Q: np.ndarray):
        """Frame poses (R (K,3,3), p (K,3)) and world-aligned Jacobians (K, 6, n)."""
        K = len(Q)
        R = np.broadcast_to(np.eye(3), (K, 3, 3))
        p = np.zeros((K, 3))
        axes, origins, cols, kinds = [], [], [], []
        for idx, revolute, RM, tM, a, RA, RAA in self.steps:
            p = p + R @ tM
            x = Q[:, idx]
            z = R @ (RM @ a)
            axes.append(z)
            origins.append(p)
            if revolute:
                R = R @ (RM + np.sin(x)[:, None, None] * RA + (1 - np.cos(x))[:, None, None] * RAA)
            else:
                R = R @ RM
                p = p + z * x[:, None]
            cols.append(idx)
            kinds.append(revolute)
        p_tcp = p + R @ self.tail_t
        R_tcp = R @ self.tail_R
        J = np.zeros((K, 6, self.nq))
        for idx, revolute, z, o in zip(cols, kinds, axes, origins, strict=True):
            if revolute:
                J[:, :3, idx] = np.cross(z, p_tcp - o)
                J[:, 3:, idx] = z
            else:
                J[:, :3, idx] = z
        return R_tcp, p_tcp, J

    def solve(
        self,
        T_targets: np.ndarray,
        Q_seeds: np.ndarray,
        *,
        position_tol_m: float = 1e-4,
        orientation_tol_rad: float = 1e-3,
        max_iterations: int = 60,
        damping: float = 1e-4,
        stall_iteration: int = 15,
        stall_position_m: float = 0.02,
    ) -> BatchIKResult:
        """IK of each target pose (K, 4, 4) from its seed (K, n), within the joint limits.

        Problems still ``stall_position_m`` away after ``stall_iteration`` iterations are dropped
        (damped least squares converges in a few iterations when it converges at all).
        """
        T = np.asarray(T_targets, dtype=float)
        Q = np.clip(np.array(Q_seeds, dtype=float), self.lower, self.upper)
        K = len(Q)
        active = np.ones(K, dtype=bool)
        pos_err = np.full(K, np.inf)
        rot_err = np.full(K, np.inf)
        eye = np.eye(6)
        for it in range(max_iterations):
            if it == stall_iteration:
                active &= pos_err <= stall_position_m
            idx = np.flatnonzero(active)
            if not len(idx):
                break
            R, p, J = self.fk_and_jacobian(Q[idx])
            e_p = T[idx, :3, 3] - p
            e_o = log3_batch(T[idx, :3, :3] @ np.transpose(R, (0, 2, 1)))
            pos_err[idx] = np.linalg.norm(e_p, axis=1)
            rot_err[idx] = np.linalg.norm(e_o, axis=1)
            done = (pos_err[idx] <= position_tol_m) & (rot_err[idx] <= orientation_tol_rad)
            active[idx[done]] = False
            keep = ~done
            if not keep.any():
                break
            idx, J = idx[keep], J[keep]
            e = np.concatenate([e_p[keep], e_o[keep]], axis=1)
            lam = damping + 1e-3 * np.sum(e * e, axis=1)
            JJt = J @ np.transpose(J, (0, 2, 1)) + lam[:, None, None] * eye
            dq = np.einsum("kji,kj->ki", J, np.linalg.solve(JJt, e[:, :, None])[..., 0])
            Q[idx] = np.clip(Q[idx] + dq, self.lower, self.upper)
        ok = (pos_err <= position_tol_m) & (rot_err <= orientation_tol_rad)
        return BatchIKResult(Q, ok, pos_err, rot_err)
