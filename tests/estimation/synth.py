"""Synthetic hand-eye data without the robot layer: random flange poses looking at a board."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimation.factors import project
from estimation.poses import exp_se3, inv

K = (600.0, 600.0, 320.0, 240.0)
WIDTH, HEIGHT = 640, 480


def board_points(cols: int = 9, rows: int = 6, square_m: float = 0.03) -> np.ndarray:
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), -1).reshape(-1, 2) * square_m
    return np.c_[g, np.zeros(len(g))]


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.c_[x, y, z]
    T[:3, 3] = eye
    return T


@dataclass
class Case:
    T_base_board: np.ndarray
    T_flange_camera: np.ndarray
    T_base_flange_true: np.ndarray  # (K, 4, 4)
    T_base_flange_meas: np.ndarray
    cov_flange: np.ndarray  # (K, 6, 6)
    points: np.ndarray
    uv: list
    ids: list


def make_case(
    n_views: int = 15,
    pixel_sigma: float = 0.0,
    pose_sigma_rot: float = 0.0,
    pose_sigma_trans: float = 0.0,
    seed: int = 0,
    single_axis: bool = False,
) -> Case:
    rng = np.random.default_rng(seed)
    pts = board_points()
    T_base_board = exp_se3(np.r_[0.0, 0.0, 0.3, 0.5, -0.1, 0.0])
    centre = T_base_board[:3, :3] @ pts.mean(0) + T_base_board[:3, 3]
    T_flange_camera = exp_se3(np.r_[0.1, -0.2, 1.5, 0.05, 0.03, 0.08])
    Tf_true, Tf_meas, cov, uvs, ids = [], [], [], [], []
    n_board = T_base_board[:3, 2]
    for k in range(n_views):
        if single_axis:  # rotations about the board normal only (one axis)
            ang = 2 * np.pi * k / n_views
            T_cam = look_at(centre - 0.45 * n_board, centre, np.array([np.cos(ang), np.sin(ang), 0.0]))
        else:
            d = -n_board + rng.normal(0, 0.45, 3)
            eye = centre + 0.4 * d / np.linalg.norm(d) * rng.uniform(0.9, 1.3)
            T_cam = look_at(eye, centre + rng.normal(0, 0.02, 3), rng.normal(0, 1, 3))
        Tf = T_cam @ inv(T_flange_camera)
        c = np.diag(np.r_[[pose_sigma_rot**2] * 3, [pose_sigma_trans**2] * 3]) + 1e-14 * np.eye(6)
        noise = rng.multivariate_normal(np.zeros(6), c) if pose_sigma_rot + pose_sigma_trans > 0 else np.zeros(6)
        Tf_true.append(Tf)
        Tf_meas.append(Tf @ exp_se3(noise))
        cov.append(c)
        uv = project(inv(T_cam) @ T_base_board, pts, K) + rng.normal(0, pixel_sigma, (len(pts), 2))
        uvs.append(uv)
        ids.append(np.arange(len(pts)))
    return Case(T_base_board, T_flange_camera, np.array(Tf_true), np.array(Tf_meas), np.array(cov), pts, uvs, ids)
