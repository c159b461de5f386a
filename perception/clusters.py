"""Euclidean cluster extraction with a distance and a normal-angle condition.

Two points are linked when they are closer than ``distance_m`` and their normals differ by less
than ``normal_angle_deg`` (up to sign); clusters are the connected components of that graph.
The radius graph comes from one KD-tree query and the components from scipy's sparse graph
code, so no Python loop touches the points.
"""

from __future__ import annotations

import numpy as np

__all__ = ["euclidean_clusters"]


def euclidean_clusters(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    distance_m: float,
    normal_angle_deg: float,
    min_points: int,
    max_points: int | None = None,
) -> np.ndarray:
    """Label (N, 3) points by cluster.

    Returns:
        (N,) cluster index per point, clusters numbered by decreasing size; -1 for points in
        clusters smaller than ``min_points`` (or larger than ``max_points``).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(points)
    if n == 0:
        return np.empty(0, np.int64)
    pairs = cKDTree(points).query_pairs(distance_m, output_type="ndarray")
    if len(pairs):
        cos = np.abs(np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]]))
        pairs = pairs[cos > np.cos(np.radians(normal_angle_deg))]
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    sizes = np.bincount(comp)
    keep = sizes >= min_points
    if max_points is not None:
        keep &= sizes <= max_points
    order = np.argsort(-sizes, kind="stable")
    order = order[keep[order]]
    rank = np.full(len(sizes), -1, np.int64)
    rank[order] = np.arange(len(order))
    return rank[comp]
