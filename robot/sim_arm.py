"""A simulated arm that moves like the real one and errs like it, with the truth kept apart.

The simulator holds the arm's TRUE joint positions. What it reports, like a real arm's
encoders, is ``true + offset + noise``: per-joint offset errors (a miscalibrated zero) and
encoder noise. Commands are in the encoder's terms, so the arm settles where its encoders
read the commanded value. Estimators see only :meth:`read_q`; evaluation reads ``true_q``.
"""

from __future__ import annotations

import numpy as np

from robot.errors import ConfigurationError, TrajectoryError
from robot.model import RobotModel
from robot.trajectory import JointTrajectory


class SimulatedArm:
    """An :class:`robot.arm.Arm` in simulated time.

    Args:
        robot: the model (joint limits, velocity limits).
        q0: initial measured joint positions; default the model's neutral pose.
        encoder_noise_rad: standard deviation of the noise on every reading.
        joint_offset_rad: (n,) reading minus truth per joint (a zero-offset error).
        seed: seed of the encoder noise.
        dt_s: the control period: execution steps the arm at this rate.
    """

    def __init__(
        self,
        robot: RobotModel,
        q0: np.ndarray | None = None,
        *,
        encoder_noise_rad: float = 0.0,
        joint_offset_rad: np.ndarray | None = None,
        seed: int = 0,
        dt_s: float = 0.01,
    ):
        if encoder_noise_rad < 0 or dt_s <= 0:
            raise ConfigurationError("encoder_noise_rad must be >= 0 and dt_s > 0")
        self.robot = robot
        self.joint_names = robot.joint_names
        self.offset_rad = (
            np.zeros(robot.nq) if joint_offset_rad is None else robot.check_q(joint_offset_rad, "joint_offset_rad")
        )
        self.encoder_noise_rad = float(encoder_noise_rad)
        self.dt_s = float(dt_s)
        self._rng = np.random.default_rng(seed)
        q0 = robot.neutral_q() if q0 is None else self._check_goal(q0)
        self.true_q = q0 - self.offset_rad
        self.time_s = 0.0
        self.max_width_m = robot.max_gripper_opening_m
        self._width_m = self.max_width_m
        self._log_t: list[float] = [0.0]
        self._log_q: list[np.ndarray] = [self.true_q.copy()]

    # -- Arm protocol -------------------------------------------------------------------------

    def read_q(self) -> np.ndarray:
        noise = self._rng.normal(0.0, self.encoder_noise_rad, self.robot.nq) if self.encoder_noise_rad else 0.0
        return self.true_q + self.offset_rad + noise

    def move_to(self, q: np.ndarray, speed_scale: float = 0.5) -> None:
        if not 0 < speed_scale <= 1:
            raise ConfigurationError(f"speed_scale must be in (0, 1], got {speed_scale}")
        goal = self._check_goal(q)
        start = self.true_q + self.offset_rad
        duration = float(np.max(np.abs(goal - start) / (self.robot.velocity_limits * speed_scale)))
        n = max(1, int(np.ceil(duration / self.dt_s)))
        t = np.linspace(0.0, n * self.dt_s, n + 1)
        self._follow(JointTrajectory(t, start + np.outer(t / t[-1], goal - start)))

    def execute(self, trajectory: JointTrajectory) -> None:
        if trajectory.dof != self.robot.nq:
            raise TrajectoryError(f"trajectory has {trajectory.dof} joints, the arm {self.robot.nq}")
        Q = trajectory.q
        outside = np.any((Q < self.robot.lower - 1e-6) | (Q > self.robot.upper + 1e-6), axis=1)
        if outside.any():  # the first point outside, named as a goal would be
            k = int(np.argmax(outside))
            self._check_goal(Q[k], f"trajectory point {k}")
        vmax = trajectory.max_velocity()
        over = vmax > self.robot.velocity_limits * (1 + 1e-6)
        if np.any(over):
            j = int(np.argmax(vmax / self.robot.velocity_limits))
            raise TrajectoryError(
                f"trajectory exceeds the velocity limit of {self.joint_names[j]}: "
                f"{vmax[j]:.3f} > {self.robot.velocity_limits[j]:.3f} rad/s"
            )
        start = self.true_q + self.offset_rad
        # A plan starts from a noisy reading: accept what a position controller would blend away.
        if np.max(np.abs(trajectory.q[0] - start)) > max(1e-3, 6 * self.encoder_noise_rad):
            raise TrajectoryError(
                f"trajectory starts {np.max(np.abs(trajectory.q[0] - start)):.4f} rad away from the arm's position"
            )
        self._follow(trajectory)

    def gripper_open(self) -> None:
        self._width_m = self.max_width_m

    def gripper_close(self) -> None:
        self._width_m = 0.0

    def gripper_width(self) -> float:
        return self._width_m

    def close(self) -> None:
        pass

    # -- simulator side -----------------------------------------------------------------------

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """Times (M,) and TRUE joint positions (M, n) of every control step so far."""
        return np.array(self._log_t), np.array(self._log_q)

    def _check_goal(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        q = self.robot.check_q(q, name)
        if not self.robot.within_limits(q, tol=1e-6):
            j = int(np.argmax(np.maximum(self.robot.lower - q, q - self.robot.upper)))
            raise ConfigurationError(
                f"{name} puts {self.joint_names[j]} at {q[j]:.4f} rad, outside "
                f"[{self.robot.lower[j]:.4f}, {self.robot.upper[j]:.4f}]"
            )
        return q

    def _follow(self, trajectory: JointTrajectory) -> None:
        """Step through the trajectory at the control rate (ideal tracking of the samples)."""
        n = max(1, int(np.ceil(trajectory.duration_s / self.dt_s)))
        t = np.minimum(np.arange(1, n + 1) * self.dt_s, trajectory.duration_s)
        q_true = np.atleast_2d(trajectory.sample(t)) - self.offset_rad
        self._log_t.extend(self.time_s + t)
        self._log_q.extend(q_true)
        self.time_s += float(t[-1])
        self.true_q = q_true[-1].copy()
