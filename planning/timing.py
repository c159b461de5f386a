"""Time-optimal parameterisation of a joint path within velocity and acceleration limits (TOPP-RA).

The waypoints are first densified (so the cubic spline through them stays within a small
tube around the checked straight segments), then TOPP-RA finds the fastest timing along the
spline that keeps every joint within its velocity and acceleration limits (times a safety
factor), starting and ending at rest. The result is sampled at a fixed period into a
:class:`robot.JointTrajectory`.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from planning.errors import TimeParameterizationError


class TimingConfig(BaseModel):
    """Time parameterisation.

    Attributes:
        velocity_scale, acceleration_scale: fraction of the robot's limits to use.
        dt_s: sampling period of the output trajectory.
        max_joint_step_rad: waypoint spacing before the spline is fitted.
        gridpoints: TOPP-RA grid points per waypoint of the densified path, at least
            ``min_gridpoints`` (more = closer to time-optimal, slower).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    velocity_scale: float = Field(0.9, gt=0, le=1)
    acceleration_scale: float = Field(0.9, gt=0, le=1)
    dt_s: float = Field(0.01, gt=0, le=0.1)
    max_joint_step_rad: float = Field(0.1, gt=0)
    gridpoints: int = Field(4, ge=1, le=100)
    min_gridpoints: int = Field(20, ge=4, le=5000)


def _densify(path: np.ndarray, max_step: float) -> np.ndarray:
    d = np.max(np.abs(np.diff(path, axis=0)), axis=1)
    keep = np.concatenate([[True], d > 1e-9])  # repeated waypoints break the spline
    path = path[keep]
    if len(path) < 2:
        return path
    n = np.maximum(1, np.ceil(np.max(np.abs(np.diff(path, axis=0)), axis=1) / max_step)).astype(int)
    return subdivide(path, n)


def subdivide(path: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``path`` (K, d) with segment k cut into ``n[k]`` >= 1 equal steps: (sum(n) + 1, d) states."""
    seg = np.repeat(np.arange(len(n)), n)
    frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    return np.vstack([path[seg] + frac[:, None] * (path[seg + 1] - path[seg]), path[-1:]])


def time_path(path, velocity_limits, acceleration_limits, config: TimingConfig | None = None, position_limits=None):
    """A timed trajectory along ``path`` (K, n) from rest to rest within the limits.

    Args:
        position_limits: (lower, upper) joint limits; a path that runs along a limit (IK
            solutions clamped there) makes the spline overshoot it by a hair: samples are clamped
            back (before the velocity and acceleration check).

    Returns:
        :class:`robot.JointTrajectory` sampled every ``config.dt_s``, ending exactly at the
        path's last waypoint.

    Raises:
        TimeParameterizationError: TOPP-RA found no feasible timing.
    """
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    from robot import JointTrajectory

    cfg = config or TimingConfig()
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or len(path) < 1:
        raise TimeParameterizationError(f"path must have shape (K, n), got {path.shape}")
    dense = _densify(path, cfg.max_joint_step_rad)
    if len(dense) < 2:  # nothing to move: a one-sample trajectory
        return JointTrajectory(np.zeros(1), dense[:1])
    vlim = np.asarray(velocity_limits, dtype=float) * cfg.velocity_scale
    alim = np.asarray(acceleration_limits, dtype=float) * cfg.acceleration_scale
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    s /= s[-1]
    ta.setup_logging("WARNING")
    spline = ta.SplineInterpolator(s, dense, bc_type="clamped")
    instance = algo.TOPPRA(
        [
            constraint.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1)),
            constraint.JointAccelerationConstraint(np.stack([-alim, alim], axis=1)),
        ],
        spline,
        gridpoints=np.linspace(0.0, 1.0, max(cfg.min_gridpoints, cfg.gridpoints * len(dense) + 1)),
        solver_wrapper="seidel",
        parametrizer="ParametrizeConstAccel",
    )
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise TimeParameterizationError("TOPP-RA found no feasible timing (limits too tight for the path?)")
    duration = float(traj.duration)
    n = max(1, int(np.ceil(duration / cfg.dt_s)))
    t = np.linspace(0.0, duration, n + 1)
    q = np.asarray(traj(t), dtype=float)
    q[0], q[-1] = dense[0], dense[-1]
    if position_limits is not None:
        q = np.clip(q, position_limits[0], position_limits[1])
    # TOPP-RA enforces the limits at its grid points; between them the spline may exceed them a
    # little. Slow the whole trajectory down uniformly until the sampled motion is within limits
    # (velocities scale by 1/k, accelerations by 1/k^2).
    k = max(1.0, _limit_ratio(t, q, vlim / cfg.velocity_scale, alim / cfg.acceleration_scale))
    return JointTrajectory(t * k, q)


def _limit_ratio(t: np.ndarray, q: np.ndarray, vlim: np.ndarray, alim: np.ndarray) -> float:
    """Time-scaling factor that brings the sampled velocities and accelerations within limits."""
    if len(t) < 3:
        return 1.0
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    a = np.diff(v, axis=0) / (0.5 * (t[2:] - t[:-2]))[:, None]
    return float(max(np.max(np.abs(v) / vlim), np.sqrt(np.max(np.abs(a) / alim))))
