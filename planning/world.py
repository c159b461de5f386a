"""The collision world: boxes, cylinders and spheres in the robot's base frame.

A world is built from a parsed scene (the JSON of ``activepick parse``), from the simulator's
truth, or from a list of obstacles; space not yet observed can be added from an occupancy grid
(voxels merged into boxes) so that the arm never sweeps through what the camera has not seen.
Graspable cylinders are marked and grouped by the object they belong to.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from planning.errors import PlanningInputError, UnknownTargetError

Kind = Literal["box", "cylinder", "sphere"]
_SIZE_LEN = {"box": 3, "cylinder": 2, "sphere": 1}


@dataclass(frozen=True)
class Obstacle:
    """One primitive obstacle.

    Attributes:
        name: unique in its world.
        kind: ``"box"`` (size_m = full extents x, y, z), ``"cylinder"`` (size_m = radius, length;
            axis = the local z axis) or ``"sphere"`` (size_m = radius,).
        T_base_obstacle: pose of the primitive's centre in the base frame (4, 4).
        target: id of the graspable object this primitive belongs to ("" when not graspable).
        role: what it is (``box``, ``table``, ``base``, ``pipe``, ``unknown``, ``unrecognised``...).
    """

    name: str
    kind: Kind
    size_m: tuple[float, ...]
    T_base_obstacle: np.ndarray
    target: str = ""
    role: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _SIZE_LEN:
            raise PlanningInputError(f"obstacle {self.name!r}: kind {self.kind!r}; valid: box, cylinder, sphere")
        size = tuple(float(s) for s in self.size_m)
        if len(size) != _SIZE_LEN[self.kind] or not all(np.isfinite(s) and s > 0 for s in size):
            raise PlanningInputError(
                f"obstacle {self.name!r}: a {self.kind} needs {_SIZE_LEN[self.kind]} positive sizes, got {size}"
            )
        T = np.array(self.T_base_obstacle, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PlanningInputError(f"obstacle {self.name!r}: pose must be a finite (4, 4) array")
        T.setflags(write=False)
        object.__setattr__(self, "size_m", size)
        object.__setattr__(self, "T_base_obstacle", T)

    @property
    def axis(self) -> np.ndarray:
        """The local z axis in the base frame (a cylinder's axis)."""
        return self.T_base_obstacle[:3, 2].copy()

    @property
    def center(self) -> np.ndarray:
        return self.T_base_obstacle[:3, 3].copy()


@dataclass(frozen=True)
class World:
    """Obstacles in the robot's base frame; the targets are the obstacles with a ``target`` id.

    Attributes:
        obstacles: every primitive, targets included.
        templates: target id -> template name of its detection (for ``--target TEMPLATE``).
    """

    obstacles: tuple[Obstacle, ...]
    templates: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise PlanningInputError(f"obstacle names must be unique; repeated: {dup}")

    @property
    def target_ids(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(o.target for o in self.obstacles if o.target))

    def target_parts(self, target: str) -> tuple[Obstacle, ...]:
        """The cylinders of target ``target`` (an id, or a template name: its best detection)."""
        tid = self.resolve_target(target)
        return tuple(o for o in self.obstacles if o.target == tid)

    def resolve_target(self, target: str) -> str:
        if target in self.target_ids:
            return target
        by_template = [tid for tid, name in self.templates.items() if name == target]
        if by_template:
            return by_template[0]  # templates map in detection order: best score first
        raise UnknownTargetError(target, list(self.target_ids) + sorted(set(self.templates.values())))

    def without(self, names: Iterable[str]) -> World:
        drop = set(names)
        return replace(self, obstacles=tuple(o for o in self.obstacles if o.name not in drop))

    def with_obstacles(self, obstacles: Iterable[Obstacle]) -> World:
        return replace(self, obstacles=self.obstacles + tuple(obstacles))

    def transformed(self, T_new_old: np.ndarray) -> World:
        """The same world with every pose premultiplied by ``T_new_old``."""
        T = np.asarray(T_new_old, dtype=float)
        return replace(self, obstacles=tuple(replace(o, T_base_obstacle=T @ o.T_base_obstacle) for o in self.obstacles))


# -- builders -------------------------------------------------------------------------------------


def pose_from_axis(center, axis) -> np.ndarray:
    """A pose at ``center`` whose z axis is ``axis`` (x, y completed deterministically).

    Raises:
        PlanningInputError: unless ``center`` is 3 finite numbers and ``axis`` a non-zero 3-vector.
    """
    try:
        z, c = np.asarray(axis, dtype=float), np.asarray(center, dtype=float)
    except (TypeError, ValueError):
        raise PlanningInputError(f"center and axis must be 3 numbers each, got {center} and {axis}") from None
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise PlanningInputError(f"center must be 3 finite numbers, got {center}")
    n = np.linalg.norm(z) if z.shape == (3,) else np.nan
    if not np.isfinite(n) or n < 1e-12:
        raise PlanningInputError(f"axis must be a non-zero 3-vector, got {axis}")
    z = z / n
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, c
    return T


def box(name: str, size_m, center, role: str = "", R=None) -> Obstacle:
    T = np.eye(4)
    T[:3, 3] = center
    if R is not None:
        T[:3, :3] = R
    return Obstacle(name, "box", tuple(size_m), T, role=role)


def bin_obstacles(
    T_base_box: np.ndarray,
    inner_size_m,
    wall_m: float = 0.01,
    floor_m: float | None = None,
    prefix: str = "box",
) -> list[Obstacle]:
    """Floor and four walls of an open box; ``T_base_box`` is the centre of the inner floor, z up.

    Args:
        inner_size_m: inner length (x), width (y) and wall height (z).
        wall_m: wall thickness; floor_m: floor thickness (default: the walls').
    """
    lx, ly, h = (float(v) for v in inner_size_m)
    t = float(wall_m)
    f = t if floor_m is None else float(floor_m)
    parts = [
        ("floor", (lx + 2 * t, ly + 2 * t, f), (0, 0, -f / 2)),
        ("wall_x+", (t, ly + 2 * t, h), ((lx + t) / 2, 0, h / 2)),
        ("wall_x-", (t, ly + 2 * t, h), (-(lx + t) / 2, 0, h / 2)),
        ("wall_y+", (lx, t, h), (0, (ly + t) / 2, h / 2)),
        ("wall_y-", (lx, t, h), (0, -(ly + t) / 2, h / 2)),
    ]
    out = []
    for name, size, c in parts:
        T = np.eye(4)
        T[:3, 3] = c
        out.append(Obstacle(f"{prefix}/{name}", "box", size, np.asarray(T_base_box, float) @ T, role="box"))
    return out


def occupancy_obstacles(occupied, origin_m, voxel_m: float, prefix: str = "unknown") -> list[Obstacle]:
    """Boxes covering the True voxels of a 3-D grid, merged along x then y (runs of whole rows).

    Args:
        occupied: (X, Y, Z) bool grid, True = unknown or occupied space.
        origin_m: base-frame position of the corner of voxel (0, 0, 0).
        voxel_m: edge of a voxel.
    """
    grid = np.asarray(occupied, dtype=bool)
    if grid.ndim != 3:
        raise PlanningInputError(f"occupancy grid must be 3-D, got shape {grid.shape}")
    if not voxel_m > 0:
        raise PlanningInputError(f"voxel_m must be positive, got {voxel_m}")
    origin = np.asarray(origin_m, dtype=float)
    # Runs along x for every (y, z) column, vectorised: start/end indices of True runs.
    g = np.moveaxis(grid, 0, -1)  # (Y, Z, X)
    padded = np.pad(g, ((0, 0), (0, 0), (1, 1)))
    d = np.diff(padded.astype(np.int8), axis=-1)
    ys, zs, x0 = np.nonzero(d == 1)
    _, _, x1 = np.nonzero(d == -1)
    # Merge identical x-runs over consecutive y (same z): sort by (z, x0, x1, y).
    order = np.lexsort((ys, x1, x0, zs))
    ys, zs, x0, x1 = ys[order], zs[order], x0[order], x1[order]
    new = np.ones(len(ys), dtype=bool)
    if len(ys) > 1:
        same = (zs[1:] == zs[:-1]) & (x0[1:] == x0[:-1]) & (x1[1:] == x1[:-1]) & (ys[1:] == ys[:-1] + 1)
        new[1:] = ~same
    starts = np.flatnonzero(new)
    y0 = ys[starts]
    y1 = np.maximum.reduceat(ys, starts) + 1 if len(starts) else ys
    out = []
    for k, s in enumerate(starts):
        lo = origin + voxel_m * np.array([x0[s], y0[k], zs[s]])
        hi = origin + voxel_m * np.array([x1[s], y1[k], zs[s] + 1])
        out.append(box(f"{prefix}/{k}", hi - lo, (lo + hi) / 2, role="unknown"))
    return out


def unknown_space_obstacles(grid, lower_m=None, upper_m=None, prefix: str = "unknown") -> list[Obstacle]:
    """The unknown voxels of a :class:`planning.occupancy.OccupancyGrid` as merged boxes.

    Args:
        lower_m, upper_m: keep only the voxels inside this base-frame box (e.g. the workspace
            minus the target's surroundings, which the grasp itself must enter).
    """
    from planning.occupancy import UNKNOWN

    unknown = grid.states() == UNKNOWN
    if lower_m is not None or upper_m is not None:
        idx = np.indices(unknown.shape).reshape(3, -1).T
        centres = grid.lower + (idx + 0.5) * grid.voxel_m
        keep = np.ones(len(idx), dtype=bool)
        if lower_m is not None:
            keep &= np.all(centres >= np.asarray(lower_m), axis=1)
        if upper_m is not None:
            keep &= np.all(centres <= np.asarray(upper_m), axis=1)
        unknown &= keep.reshape(unknown.shape)
    return occupancy_obstacles(unknown, grid.lower, grid.voxel_m, prefix)


def _cylinder_obstacle(name: str, c: Mapping[str, Any], target: str, role: str) -> Obstacle:
    center = c.get("center", c.get("centre"))
    if center is None and "T_base_cylinder" in c:
        T = np.asarray(c["T_base_cylinder"], dtype=float)
    else:
        try:
            T = pose_from_axis(center, c.get("axis"))
        except PlanningInputError as e:
            raise PlanningInputError(f"cylinder {name}: {e}") from None
    radius = float(c.get("radius_m", c.get("radius", 0.0)))
    length = float(c.get("length_m", c.get("length", 0.0)))
    return Obstacle(name, "cylinder", (radius, length), T, target=target, role=role)


_TABLE_THICKNESS_M = 0.04


def world_from_truth(truth: Mapping[str, Any]) -> World:
    """A world from the simulator's truth (``Scene.truth_dict()``, or a recording's ``truth.json``).

    Every object's cylinders become graspable targets (id ``<name>_<index>``, template = its type);
    the box's floor and walls and the table top become boxes.
    """
    truth = truth.get("scene", truth)
    if "objects" not in truth or "T_base_box" not in truth:
        raise PlanningInputError("simulator truth needs 'objects' and 'T_base_box' (see perception.sim.scene)")
    cfg = truth.get("config", {})
    obstacles: list[Obstacle] = []
    templates: dict[str, str] = {}
    for i, o in enumerate(truth["objects"]):
        oid = f"{o.get('name', o.get('type', 'object'))}_{i}"
        templates[oid] = str(o.get("type", ""))
        for k, c in enumerate(o.get("cylinders_base", [])):
            obstacles.append(_cylinder_obstacle(f"{oid}/{k}", c, oid, "pipe"))
    obstacles += bin_obstacles(
        np.asarray(truth["T_base_box"], float),
        cfg.get("box_inner_m", (0.36, 0.28, 0.12)),
        cfg.get("wall_thickness_m", 0.01),
        cfg.get("floor_thickness_m", 0.01),
    )
    if "T_base_table" in truth:
        sx, sy = cfg.get("table_size_m", (1.2, 1.0))
        T = np.asarray(truth["T_base_table"], float) @ _translation((0, 0, -_TABLE_THICKNESS_M / 2))
        obstacles.append(Obstacle("table", "box", (sx, sy, _TABLE_THICKNESS_M), T, role="table"))
    return World(tuple(obstacles), templates)


def world_from_parse(
    scene: Mapping[str, Any],
    T_base_scene: np.ndarray | None = None,
    *,
    box: Mapping[str, Any] | None = None,
    table: Mapping[str, Any] | None = None,
) -> World:
    """A world from a parsed scene (the JSON of ``activepick parse``).

    The cylinders a detection matched are a graspable target (id = the detection's object id;
    its template is the best detection's); a detection without ``matches`` (written by hand)
    takes its object's cylinders. The other cylinders are unrecognised obstacles, a pipe lying
    against the target in one cluster too, graspable by their object id when nothing was
    detected at all. The parser's planes are unbounded, so the
    box and table come from ``box`` ({T_base_box, size_m (inner), wall_m}) and ``table``
    ({T_base_table, size_m (x, y)}) when known.

    Args:
        T_base_scene: pose of the scene's frame in the base frame (default: the same frame).
    """
    if "cylinders" not in scene:
        raise PlanningInputError("a parsed scene needs 'cylinders' (the schema of activepick parse)")
    detections = sorted(scene.get("detections", []), key=lambda d: -float(d.get("score", 0.0)))
    detected: dict[str, str] = {}
    matched: dict[str, str] = {}  # cylinder id -> the object id of the best detection that matched it
    whole: set[str] = set()  # objects whose detection names no cylinders
    for d in detections:
        obj = str(d["object"])
        detected.setdefault(obj, str(d.get("template", "")))
        if "matches" not in d:
            whole.add(obj)
        for _, cylinder in d.get("matches", ()):
            matched.setdefault(str(cylinder), obj)
    obstacles: list[Obstacle] = []
    for c in scene["cylinders"]:
        obj = str(c.get("object", c["id"]))
        if not detected:
            target = obj
        else:
            target = matched.get(str(c["id"]), obj if obj in whole else "")
        obstacles.append(_cylinder_obstacle(f"cyl_{c['id']}", c, target, "pipe" if target else "unrecognised"))
    world = World(tuple(obstacles), {k: v for k, v in detected.items() if v})
    if T_base_scene is not None:
        world = world.transformed(T_base_scene)
    extra: list[Obstacle] = []
    if box:
        extra += bin_obstacles(np.asarray(box["T_base_box"], float), box["size_m"], box.get("wall_m", 0.01))
    if table:
        sx, sy = table["size_m"][:2]
        T = np.asarray(table["T_base_table"], float) @ _translation((0, 0, -_TABLE_THICKNESS_M / 2))
        extra.append(Obstacle("table", "box", (sx, sy, _TABLE_THICKNESS_M), T, role="table"))
    return world.with_obstacles(extra)


def mobile_base_obstacle(size_m=(0.455, 0.381, 0.237), mount_height_m: float = 0.235, offset_xy_m=(0.0, 0.0)):
    """The mobile base under the arm (a Pioneer P3-DX class body by default) as a box."""
    sz = size_m[2]
    return box("mobile_base", size_m, (offset_xy_m[0], offset_xy_m[1], -mount_height_m + sz / 2 - 0.002), role="base")


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T
