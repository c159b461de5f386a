"""Simulated sessions for the estimation layer: a Cyton, a wrist camera, a checkerboard or a box of pipes.

Wiring only (tools/ joins the layers): views are drawn from random joint configurations whose camera
looks at the target, the simulated arm reports noisy and offset encoder readings, the simulated
camera renders from the TRUE flange pose (of a perturbed TRUE arm, :class:`KinematicErrors`)
through the TRUE hand-eye, and the truth is returned apart for the evaluation. :class:`FaultyScans`
injects a wrong scan registration for the robustness benchmark.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from estimation.factors import project
from estimation.poses import inv, rotation_angle
from tools.scan import perturbed_pose

DEG = np.pi / 180.0


class KinematicErrors(BaseModel):
    """How the simulated arm's forward kinematics err: what a real arm's model gets wrong.

    Systematic, drawn once a session: per-joint zero offsets (the encoder reads true + offset) and
    the geometry of the TRUE arm (every joint origin and the flange moved and tilted from the
    URDF's numbers, as a real arm's links are: a kinematic calibration of a real Gamma 1500 found
    origin offsets of millimetres). Random, a reading: encoder noise. The estimators only ever see
    the nominal model and the readings.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    joint_offset_sigma_rad: float = Field(0.06 * DEG, ge=0, description="std of each joint's zero offset, rad")
    encoder_noise_rad: float = Field(0.05 * DEG, ge=0, description="std of the noise on each reading, rad")
    link_trans_sigma_m: float = Field(
        0.0004, ge=0, description="std (per axis) of each joint origin's and the flange's displacement, m"
    )
    link_rot_sigma_rad: float = Field(
        0.03 * DEG, ge=0, description="std (per axis) of each joint origin's and the flange's tilt, rad"
    )


def perturbed_robot(robot, trans_sigma_m: float, rot_sigma_rad: float, rng: np.random.Generator):
    """A copy of ``robot`` whose joint placements and flange frame are moved and tilted at random.

    The simulator's TRUE arm: the camera renders from its ``flange`` frame (only that frame and the
    joints are perturbed), the estimators never see it.
    """
    import pinocchio as pin

    from estimation.poses import exp_se3

    model = pin.Model(robot.model)
    D = [exp_se3(np.r_[rng.normal(0, rot_sigma_rad, 3), rng.normal(0, trans_sigma_m, 3)]) for _ in range(model.njoints)]
    for j in range(1, model.njoints):
        model.jointPlacements[j] = pin.SE3(model.jointPlacements[j].homogeneous @ D[j])
    fid = robot.frame_id("flange")
    flange = model.frames[fid]
    flange.placement = pin.SE3(flange.placement.homogeneous @ D[0])
    model.frames[fid] = flange
    return robot.with_model(model, f"{robot.name} (perturbed)")


def view_configurations(
    robot,
    T_flange_camera: np.ndarray,
    target_base: np.ndarray,
    n: int,
    rng: np.random.Generator,
    distance_m: tuple[float, float] = (0.25, 0.45),
    max_off_axis_rad: float = 8 * DEG,
    accept=None,
    n_samples: int = 60000,
) -> np.ndarray:
    """``n`` joint configurations whose camera looks at ``target_base``, as different in rotation as possible.

    Random configurations (vectorised FK), kept when the target is within ``max_off_axis_rad`` of the
    optical axis at a distance in ``distance_m`` and ``accept(T_base_camera (K,4,4)) -> bool mask``
    holds; then farthest-point selection on the camera rotations.
    """
    Q = robot.random_q(rng, n_samples)
    T_cam = robot.fk_batch(Q, "flange") @ T_flange_camera
    d = target_base - T_cam[:, :3, 3]
    dist = np.linalg.norm(d, axis=1)
    cos = np.einsum("ij,ij->i", d, T_cam[:, :3, 2]) / dist
    ok = (dist >= distance_m[0]) & (dist <= distance_m[1]) & (cos >= np.cos(max_off_axis_rad))
    ok &= T_cam[:, 2, 3] > target_base[2] + 0.1  # camera above the target, not through the table
    if accept is not None:
        ok[ok] &= accept(T_cam[ok])
    Q, T_cam = Q[ok], T_cam[ok]
    if len(Q) < n:
        raise RuntimeError(f"only {len(Q)} of {n_samples} random configurations see the target; need {n}")
    chosen = [int(rng.integers(len(Q)))]
    dmin = rotation_angle(np.swapaxes(T_cam[:, :3, :3], 1, 2) @ T_cam[chosen[0], :3, :3])
    for _ in range(n - 1):
        k = int(np.argmax(dmin))
        chosen.append(k)
        dmin = np.minimum(dmin, rotation_angle(np.swapaxes(T_cam[:, :3, :3], 1, 2) @ T_cam[k, :3, :3]))
    return Q[chosen]


@dataclass(frozen=True)
class BoardSession:
    """A simulated board calibration: measured joints, detected corners, and the truth."""

    Q_measured: np.ndarray
    Q_true: np.ndarray
    corners_uv: tuple[np.ndarray, ...]
    points_board: np.ndarray
    intrinsics: tuple[float, float, float, float]
    T_base_board: np.ndarray
    T_flange_camera_true: np.ndarray
    T_flange_camera_nominal: np.ndarray


def board_session(
    robot,
    n_views: int = 15,
    encoder_noise_rad: float = 0.1 * DEG,
    joint_offset_rad: np.ndarray | None = None,
    corner_sigma_px: float = 0.2,
    hand_eye_error: tuple[float, float] = (0.005, 2 * DEG),
    seed: int = 0,
    rendered: bool = True,
    image_noise: float = 2.0,
) -> BoardSession:
    """Views of a checkerboard on the table.

    With ``rendered`` the board's image is rendered from the TRUE camera pose (anti-aliased, Gaussian
    image noise ``image_noise`` grey levels) and its corners detected by OpenCV (sub-pixel); views
    where detection fails are dropped. Otherwise the corners are projected and ``corner_sigma_px``
    of Gaussian noise added.
    """
    from perception.board import Checkerboard, find_corners
    from perception.camera import Intrinsics
    from perception.sim.board import render_board_image
    from robot import SimulatedArm

    rng = np.random.default_rng(seed)
    intr = Intrinsics.preset("xtion")
    K = (intr.fx, intr.fy, intr.cx, intr.cy)
    X_nom = robot.T_flange_camera_nominal
    X_true = perturbed_pose(X_nom, *hand_eye_error, rng)
    cb = Checkerboard(rows=6, cols=9, square_m=0.02)
    pts = cb.object_points()
    T_base_board = np.diag([1.0, -1.0, -1.0, 1.0])  # lying on the table, its z into the table
    T_base_board[:3, 3] = [0.30 - pts[:, 0].mean(), pts[:, 1].mean(), -0.10]
    centre = T_base_board[:3, :3] @ pts.mean(0) + T_base_board[:3, 3]

    def in_image(T_cam: np.ndarray) -> np.ndarray:
        P = np.einsum("kij,nj->kni", inv(T_cam)[:, :3, :3], pts @ T_base_board[:3, :3].T + T_base_board[:3, 3])
        P += inv(T_cam)[:, None, :3, 3]
        z = P[..., 2]
        u = K[0] * P[..., 0] / z + K[2]
        v = K[1] * P[..., 1] / z + K[3]
        m = 15
        inside = (z > 0.1) & (u > m) & (u < intr.width - m) & (v > m) & (v < intr.height - m)
        # board seen at most 60 degrees off its normal (detection fails beyond)
        view = T_cam[:, :3, 2] @ T_base_board[:3, 2]  # board z points away from a camera facing it
        return inside.all(axis=1) & (view > np.cos(60 * DEG))

    Q_cmd = view_configurations(
        robot, X_true, centre, n_views + 5 * rendered, rng, accept=in_image, max_off_axis_rad=25 * DEG
    )
    arm = SimulatedArm(robot, encoder_noise_rad=encoder_noise_rad, joint_offset_rad=joint_offset_rad, seed=seed + 1)
    Q_meas, Q_true, uvs = [], [], []
    for q in Q_cmd:
        if len(uvs) == n_views:
            break
        arm.move_to(q, speed_scale=1.0)
        T_cam = robot.fk(arm.true_q, "flange") @ X_true
        if rendered:
            img = render_board_image(cb, intr, inv(T_cam) @ T_base_board, noise_sigma=image_noise, rng=rng)
            uv = find_corners(img, cb)
            if uv is None:
                continue
        else:
            uv = project(inv(T_cam) @ T_base_board, pts, K) + rng.normal(0, corner_sigma_px, (len(pts), 2))
        uvs.append(uv)
        Q_meas.append(arm.read_q())
        Q_true.append(arm.true_q.copy())
    arm.close()
    if len(uvs) < n_views:
        raise RuntimeError(f"the board was detected in {len(uvs)} views, fewer than the {n_views} asked for")
    return BoardSession(np.array(Q_meas), np.array(Q_true), tuple(uvs), pts, K, T_base_board, X_true, X_nom)


class FaultyScans:
    """A :class:`estimation.icp.ScanSet` whose registration of one pair comes out wrong by ``T_err``.

    Fault injection for the robustness benchmark and tests: pass it as ``align_scans(scans=...)``.
    The edge ``(i, j)`` (``T_ci_cj``, view j registered onto view i) is multiplied by ``T_err``
    every time it is registered; everything else is the wrapped scan set's.
    """

    def __init__(self, scans, pair: tuple[int, int], T_err: np.ndarray):
        self._scans = scans
        self.pair = (int(pair[0]), int(pair[1]))
        self.T_err = np.asarray(T_err, dtype=np.float64)

    def __getattr__(self, name: str):
        return getattr(self._scans, name)

    def __len__(self) -> int:
        return len(self._scans)

    def register(self, source: int, target: int, T_target_source_init: np.ndarray):
        r = self._scans.register(source, target, T_target_source_init)
        if (target, source) != self.pair:
            return r
        return replace(r, T_target_source=r.T_target_source @ self.T_err)


@dataclass(frozen=True)
class ScanSession:
    """A simulated multi-view scan of a box of pipes: clouds, measured joints, truth, the scene."""

    clouds_camera: tuple[np.ndarray, ...]
    Q_measured: np.ndarray
    Q_true: np.ndarray
    T_base_flange_true: np.ndarray  # (K, 4, 4) the TRUE arm's flange poses
    T_base_camera_true: tuple[np.ndarray, ...]
    T_flange_camera_true: np.ndarray
    T_flange_camera_nominal: np.ndarray
    joint_offset_rad: np.ndarray  # the systematic zero offsets drawn (reading minus truth)
    scene: object  # perception.sim.scene.Scene
    intrinsics: tuple[float, float, float, float, int, int]  # fx, fy, cx, cy, width, height


def scan_session(
    robot,
    n_views: int = 5,
    errors: KinematicErrors | None = None,
    sigma_px: float = 0.1,
    hand_eye_error: tuple[float, float] = (0.005, 2 * DEG),
    distance_m: tuple[float, float] = (0.35, 0.5),
    seed: int = 0,
) -> ScanSession:
    """Depth views of a box of pipes from above, Blensor noise at ``sigma_px``, kinematic ``errors``.

    The views are chosen, and the joints commanded and read, with the nominal ``robot``; the
    camera renders from the flange of a perturbed TRUE arm (:func:`perturbed_robot`).
    """
    from perception.depth import depth_to_cloud
    from perception.sim.camera_sim import SimulatedCamera
    from perception.sim.noise import NoiseConfig
    from perception.sim.scene import generate_scene
    from robot import SimulatedArm

    errors = errors or KinematicErrors()
    rng = np.random.default_rng(seed)
    scene = generate_scene(seed=seed)
    X_nom = robot.T_flange_camera_nominal
    X_true = perturbed_pose(X_nom, *hand_eye_error, rng)
    centre = np.asarray(scene.box_center_base, dtype=np.float64).copy()
    Q_cmd = view_configurations(robot, X_true, centre, n_views, rng, distance_m=distance_m, max_off_axis_rad=5 * DEG)
    # drawn from their own stream: the same seed gives the same views whatever the error sizes
    err_rng = np.random.default_rng([seed, 7])
    offsets = err_rng.normal(0, errors.joint_offset_sigma_rad, robot.nq)
    true_arm = perturbed_robot(robot, errors.link_trans_sigma_m, errors.link_rot_sigma_rad, err_rng)
    arm = SimulatedArm(robot, encoder_noise_rad=errors.encoder_noise_rad, joint_offset_rad=offsets, seed=seed + 1)
    cam = SimulatedCamera(
        scene, X_true, lambda: true_arm.fk(arm.true_q, "flange"), noise=NoiseConfig(sigma_px=sigma_px), seed=seed + 2
    )
    clouds, Q_meas, Q_true, T_true = [], [], [], []
    for q in Q_cmd:
        arm.move_to(q, speed_scale=1.0)
        frame = cam.capture()
        clouds.append(depth_to_cloud(frame.depth, frame.intrinsics))
        Q_meas.append(arm.read_q())
        Q_true.append(arm.true_q.copy())
        T_true.append(cam.last_truth.T_base_camera)
    arm.close()
    i = cam.intrinsics
    K = (i.fx, i.fy, i.cx, i.cy, i.width, i.height)
    Q_true = np.array(Q_true)
    return ScanSession(
        tuple(clouds),
        np.array(Q_meas),
        Q_true,
        true_arm.fk_batch(Q_true, "flange"),
        tuple(T_true),
        X_true,
        X_nom,
        offsets,
        scene,
        K,
    )
