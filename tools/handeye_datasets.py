"""Readers of the public hand-eye data sets in ``$ACTIVEPICK_DATA/handeye`` (I/O only, no estimation).

* ViSP's eye-in-hand layout (its Franka set here): ``<robot>_pose_rPe_i.yaml`` (end effector in
  the base frame as [tx ty tz thetaux thetauy thetauz]), ``<robot>_image-i.png``,
  ``<robot>_camera.xml`` intrinsics, ``chessboard-data.txt`` (the Franka's: a 9 x 6 inner-corner
  chessboard of 0.0236 m squares).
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


_VISP_POSE = re.compile(r"^(.+)_pose_rPe_1\.yaml$")


def visp_prefix(folder: Path) -> str | None:
    """The robot name ViSP's acquisition tools put before each file (``franka`` for
    ``franka_pose_rPe_1.yaml``), or None when ``folder`` holds no ViSP hand-eye data."""
    if not Path(folder).is_dir():
        return None
    names = sorted(m.group(1) for f in Path(folder).iterdir() if (m := _VISP_POSE.match(f.name)))
    return names[0] if names else None


def read_visp(folder: Path | None = None) -> VispSet:
    """A ViSP eye-in-hand folder: ``<robot>_pose_rPe_<i>.yaml`` (the end effector in the base frame
    as [tx ty tz thetaux thetauy thetauz], from i = 1), ``<robot>_image-<i>.png``,
    ``<robot>_camera.xml`` (intrinsics) and ``chessboard-data.txt`` (inner corners, square size).

    Default: the Franka set in the data folder. Raises FileNotFoundError when the folder or a file
    is missing, ToolError for a file that does not read as expected (naming it).
    """
    import cv2
    from scipy.spatial.transform import Rotation

    folder = folder or data_root() / "handeye" / "visp_franka_hand_eye" / "data-eye-in-hand"
    if not folder.is_dir():
        raise FileNotFoundError(f"ViSP hand-eye data not found at {folder}")
    robot = visp_prefix(folder)
    if robot is None:
        raise FileNotFoundError(f"{folder}: no <robot>_pose_rPe_1.yaml, not a ViSP hand-eye folder")

    def text(name: str) -> str:
        if not (folder / name).is_file():
            raise FileNotFoundError(f"{folder}: {name} is missing (a ViSP hand-eye folder has it)")
        return (folder / name).read_text()

    xml = text(f"{robot}_camera.xml")

    def tag(name: str) -> float | None:
        m = re.search(rf"<{name}>([^<]+)</{name}>", xml)
        return None if m is None else float(m.group(1))

    K = tuple(tag(n) for n in ("px", "py", "u0", "v0"))
    if None in K:
        raise ToolError(f"{folder / f'{robot}_camera.xml'} lacks one of <px>, <py>, <u0>, <v0>")
    if any(abs(tag(n) or 0.0) > 0 for n in ("kud", "kdu")):
        raise ToolError(
            f"{folder / f'{robot}_camera.xml'}: its model has lens distortion (kud/kdu not 0); corners are "
            "taken as undistorted here, so undistort the images and give the undistorted intrinsics"
        )
    spec = text("chessboard-data.txt")
    size, square = re.search(r"(\d+)\s*x\s*(\d+)", spec), re.search(r"square size:\s*([0-9.eE+-]+)", spec)
    if size is None or square is None:
        raise ToolError(f"{folder / 'chessboard-data.txt'}: expected '<cols> x <rows>' and 'square size: <m> m'")
    cols, rows = (int(v) for v in size.groups())
    poses, images = [], []
    i = 1
    while (folder / f"{robot}_pose_rPe_{i}.yaml").is_file():
        name = f"{robot}_pose_rPe_{i}.yaml"
        vals = [float(v) for v in re.findall(r"\[\s*([-0-9.eE+]+)\s*\]", text(name))]
        if len(vals) != 6:
            raise ToolError(f"{folder / name}: expected 6 values [tx ty tz thetaux thetauy thetauz], got {len(vals)}")
        poses.append(_pose(np.array(vals[:3]), Rotation.from_rotvec(vals[3:]).as_matrix()))
        image = folder / f"{robot}_image-{i}.png"
        img = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE) if image.is_file() else None
        if img is None:
            raise FileNotFoundError(f"{image}: missing or not an image ({name} has no image beside it)")
        images.append(img)
        i += 1
    return VispSet(np.array(poses), tuple(images), K, (cols, rows), float(square.group(1)))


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
