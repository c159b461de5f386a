"""How much of a target object a camera sees, and scenes whose target T is partly hidden.

Visibility is measured on the target's cylinder parts: their surfaces (sides and end caps)
are sampled on a regular grid of about ``spacing_m``, each sample weighted by its area;
samples inside another part of the same object are dropped (they are not surface). A sample
*faces* the camera when the angle between its outward normal and the line to the camera is
below ``max_incidence_rad``; it is *visible* when, in the noise-free rendering of the whole
scene (:class:`perception.sim.render.DepthRenderer`, projector shadow and range included),
the pixel it projects to carries the target's label and a depth within tolerance of its own.
The visible fraction is visible area over facing area, per part and in total; occluders are
other objects, the box, the projector's shadow and the object itself.

:func:`hidden_target_scene` drops pipes into the box with exactly one T among them and retries
seeds (``seed``, ``seed + 1000``, ...) until, from a given first view, the T is partly hidden:
total visible fraction in a range, one part mostly hidden, another part well seen.
:func:`default_first_view` is the view the active-perception loop starts from: from the arm's
side of the box at a moderate elevation, the first reachable of a few candidates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from perception.camera import Intrinsics
from perception.errors import NoHiddenSceneError, OcclusionError, SceneError
from perception.sim.pipes import PIPE_KINDS, Cylinder, ObjectModel, pipe
from perception.sim.render import DepthRenderer, Render
from perception.sim.scene import Scene, SceneConfig, generate_scene
from perception.views import View, look_at

__all__ = [
    "HiddenTargetConfig",
    "HiddenTargetScene",
    "TargetVisibility",
    "VisibilityConfig",
    "default_first_view",
    "first_view_candidates",
    "first_views",
    "hidden_target_scene",
    "target_visibility",
]

_INSIDE_MARGIN_M = 5e-4  # a sample deeper than this inside another part is not surface


class VisibilityConfig(BaseModel):
    """How the visible fraction of a target is measured. Metres, radians."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    spacing_m: float = Field(0.002, gt=0)
    """Spacing of the surface samples (2 mm: ~5000 samples on a 0.16 m T of radius 0.02 m)."""
    depth_tol_m: float = Field(0.003, gt=0)
    """A sample agrees with its pixel when their depths differ by less than this plus the slope term."""
    slope_px: float = Field(0.75, ge=0)
    """Pixel offset allowed for the slope term: a sample is compared with the nearest pixel
    centre, up to ~0.7 px away, where an oblique surface is ``offset * tan(incidence)`` deeper."""
    max_incidence_rad: float = Field(math.radians(75.0), gt=0, le=math.pi / 2)
    """Samples seen more obliquely than this do not count as facing the camera (a depth camera
    returns little from grazing surfaces, and a pixel cannot resolve them)."""
    baseline_m: float = Field(0.075, ge=0)
    min_range_m: float = Field(0.2, ge=0)
    max_range_m: float = Field(3.5, gt=0)
    """Projector baseline and working range of the renderer built when none is given (the
    defaults of :class:`perception.sim.camera_sim.SimulatedCamera`)."""


@dataclass(frozen=True)
class TargetVisibility:
    """The visible share of a target's camera-facing surface from one camera pose.

    Attributes:
        total: visible area over facing area, all parts together (0 when nothing faces the camera).
        per_part: the same per cylinder of the target's model, in the model's order.
        facing_area_m2: camera-facing surface area per part, square metres.
        visible_area_m2: visible surface area per part, square metres.
    """

    total: float
    per_part: tuple[float, ...]
    facing_area_m2: tuple[float, ...]
    visible_area_m2: tuple[float, ...]

    def to_dict(self) -> dict:
        return {
            "total": self.total,
            "per_part": list(self.per_part),
            "facing_area_m2": list(self.facing_area_m2),
            "visible_area_m2": list(self.visible_area_m2),
        }


def _cylinder_samples(c: Cylinder, spacing_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area-weighted surface samples of a solid cylinder: points, outward normals, areas (m^2)."""
    T = c.pose()  # z along the axis
    r, L = c.radius_m, c.length_m
    n_around = max(8, math.ceil(2 * math.pi * r / spacing_m))
    n_along = max(1, math.ceil(L / spacing_m))
    phi = (np.arange(n_around) + 0.5) * (2 * math.pi / n_around)
    s = -L / 2 + (np.arange(n_along) + 0.5) * (L / n_along)
    ring = np.stack((np.cos(phi), np.sin(phi), np.zeros(n_around)), axis=1)
    side_n = np.repeat(ring, n_along, axis=0)
    side_p = r * side_n + np.tile(s, n_around)[:, None] * np.array([0.0, 0.0, 1.0])
    side_a = np.full(len(side_p), 2 * math.pi * r * L / (n_around * n_along))
    # caps: rings of cell centres, each ring's samples sharing its annulus' area
    n_rings = max(1, math.ceil(r / spacing_m))
    rho = (np.arange(n_rings) + 0.5) * (r / n_rings)
    per_ring = np.maximum(1, np.ceil(2 * math.pi * rho / spacing_m).astype(int))
    k = np.repeat(np.arange(n_rings), per_ring)
    j = np.arange(len(k)) - np.repeat(np.cumsum(per_ring) - per_ring, per_ring)
    ang = (j + 0.5) * 2 * math.pi / per_ring[k]
    disc = np.stack((rho[k] * np.cos(ang), rho[k] * np.sin(ang), np.zeros(len(k))), axis=1)
    disc_a = 2 * math.pi * rho[k] * (r / n_rings) / per_ring[k]
    half = np.array([0.0, 0.0, L / 2])
    caps_p = np.vstack((disc + half, disc - half))
    caps_n = np.repeat([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]], len(disc), axis=0)
    p = np.vstack((side_p, caps_p)) @ T[:3, :3].T + T[:3, 3]
    n = np.vstack((side_n, caps_n)) @ T[:3, :3].T
    return p, n, np.concatenate((side_a, disc_a, disc_a))


def _inside(c: Cylinder, p: np.ndarray, margin_m: float) -> np.ndarray:
    d = p - c.center
    axial = d @ c.axis
    radial = np.linalg.norm(d - axial[:, None] * c.axis, axis=1)
    return (np.abs(axial) < c.length_m / 2 - margin_m) & (radial < c.radius_m - margin_m)


def _surface_samples(model: ObjectModel, T_base_object: np.ndarray, spacing_m: float):
    """The object's surface samples in the base frame: points, normals, areas, part index."""
    parts = model.cylinders_in(T_base_object)
    pts, nrm, area, part = [], [], [], []
    for i, c in enumerate(parts):
        p, n, a = _cylinder_samples(c, spacing_m)
        keep = np.ones(len(p), dtype=bool)
        for j, other in enumerate(parts):
            if j != i:
                keep &= ~_inside(other, p, _INSIDE_MARGIN_M)
        pts.append(p[keep])
        nrm.append(n[keep])
        area.append(a[keep])
        part.append(np.full(int(keep.sum()), i))
    return np.vstack(pts), np.vstack(nrm), np.concatenate(area), np.concatenate(part)


def _check_pose(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise OcclusionError(f"T_base_camera must be a finite 4x4 pose; got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise OcclusionError("T_base_camera's rotation block is not a rotation matrix")
    return T


def target_visibility(
    scene: Scene,
    target_index: int,
    T_base_camera: np.ndarray,
    intrinsics: Intrinsics,
    config: VisibilityConfig | None = None,
    renderer: DepthRenderer | None = None,
    render: Render | None = None,
) -> TargetVisibility:
    """Visible fraction of ``scene.objects[target_index]``'s camera-facing surface, per part and total.

    Args:
        scene: the scene; the target must have cylinder parts (a pipe fitting).
        target_index: index of the target in ``scene.objects``.
        T_base_camera: camera optical frame in the base frame.
        intrinsics: the camera's intrinsics.
        config: sampling and tolerances (defaults: :class:`VisibilityConfig`).
        renderer: a renderer of ``scene.meshes()`` with these intrinsics, to reuse across
            calls (default: one is built from ``config``'s baseline and range); it casts only
            the pixels the target's samples fall on (~10 ms, a whole image ~50 ms).
        render: the noise-free rendering from ``T_base_camera`` if already at hand (e.g. a
            simulated capture's ``last_truth.render``); then nothing is rendered.

    Returns:
        The fractions and areas; a part with no camera-facing surface gets fraction 0.

    Raises:
        OcclusionError: for a target index out of range, a target without cylinder parts, a
            pose that is not a finite rigid transform, or a renderer or rendering whose image
            size differs from ``intrinsics``.
    """
    cfg = config or VisibilityConfig()
    if not 0 <= target_index < len(scene.objects):
        raise OcclusionError(f"target_index {target_index} out of range: the scene has {len(scene.objects)} objects")
    obj = scene.objects[target_index]
    if not obj.model.cylinders:
        raise OcclusionError(f"target {target_index} ({obj.model.name}) has no cylinder parts to measure")
    T = _check_pose(T_base_camera)
    if render is None:
        if renderer is None:
            renderer = DepthRenderer(scene.meshes(), intrinsics, cfg.baseline_m, cfg.min_range_m, cfg.max_range_m)
        elif renderer.intrinsics != intrinsics:
            raise OcclusionError(f"renderer's intrinsics {renderer.intrinsics} differ from {intrinsics}")
    elif render.depth.shape != intrinsics.shape:
        raise OcclusionError(
            f"rendering of shape {render.depth.shape} does not match the intrinsics' {intrinsics.shape}"
        )

    p, n, area, part = _surface_samples(obj.model, obj.T_base_object, cfg.spacing_m)
    to_cam = T[:3, 3] - p
    dist = np.linalg.norm(to_cam, axis=1)
    cos_inc = np.einsum("ij,ij->i", n, to_cam) / dist
    facing = cos_inc > math.cos(cfg.max_incidence_rad)

    pc = (p - T[:3, 3]) @ T[:3, :3]  # camera frame
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(intrinsics.fx * pc[:, 0] / z + intrinsics.cx)
        v = np.rint(intrinsics.fy * pc[:, 1] / z + intrinsics.cy)
    inside = facing & (z > 0) & (u >= 0) & (u < intrinsics.width) & (v >= 0) & (v < intrinsics.height)
    ui, vi = u[inside].astype(np.intp), v[inside].astype(np.intp)
    tan_inc = np.tan(np.arccos(np.clip(cos_inc[inside], -1.0, 1.0)))
    tol = cfg.depth_tol_m + cfg.slope_px * z[inside] / min(intrinsics.fx, intrinsics.fy) * tan_inc
    if render is None:  # only the pixels the target's samples fall on
        depth, labels = renderer.render_pixels(T, ui, vi)
    else:
        depth, labels = render.depth[vi, ui], render.labels[vi, ui]
    agree = (labels == scene.label_of(target_index)) & (np.abs(depth - z[inside]) < tol)
    visible = np.zeros(len(p), dtype=bool)
    visible[inside] = agree

    k = len(obj.model.cylinders)
    facing_a = np.bincount(part, weights=area * facing, minlength=k)
    visible_a = np.bincount(part, weights=area * visible, minlength=k)
    frac = np.divide(visible_a, facing_a, out=np.zeros(k), where=facing_a > 0)
    total = float(visible_a.sum() / facing_a.sum()) if facing_a.sum() > 0 else 0.0
    return TargetVisibility(
        total, tuple(float(f) for f in frac), tuple(map(float, facing_a)), tuple(map(float, visible_a))
    )


# ----------------------------------------------------------------------------- hidden-target scenes


def _fraction_range(v: tuple[float, float]) -> tuple[float, float]:
    lo, hi = v
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi <= 1):
        raise OcclusionError(
            f"visible_range must satisfy 0 < low < high <= 1 (fractions of the camera-facing surface); got {v}"
        )
    return v


class HiddenTargetConfig(BaseModel):
    """What makes a scene's target T "partly hidden" from the first view, and how scenes are drawn.

    The scene's box, table and pipe sizes come from ``scene``; its ``n_objects`` and ``kinds``
    are not used (the pipes are drawn here, exactly one of them a T). Invalid values raise
    :class:`perception.errors.OcclusionError`.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    scene: SceneConfig = SceneConfig()
    n_objects_range: tuple[int, int] = (3, 6)
    """Pipes in the box, the T included, drawn uniformly in this inclusive range."""
    other_kinds: tuple[str, ...] = ("straight", "elbow", "cross")
    """Kinds of the pipes other than the T, drawn uniformly."""
    target_dropped: Literal["any", "last"] = "any"
    """When the T is dropped: at a place in the order drawn uniformly (other pipes may pile on
    it), or after all the others (on top: hidden by pipes beside it and by walls, never pinned)."""
    target_radius_m: float | None = None
    target_length_m: float | None = None
    """Size of the T (run length; its branch is half of it); None: drawn from ``scene``'s ranges."""
    visible_range: tuple[float, float] = (0.15, 0.6)
    """Accepted total visible fraction of the T's camera-facing surface from the first view."""
    max_hidden_part_visible: float = 0.25
    """At least one of the T's cylinders shows at most this fraction (a detection would be partial)."""
    min_seen_part_visible: float = 0.3
    """At least one of the T's cylinders shows at least this fraction (there is something to detect)."""
    max_tries: int = Field(100, ge=1)
    """Seeds tried: seed, seed + seed_stride, ... Each try drops a new scene (~0.3 s); about one
    in ten passes with the defaults, so 100 tries fail with odds ~1e-5."""
    seed_stride: int = Field(1000, ge=1)
    visibility: VisibilityConfig = VisibilityConfig()

    @field_validator("visible_range")
    @classmethod
    def _visible_range(cls, v: tuple[float, float]) -> tuple[float, float]:
        return _fraction_range(v)

    @field_validator("max_hidden_part_visible", "min_seen_part_visible")
    @classmethod
    def _fraction(cls, v: float, info) -> float:
        if not (math.isfinite(v) and 0 <= v <= 1):
            raise OcclusionError(f"{info.field_name} must be a fraction in [0, 1]; got {v}")
        return v

    @field_validator("n_objects_range")
    @classmethod
    def _n_objects(cls, v: tuple[int, int]) -> tuple[int, int]:
        if not 1 <= v[0] <= v[1]:
            raise OcclusionError(f"n_objects_range must satisfy 1 <= low <= high; got {v}")
        return v

    @field_validator("other_kinds")
    @classmethod
    def _kinds(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        allowed = tuple(k for k in PIPE_KINDS if k != "tee")
        if not v or any(k not in allowed for k in v):
            raise OcclusionError(f"other_kinds must be a non-empty subset of {allowed} (one T only); got {v}")
        return v

    @field_validator("target_radius_m", "target_length_m")
    @classmethod
    def _size(cls, v: float | None, info) -> float | None:
        if v is not None and not (math.isfinite(v) and v > 0):
            raise OcclusionError(f"{info.field_name} must be > 0 metres or None; got {v}")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> HiddenTargetConfig:
        if self.max_hidden_part_visible >= self.visible_range[1]:
            raise OcclusionError(
                f"max_hidden_part_visible ({self.max_hidden_part_visible}) must be below the top of "
                f"visible_range {self.visible_range}: a mostly hidden part is what makes the view partial"
            )
        return self


@dataclass(frozen=True, eq=False)
class HiddenTargetScene:
    """A scene whose target T is partly hidden from the first view.

    Attributes:
        scene: the generated scene (``scene.seed`` is ``scene_seed``).
        target_index: the T's index in ``scene.objects`` (its label: ``scene.label_of(target_index)``).
        visibility: the T's visible fractions from ``T_base_camera_first``.
        T_base_camera_first: the first view the scene was chosen for.
        seed: the seed asked for; ``scene_seed`` the one that gave the scene (``seed + k * stride``).
        tries: scenes generated to find it.
        first_view: which of the first views offered it is (0 when one was given).
    """

    scene: Scene
    target_index: int
    visibility: TargetVisibility
    T_base_camera_first: np.ndarray
    seed: int
    scene_seed: int
    tries: int
    first_view: int = 0

    def __post_init__(self) -> None:
        T = np.array(self.T_base_camera_first, dtype=np.float64)
        T.flags.writeable = False
        object.__setattr__(self, "T_base_camera_first", T)

    @property
    def visible_fraction(self) -> float:
        return self.visibility.total

    @property
    def visible_per_part(self) -> tuple[float, ...]:
        return self.visibility.per_part

    def to_dict(self) -> dict:
        return {
            "seed": self.seed,
            "scene_seed": self.scene_seed,
            "tries": self.tries,
            "first_view": self.first_view,
            "target_index": self.target_index,
            "target_label": self.scene.label_of(self.target_index),
            "T_base_camera_first": self.T_base_camera_first.tolist(),
            "visibility": self.visibility.to_dict(),
        }


def _draw_models(cfg: HiddenTargetConfig, rng: np.random.Generator) -> tuple[list[ObjectModel], int]:
    """The pipes to drop, in order, and where the T is among them."""
    sc = cfg.scene
    n = int(rng.integers(cfg.n_objects_range[0], cfg.n_objects_range[1] + 1))
    target_at = int(rng.integers(n))  # first: others pile over it; last: only walls can hide it
    if cfg.target_dropped == "last":
        target_at = n - 1
    models = []
    for i in range(n):
        kind = "tee" if i == target_at else cfg.other_kinds[int(rng.integers(len(cfg.other_kinds)))]
        r = float(rng.uniform(*sc.radius_range_m))
        L = float(rng.uniform(*sc.length_range_m))
        if kind == "tee":
            r = cfg.target_radius_m or r
            L = cfg.target_length_m or L
            models.append(pipe("tee", radius_m=r, length_m=L, branch_length_m=L / 2))
        elif kind == "elbow":
            models.append(pipe("elbow", radius_m=r, arm_length_m=L / 2))
        else:
            models.append(pipe(kind, radius_m=r, length_m=L))
    return models, target_at


def _accepts(cfg: HiddenTargetConfig, vis: TargetVisibility) -> bool:
    lo, hi = cfg.visible_range
    return (
        lo <= vis.total <= hi
        and min(vis.per_part) <= cfg.max_hidden_part_visible
        and max(vis.per_part) >= cfg.min_seen_part_visible
    )


def hidden_target_scene(
    seed: int,
    T_base_camera_first: np.ndarray,
    config: HiddenTargetConfig | None = None,
    intrinsics: Intrinsics | None = None,
    accept: Callable[[Scene, int], bool] | None = None,
) -> HiddenTargetScene:
    """A scene with exactly one T pipe, partly hidden from ``T_base_camera_first``.

    Tries scene seeds ``seed, seed + stride, ...`` (``config.max_tries`` of them): each draws
    the pipes (count, kinds, sizes, the T's place in the drop order) from its seed, drops them
    with :func:`perception.sim.scene.generate_scene`, and measures the T's visibility from the
    first view (from each of several, in order); the first scene that passes
    :class:`HiddenTargetConfig`'s tests is returned. Deterministic: the same arguments give the
    same scene.

    Args:
        seed: the first scene seed tried.
        T_base_camera_first: the first view's camera pose in the base frame (e.g.
            :func:`default_first_view`'s), or several (K, 4, 4) the loop may start from (e.g.
            :func:`first_views`'): a scene passes from whichever hides its T first.
        config: acceptance tests and scene drawing (defaults: :class:`HiddenTargetConfig`).
        intrinsics: the camera's intrinsics (default: the Xtion preset).
        accept: a further test of a scene and its target's index (e.g. that the arm can pick
            the target), applied to scenes that pass the visibility tests.

    Raises:
        OcclusionError: for a bad camera pose.
        NoHiddenSceneError: if no tried seed gives a scene that passes; the message gives the
            closest visibility seen and what to relax.
    """
    cfg = config or HiddenTargetConfig()
    intr = intrinsics or Intrinsics.preset("xtion")
    firsts = np.asarray(T_base_camera_first, dtype=np.float64)
    firsts = [_check_pose(T) for T in (firsts[None] if firsts.ndim == 2 else firsts)]
    vc = cfg.visibility
    seen: list[tuple[int, float, float, float]] = []
    refused = 0  # hidden as asked, but refused by ``accept``
    for k in range(cfg.max_tries):
        scene_seed = int(seed) + k * cfg.seed_stride
        models, target = _draw_models(cfg, np.random.default_rng([scene_seed, 1]))
        try:
            scene = generate_scene(cfg.scene, seed=scene_seed, models=models)
        except SceneError:
            continue  # the pipes found no room: another seed
        renderer = DepthRenderer(scene.meshes(), intr, vc.baseline_m, vc.min_range_m, vc.max_range_m)
        for i, T in enumerate(firsts):
            vis = target_visibility(scene, target, T, intr, vc, renderer=renderer)
            if _accepts(cfg, vis):
                if accept is None or accept(scene, target):
                    return HiddenTargetScene(scene, target, vis, T, int(seed), scene_seed, k + 1, i)
                refused += 1
                break  # the scene is refused whichever view hides its T
        seen.append((scene_seed, vis.total, min(vis.per_part), max(vis.per_part)))
    if not seen:
        raise NoHiddenSceneError(
            f"no scene could be generated for seeds {seed}, {seed} + {cfg.seed_stride}, ... "
            f"({cfg.max_tries} tries): use fewer or smaller pipes or a larger box"
        )
    totals = ", ".join(f"{t:.2f}" for _, t, _, _ in seen[:10])
    raise NoHiddenSceneError(
        f"none of {cfg.max_tries} scenes from seed {seed} (stride {cfg.seed_stride}) hides the T as asked "
        f"(total visible in {cfg.visible_range}, a part <= {cfg.max_hidden_part_visible}, a part >= "
        f"{cfg.min_seen_part_visible}; {refused} more refused by accept); totals seen: {totals}; "
        "widen visible_range, raise max_tries, "
        "or choose a first view that looks over a wall"
    )


# ----------------------------------------------------------------------------- the first view


def first_view_candidates(
    target_base: np.ndarray,
    distance_m: float = 0.45,
    elevation_rad: float = math.radians(45.0),
    azimuth_rad: float = math.pi,
) -> np.ndarray:
    """``(K, 4, 4)`` camera poses looking at ``target_base``, the preferred one first.

    A grid around the preferred distance (+-0.10 m in 0.05 m steps), elevation (+-15 degrees in
    5 degree steps, up from the horizontal plane through the target) and azimuth (+-30 degrees
    in 15 degree steps, about base z from +x; pi puts the camera on the arm's side of a target
    on +x), sorted by departure from the preferred one (5 degrees ~ 0.05 m ~ 15 degrees of
    azimuth). Image up is base +z, no roll.
    """
    target = np.asarray(target_base, dtype=np.float64).reshape(3)
    dd = np.arange(-2, 3) * 0.05
    de = np.radians(np.arange(-3, 4) * 5.0)
    da = np.radians(np.arange(-2, 3) * 15.0)
    D, E, A = (g.ravel() for g in np.meshgrid(dd, de, da, indexing="ij"))
    cost = np.abs(D) / 0.05 + np.abs(E) / math.radians(5) + np.abs(A) / math.radians(15)
    order = np.argsort(cost, kind="stable")
    d, el, az = distance_m + D[order], elevation_rad + E[order], azimuth_rad + A[order]
    keep = (d > 0) & (el > -math.pi / 2) & (el < math.pi / 2)
    d, el, az = d[keep], el[keep], az[keep]
    eyes = target + d[:, None] * np.stack((np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)), axis=1)
    return np.array([look_at(e, target) for e in eyes])


def default_first_view(
    reach: Callable[[np.ndarray, np.ndarray | None], np.ndarray | None],
    scene_config: SceneConfig | None = None,
    q_start: np.ndarray | None = None,
    distance_m: float = 0.45,
    elevation_rad: float = math.radians(45.0),
    azimuth_rad: float = math.pi,
) -> View:
    """The view the active-perception loop starts from: the box seen from the arm's side.

    The first reachable of :func:`first_view_candidates` around the centre of the box's inner
    volume. From the default 45 degrees over the near wall, the wall hides the floor within
    about one wall height of it, and pipes hide each other: scenes for
    :func:`hidden_target_scene` are found quickly.

    Args:
        reach: ``reach(T_base_camera, q_seed) -> q`` or None, as for
            :func:`perception.views.select_views` (the wiring passes IK on the camera frame,
            e.g. ``tools.scan.ik_reach(robot)``).
        scene_config: where the box is (default: :class:`SceneConfig`'s); only the box is used.
        q_start: IK seed.
        distance_m, elevation_rad, azimuth_rad: the preferred view.

    Raises:
        OcclusionError: if no candidate is reachable.
    """
    view = _first_reachable(reach, _box_center(scene_config), q_start, distance_m, elevation_rad, azimuth_rad)
    if view is None:
        raise OcclusionError(
            f"none of the first views around distance {distance_m} m, elevation "
            f"{math.degrees(elevation_rad):.0f} deg, azimuth {math.degrees(azimuth_rad):.0f} deg is reachable: "
            "move the box closer to the arm or choose another preferred view"
        )
    return view


def _box_center(scene_config: SceneConfig | None) -> np.ndarray:
    return generate_scene((scene_config or SceneConfig()).model_copy(update={"n_objects": 0})).box_center_base


def _first_reachable(reach, box_center, q_start, distance_m, elevation_rad, azimuth_rad) -> View | None:
    for T in first_view_candidates(box_center, distance_m, elevation_rad, azimuth_rad):
        q = reach(T, q_start)
        if q is not None:
            return View(T, np.asarray(q))
    return None


def first_views(
    reach: Callable[[np.ndarray, np.ndarray | None], np.ndarray | None],
    scene_config: SceneConfig | None = None,
    q_start: np.ndarray | None = None,
    distance_m: float = 0.45,
    elevations_rad: tuple[float, ...] = (math.radians(45.0), math.radians(60.0)),
    azimuths_rad: tuple[float, ...] = (math.pi, math.pi - 0.6, math.pi + 0.6),
) -> list[View]:
    """Views the loop may start from: :func:`default_first_view` for each preferred elevation and
    azimuth (every azimuth at the first elevation, then the next), those reachable; a view
    within 10 degrees of one already kept is left out. The first is :func:`default_first_view`'s
    for the first elevation and azimuth. Several first views let :func:`hidden_target_scene`
    find a scene whose T one of them partly hides in fewer tries.

    Raises:
        OcclusionError: if none is reachable.
    """
    box_center = _box_center(scene_config)
    views: list[View] = []
    for el in elevations_rad:
        for az in azimuths_rad:
            v = _first_reachable(reach, box_center, q_start, distance_m, el, az)
            if v is not None and all(
                float(v.T_base_camera[:3, 2] @ w.T_base_camera[:3, 2]) < math.cos(math.radians(10)) for w in views
            ):
                views.append(v)
    if not views:
        raise OcclusionError(
            f"no first view at distance {distance_m} m, elevations "
            f"{[round(math.degrees(e)) for e in elevations_rad]} deg, azimuths "
            f"{[round(math.degrees(a)) for a in azimuths_rad]} deg is reachable: move the box closer to the arm"
        )
    return views
