"""Depth image <-> point cloud, through pixel centres (the convention of :mod:`perception.camera`).

A depth image is ``(H, W)`` float32 metres along the optical axis (z), 0 where there is no
return. An organised cloud is ``(H, W, 3)`` with NaN where there is no return; an unorganised
cloud is ``(N, 3)`` float64 of the valid pixels only, in row-major pixel order.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from perception.camera import Intrinsics
from perception.errors import DepthImageError


@lru_cache(maxsize=8)
def pixel_rays(intrinsics: Intrinsics) -> np.ndarray:
    """Per-pixel ray directions ``(H, W, 3)`` float64 in the camera frame, scaled to z = 1.

    Pixel ``(u, v)`` gives ``((u - cx) / fx, (v - cy) / fy, 1)``; a point at depth z on the
    pixel's ray is ``z * ray``. The array is cached and read-only.
    """
    k = intrinsics
    u = (np.arange(k.width, dtype=np.float64) - k.cx) / k.fx
    v = (np.arange(k.height, dtype=np.float64) - k.cy) / k.fy
    rays = np.empty((k.height, k.width, 3))
    rays[..., 0] = u[None, :]
    rays[..., 1] = v[:, None]
    rays[..., 2] = 1.0
    rays.flags.writeable = False
    return rays


def _check_depth(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    depth = np.asarray(depth)
    if depth.shape != intrinsics.shape:
        raise DepthImageError(
            f"depth image of shape {depth.shape} does not match the intrinsics' (height, width) = {intrinsics.shape}"
        )
    if not np.issubdtype(depth.dtype, np.floating):
        raise DepthImageError(
            f"depth must be floating-point metres, got dtype {depth.dtype} "
            "(convert millimetre images with depth_mm * 0.001 first)"
        )
    return depth


def valid_mask(depth: np.ndarray) -> np.ndarray:
    """Pixels with a return: finite and > 0."""
    return np.isfinite(depth) & (depth > 0)


def depth_to_cloud(
    depth: np.ndarray,
    intrinsics: Intrinsics,
    organized: bool = False,
    T_frame_camera: np.ndarray | None = None,
) -> np.ndarray:
    """Back-project a depth image into a cloud.

    Args:
        depth: ``(H, W)`` metres, 0 (or NaN) = no return.
        intrinsics: the camera's intrinsics.
        organized: return ``(H, W, 3)`` with NaN for no return instead of ``(N, 3)``.
        T_frame_camera: optional pose of the camera in the frame the points should be in
            (default: the camera frame).

    Returns:
        float64 points in the camera frame (or ``frame``).

    Raises:
        DepthImageError: if the image's shape does not match the intrinsics or it is not float.
    """
    depth = _check_depth(depth, intrinsics)
    ok = valid_mask(depth)
    rays = pixel_rays(intrinsics)
    if organized:
        pts = rays * np.where(ok, depth, np.nan)[..., None]
    else:
        pts = rays[ok] * depth[ok].astype(np.float64)[:, None]
    if T_frame_camera is not None:
        T = np.asarray(T_frame_camera, dtype=np.float64)
        pts = pts @ T[:3, :3].T + T[:3, 3]
    return pts


def project_points(points_camera: np.ndarray, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection of camera-frame points.

    Returns:
        ``(uv, z)``: ``(N, 2)`` pixel coordinates (pixel ``u``'s centre at ``u``) and ``(N,)``
        depths; points with ``z <= 0`` get NaN coordinates.
    """
    p = np.asarray(points_camera, dtype=np.float64).reshape(-1, 3)
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(z > 0, 1.0 / z, np.nan)
    uv = np.stack(
        (intrinsics.fx * p[:, 0] * inv + intrinsics.cx, intrinsics.fy * p[:, 1] * inv + intrinsics.cy),
        axis=1,
    )
    return uv, z


def cloud_to_depth(points_camera: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Render camera-frame points into a depth image (the nearest point wins each pixel).

    Each point lands in the pixel whose centre is nearest to its projection. Pixels no point
    reaches are 0. The inverse of :func:`depth_to_cloud` for clouds made by it.

    Returns:
        ``(H, W)`` float32 depth in metres.
    """
    uv, z = project_points(points_camera, intrinsics)
    with np.errstate(invalid="ignore"):
        u = np.rint(uv[:, 0])
        v = np.rint(uv[:, 1])
        keep = (z > 0) & (u >= 0) & (u < intrinsics.width) & (v >= 0) & (v < intrinsics.height)
    idx = v[keep].astype(np.int64) * intrinsics.width + u[keep].astype(np.int64)
    zk = z[keep]
    # nearest first within each pixel, then the first of each pixel
    order = np.lexsort((zk, idx))
    idx, zk = idx[order], zk[order]
    first = np.ones(idx.shape, dtype=bool)
    first[1:] = idx[1:] != idx[:-1]
    depth = np.zeros(intrinsics.width * intrinsics.height, dtype=np.float32)
    depth[idx[first]] = zk[first]
    return depth.reshape(intrinsics.shape)


def depth_edges(image: np.ndarray, rel_jump: float = 0.01) -> np.ndarray:
    """``(H, W)`` bool: the valid pixels of a depth (or range) image at a depth discontinuity.

    A pixel on an object's silhouette mixes it with what lies behind: a stereo match's window
    fattens the nearer surface by a pixel, a time-of-flight or structured-light pixel averages
    both. Such points lie off both surfaces, and on a cylinder they are the grazing ones that
    widen its fit (the PCL mug: 41.8 mm with them, 40.9 mm without). A pixel is an edge when one
    of its 8 neighbours has no return (not finite or <= 0; the image's border does not count) or
    differs from it by more than ``rel_jump`` of its value.

    Raises:
        ValueError: if ``rel_jump`` is not in (0, 1) or the image is not 2-D.
    """
    if not 0 < rel_jump < 1:
        raise ValueError(f"rel_jump must be a fraction in (0, 1); got {rel_jump}")
    z = np.asarray(image, dtype=np.float64)
    if z.ndim != 2:
        raise ValueError(f"a depth image must be 2-D (H, W); got shape {z.shape}")
    with np.errstate(invalid="ignore"):
        z = np.where(np.isfinite(z) & (z > 0), z, np.nan)
        pad = np.pad(z, 1, mode="edge")
        h, w = z.shape
        edge = np.zeros((h, w), dtype=bool)
        for dv in (0, 1, 2):
            for du in (0, 1, 2):
                n = pad[dv : dv + h, du : du + w]
                edge |= ~np.isfinite(n) | (np.abs(n - z) > rel_jump * z)
    return edge & np.isfinite(z)


def drop_depth_edges(depth: np.ndarray, rel_jump: float = 0.01) -> np.ndarray:
    """A copy of a depth image with its :func:`depth_edges` pixels set to 0 (no return)."""
    out = np.array(depth, dtype=np.float32)
    out[depth_edges(out, rel_jump)] = 0.0
    return out
