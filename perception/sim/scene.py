"""Scenes of objects in a box on a table, generated from a seed, with their ground truth.

The base frame is the arm's base frame (z up). The table is a slab whose top is at
``table_top_z_m``; the box (floor and four walls) stands on it; its frame (``T_base_box``)
sits at the centre of the inner floor, z up.

Objects are placed one after another by a quasi-static drop: an orientation in which the
object lies flat (its model's z up, a random yaw, for a straight pipe a random roll about
its axis), a random position over the floor, then a straight fall along -z until first
contact, by conservative advancement on exact FCL distances (so nothing ever
interpenetrates). Then it settles: while its centre of mass is not over its support region
(the convex hull of its surface points within ``support_tol_m`` of what is under it), it
tips about the edge of that region in small steps, falling again after each, so pipes come
to lean on others or on the walls. A drop that has not come to rest within 60 degrees of
tilt is discarded and retried elsewhere. There is no friction, bouncing or sliding: rests
are statically plausible, not the outcome of a dynamic simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from perception.errors import SceneError
from perception.sim.pipes import PIPE_KINDS, ObjectModel, pipe

LABEL_NONE = 0
LABEL_TABLE = 1
LABEL_BOX = 2
LABEL_FIRST_OBJECT = 3


class SceneConfig(BaseModel):
    """How a scene is built. Lengths in metres, angles in radians."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    box_inner_m: tuple[float, float, float] = (0.36, 0.28, 0.12)
    """Inner length (box x), width (box y) and wall height of the box."""
    wall_thickness_m: float = Field(0.01, gt=0)
    floor_thickness_m: float = Field(0.01, gt=0)
    box_center_xy_m: tuple[float, float] = (0.30, 0.0)
    """Centre of the box in the base frame's x-y plane."""
    box_yaw_rad: float = 0.0
    table_top_z_m: float = -0.235
    """Height of the table top in the base frame: the floor under an arm on a 0.235 m mobile base."""
    table_size_m: tuple[float, float] = (1.2, 1.0)
    n_objects: int = Field(5, ge=0)
    kinds: tuple[str, ...] = PIPE_KINDS
    """Pipe kinds to draw from, uniformly."""
    radius_range_m: tuple[float, float] = (0.012, 0.02)
    length_range_m: tuple[float, float] = (0.08, 0.16)
    """Run length of straight pipes, T's and crosses; elbow arms and T branches get half of it."""
    max_attempts: int = Field(300, ge=1)
    """Drops tried per object before giving up."""
    support_tol_m: float = Field(0.002, gt=0)
    contact_gap_m: float = Field(0.0005, gt=0)
    """Gap at which a falling object stops (it never touches what it rests on)."""

    @field_validator("box_inner_m", "table_size_m")
    @classmethod
    def _positive(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if not all(math.isfinite(x) and x > 0 for x in v):
            raise ValueError(f"sizes must be finite and > 0 metres; got {v}")
        return v

    @field_validator("kinds")
    @classmethod
    def _kinds(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        bad = [k for k in v if k not in PIPE_KINDS]
        if bad or not v:
            raise ValueError(f"kinds must be a non-empty subset of {PIPE_KINDS}; got {v}")
        return v

    @model_validator(mode="after")
    def _ranges(self) -> SceneConfig:
        for name in ("radius_range_m", "length_range_m"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi):
                raise ValueError(f"{name} must satisfy 0 < low <= high; got {(lo, hi)}")
        return self


@dataclass(frozen=True, eq=False)
class PlacedObject:
    """An object model at its pose in the base frame."""

    model: ObjectModel
    T_base_object: np.ndarray

    def __post_init__(self) -> None:
        T = np.array(self.T_base_object, dtype=np.float64)
        T.flags.writeable = False
        object.__setattr__(self, "T_base_object", T)

    def vertices_base(self) -> np.ndarray:
        T = self.T_base_object
        return self.model.vertices @ T[:3, :3].T + T[:3, 3]


@dataclass(frozen=True, eq=False)
class NamedMesh:
    """A triangle mesh in the base frame with its label (what the label image reports)."""

    name: str
    label: int
    vertices: np.ndarray
    triangles: np.ndarray


@dataclass(frozen=True, eq=False)
class Scene:
    """A generated scene: table, box and objects, all poses in the base frame.

    Label ids in rendered label images: 0 no return, 1 table, 2 box,
    ``3 + i`` object ``i`` (see :meth:`label_of`).
    """

    config: SceneConfig
    seed: int | None
    T_base_table: np.ndarray
    T_base_box: np.ndarray
    objects: tuple[PlacedObject, ...]
    extra_meshes: tuple[NamedMesh, ...] = field(default=())

    def label_of(self, object_index: int) -> int:
        return LABEL_FIRST_OBJECT + object_index

    def meshes(self) -> list[NamedMesh]:
        """Every surface of the scene (table, box, objects, extras), for rendering."""
        out = [
            NamedMesh("table", LABEL_TABLE, *_transform_mesh(*_table_mesh(self.config), self.T_base_table)),
            NamedMesh("box", LABEL_BOX, *_transform_mesh(*_box_mesh(self.config), self.T_base_box)),
        ]
        for i, o in enumerate(self.objects):
            out.append(NamedMesh(f"{o.model.name}_{i}", self.label_of(i), o.vertices_base(), o.model.triangles))
        out.extend(self.extra_meshes)
        return out

    def with_extra_mesh(self, name: str, vertices: np.ndarray, triangles: np.ndarray) -> Scene:
        """The same scene with one more rendered (not collided) surface, e.g. a calibration board."""
        label = LABEL_FIRST_OBJECT + len(self.objects) + len(self.extra_meshes)
        extra = (*self.extra_meshes, NamedMesh(name, label, np.asarray(vertices), np.asarray(triangles)))
        return Scene(self.config, self.seed, self.T_base_table, self.T_base_box, self.objects, extra)

    @property
    def box_center_base(self) -> np.ndarray:
        """Centre of the box's inner volume in the base frame (a natural point to look at)."""
        return self.T_base_box[:3, :3] @ np.array([0, 0, self.config.box_inner_m[2] / 2]) + self.T_base_box[:3, 3]

    def truth_dict(self) -> dict:
        """The ground truth as JSON-able data: every object's type, pose and cylinders in the base frame."""
        return {
            "seed": self.seed,
            "config": self.config.model_dump(mode="json"),
            "T_base_table": self.T_base_table.tolist(),
            "T_base_box": self.T_base_box.tolist(),
            "labels": {str(m.label): m.name for m in self.meshes()},
            "objects": [
                {
                    "type": o.model.kind,
                    "name": o.model.name,
                    "label": self.label_of(i),
                    "T_base_object": o.T_base_object.tolist(),
                    "cylinders_object": [c.to_dict() for c in o.model.cylinders],
                    "cylinders_base": [c.to_dict() for c in o.model.cylinders_in(o.T_base_object)],
                }
                for i, o in enumerate(self.objects)
            ],
        }


# ----------------------------------------------------------------------------- geometry

_TABLE_THICKNESS_M = 0.04


def _box_parts(cfg: SceneConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """(size, centre) of the floor and the four walls, in the box frame."""
    lx, ly, h = cfg.box_inner_m
    t, f = cfg.wall_thickness_m, cfg.floor_thickness_m
    return [
        (np.array([lx + 2 * t, ly + 2 * t, f]), np.array([0, 0, -f / 2])),
        (np.array([t, ly + 2 * t, h]), np.array([(lx + t) / 2, 0, h / 2])),
        (np.array([t, ly + 2 * t, h]), np.array([-(lx + t) / 2, 0, h / 2])),
        (np.array([lx, t, h]), np.array([0, (ly + t) / 2, h / 2])),
        (np.array([lx, t, h]), np.array([0, -(ly + t) / 2, h / 2])),
    ]


def _cuboid_mesh(size: np.ndarray, center: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    m = o3d.geometry.TriangleMesh.create_box(*size)
    return np.asarray(m.vertices) - size / 2 + center, np.asarray(m.triangles)


def _merge(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    verts, tris, n = [], [], 0
    for v, t in parts:
        verts.append(v)
        tris.append(t + n)
        n += len(v)
    return np.vstack(verts), np.vstack(tris)


def _box_mesh(cfg: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    return _merge([_cuboid_mesh(s, c) for s, c in _box_parts(cfg)])


def _table_mesh(cfg: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    sx, sy = cfg.table_size_m
    return _cuboid_mesh(np.array([sx, sy, _TABLE_THICKNESS_M]), np.array([0, 0, -_TABLE_THICKNESS_M / 2]))


def _transform_mesh(v: np.ndarray, t: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return v @ T[:3, :3].T + T[:3, 3], t


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    R = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _fcl_transform(T: np.ndarray):
    import fcl

    return fcl.Transform(T[:3, :3].copy(), T[:3, 3].copy())


def _fcl_parts(model: ObjectModel) -> list[tuple[object, np.ndarray]]:
    """FCL geometries of a model with their poses in the object frame."""
    import fcl

    if model.cylinders:
        return [(fcl.Cylinder(c.radius_m, c.length_m), c.pose()) for c in model.cylinders]
    bvh = fcl.BVHModel()
    bvh.beginModel(len(model.vertices), len(model.triangles))
    bvh.addSubModel(model.vertices.astype(np.float64), model.triangles.astype(np.int32))
    bvh.endModel()
    return [(bvh, np.eye(4))]


class _Pile:
    """The static world a new object falls into: FCL for exact distances, Open3D for point queries."""

    def __init__(self, cfg: SceneConfig, T_base_table: np.ndarray, T_base_box: np.ndarray):
        import fcl

        self._objs = [
            fcl.CollisionObject(fcl.Box(*size), _fcl_transform(T_base_box @ _translation(c)))
            for size, c in _box_parts(cfg)
        ]
        sx, sy = cfg.table_size_m
        T_table_slab = _translation(np.array([0, 0, -_TABLE_THICKNESS_M / 2]))
        self._objs.append(
            fcl.CollisionObject(fcl.Box(sx, sy, _TABLE_THICKNESS_M), _fcl_transform(T_base_table @ T_table_slab))
        )
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self._objs)
        self.manager.setup()
        self._meshes = [_transform_mesh(*_box_mesh(cfg), T_base_box)]
        # bounding boxes of the floor, each wall and each object: a point farther than the
        # support tolerance from all of them needs no (costly) distance query
        parts = [_transform_mesh(*_cuboid_mesh(size, c), T_base_box)[0] for size, c in _box_parts(cfg)]
        self._lo = np.array([v.min(axis=0) for v in parts])
        self._hi = np.array([v.max(axis=0) for v in parts])
        self._rebuild_points_scene()

    def _rebuild_points_scene(self) -> None:
        import open3d as o3d

        self._o3d = o3d.t.geometry.RaycastingScene()
        for v, t in self._meshes:
            self._o3d.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32)))

    def near(self, points: np.ndarray, tol_m: float) -> np.ndarray:
        """Which points lie within ``tol_m`` of the pile's surfaces (exact: the distance to a part
        is never below the distance to its bounding box, so only points near a box are measured)."""
        import open3d as o3d

        gap = np.maximum(self._lo - points[:, None], 0.0) + np.maximum(points[:, None] - self._hi, 0.0)
        maybe = np.flatnonzero((np.einsum("nmk,nmk->nm", gap, gap) < (tol_m + 1e-6) ** 2).any(axis=1))
        out = np.zeros(len(points), dtype=bool)
        if len(maybe):
            d = self._o3d.compute_distance(o3d.core.Tensor(points[maybe].astype(np.float32))).numpy()
            out[maybe] = d < tol_m
        return out

    def add(self, placed: PlacedObject, parts: list) -> None:
        import fcl

        objs = [fcl.CollisionObject(g, _fcl_transform(placed.T_base_object @ T)) for g, T in parts]
        self._objs.extend(objs)
        self.manager.registerObjects(objs)
        self.manager.update()
        v = placed.vertices_base()
        self._meshes.append((v, placed.model.triangles))
        self._lo, self._hi = np.vstack([self._lo, v.min(axis=0)]), np.vstack([self._hi, v.max(axis=0)])
        self._rebuild_points_scene()


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


class _Faller:
    """An object's FCL parts in a manager whose pose can be moved."""

    def __init__(self, parts: list):
        import fcl

        self.parts = parts
        self.objs = [fcl.CollisionObject(g, fcl.Transform()) for g, _ in parts]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objs)
        self.manager.setup()

    def set_pose(self, T_base_object: np.ndarray) -> None:
        for o, (_, T) in zip(self.objs, self.parts, strict=True):
            o.setTransform(_fcl_transform(T_base_object @ T))
        self.manager.update()

    def distance(self, pile: _Pile) -> float:
        import fcl

        data = fcl.DistanceData()
        pile.manager.distance(self.manager, data, fcl.defaultDistanceCallback)
        return float(data.result.min_distance)


def _sample_surface(model: ObjectModel, n: int, rng: np.random.Generator) -> np.ndarray:
    a, b, c = (model.vertices[model.triangles[:, i]] for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    tri = rng.choice(len(area), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.stack((1 - s, s * (1 - r2), s * r2), axis=1)
    return w[:, :1] * a[tri] + w[:, 1:2] * b[tri] + w[:, 2:] * c[tri]


def _support_state(com_xy: np.ndarray, support_xy: np.ndarray, tol_m: float):
    """Whether the centre of mass lies over the support region, and if not, the line to tip over.

    Returns:
        ``(stable, pivot_xy, axis_xy)``: for an unstable rest, the object tips about the
        horizontal line through ``pivot_xy`` along ``axis_xy`` (the support region's edge, or
        the perpendicular to the lever at a single contact).
    """
    m = support_xy.mean(axis=0)
    centred = support_xy - m
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    d = com_xy - m

    def about_point(p: np.ndarray):
        r = com_xy - p
        n = np.linalg.norm(r)
        if n <= tol_m:
            return True, None, None
        return False, p, np.array([-r[1], r[0]]) / n

    if s[0] < 1e-6:  # a single contact patch
        return about_point(m)
    if len(s) < 2 or s[1] < 1e-3 * s[0]:  # collinear contacts: a segment
        e, n = vt[0], np.array([-vt[0][1], vt[0][0]])
        along = centred @ e
        t = d @ e
        if t < along.min() - tol_m:
            return about_point(m + along.min() * e)
        if t > along.max() + tol_m:
            return about_point(m + along.max() * e)
        if abs(d @ n) <= tol_m:
            return True, None, None
        return False, m + t * e, e
    from scipy.spatial import ConvexHull

    hull = ConvexHull(support_xy)
    out = hull.equations[:, :2] @ com_xy + hull.equations[:, 2]
    k = int(np.argmax(out))
    if out[k] <= tol_m:
        return True, None, None
    a, b = support_xy[hull.simplices[k]]
    e = (b - a) / np.linalg.norm(b - a)
    t = np.clip((com_xy - a) @ e, 0.0, np.linalg.norm(b - a))
    return False, a + t * e, e


def _rotation_about(axis: np.ndarray, angle: float, point: np.ndarray) -> np.ndarray:
    """The rigid motion turning by ``angle`` about the line through ``point`` along unit ``axis``."""
    from scipy.spatial.transform import Rotation

    M = np.eye(4)
    M[:3, :3] = Rotation.from_rotvec(angle * axis).as_matrix()
    M[:3, 3] = point - M[:3, :3] @ point
    return M


def _random_pipe(cfg: SceneConfig, rng: np.random.Generator) -> ObjectModel:
    kind = cfg.kinds[rng.integers(len(cfg.kinds))]
    r = float(rng.uniform(*cfg.radius_range_m))
    L = float(rng.uniform(*cfg.length_range_m))
    if kind == "elbow":
        return pipe(kind, radius_m=r, arm_length_m=L / 2)
    if kind == "tee":
        return pipe(kind, radius_m=r, length_m=L, branch_length_m=L / 2)
    return pipe(kind, radius_m=r, length_m=L)


def _rest_rotation(model: ObjectModel, rng: np.random.Generator) -> np.ndarray:
    R = _rot("z", rng.uniform(-np.pi, np.pi))
    if model.kind == "straight":
        return R @ _rot("x", rng.uniform(-np.pi, np.pi))
    if model.kind in PIPE_KINDS and rng.random() < 0.5:
        return R @ _rot("x", np.pi)  # lying on its other face
    return R


def generate_scene(
    config: SceneConfig | None = None,
    seed: int = 0,
    models: list[ObjectModel] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Scene:
    """A box on a table with objects dropped into it.

    Args:
        config: sizes, pose of the box, number and kinds of pipes (defaults: :class:`SceneConfig`).
        seed: seeds every random choice; the same seed gives the same scene.
        models: objects to drop instead of ``config.n_objects`` random pipes (e.g. from
            :func:`perception.sim.pipes.load_mesh`), in this order.
        progress: called with (objects placed, objects in all) after each object comes to rest
            (each is settled by simulation: a pile of hundreds takes minutes).

    Returns:
        The scene, with every object resting and no two solids interpenetrating.

    Raises:
        SceneError: if an object finds no resting place in ``config.max_attempts`` drops, or
            does not fit in the box at all.
    """
    cfg = config or SceneConfig()
    rng = np.random.default_rng(seed)
    bx, by = cfg.box_center_xy_m
    T_base_table = _translation(np.array([bx, by, cfg.table_top_z_m]))
    T_base_box = _translation(np.array([bx, by, cfg.table_top_z_m + cfg.floor_thickness_m])) @ _rot(
        "z", cfg.box_yaw_rad
    )
    pile = _Pile(cfg, T_base_table, T_base_box)
    T_box_base = np.linalg.inv(T_base_box)
    lx, ly, _ = cfg.box_inner_m
    placed: list[PlacedObject] = []
    todo = list(models) if models is not None else [_random_pipe(cfg, rng) for _ in range(cfg.n_objects)]
    top_z = 0.0  # height of the pile in the box frame
    for index, model in enumerate(todo):
        parts = _fcl_parts(model)
        faller = _Faller(parts)
        surface = _sample_surface(model, 600, rng)
        com = model.center_of_mass
        for _attempt in range(cfg.max_attempts):
            R = _rest_rotation(model, rng)
            v = model.vertices @ R[:3, :3].T
            lo, hi = v.min(axis=0), v.max(axis=0)
            room = np.array([lx, ly]) - (hi - lo)[:2] - 2 * cfg.contact_gap_m
            if np.any(room <= 0):
                continue  # this yaw does not fit between the walls
            xy = rng.uniform(-room / 2, room / 2) - (hi + lo)[:2] / 2
            T_box_obj = R.copy()
            T_box_obj[:3, 3] = [xy[0], xy[1], top_z + 0.01 - lo[2]]
            T = T_base_box @ T_box_obj
            T = _settle(faller, pile, _drop(faller, pile, T, cfg.contact_gap_m), surface, com, cfg)
            if T is None:
                continue
            obj = PlacedObject(model, T)
            pile.add(obj, parts)
            placed.append(obj)
            top_z = max(top_z, float((obj.vertices_base() @ T_box_base[:3, :3].T + T_box_base[:3, 3])[:, 2].max()))
            if progress is not None:
                progress(len(placed), len(todo))
            break
        else:
            raise SceneError(
                f"object {index} ({model.name}) found no resting place in the box after "
                f"{cfg.max_attempts} drops; use fewer or smaller objects or a larger box_inner_m"
            )
    return Scene(cfg, seed, T_base_table, T_base_box, tuple(placed))


def _settle(
    faller: _Faller,
    pile: _Pile,
    T: np.ndarray | None,
    surface: np.ndarray,
    com: np.ndarray,
    cfg: SceneConfig,
    step_rad: float = math.radians(3.0),
    max_tilt_rad: float = math.radians(60.0),
) -> np.ndarray | None:
    """Tip a dropped object over the edge of its support until its centre of mass is supported.

    Quasi-static: turn by ``step_rad`` about the support edge (the centre of mass going down),
    lift out of contact if the turn made it touch, drop again; repeat. None if the object does
    not come to rest before tilting ``max_tilt_rad`` in total (it would be standing up).
    """
    tilt = 0.0
    while T is not None:
        pts = surface @ T[:3, :3].T + T[:3, 3]
        near = pile.near(pts, cfg.support_tol_m)
        if not np.any(near):
            return None
        support = pts[near]
        com_base = T[:3, :3] @ com + T[:3, 3]
        stable, pivot_xy, axis_xy = _support_state(com_base[:2], support[:, :2], cfg.support_tol_m)
        if stable:
            return T
        if tilt >= max_tilt_rad:
            return None
        # the pivot line runs through the contacts: its height is the nearest contact's
        k = int(np.argmin(np.linalg.norm(support[:, :2] - pivot_xy, axis=1)))
        pivot = np.array([pivot_xy[0], pivot_xy[1], support[k, 2]])
        axis = np.array([axis_xy[0], axis_xy[1], 0.0])
        if np.cross(axis, com_base - pivot)[2] > 0:  # turn the way that lowers the centre of mass
            axis = -axis
        T = _rotation_about(axis, step_rad, pivot) @ T
        tilt += step_rad
        for _ in range(40):  # lift out of any contact the turn made, then fall again
            faller.set_pose(T)
            if faller.distance(pile) > 0:
                break
            T[2, 3] += 0.002
        else:
            return None
        T = _drop(faller, pile, T, cfg.contact_gap_m)
    return None


def _drop(faller: _Faller, pile: _Pile, T: np.ndarray, gap_m: float, max_steps: int = 200) -> np.ndarray | None:
    """Translate ``T`` down (base -z) until the object is within ``gap_m`` of the pile; None if it starts in contact."""
    T = T.copy()
    for _ in range(max_steps):
        faller.set_pose(T)
        d = faller.distance(pile)
        if d <= 0:
            return None
        if d <= 2 * gap_m:
            return T
        # moving down by less than the clearance cannot make the solids meet
        T[2, 3] -= d - gap_m
    return T
