"""Next best view: candidate camera poses and the score of what each would reveal.

A candidate's score is the number of still-unknown surface samples of the hypothesised
object (the template placed at the detection's pose) it would see, plus a weighted count of
unknown voxels in its view (general information gain), minus a weighted motion cost. Seen
means: inside the image and the depth range, facing the camera, and no occupied voxel on the
line of sight (:meth:`planning.occupancy.OccupancyGrid.visible`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, Field

from perception.views import look_at
from planning.occupancy import UNKNOWN, OccupancyGrid


class NBVConfig(BaseModel):
    """Weights and ranges of the next-best-view score."""

    min_range_m: float = Field(0.35, gt=0, description="nearest depth the camera returns, metres")
    max_range_m: float = Field(1.5, gt=0, description="farthest depth used, metres")
    unknown_voxel_weight: float = Field(0.05, ge=0, description="score per unknown voxel seen (general gain)")
    motion_weight: float = Field(2.0, ge=0, description="score lost per radian of joint motion (L2)")
    max_unknown_samples: int = Field(4000, gt=0, description="unknown voxels sampled for the general gain")
    seed: int = 0


def views_around(target_base: np.ndarray, distances_m, elevations_rad, azimuths_rad) -> np.ndarray:
    """Camera poses (K, 4, 4) on spheres around ``target``, all looking at it."""
    target = np.asarray(target_base, float)
    poses = []
    for r in distances_m:
        for el in elevations_rad:
            for az in azimuths_rad:
                eye = target + r * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
                # looking straight down, the image's up points away from the base
                up = (-np.cos(az), -np.sin(az), 0.0) if el > np.radians(89) else (0.0, 0.0, 1.0)
                poses.append(look_at(eye, target, up=up))
    return np.array(poses)


def cylinder_surface(center, axis, radius_m: float, length_m: float, spacing_m: float = 0.01):
    """Samples (N, 3) on a cylinder's side and their outward normals (N, 3)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    n_around = max(8, int(np.ceil(2 * np.pi * radius_m / spacing_m)))
    n_along = max(2, int(np.ceil(length_m / spacing_m)) + 1)
    phi = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    s = np.linspace(-length_m / 2, length_m / 2, n_along)
    normals = np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b
    pts = np.asarray(center, float) + s[None, :, None] * axis + radius_m * normals[:, None, :]
    return pts.reshape(-1, 3), np.repeat(normals, n_along, axis=0)


@dataclass(frozen=True)
class ViewScore:
    """The score of one candidate and its parts."""

    score: float
    hypothesis_unknown_seen: int
    unknown_voxels_seen: int
    motion_rad: float


def in_view(points_base: np.ndarray, T_base_camera: np.ndarray, intrinsics, cfg: NBVConfig) -> np.ndarray:
    """Mask of points inside the image and the depth range of a camera at ``T_base_camera``."""
    T_cb = np.linalg.inv(T_base_camera)
    p = points_base @ T_cb[:3, :3].T + T_cb[:3, 3]
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx * p[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * p[:, 1] / z + intrinsics.cy
    return (
        (z >= cfg.min_range_m)
        & (z <= cfg.max_range_m)
        & (u >= -0.5)
        & (u <= intrinsics.width - 0.5)
        & (v >= -0.5)
        & (v <= intrinsics.height - 0.5)
    )


def score_view(
    grid: OccupancyGrid,
    T_base_camera: np.ndarray,
    intrinsics,
    hypothesis_points: np.ndarray,
    hypothesis_normals: np.ndarray | None,
    motion_rad: float = 0.0,
    config: NBVConfig | None = None,
    states: np.ndarray | None = None,
) -> ViewScore:
    """Score one candidate view (see the module's docstring).

    ``hypothesis_normals`` None: the hypothesis is a volume (voxel centres), not a surface, and
    every sample counts whichever way it faces.
    """
    cfg = config or NBVConfig()
    states = grid.states() if states is None else states
    eye = np.asarray(T_base_camera)[:3, 3]
    hyp_seen = 0
    if len(hypothesis_points):
        pts = np.asarray(hypothesis_points, float)
        facing = (
            np.ones(len(pts), bool)
            if hypothesis_normals is None
            else np.einsum("ij,ij->i", hypothesis_normals, eye - pts) > 0
        )
        flat, inside = grid.index(pts)
        unknown = ~inside | (states.reshape(-1)[flat] == UNKNOWN)
        cand = facing & unknown & in_view(pts, T_base_camera, intrinsics, cfg)
        if cand.any():
            hyp_seen = int(grid.visible(pts[cand], eye, states).sum())
    unknown_centres = grid.centers(np.flatnonzero(states.reshape(-1) == UNKNOWN))
    if len(unknown_centres) > cfg.max_unknown_samples:
        rng = np.random.default_rng(cfg.seed)
        pick = rng.choice(len(unknown_centres), cfg.max_unknown_samples, replace=False)
        scale = len(unknown_centres) / cfg.max_unknown_samples
        unknown_centres = unknown_centres[pick]
    else:
        scale = 1.0
    mask = in_view(unknown_centres, T_base_camera, intrinsics, cfg)
    unk_seen = round(scale * float(grid.visible(unknown_centres[mask], eye, states).sum())) if mask.any() else 0
    score = hyp_seen + cfg.unknown_voxel_weight * unk_seen - cfg.motion_weight * motion_rad
    return ViewScore(float(score), hyp_seen, unk_seen, float(motion_rad))
