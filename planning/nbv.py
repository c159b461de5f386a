"""Next best view: candidate camera poses, the hypotheses of what is still hidden, and scores.

A candidate's score is the number of still-unknown surface samples of the hypothesised
object it would see, plus a weighted count of unknown voxels in its view (general
information gain), minus a weighted motion cost. Seen means: inside the image and the depth
range, facing the camera, and no occupied voxel on the line of sight
(:meth:`planning.occupancy.OccupancyGrid.line_of_sight`); each unknown voxel the line crosses
may hide it too, so a sample counts with the chance that none does.

The hypothesised object is the template placed at a detection's pose; or, when only a part
of it has been seen (a cylinder of one of the template's radii), the template placed at every
pose that part allows (:func:`perception.target.part_hypotheses`): the part may be any of the
template's nodes, shifted along its axis within the length still unseen and turned about it.
The score is then the mean over those hypotheses (each seen part as likely as another, its
poses sharing its weight): the expected number of unknown samples a view would reveal.
When no candidate would reveal a few, the hypotheses have failed, and :func:`rank_views`
prefers the views least like those taken.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, Field

from perception.views import look_at
from planning.errors import PlanningInputError
from planning.occupancy import UNKNOWN, OccupancyGrid


class NBVConfig(BaseModel):
    """Weights and ranges of the next-best-view score."""

    min_range_m: float = Field(0.35, gt=0, description="nearest depth the camera returns, metres")
    max_range_m: float = Field(1.5, gt=0, description="farthest depth used, metres")
    unknown_voxel_weight: float = Field(
        0.005, ge=0, description="score per unknown voxel seen (general gain; a hypothesis sample scores 1)"
    )
    motion_weight: float = Field(2.0, ge=0, description="score lost per radian of joint motion (L2)")
    max_unknown_samples: int = Field(2000, gt=0, description="unknown voxels sampled for the general gain")
    unknown_occlusion: float = Field(
        0.1,
        ge=0,
        lt=1,
        description="chance that an unknown voxel where things may lie (ViewScorer's may_hide) hides what is "
        "behind it on a line of sight (a pile's unknown space holds unseen pipes): a target behind n such "
        "voxels is seen with (1 - this)^n",
    )
    min_hypothesis_gain: float = Field(
        3.0,
        ge=0,
        description="when no candidate would see this many unknown surface samples of the hypothesis, the "
        "hypothesis has failed to say where the rest is: the views are then ranked by how unlike every view "
        "taken they look (see rank_views)",
    )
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


def template_surface(template, spacing_m: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples (S, 3) and outward normals (S, 3) of a template's cylinders, in its own frame."""
    parts = [cylinder_surface(n.center, n.axis, n.radius_m, n.length_m, spacing_m) for n in template.graph.nodes]
    return np.concatenate([p for p, _ in parts]), np.concatenate([n for _, n in parts])


def posed(points: np.ndarray, normals: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples and normals moved by one pose (4, 4) or many (H, 4, 4): (S, 3) or (H, S, 3) each."""
    T = np.asarray(T, float)
    R, t = T[..., :3, :3], T[..., :3, 3]
    p = np.einsum("...ij,sj->...si", R, points) + t[..., None, :]
    n = np.einsum("...ij,sj->...si", R, normals)
    return p, n


@dataclass(frozen=True)
class ViewScore:
    """The score of one candidate and its parts.

    ``hypothesis_unknown_seen`` is the (expected, over the hypotheses) number of unknown
    surface samples of the hypothesised object the view would see.
    """

    score: float
    hypothesis_unknown_seen: float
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


class ViewScorer:
    """Scores candidate views against one grid and one set of hypotheses (built once per choice).

    Args:
        grid: the occupancy grid.
        intrinsics: the camera's.
        hypothesis_points: surface samples of the hypothesised object, (S, 3) for one
            hypothesis or (H, S, 3) for H equally likely ones; voxel centres (S, 3) for a volume.
        hypothesis_normals: their outward normals, same shape; None for a volume (every
            sample counts whichever way it faces).
        config: weights and ranges.
        states: ``grid.states()`` if already at hand.
        may_hide: grid-shaped bool, where unknown space may hold an unseen object (e.g. inside
            the bin): each such unknown voxel on a line of sight may hide the target
            (``config.unknown_occlusion``). None: unknown space never hides.
        hypothesis_weights: (H,) how likely each hypothesis is (normalised here); None: equally.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        intrinsics,
        hypothesis_points: np.ndarray,
        hypothesis_normals: np.ndarray | None = None,
        config: NBVConfig | None = None,
        states: np.ndarray | None = None,
        may_hide: np.ndarray | None = None,
        hypothesis_weights: np.ndarray | None = None,
    ):
        self.grid, self.intrinsics, self.may_hide = grid, intrinsics, may_hide
        self.cfg = cfg = config or NBVConfig()
        self.states = grid.states() if states is None else states
        flat_states = self.states.reshape(-1)
        pts = np.asarray(hypothesis_points, float).reshape(-1, 3)
        groups = 1 if np.ndim(hypothesis_points) < 3 else int(np.shape(hypothesis_points)[0])
        per = len(pts) // max(groups, 1)
        self.n_hypotheses = groups
        w = np.full(groups, 1.0 / groups) if hypothesis_weights is None else np.asarray(hypothesis_weights, float)
        if w.shape != (groups,) or not (np.all(w >= 0) and w.sum() > 0):
            raise PlanningInputError(
                f"hypothesis_weights must be {groups} non-negative numbers, not all 0 (one per hypothesis); "
                f"got shape {w.shape}"
            )
        self._weights = w / w.sum()
        hyp = np.repeat(np.arange(groups), per)
        normals = None if hypothesis_normals is None else np.asarray(hypothesis_normals, float).reshape(-1, 3)
        flat, inside = grid.index(pts)
        # only still-unknown samples can be revealed (outside the grid nothing is known either)
        unknown = ~inside | (flat_states[np.where(inside, flat, 0)] == UNKNOWN)
        self._pts, self._hyp = pts[unknown], hyp[unknown]
        self._normals = None if normals is None else normals[unknown]
        # visibility is the same for every sample in one voxel: ray cast once per voxel
        key = np.where(inside[unknown], flat[unknown], -1 - np.arange(int(unknown.sum())))
        _, self._first, self._voxel_of = np.unique(key, return_index=True, return_inverse=True)
        self._volume_margin = 0.75  # a voxel target: blocked by any occupied voxel before its own
        centres = grid.centers(np.flatnonzero(flat_states == UNKNOWN))
        self._unknown_scale = 1.0
        if len(centres) > cfg.max_unknown_samples:
            pick = np.random.default_rng(cfg.seed).choice(len(centres), cfg.max_unknown_samples, replace=False)
            self._unknown_scale = len(centres) / cfg.max_unknown_samples
            centres = centres[pick]
        self._unknown = centres

    def _chance_seen(self, targets: np.ndarray, eye: np.ndarray, margin_voxels: float) -> np.ndarray:
        """Chance (N,) that a camera at ``eye`` sees each target: 0 behind an occupied voxel."""
        if self.may_hide is None:
            return self.grid.visible(targets, eye, self.states, margin_voxels).astype(float)
        clear, unknown = self.grid.line_of_sight(targets, eye, self.states, margin_voxels, self.may_hide)
        return clear * (1.0 - self.cfg.unknown_occlusion) ** unknown

    def score(self, T_base_camera: np.ndarray, motion_rad: float = 0.0) -> ViewScore:
        """The score of a camera at ``T_base_camera`` reached by ``motion_rad`` of joint motion."""
        cfg = self.cfg
        T = np.asarray(T_base_camera, float)
        eye = T[:3, 3]
        hyp_seen = 0.0
        if len(self._pts):
            cand = in_view(self._pts, T, self.intrinsics, cfg)
            if self._normals is not None:
                cand &= np.einsum("ij,ij->i", self._normals, eye - self._pts) > 0
            if cand.any():
                voxels = np.unique(self._voxel_of[cand])
                seen_voxel = np.zeros(len(self._first))
                margin = 1.5 if self._normals is not None else self._volume_margin
                seen_voxel[voxels] = self._chance_seen(self._pts[self._first[voxels]], eye, margin)
                seen = np.where(cand, seen_voxel[self._voxel_of], 0.0)
                hyp_seen = float(np.bincount(self._hyp, weights=seen, minlength=self.n_hypotheses) @ self._weights)
        mask = in_view(self._unknown, T, self.intrinsics, cfg)
        unk_seen = 0
        if mask.any():
            vis = self._chance_seen(self._unknown[mask], eye, self._volume_margin)
            unk_seen = round(self._unknown_scale * float(vis.sum()))
        score = hyp_seen + cfg.unknown_voxel_weight * unk_seen - cfg.motion_weight * motion_rad
        return ViewScore(float(score), hyp_seen, unk_seen, float(motion_rad))


def rank_views(scores: list[ViewScore], T_base_candidates, T_base_taken, config: NBVConfig | None = None) -> list[int]:
    """The candidates' order, best first: by score; or, when none would see ``min_hypothesis_gain``
    unknown samples of the hypothesis, by the angle between a candidate's looking direction and
    the nearest taken view's, widest first, the shorter move first among equals.

    Why: every hypothesis scoring near zero means the model of where the rest is has failed
    (what is seen fits no pose that leaves anything to find); the score is then mostly motion
    cost, which keeps the camera by the views that already failed. Measured (``bench active``,
    nbv, seeds 0-59, against a threshold of 0): 2.35 -> 2.28 views (seed 57: 6 -> 3, 34: never
    -> 6, 8: 4 -> 3, 49: 2 -> 3), the T complete within 4 views in 95 -> 97 % of scenes, for
    0.7 rad more joint travel.
    """
    cfg = config or NBVConfig()
    if not scores or max(s.hypothesis_unknown_seen for s in scores) >= cfg.min_hypothesis_gain:
        return sorted(range(len(scores)), key=lambda i: -scores[i].score)
    z_candidates = np.array([T[:3, 2] for T in T_base_candidates])
    z_taken = np.array([T[:3, 2] for T in T_base_taken])
    novelty_rad = np.arccos(np.clip((z_candidates @ z_taken.T).max(axis=1), -1.0, 1.0))
    # ties broken toward the shorter move: a milliradian of novelty per radian of motion
    return sorted(range(len(scores)), key=lambda i: -novelty_rad[i] + 1e-3 * scores[i].motion_rad)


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
    """Score one candidate view (see the module's docstring and :class:`ViewScorer`)."""
    scorer = ViewScorer(grid, intrinsics, hypothesis_points, hypothesis_normals, config, states)
    return scorer.score(T_base_camera, motion_rad)
