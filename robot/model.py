"""A robot model over Pinocchio: joints and limits, forward kinematics, Jacobians, IK.

Joint positions ``q`` are one angle (rad) or length (m) per actuated joint, in the model's
joint order. Poses are 4x4 float64 arrays ``T_base_frame``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot.errors import ConfigurationError, FrameNotFoundError

# Pinocchio joint types the vectorised batch FK handles: revolute and prismatic, one DOF each.
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_UNBOUNDED = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


@dataclass(frozen=True)
class IKResult:
    """Outcome of :meth:`RobotModel.ik`.

    Attributes:
        q: joint positions of the best solution found (within the joint limits).
        success: both errors are within their tolerances.
        position_error_m: distance between the reached and the target frame origin.
        orientation_error_rad: angle of the rotation between reached and target frame.
        iterations: solver iterations over all restarts.
        restarts: random restarts used (0 when the seed converged).
    """

    q: np.ndarray
    success: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int
    restarts: int


class RobotModel:
    """Kinematics of one robot, built once and reused for every query.

    Build it with :func:`robot.load_robot`. The Pinocchio objects are exposed read-only for
    the layers that need them (collision checking): ``model``, ``collision_model``,
    ``visual_model``.
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        visual_model: pin.GeometryModel,
        acceleration_limits: np.ndarray | None = None,
        urdf_path: str | None = None,
        gripper_opening_m: float = 0.0,
        max_gripper_opening_m: float = 0.0,
    ):
        self.name = name
        self.gripper_opening_m = float(gripper_opening_m)
        self.max_gripper_opening_m = float(max_gripper_opening_m)
        self.model = model
        self.data = model.createData()
        self.collision_model = collision_model
        self.visual_model = visual_model
        self.urdf_path = urdf_path
        joints = list(model.joints)[1:]
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        if any(j.nv != 1 for j in joints):
            bad = [n for n, j in zip(self.joint_names, joints, strict=True) if j.nv != 1]
            raise ConfigurationError(f"robot {name!r}: only 1-DOF joints are supported, not {bad}")
        self.nq = model.nv
        self._unbounded = np.array([j.shortname() in _UNBOUNDED for j in joints])
        lo = np.array(model.lowerPositionLimit, dtype=float)
        hi = np.array(model.upperPositionLimit, dtype=float)
        if self.nq != model.nq:  # unbounded joints take two numbers in Pinocchio; limits are per angle
            lo, hi = np.full(self.nq, -np.pi), np.full(self.nq, np.pi)
            for k, j in enumerate(joints):
                if not self._unbounded[k]:
                    lo[k] = model.lowerPositionLimit[j.idx_q]
                    hi[k] = model.upperPositionLimit[j.idx_q]
        # URDFs without limits give +-inf or +-max float: keep sampling and clamping finite.
        self.lower = np.where(np.isfinite(lo) & (np.abs(lo) < 1e6), lo, -np.pi)
        self.upper = np.where(np.isfinite(hi) & (np.abs(hi) < 1e6), hi, np.pi)
        self.velocity_limits = np.array(model.velocityLimit, dtype=float)
        self.acceleration_limits = (
            np.full(self.nq, 5.0) if acceleration_limits is None else np.asarray(acceleration_limits, float)
        )
        for a in (self.lower, self.upper, self.velocity_limits, self.acceleration_limits):
            a.setflags(write=False)
        self.frame_names: tuple[str, ...] = tuple(f.name for f in model.frames)
        self._batch = _BatchFK(model, joints)

    def with_limits(self, lower: np.ndarray, upper: np.ndarray, name: str | None = None) -> RobotModel:
        """A copy of this robot whose joint limits are ``lower`` and ``upper`` (n,), radians.

        Raises:
            ConfigurationError: the limits are not (n,) finite values with ``lower <= upper``.
        """
        lower, upper = self.check_q(lower, "lower"), self.check_q(upper, "upper")
        if np.any(lower > upper):
            raise ConfigurationError(f"lower limits must not exceed upper ones, got {lower} and {upper}")
        model = pin.Model(self.model)
        lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
        for k, j in enumerate(list(model.joints)[1:]):
            if not self._unbounded[k]:
                lo[j.idx_q], hi[j.idx_q] = lower[k], upper[k]
        model.lowerPositionLimit, model.upperPositionLimit = lo, hi
        return self.with_model(model, name)

    def with_model(self, model: pin.Model, name: str | None = None) -> RobotModel:
        """A copy of this robot on ``model``: the same Pinocchio model with other numbers (limits, placements).

        The collision and visual geometry, limits of acceleration and gripper are this robot's.
        """
        return RobotModel(
            name or self.name,
            model,
            self.collision_model,
            self.visual_model,
            acceleration_limits=np.array(self.acceleration_limits),
            urdf_path=self.urdf_path,
            gripper_opening_m=self.gripper_opening_m,
            max_gripper_opening_m=self.max_gripper_opening_m,
        )

    @property
    def T_flange_camera_nominal(self) -> np.ndarray:
        """The nominal hand-eye transform: the URDF's ``camera_optical`` frame on ``flange``."""
        q = self.neutral_q()
        return np.linalg.inv(self.fk(q, "flange")) @ self.fk(q, "camera_optical")

    # -- configurations -------------------------------------------------------------------------

    def check_q(self, q: Sequence[float] | np.ndarray, name: str = "q") -> np.ndarray:
        """``q`` as a float array of the right length, or a :class:`ConfigurationError`."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ConfigurationError(f"{name} must have shape ({self.nq},) for {self.name}, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ConfigurationError(f"{name} must be finite, got {q}")
        return q

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def random_q(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Configurations uniform within the joint limits: (n,) or (size, n)."""
        shape = (self.nq,) if size is None else (size, self.nq)
        return rng.uniform(self.lower, self.upper, size=shape)

    def neutral_q(self) -> np.ndarray:
        return np.clip(np.zeros(self.nq), self.lower, self.upper)

    def pin_q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration vector for ``q`` (cos/sin pairs for unbounded joints)."""
        if self.nq == self.model.nq:
            return q
        return pin.integrate(self.model, pin.neutral(self.model), q)

    def frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            raise FrameNotFoundError(frame, self.frame_names)
        return self.model.getFrameId(frame)

    # -- kinematics -----------------------------------------------------------------------------

    def fk(self, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """Pose of ``frame`` in the base frame at ``q``: ``T_base_frame`` (4, 4)."""
        fid = self.frame_id(frame)
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, self.pin_q(q))
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def fk_batch(self, Q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """Poses of ``frame`` for a batch of configurations ``Q`` (K, n): (K, 4, 4).

        Vectorised over the batch in numpy (one pass per joint), for samplers and planners.
        """
        fid = self.frame_id(frame)
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise ConfigurationError(f"Q must have shape (K, {self.nq}) for {self.name}, got {Q.shape}")
        return self._batch.frame(Q, fid)

    def jacobian(self, q: np.ndarray, frame: str = "tcp", reference: str = "local") -> np.ndarray:
        """Frame Jacobian (6, n), rows [linear; angular], Pinocchio's convention.

        Args:
            reference: ``"local"`` (twist in the frame itself), ``"world_aligned"`` (at the frame's
                origin, axes of the base) or ``"world"`` (spatial, at the base origin).
        """
        refs = {"local": pin.LOCAL, "world_aligned": pin.LOCAL_WORLD_ALIGNED, "world": pin.WORLD}
        if reference not in refs:
            raise ConfigurationError(f"reference must be one of {sorted(refs)}, got {reference!r}")
        fid = self.frame_id(frame)
        q = self.check_q(q)
        J = pin.computeFrameJacobian(self.model, self.data, self.pin_q(q), fid, refs[reference])
        return np.array(J)

    def ik(
        self,
        T_base_target: np.ndarray,
        frame: str = "tcp",
        q_seed: np.ndarray | None = None,
        *,
        seed: int | np.random.Generator = 0,
        position_tol_m: float = 1e-4,
        orientation_tol_rad: float = 1e-3,
        max_iterations: int = 60,
        max_restarts: int = 30,
        damping: float = 1e-6,
    ) -> IKResult:
        """Joint positions that put ``frame`` at ``T_base_target``, within the joint limits.

        Damped least squares on the SE(3) error in the frame (Pinocchio's log6 and its Jacobian),
        clamped to the joint limits; when a start does not converge, restart from a random
        configuration (seeded). Returns the best solution found with its residual errors; check
        ``success`` before using it.
        """
        T_target = np.asarray(T_base_target, dtype=float)
        if T_target.shape != (4, 4) or not np.all(np.isfinite(T_target)):
            raise ConfigurationError(f"T_base_target must be a finite (4, 4) pose, got shape {T_target.shape}")
        if position_tol_m <= 0 or orientation_tol_rad <= 0:
            raise ConfigurationError("IK tolerances must be positive")
        fid = self.frame_id(frame)
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        oMdes = pin.SE3(T_target[:3, :3], T_target[:3, 3])
        q = self.neutral_q() if q_seed is None else np.clip(self.check_q(q_seed, "q_seed"), self.lower, self.upper)
        model, data = self.model, self.data
        eye6 = np.eye(6)
        best: tuple[float, np.ndarray, float, float] | None = None
        iterations = 0
        for restart in range(max_restarts + 1):
            if restart:
                q = self.random_q(rng)
            for _ in range(max_iterations):
                iterations += 1
                pin.forwardKinematics(model, data, self.pin_q(q))
                oMf = pin.updateFramePlacement(model, data, fid)
                fMdes = oMf.actInv(oMdes)
                err = pin.log6(fMdes).vector  # twist (in the frame) from reached to target
                pos_err = float(np.linalg.norm(oMdes.translation - oMf.translation))
                rot_err = float(np.linalg.norm(err[3:]))
                cost = pos_err / position_tol_m + rot_err / orientation_tol_rad
                if best is None or cost < best[0]:
                    best = (cost, q.copy(), pos_err, rot_err)
                if pos_err <= position_tol_m and rot_err <= orientation_tol_rad:
                    return IKResult(q.copy(), True, pos_err, rot_err, iterations, restart)
                J = pin.computeFrameJacobian(model, data, self.pin_q(q), fid, pin.LOCAL)
                J = pin.Jlog6(fMdes.inverse()) @ J  # -d(err)/dq: err shrinks along +dq
                lam = damping + 1e-3 * float(err @ err)  # more damping far from the target
                dq = J.T @ np.linalg.solve(J @ J.T + lam * eye6, err)
                q_next = np.clip(q + dq, self.lower, self.upper)
                if np.max(np.abs(q_next - q)) < 1e-10:  # stuck on a limit or a singularity
                    break
                q = q_next
        assert best is not None
        _, q_best, pos_err, rot_err = best
        return IKResult(q_best, False, pos_err, rot_err, iterations, max_restarts)


class _BatchFK:
    """Forward kinematics of a batch of configurations in numpy: one vectorised step a joint.

    Rotations and translations are kept apart ((K, 3, 3) and (K, 3)); a revolute joint's
    placement times its rotation is ``C0 + sin(q) C1 + (1 - cos(q)) C2`` with constant
    matrices (Rodrigues), so a step costs one batched 3x3 product.
    """

    def __init__(self, model: pin.Model, joints: list):
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        self.model = model
        self.parents = [model.parents[i] for i in range(model.njoints)]
        self.steps: list[tuple] = [()]  # per joint index: (kind, C0, C1, C2 | axis, t)
        for i, j in enumerate(joints, start=1):
            M = model.jointPlacements[i]
            RM, tM = np.array(M.rotation), np.array(M.translation)
            S = np.array(data.joints[i].S).reshape(6)  # motion subspace: [linear; angular]
            kind = j.shortname()
            if kind in _REVOLUTE or kind in _UNBOUNDED:
                a = S[3:] / np.linalg.norm(S[3:])
                A = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
                self.steps.append(("R", RM, RM @ A, RM @ A @ A, tM))
            elif kind in _PRISMATIC:
                self.steps.append(("P", RM, RM @ (S[:3] / np.linalg.norm(S[:3])), None, tM))
            else:
                raise ConfigurationError(f"batch FK does not handle joint type {kind}")

    def frame(self, Q: np.ndarray, frame_id: int) -> np.ndarray:
        """World poses (K, 4, 4) of one frame; only the joints on its chain are computed."""
        f = self.model.frames[frame_id]
        chain = []
        j = f.parentJoint
        while j > 0:
            chain.append(j)
            j = self.parents[j]
        K = len(Q)
        R = np.broadcast_to(np.eye(3), (K, 3, 3))
        p = np.zeros((K, 3))
        for j in reversed(chain):
            kind, C0, C1, C2, t = self.steps[j]
            p = p + R @ t
            x = Q[:, j - 1]
            if kind == "R":
                R = R @ (C0 + np.sin(x)[:, None, None] * C1 + (1.0 - np.cos(x))[:, None, None] * C2)
            else:
                p = p + (R @ C1) * x[:, None]
                R = R @ C0
        P = f.placement
        out = np.zeros((K, 4, 4))
        out[:, :3, :3] = R @ P.rotation
        out[:, :3, 3] = p + R @ P.translation
        out[:, 3, 3] = 1.0
        return out
