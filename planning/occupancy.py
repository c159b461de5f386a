"""An occupancy grid of the workspace (unknown / free / occupied), built by ray casting.

Every depth frame carves free space along its rays and marks the voxels its points fall in
as occupied, in log-odds so that later frames can overturn earlier ones. The grid answers
the two questions of the active-perception loop: which space is still unknown (for the
planner, which must not sweep through it) and how much unknown a candidate view would see.
Everything is vectorised: rays are sampled at half a voxel and counted with ``bincount``.
"""

from __future__ import annotations

import numpy as np

from planning.errors import PlanningInputError

UNKNOWN, FREE, OCCUPIED = 0, 1, 2

# Log-odds increments of one frame's evidence, and the clamp that keeps the grid responsive.
_L_HIT, _L_MISS, _L_MIN, _L_MAX = 0.85, -0.4, -2.0, 3.5


class OccupancyGrid:
    """A dense voxel grid over an axis-aligned box of the base frame.

    Args:
        lower_m, upper_m: opposite corners of the box (base frame, metres).
        voxel_m: edge of a voxel, metres.
    """

    def __init__(self, lower_m, upper_m, voxel_m: float = 0.01):
        lower, upper = np.asarray(lower_m, float), np.asarray(upper_m, float)
        if lower.shape != (3,) or upper.shape != (3,) or np.any(upper <= lower):
            raise PlanningInputError(f"grid needs lower < upper, 3 values each; got {lower_m} and {upper_m}")
        if not voxel_m > 0:
            raise PlanningInputError(f"voxel_m must be > 0, got {voxel_m}")
        self.voxel_m = float(voxel_m)
        self.lower = lower
        self.shape = tuple(int(n) for n in np.ceil((upper - lower) / voxel_m))
        if np.prod(self.shape) > 200_000_000:
            raise PlanningInputError(f"grid of {self.shape} voxels is too large; use a coarser voxel_m")
        self.upper = lower + np.array(self.shape) * voxel_m
        self.log_odds = np.zeros(self.shape, np.float32)
        self.observed = np.zeros(self.shape, bool)

    # -- indexing -------------------------------------------------------------------------------

    def index(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat voxel indices of ``points`` (N, 3) and a mask of those inside the grid."""
        ijk = np.floor((np.asarray(points, float) - self.lower) / self.voxel_m).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < self.shape), axis=-1)
        flat = np.ravel_multi_index(tuple(np.where(inside[..., None], ijk, 0).T), self.shape).T
        return flat, inside

    def centers(self, flat: np.ndarray) -> np.ndarray:
        """Centres (N, 3) of voxels given by flat index."""
        ijk = np.stack(np.unravel_index(flat, self.shape), axis=-1)
        return self.lower + (ijk + 0.5) * self.voxel_m

    # -- updates --------------------------------------------------------------------------------

    def integrate(
        self, points_base: np.ndarray, origin_base: np.ndarray, max_free_rays: int = 40_000, seed: int = 0
    ) -> None:
        """Add one frame: ``points_base`` (N, 3) seen from the sensor at ``origin_base`` (3,).

        Args:
            max_free_rays: rays used to carve free space (a seeded subsample; every point
                still marks its voxel occupied).
        """
        pts = np.asarray(points_base, float).reshape(-1, 3)
        origin = np.asarray(origin_base, float).reshape(3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        size = self.log_odds.size
        hit_flat, inside = self.index(pts)
        hit = np.bincount(hit_flat[inside], minlength=size) > 0

        rays = pts
        if len(rays) > max_free_rays:
            rays = rays[np.random.default_rng(seed).choice(len(rays), max_free_rays, replace=False)]
        miss = np.zeros(size, bool)
        if len(rays):
            d = rays - origin
            length = np.linalg.norm(d, axis=1)
            step = 0.5 * self.voxel_m
            n_steps = int(np.ceil(length.max() / step))
            for chunk in range(0, len(rays), 4096):  # bounded memory: 4096 rays x n_steps samples
                dc, lc = d[chunk : chunk + 4096], length[chunk : chunk + 4096]
                t = np.arange(n_steps) * step
                # stop one voxel short of the return: that voxel holds the surface
                keep = t[None, :] < (lc[:, None] - self.voxel_m)
                s = origin + (dc / lc[:, None])[:, None, :] * t[None, :, None]
                flat, ok = self.index(s[keep])
                miss |= np.bincount(flat[ok], minlength=size) > 0
        miss &= ~hit
        lo = self.log_odds.reshape(-1)
        lo[hit] += _L_HIT
        lo[miss] += _L_MISS
        np.clip(lo, _L_MIN, _L_MAX, out=lo)
        self.observed.reshape(-1)[hit | miss] = True

    def integrate_depth(
        self, depth: np.ndarray, intrinsics, T_base_camera: np.ndarray, stride: int = 2, seed: int = 0
    ) -> None:
        """Add one depth frame taken from ``T_base_camera`` (pixels subsampled by ``stride``)."""
        from perception.depth import depth_to_cloud

        depth = np.asarray(depth)
        sub = np.zeros_like(depth)
        sub[::stride, ::stride] = depth[::stride, ::stride]
        pts = depth_to_cloud(sub, intrinsics, T_frame_camera=T_base_camera)
        self.integrate(pts, np.asarray(T_base_camera)[:3, 3], seed=seed)

    # -- queries --------------------------------------------------------------------------------

    def states(self) -> np.ndarray:
        """(nx, ny, nz) uint8: UNKNOWN, FREE or OCCUPIED."""
        out = np.full(self.shape, UNKNOWN, np.uint8)
        out[self.observed & (self.log_odds < 0)] = FREE
        out[self.observed & (self.log_odds > 0)] = OCCUPIED
        return out

    def state_at(self, points: np.ndarray) -> np.ndarray:
        """State of the voxel of each point (N,); points outside the grid are UNKNOWN."""
        flat, inside = self.index(points)
        return np.where(inside, self.states().reshape(-1)[flat], UNKNOWN)

    def unknown_voxels(self, lower_m=None, upper_m=None) -> np.ndarray:
        """Centres (M, 3) of the unknown voxels, optionally within a sub-box."""
        centres = self.centers(np.flatnonzero(self.states().reshape(-1) == UNKNOWN))
        if lower_m is not None:
            centres = centres[np.all(centres >= lower_m, axis=1)]
        if upper_m is not None:
            centres = centres[np.all(centres <= upper_m, axis=1)]
        return centres

    def visible(
        self,
        targets_base: np.ndarray,
        origin_base: np.ndarray,
        states: np.ndarray | None = None,
        margin_voxels: float = 1.5,
    ) -> np.ndarray:
        """Which targets (N, 3) a sensor at ``origin_base`` would see: no occupied voxel between.

        The last ``margin_voxels`` of each line of sight do not block: 1.5 (the default) spares
        the target's own voxel and the one before it, for a surface point, which sits in an
        occupied or unknown voxel; a voxel centre as the target needs only its own (0.75), else
        the unknown inside of a seen pipe would count as visible from where it was seen.
        Pass ``states`` (from :meth:`states`) to reuse it across calls.
        """
        return self.line_of_sight(targets_base, origin_base, states, margin_voxels)[0]

    def line_of_sight(
        self,
        targets_base: np.ndarray,
        origin_base: np.ndarray,
        states: np.ndarray | None = None,
        margin_voxels: float = 1.5,
        counted: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per target (N, 3): no occupied voxel on the line of sight (N,) bool, and the unknown
        voxels it crosses (N,) float (half-voxel samples counted as halves).

        ``margin_voxels`` and ``states`` as in :meth:`visible`; ``counted`` (grid-shaped bool):
        only unknown voxels there are counted (None: all of them).
        """
        targets = np.asarray(targets_base, float).reshape(-1, 3)
        if not len(targets):
            return np.zeros(0, bool), np.zeros(0)
        states = (self.states() if states is None else states).reshape(-1)
        origin = np.asarray(origin_base, float).reshape(3)
        d = targets - origin
        length = np.linalg.norm(d, axis=1)
        step = 0.5 * self.voxel_m
        t = np.arange(int(np.ceil(length.max() / step))) * step
        keep = t[None, :] < (length[:, None] - margin_voxels * self.voxel_m)
        s = origin + (d / length[:, None])[:, None, :] * t[None, :, None]
        flat, inside = self.index(s.reshape(-1, 3))
        on_ray = inside & keep.reshape(-1)
        state = states[flat]
        blocked = ((state == OCCUPIED) & on_ray).reshape(len(targets), -1).any(axis=1)
        unknown = (state == UNKNOWN) & on_ray
        if counted is not None:
            unknown &= counted.reshape(-1)[flat]
        unknown = unknown.reshape(len(targets), -1).sum(axis=1) * 0.5
        return ~blocked, unknown
