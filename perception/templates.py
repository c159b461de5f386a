"""Detection templates: the paper's "noise-free template" of an object, and :func:`detect`.

A template is made the way a scene is seen: the object model (a pipe fitting or a mesh file)
is rendered alone, noise-free, from several views around it with the simulated camera, the
fused cloud is parsed, and the cylinders found become the template graph, in the object's
frame. Templates are cached on disk, keyed by a hash of the mesh, the views and the parse
configuration.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from perception.errors import TemplateError
from perception.graph import CylinderGraph
from perception.matching import Detection, match_graph
from perception.parse import SceneModel, parse_scene
from perception.parse_config import MatchConfig, ParseConfig

__all__ = ["Template", "default_cache_dir", "detect", "template_from_mesh", "template_from_model", "template_from_name"]

_TEMPLATE_VERSION = "2"  # bump when the way templates are made changes (invalidates caches)


@dataclass(frozen=True)
class Template:
    """A named cylinder graph in the object's frame."""

    name: str
    graph: CylinderGraph

    def to_dict(self) -> dict:
        return {"name": self.name, "graph": self.graph.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> Template:
        return cls(d["name"], CylinderGraph.from_dict(d["graph"]))


def default_cache_dir() -> Path:
    """``$ACTIVEPICK_CACHE/templates`` or ``~/.cache/activepick/templates``."""
    root = os.environ.get("ACTIVEPICK_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "activepick") / "templates"


def _view_poses(center: np.ndarray, extent_m: float, views: int) -> list[np.ndarray]:
    from perception.views import look_at

    dist = max(0.6, 4.0 * extent_m)
    poses = []
    golden = np.pi * (3.0 - np.sqrt(5.0))
    for k in range(views):  # a Fibonacci sphere: even coverage, no random choice
        z = 1.0 - 2.0 * (k + 0.5) / views
        rho = np.sqrt(1.0 - z * z)
        d = np.array([rho * np.cos(golden * k), rho * np.sin(golden * k), z])
        up = (0.0, 0.0, 1.0) if abs(d[2]) < 0.95 else (1.0, 0.0, 0.0)
        poses.append(look_at(center + dist * d, center, up=up))
    return poses


def template_from_model(
    model,
    *,
    views: int = 12,
    config: ParseConfig | None = None,
    camera: str = "kinect",
    cache_dir: str | Path | None = None,
    name: str | None = None,
) -> Template:
    """The template of an object model (:class:`perception.sim.pipes.ObjectModel`).

    Args:
        model: the object, in its own frame.
        views: noise-free views rendered around it (points on a sphere).
        config: parse configuration (default: :class:`ParseConfig` with no plane removal and no
            noise-scaled thresholds).
        camera: intrinsics preset of the simulated camera.
        cache_dir: where templates are cached (None: :func:`default_cache_dir`; False: no cache).
        name: the template's name (default: the model's name).

    Raises:
        TemplateError: when the rendered object yields no cylinder, or when a cylinder part of
            the model (``model.cylinders``; a mesh model has none to check) has no node: such a
            template misses parts and would match objects it is not, e.g. a T's run alone
            matches any straight pipe of its radius.
    """
    from perception.camera import Intrinsics
    from perception.depth import depth_to_cloud
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import NamedMesh

    # the views are noise-free: no noise-scaled thresholds (the noise estimate of a lone pipe, which
    # has no flat surface, is its curvature: 4 mm on a 12 mm radius, and would widen every band)
    cfg = config or ParseConfig(planes={"max_planes": 0}, normals={"noise_sigmas": 0}, cylinders={"noise_sigmas": 0})
    name = name or model.name
    verts = np.asarray(model.vertices, np.float64)
    tris = np.asarray(model.triangles, np.int32)
    key = hashlib.sha256()
    for part in (_TEMPLATE_VERSION, camera, str(views), cfg.model_dump_json()):
        key.update(part.encode())
    key.update(verts.tobytes())
    key.update(tris.tobytes())
    digest = key.hexdigest()[:16]
    cache_path = None
    if cache_dir is not False:
        cache_path = Path(cache_dir or default_cache_dir()) / f"{name}-{digest}.json"
        if cache_path.is_file():
            return _complete(Template.from_dict(json.loads(cache_path.read_text())), model)
    intr = Intrinsics.preset(camera)
    renderer = DepthRenderer([NamedMesh(name, 1, verts, tris)], intr, baseline_m=0.0)
    center = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    extent = float(np.linalg.norm(verts.max(axis=0) - verts.min(axis=0)))
    clouds, origins = [], []
    for T in _view_poses(center, extent, views):
        pts = depth_to_cloud(renderer.render(T).depth, intr, T_frame_camera=T)
        clouds.append(pts)
        origins.append(np.broadcast_to(T[:3, 3], pts.shape))
    scene = parse_scene(np.vstack(clouds), cfg, viewpoint=np.vstack(origins))
    if not scene.cylinders:
        raise TemplateError(f"template {name!r}: the rendered object yields no cylinder (is it cylindrical?)")
    # the object is alone: every cylinder belongs to it, largest first, joined by the paper's rule
    from perception.graph import Node, build_graph

    cyl = sorted(scene.cylinders, key=lambda c: -c.inliers)
    graph = build_graph([Node(i, c.radius_m, c.length_m, c.center, c.axis) for i, c in enumerate(cyl)])
    template = _complete(Template(name, graph), model)
    if cache_path is not None:
        cache_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(template.to_dict()))
        tmp.replace(cache_path)
    return template


def _complete(template: Template, model) -> Template:
    """``template`` if each cylinder part of ``model`` has a node; TemplateError otherwise.

    A part has a node when one lies on its axis line (within its radius) with an axis within
    5 degrees and a radius within 3 mm: the template is in the model's frame, so the parts say
    where. A mesh model has no parts to check.
    """
    parts = tuple(getattr(model, "cylinders", ()) or ())
    nodes = template.graph.nodes
    if not parts:
        return template

    def has_node(part) -> bool:
        a = np.asarray(part.axis, float)
        for n in nodes:
            off = np.asarray(n.center) - np.asarray(part.center)
            if (
                abs(float(np.dot(n.axis, a))) > np.cos(np.radians(5.0))
                and abs(n.radius_m - part.radius_m) < 0.003
                and np.linalg.norm(off - (off @ a) * a) < part.radius_m
            ):
                return True
        return False

    matched = sum(has_node(p) for p in parts)
    if len(nodes) < len(parts) or matched < len(parts):
        sizes = ", ".join(f"r={n.radius_m * 1e3:.1f} mm L={n.length_m * 1e3:.0f} mm" for n in nodes)
        raise TemplateError(
            f"template {template.name!r} of model {model.name!r} ({model.kind}) is incomplete: the model is made "
            f"of {len(parts)} cylinders, the rendered views gave {len(nodes)} ({sizes}), {matched} of them on a "
            f"part; a template needs a node per part"
        )
    return template


def template_from_mesh(path: str | Path, *, scale: float = 1.0, **kwargs) -> Template:
    """The template of a mesh file (STL, OBJ, PLY, ...; vertices times ``scale`` in metres)."""
    from perception.sim.pipes import load_mesh

    return template_from_model(load_mesh(path, scale=scale), **kwargs)


def template_from_name(name: str, **kwargs) -> Template:
    """A template by pipe kind (``straight``, ``elbow``, ``tee``, ``cross``, default sizes) or mesh path.

    Raises:
        TemplateError: when ``name`` is neither a pipe kind nor an existing mesh file.
    """
    from perception.sim.pipes import PIPE_KINDS, pipe

    if name in PIPE_KINDS:
        return template_from_model(pipe(name), **kwargs)
    if Path(name).is_file():
        return template_from_mesh(name, **kwargs)
    raise TemplateError(f"unknown template {name!r}: give a pipe kind ({', '.join(PIPE_KINDS)}) or a mesh file")


def detect(
    template: Template, scene_model: SceneModel, config: MatchConfig | None = None, seed: int = 0
) -> list[Detection]:
    """Every detection of ``template`` in the scene's objects (Algorithm 1 per object), best first.

    Poses are ``T_scene_template``: the template's (object) frame in the scene's frame.
    """
    cfg = config or MatchConfig()
    rng = np.random.default_rng(seed)
    found: list[Detection] = []
    for obj in scene_model.objects:
        if len(obj.graph):
            found += match_graph(template.graph, obj.graph, cfg, rng, template.name, obj.id)
    return sorted(found, key=lambda d: (-d.completeness, -d.score))
