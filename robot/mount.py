"""Where the arm stands and where its camera sits: the base on the floor, the camera on the flange."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot.errors import ConfigurationError


def planar_pose(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """The pose (4, 4) of a frame at (x, y, z) turned by ``yaw`` (rad) about the vertical axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, z)
    return T


def _check_pose(T: np.ndarray, name: str) -> np.ndarray:
    T = np.array(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ConfigurationError(f"{name} must be a finite (4, 4) pose, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0 or not np.allclose(T[3], (0, 0, 0, 1)):
        raise ConfigurationError(f"{name} is not a rigid transform (rotation not orthonormal or last row not 0 0 0 1)")
    T.setflags(write=False)
    return T


@dataclass(frozen=True)
class Mount:
    """The arm on a (possibly mobile) base and the camera on its flange.

    Attributes:
        T_world_base: the arm's base in the world (map or tracker) frame.
        T_flange_camera: the camera's optical frame on the flange (the hand-eye transform).
    """

    T_world_base: np.ndarray
    T_flange_camera: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_base", _check_pose(self.T_world_base, "T_world_base"))
        object.__setattr__(self, "T_flange_camera", _check_pose(self.T_flange_camera, "T_flange_camera"))

    @classmethod
    def on_mobile_base(cls, x: float, y: float, yaw: float, T_flange_camera: np.ndarray, height_m: float = 0.235):
        """The arm ``height_m`` above a planar base at (x, y, yaw) (a Pioneer P3-DX: 0.235 m)."""
        return cls(planar_pose(x, y, yaw, height_m), T_flange_camera)

    def T_base_camera(self, T_base_flange: np.ndarray) -> np.ndarray:
        return np.asarray(T_base_flange) @ self.T_flange_camera

    def T_world_camera(self, T_base_flange: np.ndarray) -> np.ndarray:
        return self.T_world_base @ self.T_base_camera(T_base_flange)
