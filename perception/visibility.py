"""Seen-through tests: does a camera's view show space where a hypothesised surface would be?

A depth camera's return along a ray is the first surface on it. A hypothesised surface point
``p`` that faces a camera is contradicted by that camera when the return along the ray through
``p`` lies well beyond it (the camera saw through ``p``), supported when the return is at ``p``,
and undecided when the return is nearer (an occluder hides ``p``) or when there is none.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["RayEvidence", "cylinder_surface", "depth_evidence", "ray_evidence", "views_of_cloud"]


@dataclass(frozen=True)
class RayEvidence:
    """What the views say about a set of surface points (counts over points x views that face them)."""

    seen_through: int
    """rays whose return lies beyond the point: it is not there."""
    seen_at: int
    """rays whose return is at the point: consistent."""
    hidden: int
    """rays whose return is nearer: an occluder hides the point."""

    @property
    def decided(self) -> int:
        return self.seen_through + self.seen_at

    @property
    def free_fraction(self) -> float:
        """Share of the decided rays that saw through (0 when none is decided)."""
        return self.seen_through / self.decided if self.decided else 0.0


def _returns_vs_points(ret: np.ndarray, dist: np.ndarray, margin_m: float) -> np.ndarray:
    """(seen through, seen at, hidden) counts of returns ``ret`` against the points' ``dist`` along the same rays."""
    beyond, nearer = ret > dist + margin_m, ret < dist - margin_m
    return np.array([beyond.sum(), (~beyond & ~nearer).sum(), nearer.sum()])


def ray_evidence(
    points: np.ndarray,
    normals: np.ndarray,
    views: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    ray_radius_m: float,
    depth_margin_m: float,
) -> RayEvidence:
    """The views' evidence on surface ``points`` (K, 3) with outward ``normals`` (K, 3).

    Args:
        views: (origin (3,), points seen from it (M, 3)) per camera, in the frame of ``points``.
        ray_radius_m: how far (at the point's range) a seen point may be from the ray through a
            query point and still be its return, e.g. a voxel edge and a half.
        depth_margin_m: how far beyond (or before) the query point the return must lie to see
            through it (or to hide it); above the depth noise.
    """
    from scipy.spatial import cKDTree

    counts = np.zeros(3, np.int64)
    for origin, seen in views:
        if len(seen) == 0 or len(points) == 0:
            continue
        o = np.asarray(origin, float)
        v = points - o
        r = np.linalg.norm(v, axis=1)
        facing = np.einsum("ij,ij->i", normals, -v) > 0.1 * r  # the back of a cylinder is never seen
        if not facing.any():
            continue
        w = seen - o
        rs = np.linalg.norm(w, axis=1)
        tree = cKDTree(w / rs[:, None])
        q = v[facing] / r[facing, None]
        rq = r[facing]
        # on the unit sphere the chord to the nearest seen direction is the angle off the ray
        dist, idx = tree.query(q, k=1)
        near = dist * rq <= ray_radius_m
        ret = rs[idx[near]]
        rn = rq[near]
        counts += _returns_vs_points(ret, rn, depth_margin_m)
    return RayEvidence(*(int(c) for c in counts))


def depth_evidence(
    points: np.ndarray,
    normals: np.ndarray,
    frames: Sequence[tuple[np.ndarray, object, np.ndarray]],
    *,
    depth_margin_m: float,
    min_facing: float = 0.1,
) -> RayEvidence:
    """The depth images' evidence on surface ``points`` (K, 3) with outward ``normals`` (K, 3).

    Each point is projected into each image; the depth there is the return along its ray. No
    voxels and no neighbour search: a 12 mm pipe is tested at the sensor's resolution.

    Args:
        frames: (depth (H, W) metres along z, 0 or NaN without a return; its ``Intrinsics``;
            ``T_frame_camera`` (4, 4)) per view, in the frame of ``points``.
        depth_margin_m: how far beyond (or before) the point the return must lie to see through
            it (or to hide it): above the depth noise and the hypothesis' pose error.
        min_facing: the cosine between a point's normal and its ray to the camera below which the
            point is not tested (near the silhouette a millimetre of pose error sees past it).
    """
    from perception.depth import project_points

    counts = np.zeros(3, np.int64)
    p = np.asarray(points, float).reshape(-1, 3)
    n = np.asarray(normals, float).reshape(-1, 3)
    for depth, intrinsics, T_frame_camera in frames:
        T = np.asarray(T_frame_camera, float)
        v = T[:3, 3] - p
        facing = np.einsum("ij,ij->i", n, v) > min_facing * np.linalg.norm(v, axis=1)
        uv, z = project_points((p[facing] - T[:3, 3]) @ T[:3, :3], intrinsics)
        h, w = depth.shape
        with np.errstate(invalid="ignore"):
            u, r = np.rint(uv[:, 0]), np.rint(uv[:, 1])
            ok = (u >= 0) & (u < w) & (r >= 0) & (r < h)
        ret = depth[r[ok].astype(int), u[ok].astype(int)].astype(float)
        z = z[ok]
        seen = np.isfinite(ret) & (ret > 0)
        ret, z = ret[seen], z[seen]
        counts += _returns_vs_points(ret, z, depth_margin_m)
    return RayEvidence(*(int(c) for c in counts))


def views_of_cloud(
    points: np.ndarray, voxel_of_input: np.ndarray, viewpoint: np.ndarray, max_views: int = 16
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(origin, points seen from it) per sensor position of a (voxelised) cloud.

    Args:
        points: (M, 3) the voxel points.
        voxel_of_input: (N,) voxel of each input point (-1: none).
        viewpoint: (3,) one sensor for all, or (N, 3) one per input point (a fused cloud).
        max_views: positions kept (those most input points come from); positions are told apart
            to the millimetre.
    """
    vp = np.asarray(viewpoint, float)
    if vp.shape == (3,):
        return [(vp, points)]
    ok = voxel_of_input >= 0
    vp, vo = vp[ok], voxel_of_input[ok]
    # one projection of the rounded positions: a sort of N numbers, not of N rows
    key = np.round(vp * 1e3) @ np.array([1.0, 2.0**21, 2.0**42])
    keys, first, counts = np.unique(key, return_index=True, return_counts=True)
    out = []
    for k in np.argsort(-counts)[:max_views]:  # a few cameras
        seen = np.zeros(len(points), bool)
        seen[vo[key == keys[k]]] = True
        out.append((vp[first[k]], points[seen]))
    return out


def cylinder_surface(
    center: np.ndarray, axis: np.ndarray, radius_m: float, span: tuple[float, float], spacing_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Points (K, 3) and outward normals (K, 3) on a cylinder's surface between offsets ``span`` along its axis."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    u = np.arange(span[0] + spacing_m / 2, span[1], spacing_m)
    phi = np.arange(0.0, 2 * np.pi, spacing_m / radius_m)
    U, PHI = np.meshgrid(u, phi, indexing="ij")
    normals = np.cos(PHI).reshape(-1, 1) * e1 + np.sin(PHI).reshape(-1, 1) * e2
    return center + U.reshape(-1, 1) * axis + radius_m * normals, normals
