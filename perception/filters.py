"""Cloud filters: voxel-grid averaging and surface normals."""

from __future__ import annotations

import numpy as np

from perception.errors import CloudError

__all__ = ["as_points", "estimate_normals", "finite_rows", "voxel_downsample"]


def finite_rows(points: np.ndarray) -> np.ndarray:
    """(N,) mask of the rows of an (N, 3) array with no NaN or infinity."""
    f = np.isfinite(points)
    return f[:, 0] & f[:, 1] & f[:, 2]  # 5x faster than .all(axis=1) on three columns


def as_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """Check an (N, 3) cloud and return it as float64 without its non-finite rows.

    Raises:
        CloudError: when the array is not (N, 3).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise CloudError(f"{name} must be an (N, 3) array, got shape {pts.shape}")
    return pts[finite_rows(pts)]


def voxel_downsample(points: np.ndarray, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Average the points falling in each cube of a regular grid.

    Deterministic: voxels come out sorted by their integer grid key.

    Args:
        points: (N, 3) finite points, metres.
        voxel_m: cube edge, metres (> 0).

    Returns:
        (M, 3) voxel centroids and the (N,) index of each input point's voxel.
    """
    if not voxel_m > 0:
        raise CloudError(f"voxel_m must be > 0, got {voxel_m}")
    if len(points) == 0:
        return np.empty((0, 3)), np.empty(0, np.int64)
    # reductions column by column: numpy's axis-0 reduction of an (N, 3) array is ~10x slower
    g = points - np.array([points[:, k].min() for k in range(3)])
    g /= voxel_m
    grid = np.floor(g, out=g).astype(np.int64)
    span = [int(grid[:, k].max()) + 1 for k in range(3)]
    key = (grid[:, 0] * span[1] + grid[:, 1]) * span[2] + grid[:, 2]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    sums = np.zeros((len(counts), 3))
    for k in range(3):  # three bincounts beat np.add.at by ~10x
        sums[:, k] = np.bincount(inverse, weights=points[:, k], minlength=len(counts))
    return sums / counts[:, None], inverse


def estimate_normals(
    points: np.ndarray, radius_m: float, max_nn: int = 30, viewpoint: np.ndarray | None = None
) -> np.ndarray:
    """Unit normals from the covariance of each point's neighbours (Open3D hybrid KD-tree search).

    Args:
        points: (N, 3) points, metres.
        radius_m: neighbourhood radius, metres.
        max_nn: at most this many neighbours.
        viewpoint: (3,) sensor position; normals are flipped to face it. Without it their sign is
            arbitrary (every consumer here compares normals up to sign).

    Returns:
        (N, 3) float64 unit normals.
    """
    import open3d as o3d

    if len(points) == 0:
        return np.empty((0, 3))
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn))
    normals = np.asarray(pcd.normals)
    if viewpoint is not None:
        flip = np.einsum("ij,ij->i", normals, np.asarray(viewpoint, float)[None, :] - points) < 0
        normals[flip] *= -1
    return normals


def normal_turn(
    points: np.ndarray,
    normals: np.ndarray,
    pair_m: float,
    across_axis: np.ndarray | None = None,
    min_pair_m: float = 0.0,
) -> float:
    """How fast the normals, as oriented, turn with position (1/m): the mean of
    ``(n_j - n_i) . d / |d|^2`` over the pairs of points closer than ``pair_m``, ``d = p_j - p_i``.

    With ``across_axis``, ``d`` loses its component along it (a cylinder's bend, not its length);
    pairs with ``|d|`` not above ``min_pair_m`` are left out. A plane gives 0, a sphere of radius r
    with outward normals 1/r. 0 when there is no pair.
    """
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_pairs(pair_m, output_type="ndarray")
    if not len(pairs):
        return 0.0
    d = points[pairs[:, 1]] - points[pairs[:, 0]]
    if across_axis is not None:
        d -= np.outer(d @ across_axis, across_axis)
    dd = np.einsum("ij,ij->i", d, d)
    if min_pair_m > 0:
        far = dd > min_pair_m**2
        if not far.any():
            return 0.0
        pairs, d, dd = pairs[far], d[far], dd[far]
    dn = normals[pairs[:, 1]] - normals[pairs[:, 0]]
    return float(np.mean(np.einsum("ij,ij->i", dn, d) / np.maximum(dd, 1e-12)))


def estimate_noise(
    points: np.ndarray, rng: np.random.Generator, radius_m: float = 0.02, samples: int = 400, min_neighbours: int = 12
) -> float:
    """Depth noise of a cloud: the median spread of points across their local plane, metres.

    For a sample of points, the smallest eigenvalue of the covariance of the neighbours within
    ``radius_m`` is the variance across the local surface (a radius, not k nearest neighbours:
    those would come from one layer of a noise-thickened surface). Scenes of boxes and tables
    are mostly flat, so the median is the noise (curved pipes raise it a little).
    """
    from scipy.spatial import cKDTree

    if len(points) < min_neighbours:
        return 0.0
    # a tree built for a few hundred queries: the unbalanced, uncompacted build takes 8 ms for a
    # two-view scene's 86k voxels instead of 23, and its queries are no slower
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    sel = rng.choice(len(points), min(samples, len(points)), replace=False)
    nbrs = tree.query_ball_point(points[sel], radius_m, return_sorted=False)
    sizes = np.array([len(n) for n in nbrs])
    ok = sizes >= min_neighbours
    if not ok.any():
        return 0.0
    # covariances of all neighbourhoods at once from per-sample sums (no loop over points)
    flat = np.concatenate([np.asarray(nbrs[i], np.int64) for i in np.flatnonzero(ok)])
    owner = np.repeat(np.arange(int(ok.sum())), sizes[ok])
    p = points[flat]
    n = sizes[ok].astype(float)
    s1 = np.stack([np.bincount(owner, weights=p[:, i]) for i in range(3)], axis=1) / n[:, None]
    s2 = np.empty((len(n), 3, 3))
    for i in range(3):
        for j in range(i, 3):
            s2[:, i, j] = s2[:, j, i] = np.bincount(owner, weights=p[:, i] * p[:, j]) / n
    cov = s2 - np.einsum("si,sj->sij", s1, s1)
    lam = np.linalg.eigvalsh(cov)[:, 0]
    return float(np.sqrt(np.median(np.maximum(lam, 0.0))))
