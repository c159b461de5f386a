"""Readers of the public hand-eye data sets in ``$ACTIVEPICK_DATA/handeye`` (I/O only, no estimation).

* ViSP's Franka eye-in-hand set: ``franka_pose_rPe_i.yaml`` (end effector in the base frame as
  [tx ty tz thetaux thetauy thetauz]), ``franka_image-i.png``, ``franka_camera.xml`` intrinsics,
  a 9 x 6 inner-corner chessboard of 0.0236 m squares.
* ETH's robot-arm set: ``*_base_link_sr300_hinge.csv`` (hand in base, 50 Hz) and ``*_target_ir.csv``
  (the target stream, 30 Hz), rows ``t, x, y, z, qx, qy, qz, qw`` (Hamilton), unsynchronised.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tools.errors import ToolError


def data_root() -> Path:
    """``$ACTIVEPICK_DATA``, else the ``shared/data`` folder beside the repository."""
    env = os.environ.get("ACTIVEPICK_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data"


def _pose(t: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


@dataclass(frozen=True)
class VispSet:
    T_base_flange: np.ndarray  # (K, 4, 4)
    images: tuple[np.ndarray, ...]  # (H, W) uint8
    intrinsics: tuple[float, float, float, float]
    inner_corners: tuple[int, int]  # (cols, rows) of inner corners
    square_m: float


def read_visp(folder: Path | None = None) -> VispSet:
    """The ViSP Franka eye-in-hand set. Raises FileNotFoundError when absent."""
    import cv2
    from scipy.spatial.transform import Rotation

    folder = folder or data_root() / "handeye" / "visp_franka_hand_eye" / "data-eye-in-hand"
    if not folder.is_dir():
        raise FileNotFoundError(f"ViSP hand-eye data not found at {folder}")
    xml = (folder / "franka_camera.xml").read_text()

    def tag(name: str) -> float:
        m = re.search(rf"<{name}>([^<]+)</{name}>", xml)
        if m is None:
            raise ToolError(f"{folder / 'franka_camera.xml'} has no <{name}>")
        return float(m.group(1))

    K = (tag("px"), tag("py"), tag("u0"), tag("v0"))
    spec = (folder / "chessboard-data.txt").read_text()
    cols, rows = (int(v) for v in re.search(r"(\d+)\s*x\s*(\d+)", spec).groups())
    square = float(re.search(r"square size:\s*([0-9.]+)", spec).group(1))
    poses, images = [], []
    i = 1
    while (folder / f"franka_pose_rPe_{i}.yaml").is_file():
        vals = [
            float(v) for v in re.findall(r"\[\s*([-0-9.eE+]+)\s*\]", (folder / f"franka_pose_rPe_{i}.yaml").read_text())
        ]
        if len(vals) != 6:
            raise ToolError(f"franka_pose_rPe_{i}.yaml: expected 6 values, got {len(vals)}")
        poses.append(_pose(np.array(vals[:3]), Rotation.from_rotvec(vals[3:]).as_matrix()))
        img = cv2.imread(str(folder / f"franka_image-{i}.png"), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ToolError(f"cannot read franka_image-{i}.png")
        images.append(img)
        i += 1
    return VispSet(np.array(poses), tuple(images), K, (cols, rows), square)


@dataclass(frozen=True)
class EthSet:
    hand_t_s: np.ndarray
    T_base_hand: np.ndarray
    target_t_s: np.ndarray
    T_target_stream: np.ndarray  # as stored in the file (pose of the camera in the target frame)


def _read_csv_poses(path: Path) -> tuple[np.ndarray, np.ndarray]:
    from scipy.spatial.transform import Rotation

    a = np.loadtxt(path, delimiter=",")
    if a.ndim != 2 or a.shape[1] != 8:
        raise ToolError(f"{path}: expected rows t, x, y, z, qx, qy, qz, qw")
    T = np.tile(np.eye(4), (len(a), 1, 1))
    T[:, :3, :3] = Rotation.from_quat(a[:, 4:8]).as_matrix()  # scipy: x, y, z, w (Hamilton)
    T[:, :3, 3] = a[:, 1:4]
    return a[:, 0], T


def read_eth(folder: Path | None = None) -> EthSet:
    """ETH's real robot-arm set (SR300). Raises FileNotFoundError when absent."""
    folder = folder or data_root() / "handeye" / "ethz_hand_eye" / "robot_arm"
    hand = sorted(folder.glob("*_base_link_sr300_hinge.csv")) if folder.is_dir() else []
    target = sorted(folder.glob("*_target_ir.csv")) if folder.is_dir() else []
    if not hand or not target:
        raise FileNotFoundError(f"ETH hand-eye data not found at {folder}")
    th, Th = _read_csv_poses(hand[0])
    tt, Tt = _read_csv_poses(target[0])
    return EthSet(th, Th, tt, Tt)
