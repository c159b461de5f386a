"""Detection templates: the paper's "noise-free template" of an object, and :func:`detect`.

A template is made the way a scene is seen: the object model (a pipe fitting or a mesh file)
is rendered alone, noise-free, from several views around it with the simulated camera, the
fused cloud is parsed, and the cylinders found become the template graph, in the object's
frame. Templates are cached on disk, keyed by a hash of the mesh, the views, the parse
configuration and the source of :mod:`perception` (what renders and parses them); a template
made by other code replaces that code's file.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from perception.errors import TemplateError
from perception.files import source_digest
from perception.graph import CylinderGraph, Node
from perception.matching import Detection, match_objects
from perception.parse import SceneModel, parse_scene
from perception.parse_config import MatchConfig, ParseConfig

__all__ = ["Template", "default_cache_dir", "detect", "template_from_mesh", "template_from_model", "template_from_name"]

_RADIAL_NORMAL_DEG = 6.0  # template node inliers' median normal angle from radial (see _curved)
_DENSITY_WINDOW_M = 0.01  # neighbourhood along a cylinder's axis in which its inliers are counted
_DENSE_SHARE = 0.15  # a neighbourhood with less than this share of the median count is sparse
# a one-sided match is an elbow, not a T hidden on one side, when the views saw through its hidden
# side or saw something inside it:
_SEEN_THROUGH_MARGIN_M = 0.02  # a return this far beyond the hypothesised surface sees through it
_MIN_DECIDED_RAYS = 10  # rays that hit near the surface or beyond it, needed to decide
_MAX_FREE_FRACTION = 0.3  # share of those that may see through (grazing rays, noise)
_MAX_VIEWS = 16  # sensor positions whose rays are tested (the ones most points come from)
_CORE_INSET_M = 0.01  # the hidden side's core: its pipe a centimetre in from the surface (pose error, noise)
_MAX_POINTS_INSIDE = 10  # seen points in that core that disprove it (a solid pipe hides its inside)
_MAX_REST_FREE = 0.12  # a template placed by one part: of the rays that decide, this share may see through it
_MAX_REST_INSIDE = 20  # ... and this many points may lie in its parts' cores (see _unseen_parts_contradicted)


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
    for part in (camera, str(views), cfg.model_dump_json()):
        key.update(part.encode())
    key.update(verts.tobytes())
    key.update(tris.tobytes())
    cache_path = None
    if cache_dir is not False:
        stem = re.sub(r"[^\w.-]", "_", name)  # a sized pipe's name holds ':', '=' and ','
        code = source_digest(Path(__file__).parent)[:12]
        cache_path = Path(cache_dir or default_cache_dir()) / f"{stem}-{key.hexdigest()[:16]}-{code}.json"
        try:
            return _complete(Template.from_dict(json.loads(cache_path.read_text())), model)
        except FileNotFoundError:
            pass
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
    # the object is alone: every cylinder belongs to it, largest first, joined by the paper's rule
    from perception.graph import build_graph

    cyl = sorted((c for c in scene.cylinders if _curved(scene, c)), key=lambda c: -c.inliers)
    if not cyl:
        raise TemplateError(f"template {name!r}: the rendered object yields no cylinder (is it cylindrical?)")
    graph = build_graph([Node(i, c.radius_m, c.length_m, c.center, c.axis) for i, c in enumerate(cyl)])
    template = _complete(Template(name, graph), model)
    if cache_path is not None:
        from perception.files import remove_other_versions, write_text_atomic

        write_text_atomic(cache_path, json.dumps(template.to_dict()))
        remove_other_versions(cache_path)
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
    """A template by pipe kind (``straight``, ``elbow``, ``tee``, ``cross``), optionally sized as in
    :func:`perception.sim.pipes.pipe_from_spec` (``tee:radius_m=0.012``, else the default sizes),
    or by mesh path. A sized pipe's template is named by the whole text.

    Raises:
        TemplateError: when ``name`` is neither a pipe kind nor an existing mesh file.
        SceneError: when a pipe's sizes are not its kind's or not valid.
    """
    from perception.sim.pipes import PIPE_KINDS, pipe_from_spec

    if name.partition(":")[0] in PIPE_KINDS:
        return template_from_model(pipe_from_spec(name), **{"name": name, **kwargs})
    if Path(name).is_file():
        return template_from_mesh(name, **kwargs)
    if Path(name).suffix:
        kinds = ", ".join(PIPE_KINDS)
        raise TemplateError(f"no such mesh file: {name} (a template is a pipe kind, {kinds}, or a mesh file)")
    raise TemplateError(f"unknown template {name!r}: give a pipe kind ({', '.join(PIPE_KINDS)}) or a mesh file")


def _curved(scene, c) -> bool:
    """Whether the normals of cylinder ``c``'s inliers are its radial directions, as on a cylinder.

    Two flat faces can pass for the top and bottom strips of a larger cylinder laid across them
    (a fat can's end caps: 94 % of such a node's inliers had the caps' normal): near the strips'
    middle their normal is within the inlier angle of radial, but it does not turn about the axis
    as the points do, so its angle from radial grows across the strip (median half the strip's
    half-arc). In the noise-free template views a true cylinder's normals are radial to within
    the normal estimation's error: the median angle must stay under ``_RADIAL_NORMAL_DEG``.
    """
    from perception.cylinders import perpendicular_basis

    idx = np.flatnonzero(scene.point_cylinder == c.id)
    e1, e2 = perpendicular_basis(np.asarray(c.axis, float))

    def angle(v: np.ndarray) -> np.ndarray:
        return np.arctan2(v @ e2, v @ e1)

    off = angle(scene.normals[idx]) - angle(scene.points[idx] - np.asarray(c.center))
    return float(np.degrees(np.median(np.abs(np.angle(np.exp(1j * off)))))) <= _RADIAL_NORMAL_DEG


def _supported_node(node: Node, u: np.ndarray) -> Node:
    """``node`` cut to the extent its inliers densely cover (``u``: their offsets along its axis).

    A fit's inliers may run on, sparsely, along a touching neighbour or noise beyond the part's
    end (an overlong run, an elbow arm reaching past its corner): the sparse tails, points whose
    neighbourhood along the axis holds under ``_DENSE_SHARE`` of the median count, are cut off.
    """
    if len(u) < 20:
        return node
    u = np.sort(u)
    pad = max(node.length_m - (u[-1] - u[0]), 0.0)  # the parse's length convention: extent plus a voxel edge
    half = max(_DENSITY_WINDOW_M, 2.0 * pad) / 2
    count = np.searchsorted(u, u + half, side="right") - np.searchsorted(u, u - half, side="left")
    dense = u[count >= _DENSE_SHARE * np.median(count)]
    lo, hi = dense[0], dense[-1]  # sparse stretches inside stay: a branch hides the run beneath it
    if hi - lo >= u[-1] - u[0] - 1e-9:
        return node
    return Node(
        node.cylinder_id, node.radius_m, float(hi - lo + pad), node.center + 0.5 * (lo + hi) * node.axis, node.axis
    )


def detect(
    template: Template,
    scene_model: SceneModel,
    config: MatchConfig | None = None,
    seed: int = 0,
    *,
    one_sided: bool = False,
    viewpoint: np.ndarray | None = None,
    review: Callable[[Detection], Detection | None] | None = None,
) -> list[Detection]:
    """Every detection of ``template`` in the scene (Algorithm 1 per object, then across objects), best first.

    The scene's cylinders are matched with the extent their inliers densely cover along the
    axis (:func:`_supported_node`). Poses are ``T_scene_template``: the template's (object)
    frame in the scene's frame.

    A part the template joins in its middle (a T's run) seen on one side of the junction only
    is also what an elbow looks like. Such matches are dropped, unless ``one_sided`` (the
    caller tells them apart, e.g. by space seen free), or unless ``viewpoint`` is given: then
    they are kept when no view saw through the hidden side and nothing stands inside it
    (:func:`_hidden_side_contradicted`).
    Either way that part counts half in the completeness. With ``viewpoint`` and no match at
    all, one fitted part places the template when the other parts' posed surfaces hold enough
    unfitted points and the views do not contradict it (:func:`perception.target.from_one_part`,
    :func:`_unseen_parts_contradicted`): a T's branch seen too little for a fit.

    Args:
        one_sided: keep every one-sided match (see :func:`perception.matching.match_graph`).
        viewpoint: the cloud's sensor positions as given to :func:`perception.parse_scene`
            ((3,) or one per input point), to test one-sided matches against the views.
        review: the caller's review of each match while matching: the detection as it sees
            it, or None to refute it (see :func:`perception.matching.match_objects`).

    Raises:
        TemplateError: when ``viewpoint`` is neither (3,) nor one row per input point.
    """
    if viewpoint is not None:
        shape = np.shape(viewpoint)
        if shape != (3,) and shape != (len(scene_model.voxel_of_input), 3):
            raise TemplateError(
                f"viewpoint must be (3,) or one row per input point ({len(scene_model.voxel_of_input)}, 3); got {shape}"
            )
    cfg = config or MatchConfig()
    rng = np.random.default_rng(seed)
    pts = scene_model.points
    graphs = []
    for obj in scene_model.objects:
        if not len(obj.graph):
            continue
        nodes = []
        for n in obj.graph.nodes:
            c = scene_model.cylinders[n.cylinder_id]
            u = (pts[c.inlier_indices] - n.center) @ n.axis
            nodes.append(_supported_node(n, u))
        graphs.append((obj.id, CylinderGraph(tuple(nodes), obj.graph.edges)))
    check = None
    if viewpoint is not None and not one_sided:
        from functools import cache

        from perception.visibility import views_of_cloud

        @cache
        def views():  # only scenes with a one-sided match, or none, pay for the views
            return views_of_cloud(pts, scene_model.voxel_of_input, viewpoint, max_views=_MAX_VIEWS)

        nodes = {n.cylinder_id: n for _, g in graphs for n in g.nodes}

        def check(d: Detection) -> bool:
            return not _hidden_side_contradicted(template, d, nodes, views(), scene_model)

    found = match_objects(
        template.graph,
        graphs,
        cfg,
        rng,
        template.name,
        one_sided=one_sided or check is not None,
        check_one_sided=check,
        review=review,
    )
    if found or check is None:
        return found
    from perception.target import from_one_part, goes_on_through

    def rest_seen(d: Detection) -> Detection | None:
        if goes_on_through(template, d, scene_model) or _unseen_parts_contradicted(template, d, views(), scene_model):
            return None
        return d if review is None else review(d)

    return from_one_part(template, scene_model, cfg.part_points, cfg.radius_tol_m, rest_seen)


def _hidden_side_contradicted(template: Template, d: Detection, nodes: dict, views, scene_model: SceneModel) -> bool:
    """Whether the views contradict the unseen side of a one-sided part of detection ``d``.

    The posed template part beyond its junction, on the side its matched pieces do not reach, is
    where the rest of the object must be, unseen. A T hidden there by an occluder passes; an elbow
    (nothing beyond its corner) does not: its would-be side is either seen through, ray by ray
    (:func:`perception.visibility.ray_evidence`), or occupied by whatever stands there (points of
    the floor or of another object inside the would-be pipe's core).
    """
    from perception.visibility import cylinder_surface

    R, t = d.pose[:3, :3], d.pose[:3, 3]
    voxel_m = _voxel_edge(scene_model)
    for ti in d.one_sided:
        tn = template.graph.nodes[ti]
        a = R @ tn.axis
        c = R @ tn.center + t
        u = [float((nodes[cid].center - c) @ a) for k, cid in d.matches if k == ti]
        half = [nodes[cid].length_m / 2 for k, cid in d.matches if k == ti]
        lo = min(x - h for x, h in zip(u, half, strict=True))
        hi = max(x + h for x, h in zip(u, half, strict=True))
        # the side the pieces reach less far is the hidden one; test beyond the junction's reach
        joins = [
            j
            for tj in range(len(template.graph))
            if tj != ti and (j := _junction_of(tn, template.graph.nodes[tj])) is not None
        ]
        if not joins:
            continue
        j, reach = joins[0]
        span = (j + reach, 0.5 * tn.length_m) if hi - j < j - lo else (-0.5 * tn.length_m, j - reach)
        if span[1] - span[0] < voxel_m:
            continue
        # points inside the pipe's core: a centimetre in from its surface, end faces included (a
        # seen end face is the object's own), where no view can see
        end = 0.5 * tn.length_m - _CORE_INSET_M
        inside = _core_points(scene_model, c, a, tn.radius_m, (max(span[0], -end), min(span[1], end)), _CORE_INSET_M)
        if inside > _MAX_POINTS_INSIDE:
            return True
        pts, normals = cylinder_surface(c, a, tn.radius_m, span, spacing_m=2.0 * voxel_m)
        if _seen_through(pts, normals, views, scene_model) > _MAX_FREE_FRACTION:
            return True
    return False


def _core_points(scene_model: SceneModel, c, a, radius_m: float, span: tuple[float, float], inset_m: float) -> int:
    """Scene points inside a posed part's core: ``inset_m`` in from its surface (at most half its
    radius), strictly between offsets ``span`` along its axis ``a`` from ``c``."""
    v = scene_model.points - c
    along = v @ a
    inside = (along > span[0]) & (along < span[1])
    off = v[inside] - along[inside, None] * a
    core = max(radius_m - inset_m, 0.5 * radius_m)
    return int((np.einsum("ij,ij->i", off, off) < core * core).sum())


def _seen_through(pts, normals, views, scene_model: SceneModel) -> float:
    """Share of the decided rays that see through surface ``pts`` (0 when fewer than _MIN_DECIDED_RAYS decide)."""
    from perception.visibility import ray_evidence

    voxel_m = _voxel_edge(scene_model)
    margin = max(_SEEN_THROUGH_MARGIN_M, 3.0 * scene_model.noise_sigma_m)
    ev = ray_evidence(pts, normals, views, ray_radius_m=1.5 * voxel_m, depth_margin_m=margin)
    return ev.free_fraction if ev.decided >= _MIN_DECIDED_RAYS else 0.0


def _unseen_parts_contradicted(template: Template, d: Detection, views, scene_model: SceneModel) -> bool:
    """Whether the views contradict a detection placed by one fitted part (:func:`perception.target.from_one_part`).

    Its other parts hold some unfitted points, but so may clutter beside a pipe, or the T turned
    the wrong way about its fitted run. The posed template's whole surface is tested ray by ray, and
    stricter than a one-sided part's hidden side (:func:`_hidden_side_contradicted`): at most
    ``_MAX_REST_FREE`` of the decided rays may see through it, and at most ``_MAX_REST_INSIDE``
    points lie in its parts' cores (inset by three noise deviations, at least a centimetre).
    Chosen on the best-supported pose of every fitted cylinder in the ``activepick bench
    perception`` scenes of seeds 0-2 at 0.19 px: at the true T, 0.01-0.10 seen through and 0-18
    points inside; on crosses, elbows and straight pipes, a cross's fourth arm beyond
    (:func:`perception.target.goes_on_through`), or 0.11 and more seen through, or more points
    inside. The T turned the wrong way about its fitted run passes too (4 of 70 scenes, all where
    the matcher had found it): the pose is then wrong, not the object.
    """
    from perception.visibility import cylinder_surface

    R, t = d.pose[:3, :3], d.pose[:3, 3]
    voxel_m = _voxel_edge(scene_model)
    inset = max(_CORE_INSET_M, 3.0 * scene_model.noise_sigma_m)
    surface, inside = [], 0
    for n in template.graph.nodes:
        a, c = R @ n.axis, R @ n.center + t
        surface.append(cylinder_surface(c, a, n.radius_m, (-0.5 * n.length_m, 0.5 * n.length_m), 2.0 * voxel_m))
        end = 0.5 * n.length_m - inset
        inside += _core_points(scene_model, c, a, n.radius_m, (-end, end), inset)
    if inside > _MAX_REST_INSIDE:
        return True
    pts, normals = (np.concatenate(x) for x in zip(*surface, strict=True))
    return _seen_through(pts, normals, views, scene_model) > _MAX_REST_FREE


def _junction_of(t1, t2) -> tuple[float, float] | None:
    """(offset along t1 where t2 joins its middle, the reach a view must show beyond it), or None."""
    from perception.matching import JUNCTION_REACH_RADII, interior_junction

    j = interior_junction(t1, t2)
    return None if j is None else (j, JUNCTION_REACH_RADII * t2.radius_m)


def _voxel_edge(scene_model: SceneModel) -> float:
    """The voxel edge the scene was parsed with: the cylinders' length is their inliers' extent plus one."""
    pads = [
        c.length_m - float(np.ptp((scene_model.points[c.inlier_indices] - c.center) @ c.axis))
        for c in scene_model.cylinders
        if len(c.inlier_indices) >= 2
    ]
    return float(np.median(pads)) if pads else 0.004
