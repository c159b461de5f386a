"""A timed joint trajectory: the one format every arm driver executes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot.errors import TrajectoryError


@dataclass(frozen=True)
class JointTrajectory:
    """Joint positions at strictly increasing times, linearly interpolated in between.

    Attributes:
        t_s: (K,) times in seconds, starting at 0.
        q: (K, n) joint positions in radians.
    """

    t_s: np.ndarray
    q: np.ndarray

    def __post_init__(self) -> None:
        t = np.array(self.t_s, dtype=float, order="C")  # a copy: freezing it leaves the caller's array writable
        q = np.array(self.q, dtype=float, order="C")
        if t.ndim != 1 or q.ndim != 2 or len(t) != len(q) or len(t) < 1:
            raise TrajectoryError(
                f"trajectory needs t_s of shape (K,) and q of shape (K, n), got {t.shape} and {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise TrajectoryError("trajectory times and positions must be finite")
        if abs(t[0]) > 1e-12 or np.any(np.diff(t) <= 0):
            raise TrajectoryError("trajectory times must start at 0 and increase strictly")
        t.setflags(write=False)
        q.setflags(write=False)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "q", q)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def dof(self) -> int:
        return self.q.shape[1]

    def sample(self, t_s: float | np.ndarray) -> np.ndarray:
        """Positions at time(s) ``t_s`` (clamped to the trajectory's span): (n,) or (M, n)."""
        t = np.clip(np.asarray(t_s, dtype=float), 0.0, self.duration_s)
        out = np.stack([np.interp(t, self.t_s, self.q[:, j]) for j in range(self.dof)], axis=-1)
        return out

    def max_velocity(self) -> np.ndarray:
        """Largest absolute joint speed (rad/s) over the piecewise-linear segments, per joint."""
        if len(self.t_s) < 2:
            return np.zeros(self.dof)
        return np.max(np.abs(np.diff(self.q, axis=0)) / np.diff(self.t_s)[:, None], axis=0)
