"""The simulated rig: a Cyton with real-arm errors, a wrist camera at a TRUE hand-eye, a scene.

Wiring only (DESIGN.md: a simulated run is wiring done in ``tools/``): the simulator keeps the
truth (true joints, true hand-eye, the scene), the estimators get what a real rig would give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEG = math.pi / 180.0

# The T that the simulated loop picks, and `pick`'s default template: thin enough for the Cyton's
# 30 mm gripper stroke (the pipe kinds' default 20 mm radius is not), long enough to tell from a cross
TEE_RADIUS_M = 0.012
TEE_LENGTH_M = 0.16
TEE_SPEC = f"tee:radius_m={TEE_RADIUS_M},length_m={TEE_LENGTH_M},branch_length_m={TEE_LENGTH_M / 2}"


@dataclass
class SimRig:
    """A simulated arm and its truth.

    Attributes:
        robot: the NOMINAL model (what every estimator and planner uses).
        arm: the simulated arm (reports measured joints; holds ``true_q``).
        X_true: the TRUE hand-eye; ``X_nominal`` the URDF's.
        joint_offset_rad: the arm's true encoder zero errors.
    """

    robot: object
    arm: object
    X_true: np.ndarray
    X_nominal: np.ndarray
    joint_offset_rad: np.ndarray
    seed: int

    def true_flange(self) -> np.ndarray:
        return self.robot.fk(self.arm.true_q, "flange")

    def camera(self, meshes, noise=None, min_range_m: float = 0.3):
        """A simulated camera on this arm's flange, at the TRUE hand-eye."""
        from perception.sim.camera_sim import SimulatedCamera

        return SimulatedCamera(
            meshes,
            self.X_true,
            self.true_flange,
            noise=noise,
            seed=self.seed + 2,
            clock=lambda: self.arm.time_s,
            min_range_m=min_range_m,
        )


def workcell_of(scene):
    """The simulated scene's bin and table as the loop knows them (part of the cell's set-up)."""
    from planning.active import Workcell

    cfg = scene.config
    return Workcell(scene.T_base_box, cfg.box_inner_m, cfg.wall_thickness_m, scene.T_base_table, cfg.table_size_m)


def make_rig(
    seed: int = 0,
    encoder_noise_rad: float = 0.05 * DEG,
    joint_offset_sigma_rad: float = 0.1 * DEG,
    hand_eye_error: tuple[float, float] = (0.005, 2.0 * DEG),
    q0: np.ndarray | None = None,
    robot=None,
) -> SimRig:
    """A Cyton rig whose joints and hand-eye are off by the given errors (drawn from ``seed``).

    Pass ``robot`` to share one model across rigs (planners cache per model).
    """
    from robot import SimulatedArm, load_robot
    from tools.scan import perturbed_pose

    rng = np.random.default_rng([seed, 7])
    robot = robot or load_robot("cyton")
    offsets = rng.normal(0.0, joint_offset_sigma_rad, robot.nq)
    arm = SimulatedArm(robot, q0, encoder_noise_rad=encoder_noise_rad, joint_offset_rad=offsets, seed=seed + 1)
    X_nominal = robot.T_flange_camera_nominal
    X_true = perturbed_pose(X_nominal, *hand_eye_error, rng)
    return SimRig(robot, arm, X_true, X_nominal, offsets, seed)


def free_reach(robot, reach, scene_config):
    """``reach`` (IK) that also refuses configurations in collision with the box, the table or the arm."""
    from perception.sim.scene import generate_scene
    from planning.collision import CollisionChecker
    from planning.world import world_from_truth

    empty = generate_scene(scene_config.model_copy(update={"n_objects": 0}), seed=0)
    checker = CollisionChecker(robot, world_from_truth(empty.truth_dict()))

    def free(T: np.ndarray, q_seed: np.ndarray | None) -> np.ndarray | None:
        q = reach(T, q_seed)
        return q if q is not None and checker.is_valid(q) else None

    return free


def can_pick(robot, q_start: np.ndarray):
    """``accept(scene, target_index)``: the arm can pick the target in the scene's TRUE world from ``q_start``.

    For choosing demo scenes only (it reads the truth): a T pinned under other pipes, or too
    close to a wall for the wrist camera, cannot be picked by any planner.
    """
    from planning.errors import PlanningError
    from planning.grasp_planner import plan_grasp
    from planning.world import world_from_truth

    def accept(scene, target_index: int) -> bool:
        target_id = f"{scene.objects[target_index].model.name}_{target_index}"  # world_from_truth's naming
        try:
            plan_grasp(robot, world_from_truth(scene.truth_dict()), target_id, q_start=q_start)
        except PlanningError:
            return False
        return True

    return accept


def calibrate_on_board(rig: SimRig, out_dir: Path, views: int = 10, seed: int = 0, progress=print):
    """Record a checkerboard session with the rig, then calibrate the hand-eye from the recording.

    The board lies on the table (no box); the recording is written to ``out_dir`` exactly as a
    real session would be, and :func:`estimation.handeye.calibrate_hand_eye` reads it back.
    """
    from estimation.handeye import calibrate_hand_eye
    from perception.recording import RecordingMeta, RecordingWriter, read_recording
    from perception.sim.scene import SceneConfig, generate_scene
    from tools.scan import board_on_table, plan_scan_views

    rng = np.random.default_rng([seed, 11])
    board, T_base_board, meshes, top = board_on_table(generate_scene(SceneConfig(n_objects=0), seed=seed))
    camera = rig.camera(meshes)
    robot = rig.robot
    meta = RecordingMeta(
        intrinsics=camera.intrinsics,
        robot=robot.name,
        joint_names=robot.joint_names,
        T_flange_camera_nominal=rig.X_nominal,
        board=board.to_dict(),
        extra={"simulated": True, "seed": seed},
    )
    plan = plan_scan_views(robot, top, views, rng, q_start=rig.arm.read_q())
    with RecordingWriter(out_dir, meta, overwrite=True) as rec:
        for k, view in enumerate(plan):
            rig.arm.move_to(view.q, speed_scale=1.0)
            frame = camera.capture()
            rec.add(frame.depth, rig.arm.read_q(), frame.time_s, board_image=camera.capture_board(board, T_base_board))
            progress(f"  board view {k + 1}/{len(plan)}")
    return calibrate_hand_eye(read_recording(out_dir), robot)


# ----------------------------------------------------------------------------- saved calibrations


@dataclass(frozen=True)
class Calibration:
    """A hand-eye the loop can use: the estimate, its covariance and where it came from.

    Attributes:
        T_flange_camera: (4, 4) the hand-eye.
        cov: (6, 6) its covariance (GTSAM tangent order), or None when the file has none.
        source: ``"board"`` (calibrated now), ``"cache"`` (this rig's earlier run) or ``"file"``.
        path: the file it was read from or written to.
        summary: the rest of the file (views' residuals, mode, ...), as written.
        joint_offset_rad: (n,) the encoders' zero offsets estimated with the hand-eye (reading minus
            true angle), or None when the calibration did not estimate them.
    """

    T_flange_camera: np.ndarray
    cov: np.ndarray | None
    source: str
    path: Path | None
    summary: dict
    joint_offset_rad: np.ndarray | None = None

    def check_joints(self, robot) -> Calibration:
        """This calibration, or a ToolError when its joint offsets are not one per joint of ``robot``."""
        from tools.errors import ToolError

        if self.joint_offset_rad is not None and self.joint_offset_rad.shape != (robot.nq,):
            raise ToolError(
                f"calibration {self.path}: joint_offsets_deg holds {self.joint_offset_rad.size} values, "
                f"the {robot.name} has {robot.nq} joints"
            )
        return self

    def corrected(self, arm, robot):
        """``arm`` and ``robot`` as the loop should use them: through the calibrated offsets if any.

        The hand-eye was estimated together with the offsets, so it holds for readings corrected by
        them; the robot's limits narrow so that the corrected commands stay within the driver's.
        """
        from robot import OffsetCorrectedArm, limits_within_offsets

        if self.joint_offset_rad is None:
            return arm, robot
        return OffsetCorrectedArm(arm, self.joint_offset_rad), limits_within_offsets(robot, self.joint_offset_rad)


def load_calibration(path: Path, source: str = "file") -> Calibration:
    """Read a hand-eye JSON as ``activepick calibrate --json`` writes it.

    Raises:
        ToolError: when the file is not JSON, has no ``T_flange_camera``, or holds a matrix that is
            not a finite rigid transform, or a ``cov`` that is not a (6, 6) symmetric matrix.
    """
    import json

    from tools.errors import ToolError

    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ToolError(f"calibration {path}: not JSON ({e})") from e
    if not isinstance(d, dict) or "T_flange_camera" not in d:
        raise ToolError(f"calibration {path}: no 'T_flange_camera' (write one with `activepick calibrate --json`)")
    from perception.poses import is_rigid

    T = _numbers(d["T_flange_camera"])
    if not is_rigid(T):
        got = d["T_flange_camera"]
        raise ToolError(f"calibration {path}: T_flange_camera must be a 4x4 rigid transform, got {got}")
    cov = d.get("cov")
    if cov is not None:
        cov = _numbers(cov)
        if cov.shape != (6, 6) or not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T, atol=1e-12):
            raise ToolError(f"calibration {path}: cov must be a symmetric 6x6 matrix, got shape {cov.shape}")
    offsets = d.get("joint_offsets_deg")
    if offsets is not None:
        offsets = np.radians(_numbers(offsets))
        if offsets.ndim != 1 or not np.all(np.isfinite(offsets)):
            raise ToolError(
                f"calibration {path}: joint_offsets_deg must be a list of finite numbers, got {d['joint_offsets_deg']}"
            )
    rest = {k: v for k, v in d.items() if k not in ("T_flange_camera", "cov")}
    return Calibration(T, cov, source, path, rest, offsets)


def _numbers(value) -> np.ndarray:
    """``value`` as a float array; NaN (refused by the checks after) when it is not numbers."""
    try:
        return np.asarray(value, float)
    except (TypeError, ValueError):
        return np.full(1, np.nan)


def code_digest() -> str:
    """A hash of the project's source: every package a simulated calibration runs through."""
    import hashlib

    from perception.files import source_digest

    root = Path(__file__).resolve().parents[1]
    parts = (source_digest(root / name) for name in ("robot", "perception", "estimation", "tools"))
    return hashlib.sha256("".join(parts).encode()).hexdigest()


def calibration_cache_dir() -> Path:
    """``$ACTIVEPICK_CACHE/calibration`` or ``~/.cache/activepick/calibration``."""
    import os

    root = os.environ.get("ACTIVEPICK_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "activepick") / "calibration"


def rig_calibration(
    rig: SimRig,
    recording_dir: Path,
    cache_dir: Path | None,
    views: int = 10,
    seed: int = 0,
    reuse: bool = True,
    progress=print,
) -> Calibration:
    """This rig's board calibration: read from ``cache_dir`` when an earlier run saved it, else made.

    The simulated rig's hand-eye and joint errors are drawn from its seed, so the cache is keyed
    by the robot, the rig's seed, the board views and their seed, and the code that simulates
    and calibrates (:func:`code_digest`); a real rig would key it by the camera's mounting instead.
    ``cache_dir`` None: always calibrate, save nothing; ``reuse`` False: calibrate and overwrite
    the saved one.
    """
    import json

    key = f"sim-{rig.robot.name}-seed{rig.seed}-views{views}-calib{seed}-{code_digest()[:12]}.json"
    path = None if cache_dir is None else Path(cache_dir) / key
    if reuse and path is not None:
        try:
            return load_calibration(path, source="cache")
        except FileNotFoundError:
            pass
    res = calibrate_on_board(rig, recording_dir, views=views, seed=seed, progress=progress)
    summary = {"recording": str(recording_dir), **res.to_dict()}
    if path is not None:
        from perception.files import remove_other_versions, write_text_atomic

        write_text_atomic(path, json.dumps(summary, indent=2) + "\n")
        remove_other_versions(path)
    rest = {k: v for k, v in summary.items() if k not in ("T_flange_camera", "cov")}
    return Calibration(res.T_flange_camera, res.cov, "board", path, rest, res.joint_offsets)
