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

_TEMPLATE_VERSION = "1"  # bump when the way templates are made changes (invalidates caches)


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
        config: parse configuration (default: :class:`ParseConfig` with no plane removal).
        camera: intrinsics preset of the simulated camera.
        cache_dir: where templates are cached (None: :func:`default_cache_dir`; False: no cache).
        name: the template's name (default: the model's name).

    Raises:
        TemplateError: when the rendered object yields no cylinder.
    """
    from perception.camera import Intrinsics
    from perception.depth import depth_to_cloud
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import NamedMesh

    cfg = config or ParseConfig(planes={"max_planes": 0})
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
            return Template.from_dict(json.loads(cache_path.read_text()))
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
    template = Template(name, graph)
    if cache_path is not None:
        cache_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(template.to_dict()))
        tmp.replace(cache_path)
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
