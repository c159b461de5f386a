"""Scene parsing: cloud -> voxels -> normals -> planes -> clusters -> cylinders -> cylinder graphs.

The pipeline of section II-C as one function, :func:`parse_scene`, every stage timed. The
result is a frozen :class:`SceneModel` whose :meth:`SceneModel.to_json` is the format the
``activepick parse`` command writes.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from perception.clusters import euclidean_clusters
from perception.cylinders import (
    arc_supported,
    claim_free_points,
    closest_offsets,
    drop_ends_on_planes,
    extend_along_axes,
    extract_cylinders,
    flatter_than_cylinder,
    merge_collinear,
    narrow_duplicates,
    point_line_distance,
    refit_at_junctions,
)
from perception.errors import CloudError
from perception.filters import estimate_noise, estimate_normals, finite_rows, voxel_downsample
from perception.graph import CylinderGraph, Node, build_graph
from perception.matching import Detection
from perception.parse_config import ParseConfig
from perception.planes import Plane, remove_planes

__all__ = ["Cylinder", "SceneModel", "SceneObject", "parse_scene"]


@dataclass(frozen=True)
class Cylinder:
    """A cylinder found in the scene (the scene's frame, metres).

    Attributes:
        id: index in :attr:`SceneModel.cylinders`.
        object: id of the object it belongs to.
        center: (3,) on the axis, the middle of the inliers' extent along it.
        axis: (3,) unit direction.
        radius_m, length_m: size; length is the inliers' extent along the axis plus one voxel
            edge (each voxel centroid stands for the surface half a voxel either side of it).
        inliers: number of (voxel) points on it.
        arc_deg: how much of its circle the inliers cover.
        rms_m: RMS residual of its inliers.
        inlier_indices: indices into :attr:`SceneModel.points`.
    """

    id: int
    object: int
    center: np.ndarray
    axis: np.ndarray
    radius_m: float
    length_m: float
    inliers: int
    arc_deg: float
    rms_m: float
    inlier_indices: np.ndarray = field(repr=False)

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "object": self.object,
            "center": self.center.tolist(),
            "axis": self.axis.tolist(),
            "radius_m": self.radius_m,
            "length_m": self.length_m,
            "inliers": self.inliers,
        }


@dataclass(frozen=True)
class SceneObject:
    """One cluster (after merging pieces of one pipe): its point count, cylinders and graph."""

    id: int
    points: int
    cylinders: tuple[int, ...]
    graph: CylinderGraph

    def to_dict(self) -> dict:
        edges = [[self.graph.nodes[i].cylinder_id, self.graph.nodes[j].cylinder_id, d] for i, j, d in self.graph.edges]
        return {"id": self.id, "points": self.points, "cylinders": list(self.cylinders), "edges": edges}


@dataclass(frozen=True)
class SceneModel:
    """What :func:`parse_scene` found.

    Attributes:
        points: (M, 3) voxel centroids the stages worked on.
        normals: (M, 3) their unit normals.
        point_plane, point_object, point_cylinder: (M,) index of the plane / object / cylinder
            of each voxel point (-1 = none).
        voxel_of_input: (N,) voxel of each input point (-1 for non-finite input points and those out of range).
        planes, cylinders, objects, detections: the findings.
        noise_sigma_m: depth noise measured on the cloud (spread across local planes).
        timings_s: seconds per stage and ``total``.
    """

    points: np.ndarray = field(repr=False)
    normals: np.ndarray = field(repr=False)
    point_plane: np.ndarray = field(repr=False)
    point_object: np.ndarray = field(repr=False)
    point_cylinder: np.ndarray = field(repr=False)
    voxel_of_input: np.ndarray = field(repr=False)
    planes: tuple[Plane, ...]
    cylinders: tuple[Cylinder, ...]
    objects: tuple[SceneObject, ...]
    detections: tuple[Detection, ...]
    noise_sigma_m: float
    timings_s: dict[str, float]

    def with_detections(self, detections: Sequence[Detection], seconds: float | None = None) -> SceneModel:
        """A copy with these detections (and the matching time added to the timings)."""
        timings = dict(self.timings_s)
        if seconds is not None:
            timings["match"] = timings.get("match", 0.0) + seconds
            timings["total"] = timings.get("total", 0.0) + seconds
        return replace(self, detections=tuple(detections), timings_s=timings)

    def to_json(self) -> dict:
        """The JSON document of ``activepick parse``: planes, cylinders, objects, detections, timings_s."""
        return {
            "planes": [{"normal": p.normal.tolist(), "d": p.d, "inliers": p.inliers} for p in self.planes],
            "cylinders": [c.to_dict() for c in self.cylinders],
            "objects": [o.to_dict() for o in self.objects],
            "detections": [d.to_dict() for d in self.detections],
            "timings_s": dict(self.timings_s),
        }


def _cell_means(values: np.ndarray, cell: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) unit means of (N, 3) unit ``values`` grouped by ``cell`` (N,) in 0..n-1."""
    m = np.column_stack([np.bincount(cell, weights=values[:, k], minlength=n) for k in range(3)])
    return m / np.maximum(np.linalg.norm(m, axis=1), 1e-12)[:, None]


def _junctions(fits, gap_m: float, reach_m: float) -> list[tuple[int, int]]:
    """Pairs of non-parallel cylinders whose axes meet (within ``gap_m``) inside both extents
    (each extended by the other's radius and ``reach_m``: the part nearest a junction is often
    hidden or cut off)."""
    out = []
    for i in range(len(fits)):
        for j in range(i + 1, len(fits)):  # a few dozen cylinders a scene
            f, g = fits[i], fits[j]
            n = np.cross(f.axis, g.axis)
            nn = float(np.linalg.norm(n))
            if nn < np.sin(np.radians(30.0)):
                continue
            if abs((g.center - f.center) @ n) / nn > gap_m:  # distance between the axis lines
                continue
            tf, tg = closest_offsets(f.center, f.axis, g.center, g.axis)
            if abs(tf) <= f.length_m / 2 + g.radius_m + reach_m and abs(tg) <= g.length_m / 2 + f.radius_m + reach_m:
                out.append((i, j))
    return out


def _objects(points, point_cluster, n_clusters: int, fits, fit_clusters, parts):
    """The object of each cylinder and of each point, and the number of objects.

    Cylinders that are ``parts`` of one (meeting at a junction: the normal-angle condition of
    the clustering cuts a T or an elbow where its parts meet) are one object, and so are the
    pieces of one cylinder merged across clusters. Cylinders of one cluster that do not meet are
    not: pipes that touch fall into one cluster. A cluster's points off its cylinders go to the
    object of the cylinder of that cluster whose surface (within its extent) is nearest; a
    cluster without cylinders is an object of its own.

    Args:
        fit_clusters: per cylinder, the clusters its pieces came from.
        parts: index pairs of cylinders of one object.

    Returns:
        ``(fit_object (K,), point_object (N,) with -1 for points of no cluster, n_objects)``.
    """
    k = len(fits)
    _, fit_object = np.unique(_union_find(k, [list(p) for p in parts]), return_inverse=True)
    n_fit_objects = int(fit_object.max()) + 1 if k else 0
    member = np.zeros((n_clusters, k), bool)  # cluster x cylinder
    for i, clusters in enumerate(fit_clusters):
        member[clusters, i] = True
    bare = np.flatnonzero(~member.any(axis=1))
    cluster_object = np.full(n_clusters, -1, np.int64)
    cluster_object[bare] = n_fit_objects + np.arange(len(bare))
    cluster = np.maximum(point_cluster, 0)
    point_object = np.where(point_cluster >= 0, cluster_object[cluster], -1) if n_clusters else point_cluster.copy()
    todo = np.flatnonzero((point_cluster >= 0) & (point_object < 0))
    if len(todo):  # a few dozen cylinders a scene: one column each
        p = points[todo]
        dist = np.empty((len(todo), k))
        for i, f in enumerate(fits):
            t = (p - f.center) @ f.axis
            radial = np.abs(point_line_distance(p, f.center, f.axis) - f.radius_m)
            dist[:, i] = np.hypot(radial, np.maximum(np.abs(t) - 0.5 * f.length_m, 0.0))
        dist[~member[cluster[todo]]] = np.inf
        point_object[todo] = fit_object[np.argmin(dist, axis=1)]
    for i, f in enumerate(fits):
        point_object[f.inliers] = fit_object[i]
    return fit_object, point_object, n_fit_objects + len(bare)


def _union_find(n: int, groups: list[list[int]]) -> np.ndarray:
    parent = np.arange(n)

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for g in groups:
        for k in g[1:]:
            parent[root(k)] = root(g[0])
    return np.array([root(i) for i in range(n)])


def _load_libraries() -> None:
    """Import what the stages use lazily, before the clock starts: in a process's first parse the
    imports took ~1 s (Open3D 0.5 s, scipy.spatial 0.4 s) and were timed as the noise and plane
    stages; the PCL mug then read 0.73 s for 0.09 s of work."""
    import importlib

    for name in ("open3d", "scipy.sparse.csgraph", "scipy.spatial"):
        importlib.import_module(name)


def parse_scene(
    points: np.ndarray, config: ParseConfig | None = None, viewpoint: np.ndarray | None = None
) -> SceneModel:
    """Parse a cloud into planes, objects, cylinders and cylinder graphs.

    Args:
        points: (N, 3) cloud in any frame, metres; non-finite rows are ignored, and with a viewpoint
            those beyond ``config.voxel.max_range_m`` of it.
        config: every stage's parameters (defaults: :class:`ParseConfig`).
        viewpoint: the sensor position, (3,), or one per point, (N, 3) for a fused multi-view
            cloud. With it normals face the sensor and cylinder fits use the viewing rays
            (unbiased under depth noise); without it, fits use radial residuals.

    Returns:
        The frozen scene model (no detections: see :func:`perception.detect`).

    Raises:
        CloudError: when ``points`` is not (N, 3) or ``viewpoint`` does not fit it.
    """
    cfg = config or ParseConfig()
    rng = np.random.default_rng(cfg.seed)
    _load_libraries()
    timings: dict[str, float] = {}
    t_all = time.perf_counter()

    raw = np.asarray(points, dtype=np.float64)
    if raw.ndim != 2 or raw.shape[1] != 3:
        raise CloudError(f"points must be an (N, 3) array, got shape {raw.shape}")
    vp = None if viewpoint is None else np.asarray(viewpoint, float)
    if vp is not None and vp.shape not in ((3,), raw.shape):
        raise CloudError(f"viewpoint must be (3,) or (N, 3) like the points {raw.shape}; got {vp.shape}")
    used = finite_rows(raw)  # the input points the stages work on
    pts, rays_in = raw[used], None
    if vp is not None:
        rays_in = pts - (vp[used] if vp.ndim == 2 else vp)  # sensor to point
        dist = np.sqrt(np.einsum("ij,ij->i", rays_in, rays_in))
        if cfg.voxel.max_range_m is not None and not (near := dist <= cfg.voxel.max_range_m).all():
            used[used] = near
            pts, rays_in, dist = pts[near], rays_in[near], dist[near]
        rays_in /= np.maximum(dist, 1e-12)[:, None]

    t = time.perf_counter()
    vox, inverse = voxel_downsample(pts, cfg.voxel.voxel_m)
    counts = np.bincount(inverse, minlength=len(vox)).astype(np.float64)
    rays = None
    if rays_in is not None:
        rays = np.column_stack(
            [np.bincount(inverse, weights=rays_in[:, k], minlength=len(vox)) for k in range(3)]
        ).astype(np.float64)  # float even when there are no points (bincount's empty result is int)
        rays /= np.maximum(np.linalg.norm(rays, axis=1), 1e-12)[:, None]
    voxel_of_input = np.full(len(raw), -1, np.int64)
    voxel_of_input[used] = inverse
    timings["voxel"] = time.perf_counter() - t

    t = time.perf_counter()
    # the depth noise sets every distance threshold below (never below the configured ones)
    noise = estimate_noise(vox, rng)
    timings["noise"] = time.perf_counter() - t

    t = time.perf_counter()
    # planes on a coarse grid (cheap normals, few points), then their fine points by distance
    pc = cfg.planes
    coarse, fine_to_coarse = voxel_downsample(vox, pc.coarse_voxel_m)
    coarse_normals = estimate_normals(coarse, 2.5 * pc.coarse_voxel_m, cfg.normals.max_nn)
    min_plane = max(int(pc.min_area_m2 / pc.coarse_voxel_m**2), 10)
    planes, coarse_plane = remove_planes(
        coarse,
        coarse_normals,
        distance_m=max(pc.distance_m, pc.coarse_noise_sigmas * noise),
        normal_angle_deg=pc.normal_angle_deg,
        min_inliers=min_plane,
        max_planes=pc.max_planes,
        hypotheses=pc.hypotheses,
        sample_size=pc.sample_size,
        rng=rng,
        connect_m=1.5 * pc.coarse_voxel_m,
        rays=None if rays is None else _cell_means(rays, fine_to_coarse, len(coarse)),
        max_convexity_per_m=pc.max_convexity_per_m,
    )
    point_plane = np.full(len(vox), -1, np.int64)
    if planes:
        from scipy.spatial import cKDTree

        pn = np.array([p.normal for p in planes])
        pd = np.array([p.d for p in planes])
        band = max(pc.remove_distance_m, pc.noise_sigmas * noise)
        # a fine point is on plane k when it is within the band of k and in or next to one of
        # k's coarse cells (one cell of dilation takes the plane's rim and corners too)
        on_any = np.flatnonzero(coarse_plane >= 0)
        off = np.flatnonzero(coarse_plane < 0)
        dilated = coarse_plane.copy()
        if len(on_any) and len(off):
            _, near = cKDTree(coarse[on_any]).query(coarse[off], k=1, distance_upper_bound=1.8 * pc.coarse_voxel_m)
            has = near < len(on_any)
            dilated[off[has]] = coarse_plane[on_any[near[has]]]
        k_of = dilated[fine_to_coarse]
        idx_on = np.flatnonzero(k_of >= 0)
        dist = np.einsum("ij,ij->i", vox[idx_on], pn[k_of[idx_on]]) + pd[k_of[idx_on]]
        keep = np.abs(dist) < band
        point_plane[idx_on[keep]] = k_of[idx_on[keep]]
        counts_plane = np.bincount(point_plane[point_plane >= 0], minlength=len(planes))
        planes = [Plane(p.normal, p.d, int(n)) for p, n in zip(planes, counts_plane, strict=True)]
    timings["planes"] = time.perf_counter() - t

    t = time.perf_counter()
    normals = np.zeros_like(vox)
    rest = np.flatnonzero(point_plane < 0)
    nc = cfg.normals
    normal_radius = max(nc.radius_m, nc.noise_sigmas * noise)
    # the neighbour cap grows with the neighbourhood's area: a fixed cap would silently shrink a
    # noise-widened radius back to the floor's (30 neighbours of 4 mm voxels lie within ~12 mm)
    normals[rest] = estimate_normals(vox[rest], normal_radius, round(nc.max_nn * (normal_radius / nc.radius_m) ** 2))
    if rays is not None:
        normals[np.einsum("ij,ij->i", normals, rays) > 0] *= -1  # face the sensor
    if planes:
        # second pass with the fine normals: any remaining point within the band of a plane whose
        # normal agrees with it is on it (what the coarse cells missed at the plane's borders, or
        # where a noisy plane fit leans across two parallel surfaces)
        cos_min = np.cos(np.radians(pc.normal_angle_deg))
        dist = np.abs(vox[rest] @ pn.T + pd)  # (R, P)
        agree = np.abs(normals[rest] @ pn.T) > cos_min
        score = np.where((dist < band) & agree, dist, np.inf)
        k = np.argmin(score, axis=1)
        hit = np.isfinite(score[np.arange(len(rest)), k])
        point_plane[rest[hit]] = k[hit]
        rest = rest[~hit]
        counts_plane = np.bincount(point_plane[point_plane >= 0], minlength=len(planes))
        planes = [Plane(p.normal, p.d, int(n)) for p, n in zip(planes, counts_plane, strict=True)]
    timings["normals"] = time.perf_counter() - t

    t = time.perf_counter()
    cc = cfg.clusters
    cluster_of_rest = euclidean_clusters(
        vox[rest],
        normals[rest],
        distance_m=cc.distance_m,
        normal_angle_deg=cc.normal_angle_deg,
        min_points=cc.min_points,
    )
    n_clusters = int(cluster_of_rest.max()) + 1 if len(cluster_of_rest) else 0
    point_cluster = np.full(len(vox), -1, np.int64)
    point_cluster[rest] = cluster_of_rest
    timings["clusters"] = time.perf_counter() - t

    t = time.perf_counter()
    yc = cfg.cylinders
    distance = max(yc.distance_m, yc.noise_sigmas * noise)
    # normals tell a branch's start from a surface's noisy fringe only while the noise is small
    # against the inlier band (it is at its floor): noise-free templates, close views
    low_noise = yc.noise_sigmas * noise <= yc.distance_m
    order = np.argsort(point_cluster, kind="stable")
    bounds = np.searchsorted(point_cluster[order], np.arange(-1, n_clusters + 1))
    fits, fit_cluster = [], []
    for k in range(n_clusters):
        idx = order[bounds[k + 1] : bounds[k + 2]]
        sub = extract_cylinders(
            vox[idx],
            normals[idx],
            radius_min_m=yc.radius_min_m,
            radius_max_m=yc.radius_max_m,
            distance_m=distance,
            normal_angle_deg=yc.normal_angle_deg,
            min_inliers=yc.min_inliers,
            min_arc_deg=yc.min_arc_deg,
            narrow_arc_deg=yc.narrow_arc_deg,
            max_cylinders=yc.max_cylinders,
            batches=yc.batches,
            batch_size=yc.batch_size,
            sample_size=yc.sample_size,
            pair_max_distance_m=yc.pair_max_distance_m,
            max_gap_m=yc.max_gap_m,
            rng=rng,
            rays=None if rays is None else rays[idx],
            weights=counts[idx],
            refine_points=yc.refine_points,
            min_length_m=yc.min_length_m,
            point_spacing_m=cfg.voxel.voxel_m,
            low_noise=low_noise,
            trim_slice_m=yc.trim_slice_m,
            split_radius_m=yc.merge_radius_m,
            refit_shared=yc.refit_shared,
        )
        for f in sub:
            fits.append(replace(f, inliers=idx[f.inliers], withheld=idx[f.withheld]))
            fit_cluster.append(k)
    merged, groups = merge_collinear(
        fits,
        vox,
        angle_deg=yc.merge_angle_deg,
        radius_tol_m=yc.merge_radius_m,
        offset_m=yc.merge_offset_m,
        max_gap_m=yc.merge_gap_m,
        loss_scale_m=distance,
        rays=rays,
        weights=counts,
        point_spacing_m=cfg.voxel.voxel_m,
    )
    # a wrong model collects the points within its band of any surface it passes near: the band
    # widens with the noise, and so does the evidence a cylinder needs (measured on the bench's
    # scenes at 0.16-0.3 px: false cylinders had 86-250 inliers, true ones 245 or more). Checked
    # once the pieces of a pipe are merged, so that they count together.
    min_inliers = yc.min_inliers * distance / yc.distance_m
    strong = [
        k
        for k, f in enumerate(merged)
        if arc_supported(
            vox[f.inliers], f.center, f.axis, f.arc_deg, min_inliers, yc.min_arc_deg, yc.narrow_arc_deg, distance
        )
    ]
    merged, groups = [merged[k] for k in strong], [groups[k] for k in strong]
    # a narrow strip's radius is too loose to merge it with the pipe it is a piece of: it goes
    dup = set(narrow_duplicates(merged, vox, yc.min_arc_deg, distance))
    merged, groups = (
        [f for k, f in enumerate(merged) if k not in dup],
        [g for k, g in enumerate(groups) if k not in dup],
    )
    cluster_groups = [[fit_cluster[g] for g in grp] for grp in groups]
    cos_inlier = np.cos(np.radians(yc.normal_angle_deg))
    clustered = np.flatnonzero(point_cluster >= 0)
    # what the stages after the extraction share: their inlier band, how they refit a cylinder,
    # and the radii it may end with
    refit = dict(
        band_m=distance,
        loss_scale_m=distance,
        radius_min_m=yc.radius_min_m,
        radius_max_m=yc.radius_max_m,
        rays=rays,
        weights=counts,
    )

    def nobodys(fits: list) -> np.ndarray:
        """The clustered points no cylinder holds."""
        return np.setdiff1d(clustered, np.concatenate([f.inliers for f in fits]))

    if yc.extend_pieces and merged:
        merged, pieces = extend_along_axes(
            merged,
            vox,
            normals,
            nobodys(merged),
            band_m=distance,
            cos_min=cos_inlier,
            reach_m=yc.merge_gap_m,
            max_gap_m=yc.max_gap_m,
            min_inliers=yc.min_inliers,
            min_arc_deg=yc.min_arc_deg if yc.narrow_arc_deg is None else min(yc.min_arc_deg, yc.narrow_arc_deg),
            loss_scale_m=distance,
            rays=rays,
            weights=counts,
            spacing_m=cfg.voxel.voxel_m,
            radius_tol_m=yc.merge_radius_m,
        )
        cluster_groups = [
            sorted(set(grp) | set(np.unique(point_cluster[piece]).tolist()))
            for grp, piece in zip(cluster_groups, pieces, strict=True)
        ]
    junctions = _junctions(merged, yc.junction_gap_m, yc.junction_reach_m)
    if yc.refit_junctions and junctions:
        merged = refit_at_junctions(
            merged,
            vox,
            junctions,
            min_inliers=yc.min_inliers,
            normals=normals,
            cos_min=cos_inlier,
            same_size_m=yc.merge_radius_m,
            **refit,
        )
    if yc.claim_free and merged:
        free = nobodys(merged)
        merged = claim_free_points(
            merged,
            vox,
            normals,
            [free[np.isin(point_cluster[free], grp)] for grp in cluster_groups],
            junctions,
            cos_min=cos_inlier,
            surface_share=yc.claim_surface_share,
            neighbour_radius_m=normal_radius,
            **refit,
        )
    if yc.drop_plane_ends and merged:
        merged = drop_ends_on_planes(
            merged,
            vox,
            planes,
            spacing_m=cfg.voxel.voxel_m,
            **refit,
        )
    if yc.drop_flat and merged:
        kept = [k for k, f in enumerate(merged) if not flatter_than_cylinder(vox[f.inliers], f.center, f.axis)]
        if len(kept) < len(merged):
            new_index = {k: i for i, k in enumerate(kept)}
            merged = [merged[k] for k in kept]
            cluster_groups = [cluster_groups[k] for k in kept]
            junctions = [(new_index[i], new_index[j]) for i, j in junctions if i in new_index and j in new_index]
    timings["cylinders"] = time.perf_counter() - t

    t = time.perf_counter()
    # a fitting's parts are of one pipe size: a pipe of another size whose end lies against
    # another's side meets it like a branch, and is not a part of it
    parts = [(i, j) for i, j in junctions if abs(merged[i].radius_m - merged[j].radius_m) <= yc.merge_radius_m]
    fit_object, point_object, n_objects = _objects(vox, point_cluster, n_clusters, merged, cluster_groups, parts)
    # ids: by object, then by size (the graph's insertion order: largest primitive first)
    order_fits = sorted(range(len(merged)), key=lambda i: (fit_object[i], -len(merged[i].inliers)))
    cylinders: list[Cylinder] = []
    point_cylinder = np.full(len(vox), -1, np.int64)
    for new_id, i in enumerate(order_fits):
        f = merged[i]
        cylinders.append(
            Cylinder(
                new_id,
                int(fit_object[i]),
                f.center,
                f.axis,
                float(f.radius_m),
                float(f.length_m) + cfg.voxel.voxel_m,
                len(f.inliers),
                f.arc_deg,
                f.rms_m,
                f.inliers,
            )
        )
        point_cylinder[f.inliers] = new_id
    objects = []
    n_points = np.bincount(point_object[point_object >= 0], minlength=n_objects)
    for o in range(n_objects):
        cyl = [c for c in cylinders if c.object == o]
        graph = build_graph([Node(c.id, c.radius_m, c.length_m, c.center, c.axis) for c in cyl])
        objects.append(SceneObject(o, int(n_points[o]), tuple(c.id for c in cyl), graph))
    timings["graph"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_all
    for a in (vox, normals, point_plane, point_object, point_cylinder, voxel_of_input):
        a.flags.writeable = False  # the model is frozen: so are its arrays
    return SceneModel(
        points=vox,
        normals=normals,
        point_plane=point_plane,
        point_object=point_object,
        point_cylinder=point_cylinder,
        voxel_of_input=voxel_of_input,
        planes=tuple(planes),
        cylinders=tuple(cylinders),
        objects=tuple(objects),
        detections=(),
        noise_sigma_m=noise,
        timings_s=timings,
    )
