"""Synthetic clouds for the parsing tests: cylinders seen by a pinhole camera, noise along the rays."""

from __future__ import annotations

import numpy as np

F_PX = 570.0


def camera_rays(width: int = 640, height: int = 480, f_px: float = F_PX) -> np.ndarray:
    """(H*W, 3) pixel-centre rays of a camera at the origin looking along +z (z component 1)."""
    u = np.arange(width) - width / 2 + 0.5
    v = np.arange(height) - height / 2 + 0.5
    U, V = np.meshgrid(u, v)
    return np.stack([U / f_px, V / f_px, np.ones_like(U)], axis=-1).reshape(-1, 3)


def view_cylinder(center, axis, radius_m, length_m, sigma_m, rng, rays=None):
    """Points where camera rays first hit a finite cylinder, with depth noise sigma_m * z^2 (z in m).

    Returns (points (N, 3), the camera position (3,)).
    """
    d = camera_rays() if rays is None else rays
    c = np.asarray(center, float)
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    dp = d - (d @ a)[:, None] * a
    w = -c
    wp = w - (w @ a) * a
    A = np.einsum("ij,ij->i", dp, dp)
    B = dp @ wp
    C = wp @ wp - radius_m**2
    disc = B * B - A * C
    ok = disc > 0
    t = (-B[ok] - np.sqrt(disc[ok])) / A[ok]
    p = d[ok] * t[:, None]
    along = (p - c) @ a
    keep = (np.abs(along) <= length_m / 2) & (t > 0)
    p, dd = p[keep], d[ok][keep]
    z = p[:, 2] + sigma_m * p[:, 2] ** 2 * rng.standard_normal(len(p))
    return dd * z[:, None], np.zeros(3)


def view_plane(normal, d, half_size_m, sigma_m, rng, center_xy=(0.0, 0.0)):
    """Points of the plane n.p + d = 0 hit by the camera rays within a square window."""
    rays = camera_rays()
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    t = -d / (rays @ n)
    p = rays * t[:, None]
    keep = (t > 0) & (np.abs(p[:, 0] - center_xy[0]) < half_size_m) & (np.abs(p[:, 1] - center_xy[1]) < half_size_m)
    p, r = p[keep], rays[keep]
    z = p[:, 2] + sigma_m * p[:, 2] ** 2 * rng.standard_normal(len(p))
    return r * z[:, None]
