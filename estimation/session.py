"""From a recording on disk to the estimation's inputs: flange poses, board corners, tracker poses, clouds.

A recording (``perception.recording``) holds the measured joints of each frame, its depth image, and
when present a board image and a tracker sample. This module turns them into arrays once; the
algorithms (:mod:`estimation.handeye`, :mod:`estimation.align`) never touch files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimation.errors import InputError
from estimation.kinematics import flange_poses
from estimation.poses import inv


@dataclass(frozen=True)
class SessionData:
    """What the estimators need from one recording.

    Attributes:
        T_base_flange: (K, 4, 4) FK of the measured joints, each in its own base placement's frame.
        cov_flange: (K, 6, 6) their covariances (GTSAM tangent order).
        placement: (K,) index of the base placement of each frame (0 = the first).
        T_base_placement: placements 1.. in the first placement's frame (``T_base0_basek``).
        T_flange_camera_nominal: the recording's nominal hand-eye (else the robot's).
        intrinsics: (fx, fy, cx, cy).
        board_points: (M, 3) inner corners in the board frame, or None without a board.
        corners_uv: per frame detected corners (None: board not found or no image).
        T_tracker_marker, T_tracker_board: per frame tracked marker poses (None: no sample).
        depth: per frame (H, W) float32 depth images (loaded only when asked for).
    """

    T_base_flange: np.ndarray
    cov_flange: np.ndarray
    placement: np.ndarray
    T_base_placement: tuple[np.ndarray, ...]
    T_flange_camera_nominal: np.ndarray
    intrinsics: tuple[float, float, float, float]
    image_size: tuple[int, int]  # width, height
    board_points: np.ndarray | None
    corners_uv: tuple[np.ndarray | None, ...]
    T_tracker_marker: tuple[np.ndarray | None, ...]
    T_tracker_board: tuple[np.ndarray | None, ...]
    clouds_camera: tuple[np.ndarray, ...]
    q_measured: np.ndarray | None = None  # (K, n) the joint readings behind T_base_flange
    flange_frame: str = "flange"

    def joint_model(self, robot, enabled: bool) -> dict:
        """``joint_readings``/``kinematics`` arguments that make the graph estimate the joint offsets
        (empty when not ``enabled``, or when the flange is not the robot's ``flange`` frame, which
        the offsets' factor works on)."""
        if not enabled or self.q_measured is None or self.flange_frame != "flange":
            return {}
        return {"joint_readings": self.q_measured, "kinematics": robot}

    @property
    def has_board(self) -> bool:
        return self.board_points is not None and any(c is not None for c in self.corners_uv)

    @property
    def has_tracker(self) -> bool:
        return any(t is not None for t in self.T_tracker_marker)


def _placements(T_world_base: np.ndarray, tol_m: float = 1e-6) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """Group frames by base pose (a new placement whenever it changes)."""
    placement = np.zeros(len(T_world_base), dtype=int)
    poses = [T_world_base[0]]
    for i in range(1, len(T_world_base)):
        if np.abs(T_world_base[i] - poses[-1]).max() > tol_m:
            poses.append(T_world_base[i])
        placement[i] = len(poses) - 1
    ref = inv(poses[0])
    return placement, tuple(ref @ T for T in poses[1:])


def load_session(
    recording,
    robot,
    sigma_q_rad: float,
    board: bool = True,
    clouds: bool = False,
    joint_offset_rad: np.ndarray | None = None,
) -> SessionData:
    """Read a recording's frames into :class:`SessionData`.

    Args:
        recording: a ``perception.recording.Recording``.
        robot: the ``robot.load_robot`` model the recording was made with.
        sigma_q_rad: joint-encoder noise for the FK covariances.
        board: detect the board's corners in the board images (when the recording has a board).
        clouds: back-project the depth images into camera-frame clouds.
        joint_offset_rad: (n,) calibrated encoder zero offsets (reading minus true angle), taken
            off every reading before forward kinematics.

    Raises:
        InputError: the recording has no frames, its robot's joints do not match, or the offsets
            are not one finite value per joint.
    """
    from perception.depth import depth_to_cloud

    frames = recording.frames
    if len(frames) == 0:
        raise InputError(f"recording {recording.root} has no frames")
    meta = recording.meta
    if tuple(meta.joint_names) != tuple(robot.joint_names):
        raise InputError(
            f"recording joints {meta.joint_names} do not match robot {robot.name!r} joints {robot.joint_names}"
        )
    flange = meta.frame_names.get("flange", "flange")
    Q = np.array([f.q for f in frames])
    if joint_offset_rad is not None:
        d = np.asarray(joint_offset_rad, dtype=np.float64)
        if d.shape != (robot.nq,) or not np.all(np.isfinite(d)):
            raise InputError(f"joint_offset_rad must be {robot.nq} finite values, got shape {d.shape}")
        Q = Q - d
    T, cov = flange_poses(robot, Q, sigma_q_rad, flange)
    placement, T_place = _placements(np.array([f.T_world_base for f in frames]))
    intr = meta.intrinsics
    K = (intr.fx, intr.fy, intr.cx, intr.cy)

    points = None
    corners: list[np.ndarray | None] = [None] * len(frames)
    if board and meta.board is not None:
        from perception.board import Checkerboard, find_corners

        cb = Checkerboard.from_dict(meta.board)
        points = cb.object_points()
        for k, f in enumerate(frames):
            img = f.load_board_image()
            corners[k] = None if img is None else find_corners(img, cb)
    marker = tuple(None if f.tracker is None else f.tracker.T_tracker_flange_marker for f in frames)
    tboard = tuple(None if f.tracker is None else f.tracker.T_tracker_board_marker for f in frames)
    cl = tuple(depth_to_cloud(f.load_depth(), intr) for f in frames) if clouds else ()
    X_nom = meta.T_flange_camera_nominal if meta.T_flange_camera_nominal is not None else robot.T_flange_camera_nominal
    return SessionData(
        T,
        cov,
        placement,
        T_place,
        np.asarray(X_nom),
        K,
        (intr.width, intr.height),
        points,
        tuple(corners),
        marker,
        tboard,
        cl,
        Q,
        flange,
    )
