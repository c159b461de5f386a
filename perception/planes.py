"""Plane removal: iterative RANSAC with a normal check, keeping the planes found.

Hypotheses (three points) are drawn in batches and scored together on a subsample of the cloud;
the best is re-scored on the whole cloud and refined by a total-least-squares fit of its
inliers. Numpy with a seeded Generator: the same seed gives the same planes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception._kernels import dot3
from perception.filters import normal_turn

__all__ = ["Plane", "fit_plane", "remove_planes"]


@dataclass(frozen=True)
class Plane:
    """The plane ``normal . p + d = 0`` (unit normal) and the number of cloud points on it."""

    normal: np.ndarray
    d: float
    inliers: int

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distances of (N, 3) points to the plane, metres."""
        return points @ self.normal + self.d


def fit_plane(points: np.ndarray, weights: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """(Weighted) total-least-squares plane through (N >= 3, 3) points: (unit normal, d)."""
    w = np.ones(len(points)) if weights is None else np.asarray(weights, float)
    c = (points * w[:, None]).sum(axis=0) / w.sum()
    q = (points - c) * np.sqrt(w)[:, None]
    _, vecs = np.linalg.eigh(q.T @ q)
    n = vecs[:, 0]
    return n, float(-n @ c)


def _inlier_mask(points, normals, n, d, distance_m, cos_min):
    return (np.abs(points @ n + d) < distance_m) & (np.abs(normals @ n) > cos_min)


def remove_planes(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    distance_m: float,
    normal_angle_deg: float,
    min_inliers: int,
    max_planes: int,
    hypotheses: int,
    sample_size: int,
    rng: np.random.Generator,
    connect_m: float | None = None,
    rays: np.ndarray | None = None,
    max_convexity_per_m: float | None = None,
) -> tuple[list[Plane], np.ndarray]:
    """Find planes one after the other and label their points.

    A plane is kept while it has at least ``min_inliers`` points within ``distance_m`` whose
    normals are within ``normal_angle_deg`` of its normal (the normal check keeps pipes lying on
    the floor off the floor plane). With ``connect_m``, only the connected pieces (points closer
    than ``connect_m`` linked) of at least ``min_inliers`` points count: the tops of pipes of one
    size lying side by side are coplanar strips, not a plane. With ``rays`` (unit viewing
    directions, sensor to point) and ``max_convexity_per_m``, a plane whose points bulge toward
    the sensor (:func:`_convexity`) more than that is no plane but the top of a fat pipe, whose
    strip within the inlier band and the normal check can hold more points than a plane needs
    (measured on the bench's 3.9-4.5 cm crosses: 60 % of their points taken). Its points stay
    for the clusters.

    Returns:
        The planes, largest first, and the (N,) plane index of each point (-1 = on no plane).
    """
    labels = np.full(len(points), -1, np.int64)
    planes: list[Plane] = []
    cos_min = np.cos(np.radians(normal_angle_deg))
    free = np.arange(len(points))
    for _ in range(max_planes):
        if len(free) < max(min_inliers, 3):
            break
        sub = free if len(free) <= sample_size else rng.choice(free, sample_size, replace=False)
        ps, ns = points[sub].astype(np.float32), normals[sub].astype(np.float32)
        tri = rng.integers(0, len(sub), size=(hypotheses, 3))
        a, b, c = ps[tri[:, 0]], ps[tri[:, 1]], ps[tri[:, 2]]
        hn = np.cross(b - a, c - a)
        norm = np.linalg.norm(hn, axis=1)
        ok = norm > 1e-9
        hn, a = hn[ok] / norm[ok, None], a[ok]
        if len(hn) == 0:
            break
        hd = -np.einsum("ij,ij->i", hn, a)
        hn32, hd32 = hn.astype(np.float32), hd.astype(np.float32)
        # (S, H) in one product: distance and normal agreement of every sample point. A truncated
        # quadratic (MSAC) score, so that a plane squeezed between two parallel ones (the box floor
        # 1 cm above the table) loses to either of them.
        dist = np.abs(dot3(ps, hn32) + hd32) * np.float32(1.0 / distance_m)
        score = np.where((dist < 1.0) & (np.abs(dot3(ns, hn32)) > cos_min), 1.0 - dist * dist, 0.0).sum(axis=0)
        best = int(np.argmax(score))
        if score[best] * len(free) / len(sub) < 0.3 * min_inliers:
            break
        n, d = hn[best], hd[best]
        pf, nf = points[free], normals[free]
        for _refine in range(4):
            # weighted (truncated quadratic) refits: the fit settles on the densest layer instead
            # of tilting across two parallel surfaces (the floor 1 cm above the table)
            mask = _inlier_mask(pf, nf, n, d, distance_m, cos_min)
            if mask.sum() < 3:
                break
            r = (pf[mask] @ n + d) / distance_m
            n, d = fit_plane(pf[mask], weights=np.maximum(1.0 - r * r, 1e-3))
        mask = _inlier_mask(pf, nf, n, d, distance_m, cos_min)
        if mask.sum() < min_inliers:
            break
        keep = mask if connect_m is None else _large_pieces(pf, mask, connect_m, min_inliers)
        free_next = free[~mask]
        if keep.sum() >= min_inliers and rays is not None and max_convexity_per_m is not None and connect_m is not None:
            on = free[keep]
            if _convexity(points[on], normals[on], rays[on], n, connect_m) > max_convexity_per_m:
                keep[:] = False
        if keep.sum() >= min_inliers:
            n, d = fit_plane(pf[keep])
            labels[free[keep]] = len(planes)
            planes.append(Plane(normal=n, d=d, inliers=int(keep.sum())))
        free = free_next  # small pieces are not planes, and not drawn from again
    return planes, labels


def _large_pieces(points: np.ndarray, mask: np.ndarray, connect_m: float, min_points: int) -> np.ndarray:
    """The part of ``mask`` in connected pieces of at least ``min_points`` points."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    idx = np.flatnonzero(mask)
    pairs = cKDTree(points[idx]).query_pairs(connect_m, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(len(idx), len(idx)))
    _, comp = connected_components(graph, directed=False)
    big = np.bincount(comp)[comp] >= min_points
    out = np.zeros_like(mask)
    out[idx[big]] = True
    return out


def _convexity(points: np.ndarray, normals: np.ndarray, rays: np.ndarray, normal: np.ndarray, pair_m: float) -> float:
    """Mean normal curvature (1/m) of a surface patch, positive where it bulges toward the sensor.

    Over the pairs of points closer than ``pair_m``, the mean of ``(n_j - n_i) . (p_j - p_i) /
    |p_j - p_i|^2``, normals turned to face the sensor: a plane's normals are parallel (0, and
    negative at its concave borders with walls and objects), a cylinder's of radius r diverge
    (1/r across its axis, 0 along it: 1/(2r) on average).
    """
    front = np.sign(-(rays @ normal).sum()) or 1.0  # the plane's normal as the sensor sees it
    return normal_turn(points, normals * np.where(normals @ normal >= 0, front, -front)[:, None], pair_m)
