"""Straight tcp lines (approach and retreat) followed by IK, on one continuous IK branch."""

from __future__ import annotations

import numpy as np

from planning.errors import CartesianPathError
from planning.ik_batch import BatchIK


def line_poses(T_start: np.ndarray, T_goal: np.ndarray, step_m: float) -> np.ndarray:
    """Poses (K+1, 4, 4) from ``T_start`` to ``T_goal``: positions on the segment at most
    ``step_m`` apart, orientations interpolated on SO(3) (geodesic)."""
    import pinocchio as pin

    dist = float(np.linalg.norm(T_goal[:3, 3] - T_start[:3, 3]))
    n = max(1, int(np.ceil(dist / step_m)))
    w = pin.log3(T_start[:3, :3].T @ T_goal[:3, :3])
    a = np.linspace(0.0, 1.0, n + 1)
    out = np.tile(np.eye(4), (n + 1, 1, 1))
    out[:, :3, :3] = np.array([T_start[:3, :3] @ pin.exp3(x * w) for x in a])
    out[:, :3, 3] = (1 - a)[:, None] * T_start[:3, 3] + a[:, None] * T_goal[:3, 3]
    return out


def cartesian_line(
    robot,
    q_start: np.ndarray,
    T_base_goal: np.ndarray,
    *,
    frame: str = "tcp",
    step_m: float = 0.01,
    max_joint_step_rad: float = 0.1,
    ik: BatchIK | None = None,
    min_distance_m: float | None = None,
) -> np.ndarray:
    """Joint waypoints (K, n) that move ``frame`` in a straight line from its pose at ``q_start``
    to ``T_base_goal``, tcp steps of at most ``step_m``.

    Every pose on the line is solved at once (batched IK) from ``q_start``; where the batch
    leaves the branch (a joint step above ``max_joint_step_rad``), the line is solved again
    step by step, each seeded by the previous solution.

    Args:
        min_distance_m: when given, a line that cannot be followed to its end is returned up to
            where it can, if that is at least this far (e.g. a lift that stops at the workspace's edge).

    Raises:
        CartesianPathError: a pose has no IK solution, or the arm would have to jump (before
            ``min_distance_m`` when it is given).
    """
    ik = ik or BatchIK(robot, frame)
    q0 = np.asarray(q_start, dtype=float)
    poses = line_poses(robot.fk(q0, frame), np.asarray(T_base_goal, dtype=float), step_m)
    res = ik.solve(poses[1:], np.broadcast_to(q0, (len(poses) - 1, len(q0))))
    Q = np.vstack([q0, res.q])
    jumps = np.max(np.abs(np.diff(Q, axis=0)), axis=1)
    if res.success.all() and jumps.max() <= max_joint_step_rad:
        return Q
    out = [q0]
    for k, T in enumerate(poses[1:], start=1):  # a few steps: sequential seeding keeps the branch
        r = ik.solve(T[None], out[-1][None])
        jump = float(np.max(np.abs(r.q[0] - out[-1])))
        if r.success[0] and jump <= max_joint_step_rad:
            out.append(r.q[0])
            continue
        reached = float(np.linalg.norm(poses[k - 1][:3, 3] - poses[0][:3, 3]))
        if min_distance_m is not None and reached >= min_distance_m:
            return np.array(out)
        if not r.success[0]:
            raise CartesianPathError(
                f"no IK solution {k}/{len(poses) - 1} of the way along the straight line "
                f"(error {r.position_error_m[0] * 1e3:.1f} mm, {np.rad2deg(r.orientation_error_rad[0]):.1f} deg)"
            )
        raise CartesianPathError(f"the straight line needs a joint jump of {jump:.2f} rad at step {k}")
    return np.array(out)
