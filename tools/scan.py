"""``activepick scan --sim``: drive a simulated Cyton through views around a box and record depth frames.

Wiring only: a generated scene (perception), a simulated arm with encoder noise and joint
offsets (robot), a simulated camera that renders from the arm's TRUE flange pose through a TRUE
hand-eye transform perturbed from the nominal one, optionally a checkerboard and an external
tracker. The recording holds what a real session would; the truth goes to ``truth.json``.

With ``--board`` the session is a calibration session: the box is replaced by a checkerboard
lying on the table where the box stood, and the views look at the board.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from perception.sim.noise import NoiseConfig
from perception.sim.scene import SceneConfig
from perception.sim.tracker import TrackerConfig
from tools.argtypes import (
    OrderedPair,
    add_radius_range,
    non_negative,
    non_negative_number,
    positive,
    positive_number,
    radius_range_setting,
    rng_seed,
)
from tools.errors import ToolError, validation_summary

DEG = math.pi / 180.0


class ScanConfig(BaseModel):
    """Everything a simulated scan session is built from (written into the recording's meta)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    views: int = Field(8, ge=1)
    distance_m: tuple[float, float] = (0.40, 0.55)
    """Camera-to-target distance range. The Cyton cannot hold the camera 0.5 m or more from the box
    while looking at it from most sides, hence closer than the Xtion's nominal 0.5 m minimum."""
    min_range_m: float = Field(0.3, gt=0)
    """Simulated sensor's minimum range."""
    board: bool = False
    tracker: bool = False
    camera: Literal["xtion", "kinect", "d405"] = "xtion"
    scene: SceneConfig = SceneConfig()
    noise: NoiseConfig = NoiseConfig()
    tracker_noise: TrackerConfig = TrackerConfig()
    encoder_noise_rad: float = Field(0.05 * DEG, ge=0)
    joint_offset_sigma_rad: float = Field(0.1 * DEG, ge=0)
    """Standard deviation of the per-joint zero offsets (drawn once from the seed)."""
    handeye_error_m: float = Field(0.005, ge=0)
    handeye_error_rad: float = Field(2.0 * DEG, ge=0)
    """True minus nominal hand-eye: exactly this far and this much, in random directions."""

    @field_validator("distance_m")
    @classmethod
    def _distance(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0 < v[0] <= v[1]:
            raise ValueError(f"distance_m needs 0 < min <= max, got {v}")
        return v


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim", action="store_true", help="simulate arm, camera and scene (required for now)")
    parser.add_argument("--views", type=positive, default=8, help="number of views (frames)")
    parser.add_argument("--out", type=Path, required=True, help="recording folder to write")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing recording in --out")
    parser.add_argument("--board", action="store_true", help="calibration session: a checkerboard instead of the box")
    parser.add_argument(
        "--tracker", action="store_true", help="record external-tracker poses of flange and board markers"
    )
    parser.add_argument("--seed", type=rng_seed, default=0, help="seed of every random choice")
    parser.add_argument("--objects", type=non_negative, default=5, help="pipes in the box")
    add_radius_range(parser)
    parser.add_argument("--camera", default="xtion", help="intrinsics preset: xtion, kinect, d405")
    parser.add_argument("--noise", default="blensor", choices=("none", "blensor", "nguyen"), help="depth-noise model")
    for option, default, what in (  # sizes of the simulated errors: 0 is none
        ("--sigma-px", 0.1, "blensor disparity noise, px (paper: 0.1/0.16/0.19)"),
        ("--global-px", 0.0, "blensor smooth global disparity noise, px"),
        ("--encoder-noise-deg", 0.05, "encoder noise std per reading, deg"),
        ("--joint-offset-deg", 0.1, "std of the per-joint zero offsets, deg"),
        ("--handeye-error-mm", 5.0, "true minus nominal hand-eye, mm"),
        ("--handeye-error-deg", 2.0, "true minus nominal hand-eye, deg"),
    ):
        parser.add_argument(option, type=non_negative_number, default=default, help=what)
    parser.add_argument(
        "--distance",
        type=positive_number,
        nargs=2,
        default=(0.40, 0.55),
        action=OrderedPair,
        metavar=("MIN", "MAX"),
        help="camera-to-target distance range, m",
    )


def build_config(args: argparse.Namespace) -> ScanConfig:
    """The session's configuration from the command line; bad values are a :class:`ToolError`."""
    if not args.sim:
        raise ToolError("only simulated scans exist so far: pass --sim")
    try:
        return ScanConfig(
            views=args.views,
            distance_m=tuple(args.distance),
            board=args.board,
            tracker=args.tracker,
            camera=args.camera,
            scene=SceneConfig(
                n_objects=0 if args.board else args.objects,
                **radius_range_setting(args),
            ),
            noise=NoiseConfig(model=args.noise, sigma_px=args.sigma_px, global_px=args.global_px),
            encoder_noise_rad=args.encoder_noise_deg * DEG,
            joint_offset_sigma_rad=args.joint_offset_deg * DEG,
            handeye_error_m=args.handeye_error_mm * 1e-3,
            handeye_error_rad=args.handeye_error_deg * DEG,
        )
    except ValidationError as e:
        raise ToolError(f"bad scan settings: {validation_summary(e)}") from None


def perturbed_pose(T: np.ndarray, trans_m: float, rot_rad: float, rng: np.random.Generator) -> np.ndarray:
    """``T`` moved by exactly ``trans_m`` and turned by exactly ``rot_rad``, in random directions (in T's frame)."""
    from scipy.spatial.transform import Rotation

    a = rng.normal(size=3)
    t = rng.normal(size=3)
    D = np.eye(4)
    D[:3, :3] = Rotation.from_rotvec(rot_rad * a / np.linalg.norm(a)).as_matrix()
    D[:3, 3] = trans_m * t / np.linalg.norm(t)
    return T @ D


def ik_reach(
    robot,
    frame: str = "camera_optical",
    position_tol_m: float = 2e-3,
    orientation_tol_rad: float = 1.0 * DEG,
    max_restarts: int = 20,
    seed: int = 0,
):
    """A ``reach(T_base_frame, q_seed) -> q | None`` callable for :func:`perception.views.select_views`.

    IK on ``frame`` of the NOMINAL model; a view counts as reachable when IK succeeds within the
    tolerances and the solution is within the joint limits.
    """

    def reach(T: np.ndarray, q_seed: np.ndarray | None) -> np.ndarray | None:
        res = robot.ik(
            T,
            frame,
            q_seed=q_seed,
            seed=seed,
            position_tol_m=position_tol_m,
            orientation_tol_rad=orientation_tol_rad,
            max_restarts=max_restarts,
        )
        return res.q if res.success and robot.within_limits(res.q) else None

    return reach


def plan_scan_views(
    robot,
    target: np.ndarray,
    n: int,
    rng: np.random.Generator,
    distance_m: tuple[float, float] = (0.40, 0.55),
    candidates: int | None = None,
    q_start: np.ndarray | None = None,
):
    """``n`` reachable, diverse views of ``target`` for ``robot``'s camera, in a short visiting order.

    Candidates come from :func:`perception.views.sample_view_poses` on the side of the target
    facing the arm (azimuth 110-250 degrees, elevation 45-88 degrees, roll +-90 degrees), then
    :func:`perception.views.select_views` with IK on ``camera_optical``; the chosen views are
    visited nearest-first in joint space from ``q_start``.
    """
    from perception.views import sample_view_poses, select_views

    q0 = robot.neutral_q() if q_start is None else q_start
    C = sample_view_poses(
        target,
        candidates or max(48, 8 * n),
        rng,
        distance_m=distance_m,
        elevation_rad=(45 * DEG, 88 * DEG),
        azimuth_rad=(110 * DEG, 250 * DEG),
        roll_rad=(-90 * DEG, 90 * DEG),
    )
    views = select_views(C, ik_reach(robot, seed=int(rng.integers(2**31))), n, q_start=q0)
    ordered, q, left = [], q0, list(views)
    while left:
        k = int(np.argmin([np.max(np.abs(v.q - q)) for v in left]))
        ordered.append(left.pop(k))
        q = ordered[-1].q
    return ordered


def board_on_table(scene, yaw_rad: float = 0.0, thickness_m: float = 0.003):
    """A 6 x 9 checkerboard (25 mm squares) face up at the centre of the scene's table, turned by ``yaw_rad``.

    Returns:
        The board, its pose ``T_base_board`` (its z into the table), the meshes to render (the
        table and the board) and the board's top centre in the base frame.
    """
    from perception.board import Checkerboard
    from perception.sim.scene import LABEL_FIRST_OBJECT, NamedMesh

    board = Checkerboard(rows=6, cols=9, square_m=0.025)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    T_base_board = np.eye(4)
    T_base_board[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])
    centre_board = np.array([board.cols * board.square_m / 2, board.rows * board.square_m / 2, 0.0])
    top = scene.T_base_table[:3, 3] + np.array([0, 0, thickness_m])
    T_base_board[:3, 3] = top - T_base_board[:3, :3] @ centre_board
    v, t = board.mesh(thickness_m)
    meshes = [m for m in scene.meshes() if m.name == "table"]
    meshes.append(NamedMesh("board", LABEL_FIRST_OBJECT, v @ T_base_board[:3, :3].T + T_base_board[:3, 3], t))
    return board, T_base_board, meshes, top


@contextlib.contextmanager
def _ctrl_c_deferred(flag: list):
    """Ctrl-C appends to ``flag`` instead of raising, so that the scan ends after the view in hand
    and the frames taken stay whole, with their truth."""
    previous = signal.signal(signal.SIGINT, lambda *_: flag.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run(args: argparse.Namespace) -> int:
    cfg = build_config(args)
    from tqdm import tqdm

    from estimation.kinematics import hand_eye_at_encoder_zero
    from perception.camera import Intrinsics
    from perception.recording import RecordingMeta, RecordingWriter, write_truth_image
    from perception.sim.camera_sim import SimulatedCamera
    from perception.sim.scene import generate_scene
    from perception.sim.tracker import SimulatedTracker
    from robot import SimulatedArm, load_robot

    rng = np.random.default_rng(args.seed)
    robot = load_robot("cyton")
    intr = Intrinsics.preset(cfg.camera)

    offsets = rng.normal(0.0, cfg.joint_offset_sigma_rad, robot.nq)
    arm = SimulatedArm(robot, encoder_noise_rad=cfg.encoder_noise_rad, joint_offset_rad=offsets, seed=args.seed + 1)
    X_nominal = robot.T_flange_camera_nominal
    X_true = perturbed_pose(X_nominal, cfg.handeye_error_m, cfg.handeye_error_rad, rng)

    with tqdm(total=cfg.scene.n_objects, desc="pipes", unit="pipe", leave=False) as bar:
        scene = generate_scene(cfg.scene, seed=args.seed, progress=lambda done, _: bar.update(done - bar.n))
    board = T_base_board = None
    if cfg.board:
        board, T_base_board, meshes, top = board_on_table(scene, rng.uniform(-20, 20) * DEG)
        target = top
    else:
        meshes = scene.meshes()
        target = scene.box_center_base

    camera = SimulatedCamera(
        meshes,
        X_true,
        lambda: robot.fk(arm.true_q, "flange"),
        intrinsics=intr,
        noise=cfg.noise,
        seed=args.seed + 2,
        clock=lambda: arm.time_s,
        min_range_m=cfg.min_range_m,
    )
    tracker = None
    if cfg.tracker:
        tracker = SimulatedTracker(
            perturbed_pose(np.eye(4), 2.0, 1.0, rng),  # the tracker a couple of metres away
            perturbed_pose(np.eye(4), 0.06, 1.0, rng),  # marker body on the flange
            T_base_board,
            None if board is None else perturbed_pose(np.eye(4), 0.05, 1.0, rng),
            config=cfg.tracker_noise,
            seed=args.seed + 3,
        )

    t0 = time.perf_counter()
    views = plan_scan_views(robot, target, cfg.views, rng, distance_m=cfg.distance_m)
    plan_s = time.perf_counter() - t0
    meta = RecordingMeta(
        intrinsics=intr,
        robot=robot.name,
        joint_names=robot.joint_names,
        T_flange_camera_nominal=X_nominal,
        board=None if board is None else board.to_dict(),
        extra={"simulated": True, "seed": args.seed, "scan_config": cfg.model_dump(mode="json")},
    )
    truth_frames = []
    valid = []
    t0 = time.perf_counter()
    interrupted: list[bool] = []
    with _ctrl_c_deferred(interrupted), RecordingWriter(args.out, meta, overwrite=args.overwrite) as rec:
        for view in tqdm(views, desc="scan", unit="view"):
            if interrupted:
                break
            arm.move_to(view.q, speed_scale=0.5)
            frame = camera.capture()
            q_measured = arm.read_q()
            T_base_flange = robot.fk(arm.true_q, "flange")
            board_img = camera.capture_board(board, T_base_board) if board is not None else None
            sample = tracker.measure(frame.time_s, T_base_flange) if tracker is not None else None
            index = rec.add(frame.depth, q_measured, frame.time_s, board_image=board_img, tracker=sample)
            valid.append(float((frame.depth > 0).mean()))
            truth_frames.append(
                {
                    "labels": write_truth_image(args.out, "labels", index, camera.last_truth.render.labels),
                    "q_true": arm.true_q.copy(),
                    "q_commanded": view.q,
                    "T_base_flange": T_base_flange,
                    "T_base_camera": camera.last_truth.T_base_camera,
                }
            )
        rec.write_truth(
            {
                "seed": args.seed,
                "T_flange_camera": X_true,
                # what a calibration from the joint readings can determine (the wrist roll's zero
                # offset is indistinguishable from a turn of the hand-eye): compare estimates to this
                "T_flange_camera_encoder_zero": hand_eye_at_encoder_zero(robot, X_true, offsets),
                "T_flange_camera_nominal": X_nominal,
                "joint_offset_rad": offsets,
                "encoder_noise_rad": cfg.encoder_noise_rad,
                "frames": truth_frames,
                "labels": {str(m.label): m.name for m in meshes},
                "scene": None if cfg.board else scene.truth_dict(),
                "board": None if board is None else {**board.to_dict(), "T_base_board": T_base_board},
                "tracker": None if tracker is None else tracker.truth_dict(),
            }
        )
    arm.close()
    print(
        f"wrote {len(valid)} frames to {args.out}: {100 * np.mean(valid):.0f}% of pixels with depth, "
        f"{arm.time_s:.1f} s of simulated motion; views planned in {plan_s:.1f} s, "
        f"captured in {time.perf_counter() - t0:.1f} s"
    )
    if interrupted:
        print(
            f"activepick scan: interrupted: {args.out} holds the first {len(valid)} of {len(views)} views, "
            "with their truth",
            file=sys.stderr,
        )
        return 1
    empty = [k for k, v in enumerate(valid) if v == 0]
    if empty:
        print(
            f"activepick scan: {len(empty)} of {len(valid)} frames have no depth at all (frames {empty}): the "
            "camera saw nothing within its range; check --distance, --camera and the simulated errors",
            file=sys.stderr,
        )
    return 1 if len(empty) == len(valid) else 0
