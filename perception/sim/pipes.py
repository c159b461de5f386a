"""Object models made of cylinders (straight pipe, 90-degree elbow, T, cross) or read from a mesh file.

A model is given in its object frame: for the pipe fittings the axes lie in the object's
x-y plane, the origin is the junction (the middle for a straight pipe), and z is the normal
of that plane, so a fitting lying flat rests with its z up. The same cylinder parts serve as
detection templates; the triangle mesh is what the simulator renders and collides.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from perception.errors import SceneError

PIPE_KINDS = ("straight", "elbow", "tee", "cross")
_MESH_RESOLUTION = 48  # facets round a cylinder: sagitta r * (1 - cos(pi / 48)) ~ 0.2 % of r


def _readonly(a: np.ndarray, dtype) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Cylinder:
    """A solid cylinder: ``center`` and unit ``axis`` (3,) in some frame, radius and length in metres."""

    radius_m: float
    length_m: float
    center: np.ndarray
    axis: np.ndarray

    def __post_init__(self) -> None:
        if not (self.radius_m > 0 and self.length_m > 0):
            raise SceneError(f"cylinder needs radius_m > 0 and length_m > 0; got {self.radius_m}, {self.length_m}")
        axis = np.asarray(self.axis, dtype=np.float64).reshape(3)
        n = np.linalg.norm(axis)
        if not n > 0:
            raise SceneError(f"cylinder axis must be a non-zero 3-vector; got {self.axis}")
        object.__setattr__(self, "center", _readonly(np.reshape(self.center, 3), np.float64))
        object.__setattr__(self, "axis", _readonly(axis / n, np.float64))
        object.__setattr__(self, "radius_m", float(self.radius_m))
        object.__setattr__(self, "length_m", float(self.length_m))

    def transformed(self, T_new_old: np.ndarray) -> Cylinder:
        """The same cylinder in another frame."""
        T = np.asarray(T_new_old, dtype=np.float64)
        return Cylinder(self.radius_m, self.length_m, T[:3, :3] @ self.center + T[:3, 3], T[:3, :3] @ self.axis)

    def pose(self) -> np.ndarray:
        """``T_frame_cylinder``: z along the axis, origin at the centre (how FCL and Open3D model cylinders)."""
        z = self.axis
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, self.center
        return T

    @property
    def volume_m3(self) -> float:
        return float(np.pi * self.radius_m**2 * self.length_m)

    def to_dict(self) -> dict:
        return {
            "radius_m": self.radius_m,
            "length_m": self.length_m,
            "center": self.center.tolist(),
            "axis": self.axis.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Cylinder:
        return cls(d["radius_m"], d["length_m"], d["center"], d["axis"])


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A rigid object in its own frame.

    Attributes:
        kind: ``straight``, ``elbow``, ``tee``, ``cross`` or ``mesh``.
        name: a label for reports (the kind, or the mesh file's stem).
        cylinders: the cylinder parts (empty for a mesh object).
        vertices: ``(V, 3)`` float64 mesh vertices, metres, object frame.
        triangles: ``(F, 3)`` int32 vertex indices, outward-facing.
    """

    kind: str
    name: str
    cylinders: tuple[Cylinder, ...]
    vertices: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", _readonly(self.vertices, np.float64))
        object.__setattr__(self, "triangles", _readonly(self.triangles, np.int32))

    @property
    def center_of_mass(self) -> np.ndarray:
        """Centre of mass in the object frame (uniform density; overlaps of parts counted twice)."""
        if self.cylinders:
            w = np.array([c.volume_m3 for c in self.cylinders])
            return np.average([c.center for c in self.cylinders], axis=0, weights=w)
        # closed mesh: volume centroid by the divergence theorem; fall back to the area centroid
        a, b, c = (self.vertices[self.triangles[:, i]] for i in range(3))
        vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
        if abs(vol.sum()) > 1e-12:
            return ((a + b + c) / 4.0 * vol[:, None]).sum(axis=0) / vol.sum()
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        return ((a + b + c) / 3.0 * area[:, None]).sum(axis=0) / area.sum()

    def cylinders_in(self, T_frame_object: np.ndarray) -> list[Cylinder]:
        """The cylinder parts expressed in another frame (e.g. the base frame of a scene)."""
        return [c.transformed(T_frame_object) for c in self.cylinders]

    def to_dict(self) -> dict:
        return {"kind": self.kind, "name": self.name, "cylinders": [c.to_dict() for c in self.cylinders]}


def _cylinder_mesh(c: Cylinder) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    m = o3d.geometry.TriangleMesh.create_cylinder(
        radius=c.radius_m, height=c.length_m, resolution=_MESH_RESOLUTION, split=max(1, round(c.length_m / 0.02))
    )
    v = np.asarray(m.vertices) @ c.pose()[:3, :3].T + c.center
    return v, np.asarray(m.triangles)


def _from_cylinders(kind: str, parts: list[Cylinder]) -> ObjectModel:
    verts, tris, offset = [], [], 0
    for c in parts:
        v, t = _cylinder_mesh(c)
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    return ObjectModel(kind, kind, tuple(parts), np.vstack(verts), np.vstack(tris))


def _check_sizes(**sizes: float) -> None:
    bad = {k: v for k, v in sizes.items() if not (np.isfinite(v) and v > 0)}
    if bad:
        raise SceneError(f"pipe sizes must be finite and > 0 (metres); got {bad}")


_X, _Y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def straight_pipe(radius_m: float = 0.02, length_m: float = 0.20) -> ObjectModel:
    """A straight pipe along the object's x axis, centred on the origin."""
    _check_sizes(radius_m=radius_m, length_m=length_m)
    return _from_cylinders("straight", [Cylinder(radius_m, length_m, (0, 0, 0), _X)])


def elbow_pipe(radius_m: float = 0.02, arm_length_m: float = 0.10) -> ObjectModel:
    """A 90-degree elbow: arms along +x and +y from the origin, each ``arm_length_m`` to its end.

    Each arm's cylinder also covers the corner (it starts ``radius_m`` behind the origin) so
    the bend is closed.
    """
    _check_sizes(radius_m=radius_m, arm_length_m=arm_length_m)
    L, r = arm_length_m + radius_m, radius_m
    c = (arm_length_m - radius_m) / 2.0
    return _from_cylinders("elbow", [Cylinder(r, L, c * _X, _X), Cylinder(r, L, c * _Y, _Y)])


def tee_pipe(radius_m: float = 0.02, length_m: float = 0.20, branch_length_m: float = 0.10) -> ObjectModel:
    """A T: a run along x centred on the origin and a branch along +y from the run's axis."""
    _check_sizes(radius_m=radius_m, length_m=length_m, branch_length_m=branch_length_m)
    return _from_cylinders(
        "tee",
        [
            Cylinder(radius_m, length_m, (0, 0, 0), _X),
            Cylinder(radius_m, branch_length_m, branch_length_m / 2.0 * _Y, _Y),
        ],
    )


def cross_pipe(radius_m: float = 0.02, length_m: float = 0.20) -> ObjectModel:
    """A cross: two runs of ``length_m`` along x and y, crossing at the origin."""
    _check_sizes(radius_m=radius_m, length_m=length_m)
    return _from_cylinders(
        "cross", [Cylinder(radius_m, length_m, (0, 0, 0), _X), Cylinder(radius_m, length_m, (0, 0, 0), _Y)]
    )


def _factory(kind: str):
    factories = {"straight": straight_pipe, "elbow": elbow_pipe, "tee": tee_pipe, "cross": cross_pipe}
    if kind not in factories:
        raise SceneError(f"unknown pipe kind {kind!r}; kinds: {', '.join(PIPE_KINDS)}")
    return factories[kind]


def pipe(kind: str, **sizes: float) -> ObjectModel:
    """A pipe fitting by kind name (``straight``, ``elbow``, ``tee``, ``cross``) with its factory's sizes."""
    return _factory(kind)(**sizes)


def pipe_from_spec(spec: str) -> ObjectModel:
    """A pipe fitting from text: its kind, then any of its factory's sizes in metres,
    e.g. ``tee`` or ``tee:radius_m=0.012,length_m=0.16,branch_length_m=0.08``.

    Raises:
        SceneError: naming the part of ``spec`` that is not a kind, a size of that kind or a number.
    """
    import inspect

    kind, _, rest = spec.partition(":")
    factory = _factory(kind)
    names = list(inspect.signature(factory).parameters)
    sizes = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if key not in names or not eq:
            sizes_m = ", ".join(f"{n}=..." for n in names)
            raise SceneError(f"pipe {spec!r}: {item!r} is not one of the {kind}'s sizes in metres ({sizes_m})")
        try:
            sizes[key] = float(value)
        except ValueError:
            raise SceneError(f"pipe {spec!r}: {key} must be a number of metres, got {value!r}") from None
    return factory(**sizes)


def load_mesh(path: str | Path, scale: float = 1.0, name: str | None = None) -> ObjectModel:
    """An object from a mesh file (STL, OBJ, PLY, ...), its vertices times ``scale`` (to metres).

    Raises:
        FileNotFoundError: if the file does not exist.
        SceneError: if the file holds no triangles or ``scale`` is not > 0.
    """
    import open3d as o3d

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    if not (np.isfinite(scale) and scale > 0):
        raise SceneError(f"mesh scale must be finite and > 0; got {scale}")
    m = o3d.io.read_triangle_mesh(str(path))
    if len(m.triangles) == 0:
        raise SceneError(f"mesh file {path} has no triangles (STL, OBJ, PLY, OFF, GLTF are read)")
    m.remove_duplicated_vertices()
    return ObjectModel("mesh", name or path.stem, (), np.asarray(m.vertices) * scale, np.asarray(m.triangles))
