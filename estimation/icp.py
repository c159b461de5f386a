"""Scan-to-scan edges between camera views: KISS-ICP seeded, Open3D refined, information from correspondences.

KISS-ICP's pipeline defaults are for LiDAR; here its lower-level API is configured for a depth
camera (voxel of millimetres, kernel from the sensor noise) as a robust coarse step, then Open3D's
point-to-plane (or generalized) ICP refines it. The information matrix is the point-to-plane one
of the final correspondences (it knows that a plane lets the scans slide), scaled down for the
correlation of neighbouring points' errors, and mapped to GTSAM's tangent of the edge.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from estimation.config import IcpConfig
from estimation.errors import RegistrationError
from estimation.graph import Edge
from estimation.poses import adjoint, inv


@dataclass(frozen=True)
class PairRegistration:
    """One registered pair: ``T_target_source`` (camera frames) and how much to trust it.

    Attributes:
        T_target_source: (4, 4) the refined relative pose.
        information: (6, 6) GTSAM-ordered information of the right perturbation of ``T_target_source``.
        overlap: share of the source points with a correspondence within the refinement distance.
        rmse_m: RMS point-to-plane distance of those correspondences.
        coarse_shift_m: how far KISS-ICP moved the seed (translation), a sanity figure.
    """

    T_target_source: np.ndarray
    information: np.ndarray
    overlap: float
    rmse_m: float
    coarse_shift_m: float


class ScanSet:
    """The scans of one alignment, preprocessed once and reused for every pair and every re-run.

    Args:
        clouds_camera: per view (N_i, 3) points in that view's camera frame, metres.
        config: ICP settings.
        intrinsics: (fx, fy, cx, cy, width, height) of the depth camera. With them each pair keeps
            only the source points the target camera could see (inside its image, not behind its
            surface): points beyond the target's image border would otherwise pull towards the
            border's points and bias a partly overlapping pair by up to the correspondence distance.
    """

    def __init__(
        self,
        clouds_camera: Sequence[np.ndarray],
        config: IcpConfig | None = None,
        intrinsics: Sequence[float] | None = None,
    ):
        import open3d as o3d

        self.config = config or IcpConfig()
        self._o3d = o3d
        self.coarse: list[np.ndarray] = []  # KISS-ICP source, ~1.5 voxels apart
        self.fine: list = []  # Open3D target with normals, refine_voxel_m apart
        self.source: list = []  # Open3D refinement source, refine_source_voxel_m apart
        self.zbuffer: list[np.ndarray] = []  # per view its depth image (nearest point a pixel), inf = none
        self.intrinsics = None if intrinsics is None else tuple(float(v) for v in intrinsics)
        if self.intrinsics is not None and len(self.intrinsics) != 6:
            raise RegistrationError(f"intrinsics must be (fx, fy, cx, cy, width, height), got {intrinsics}")
        self._maps: dict[int, object] = {}
        self._trees: dict[int, object] = {}
        for pts in clouds_camera:
            self.add(pts)

    def pop(self) -> None:
        """Forget the last scan added (a view the alignment could not take)."""
        k = len(self.fine) - 1
        for lst in (self.coarse, self.fine, self.source, self.zbuffer):
            if len(lst) > k:
                lst.pop()
        self._maps.pop(k, None)
        self._trees.pop(k, None)

    def add(self, points_camera: np.ndarray) -> int:
        """Preprocess one more scan ((N, 3) in its camera frame, metres); returns its index."""
        o3d = self._o3d
        from kiss_icp.voxelization import voxel_down_sample

        c = self.config
        k = len(self.fine)
        pts = np.asarray(points_camera, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise RegistrationError(f"cloud {k} must be (N, 3), got {pts.shape}")
        r = np.linalg.norm(pts, axis=1)
        pts = pts[np.isfinite(r) & (r >= c.min_range_m) & (r <= c.max_range_m)]
        if len(pts) < c.min_points:
            raise RegistrationError(f"cloud {k} has {len(pts)} points in range, need >= {c.min_points}")
        fine = voxel_down_sample(pts, c.refine_voxel_m)
        self.coarse.append(voxel_down_sample(fine, 1.5 * c.voxel_m))
        p = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(fine))
        p.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=c.normal_radius_m, max_nn=c.normal_max_nn))
        p.orient_normals_towards_camera_location(np.zeros(3))
        self.fine.append(p)
        src = p.voxel_down_sample(c.refine_source_voxel_m)  # normals averaged per voxel
        src.normalize_normals()
        self.source.append(src)
        if self.intrinsics is not None:
            self.zbuffer.append(self._zbuffer(pts))
        return k

    def __len__(self) -> int:
        return len(self.fine)

    def _inlier_share(self, points_source: np.ndarray, target: int, T: np.ndarray, distance_m: float) -> float:
        """Share of source points within ``distance_m`` of the target's points at pose ``T`` (k-d tree, cached)."""
        from scipy.spatial import cKDTree

        if target not in self._trees:
            self._trees[target] = cKDTree(np.asarray(self.fine[target].points))
        d, _ = self._trees[target].query(points_source @ T[:3, :3].T + T[:3, 3], distance_upper_bound=distance_m)
        return float(np.mean(np.isfinite(d)))

    def _zbuffer(self, pts: np.ndarray) -> np.ndarray:
        fx, fy, cx, cy, w, h = self.intrinsics
        z = pts[:, 2]
        ok = z > 0
        u = np.rint(fx * pts[ok, 0] / z[ok] + cx).astype(np.int64)
        v = np.rint(fy * pts[ok, 1] / z[ok] + cy).astype(np.int64)
        inside = (u >= 0) & (u < int(w)) & (v >= 0) & (v < int(h))
        zb = np.full((int(h), int(w)), np.inf)
        np.minimum.at(zb, (v[inside], u[inside]), z[ok][inside])
        return zb

    def _visible(
        self,
        points_source: np.ndarray,
        target: int,
        T_target_source: np.ndarray,
        tolerance_m: float | None = None,
        normals_source: np.ndarray | None = None,
    ) -> np.ndarray:
        """Mask of source points the target camera sees at this relative pose (all True without intrinsics).

        Seen: inside the target image, not behind the target's surface, and (with normals) facing
        the target camera -- the far face of a thin wall faces away from it.
        """
        if self.intrinsics is None:
            return np.ones(len(points_source), dtype=bool)
        fx, fy, cx, cy, w, h = self.intrinsics
        m = self.config.visibility_margin_px
        p = points_source @ T_target_source[:3, :3].T + T_target_source[:3, 3]
        facing = np.ones(len(p), dtype=bool)
        if normals_source is not None:
            n = normals_source @ T_target_source[:3, :3].T
            facing = np.einsum("ij,ij->i", n, -p) > self.config.min_facing_cos * np.linalg.norm(p, axis=1)
        z = p[:, 2]
        ok = z > 1e-6
        u = np.full(len(p), -1, dtype=np.int64)
        v = np.full(len(p), -1, dtype=np.int64)
        u[ok] = np.rint(fx * p[ok, 0] / z[ok] + cx).astype(np.int64)
        v[ok] = np.rint(fy * p[ok, 1] / z[ok] + cy).astype(np.int64)
        ok &= (u >= m) & (u < int(w) - m) & (v >= m) & (v < int(h) - m)
        zb = np.full(len(p), np.inf)
        zb[ok] = self.zbuffer[target][v[ok], u[ok]]
        # seen: the target has depth there and the point is not behind that surface
        tol = self.config.visibility_tolerance_m if tolerance_m is None else tolerance_m
        return ok & facing & np.isfinite(zb) & (z <= zb + tol)

    def _map(self, k: int):
        from kiss_icp.mapping import VoxelHashMap

        if k not in self._maps:
            c = self.config
            m = VoxelHashMap(voxel_size=c.voxel_m, max_distance=c.max_range_m, max_points_per_voxel=20)
            m.add_points(np.asarray(self.fine[k].points))
            self._maps[k] = m
        return self._maps[k]

    def register(self, source: int, target: int, T_target_source_init: np.ndarray) -> PairRegistration:
        """Register scan ``source`` onto scan ``target`` from the seed ``T_target_source_init``.

        Raises:
            RegistrationError: the overlap after refinement is below ``config.min_overlap``.
        """
        from kiss_icp.registration import Registration

        o3d = self._o3d
        c = self.config
        sigma = c.sensor_sigma_m
        reg = Registration(c.kiss_iterations, 1e-4, c.threads)
        T0 = np.asarray(T_target_source_init, dtype=np.float64)
        coarse = self.coarse[source]
        coarse = coarse[self._visible(coarse, target, T0)]
        if len(coarse) < 10:
            raise RegistrationError(f"scans {source} -> {target}: the target camera sees {len(coarse)} source points")
        T1 = reg.align_points_to_map(
            points=coarse,
            voxel_map=self._map(target),
            initial_guess=T0,
            max_correspondance_distance=c.coarse_max_distance_m,
            kernel=sigma,
        )
        T1 = np.asarray(T1)
        tgt = self.fine[target]
        src = self.source[source]
        pts, nrm_s = np.asarray(src.points), np.asarray(src.normals)
        if self.intrinsics is not None:
            src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[self._visible(pts, target, T1, None, nrm_s)]))
        R = o3d.pipelines.registration
        # KISS-ICP is point-to-point: on scenes dominated by planes it can slide away from a good
        # seed. Keep its pose only if more source points land within the inlier distance there.
        gate = c.refine_kernel_m if c.refine_kernel_m > 0 else c.refine_max_distance_m
        if self._inlier_share(coarse, target, T1, gate) < self._inlier_share(coarse, target, T0, gate):
            T1 = T0
        crit = R.ICPConvergenceCriteria(relative_fitness=1e-7, relative_rmse=1e-7, max_iteration=c.refine_iterations)
        if c.refine == "point_to_plane":
            # a robust loss: surfaces seen in one view only give wrong correspondences within the distance
            # (coarse to fine: a wide Huber pass pulls in what the narrow Tukey pass would ignore)
            if c.refine_coarse_distance_m > c.refine_max_distance_m:
                wide = R.TransformationEstimationPointToPlane(R.HuberLoss(k=c.refine_coarse_distance_m / 3))
                T1 = np.asarray(R.registration_icp(src, tgt, c.refine_coarse_distance_m, T1, wide, crit).transformation)
            loss = R.TukeyLoss(k=c.refine_kernel_m) if c.refine_kernel_m > 0 else R.L2Loss()
            p2l = R.TransformationEstimationPointToPlane(loss)
            res = R.registration_icp(src, tgt, c.refine_max_distance_m, T1, p2l, crit)
            if self.intrinsics is not None:
                # close to the solution now: cull again, tightly, so that the far side of a thin
                # wall (seen by the source camera only) cannot be matched to its near side
                T2 = np.array(res.transformation)
                keep = self._visible(pts, target, T2, c.visibility_tolerance_fine_m, nrm_s)
                src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[keep]))
                res = R.registration_icp(src, tgt, c.refine_max_distance_m, T2, p2l, crit)
        elif c.refine == "generalized":
            src = self.fine[source]  # generalized ICP needs both clouds equally dense
            res = R.registration_generalized_icp(
                src, tgt, c.refine_max_distance_m, T1, R.TransformationEstimationForGeneralizedICP(), crit
            )
        else:
            res = R.evaluate_registration(src, tgt, c.refine_max_distance_m, T1)
        T = np.array(res.transformation) if c.refine != "none" else T1
        corr = np.asarray(res.correspondence_set)
        # of all source points (of the cloud that was registered: generalized ICP takes the denser one)
        every = self.fine[source] if c.refine == "generalized" else self.source[source]
        overlap = len(corr) / max(len(every.points), 1)
        if overlap < c.min_overlap or len(corr) < 6:
            raise RegistrationError(
                f"scans {source} -> {target}: overlap {overlap:.2f} after ICP, need >= {c.min_overlap}"
            )
        p = np.asarray(src.points)[corr[:, 0]] @ T[:3, :3].T + T[:3, 3]  # source points in the target frame
        q = np.asarray(tgt.points)[corr[:, 1]]
        nrm = np.asarray(tgt.normals)[corr[:, 1]]
        d = np.einsum("ij,ij->i", p - q, nrm)
        if c.refine_kernel_m > 0:  # the information counts the inliers of the robust loss only
            keep = np.abs(d) < c.refine_kernel_m
            p, nrm, d = p[keep], nrm[keep], d[keep]
        rmse = float(np.sqrt(np.mean(d**2)))
        # Point-to-plane rows for a left perturbation exp(xi) T: [(p x n)^T, n^T]; GTSAM's right one is
        # xi = Ad_T eta, so info_right = Ad^T info_left Ad. Residual variance: the sensor's, not the fit's
        # (a lucky small rmse must not make an edge overconfident).
        Jl = np.hstack([np.cross(p, nrm), nrm])
        var = max(sigma, rmse) ** 2
        info_left = (Jl.T @ Jl) / var
        Ad = adjoint(T)
        info = Ad.T @ info_left @ Ad
        return PairRegistration(
            _repeatable(T),
            _repeatable(0.5 * (info + info.T)),
            float(overlap),
            rmse,
            float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])),
        )


def _repeatable(a: np.ndarray, bits: int = 32) -> np.ndarray:
    """``a`` with every mantissa rounded to ``bits`` bits (2e-10 relative).

    KISS-ICP's and Open3D's parallel reductions add in a varying order, so the same registration
    differs from run to run in its last bits (1e-16 measured); the thresholds downstream (RANSAC,
    IK, a planner's checks) turn that into different runs. Rounding far above that, and far below
    any accuracy that matters, makes runs repeat.
    """
    m, e = np.frexp(np.asarray(a, dtype=np.float64))
    return np.ldexp(np.round(np.ldexp(m, bits)), e - bits)


def candidate_pairs(T_base_camera: Sequence[np.ndarray], max_distance_m: float) -> list[tuple[int, int]]:
    """View pairs whose camera centres are within ``max_distance_m`` (all pairs of a few views)."""
    c = np.array([T[:3, 3] for T in T_base_camera])
    return [(i, j) for i, j in combinations(range(len(c)), 2) if np.linalg.norm(c[i] - c[j]) <= max_distance_m]


def scan_edges(
    scans: ScanSet,
    T_base_camera: Sequence[np.ndarray],
    information_scale: float,
    pairs: Sequence[tuple[int, int]] | None = None,
) -> tuple[tuple[Edge, ...], tuple[PairRegistration, ...], tuple[tuple[int, int], ...]]:
    """Edges ``T_ci_cj`` between overlapping views, each seeded by the current camera poses.

    Pairs whose registration fails the overlap check are left out (and reported by omission).

    Returns:
        The graph edges, the registrations behind them, and the pairs that were dropped.
    """
    if pairs is None:
        pairs = candidate_pairs(T_base_camera, scans.config.max_pairs_distance_m)
    edges, regs, dropped = [], [], []
    for i, j in pairs:
        seed = inv(T_base_camera[i]) @ T_base_camera[j]  # T_ci_cj: source j into target i
        try:
            r = scans.register(j, i, seed)
        except RegistrationError:
            dropped.append((i, j))
            continue
        edges.append(Edge(i, j, r.T_target_source, r.information * information_scale))
        regs.append(r)
    return tuple(edges), tuple(regs), tuple(dropped)
