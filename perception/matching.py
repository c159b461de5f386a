"""Template-graph matching, the paper's Algorithm 1, and the 6-D pose of a match.

1. pick a random template node; 2. find the most similar scene node (radius, length);
3. from each matched pair, follow the template's edges and find scene nodes whose edge to the
matched one is similar (centre distance, angle between axes); 4. repeat 2-3 until every
template node is visited or nothing similar is left. Several random starts are tried and the
largest, best-fitting match is kept; the pose comes from the matched primitives' axes (rotation)
and axis lines (translation), and is checked by putting the template's axes back into the scene.

Partial views are expected: an occluded cylinder is shorter and its centre moves along its
axis by up to half the missing length, so lengths only bound from above and centre distances
are compared with that allowance.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.graph import CylinderGraph, Node
from perception.parse_config import MatchConfig

__all__ = ["Detection", "match_graph", "pose_from_matches"]


@dataclass(frozen=True)
class Detection:
    """A template found in a scene object.

    Attributes:
        template: the template's name.
        object: the scene object's id.
        pose: (4, 4) ``T_scene_template`` (template frame into the scene's frame).
        score: 0-1, how well the matched primitives agree (1 = exactly).
        completeness: share of template nodes matched.
        matches: (template node index, scene cylinder id) pairs.
        symmetric_poses: other poses that explain the matched primitives equally well (the
            template's symmetries), (K, 4, 4).
    """

    template: str
    object: int
    pose: np.ndarray
    score: float
    completeness: float
    matches: tuple[tuple[int, int], ...]
    symmetric_poses: np.ndarray

    def to_dict(self) -> dict:
        return {
            "template": self.template,
            "object": self.object,
            "pose": self.pose.tolist(),
            "score": self.score,
            "completeness": self.completeness,
            "matches": [[t, s] for t, s in self.matches],
        }


def _node_cost(t: Node, s: Node, cfg: MatchConfig) -> float | None:
    dr = abs(t.radius_m - s.radius_m)
    if dr > cfg.radius_tol_m:
        return None
    if s.length_m > t.length_m + cfg.length_tol_m or s.length_m < cfg.min_length_fraction * t.length_m:
        return None
    return dr / cfg.radius_tol_m + 0.5 * max(t.length_m - s.length_m, 0.0) / max(t.length_m, 1e-9)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(a @ b), 0.0, 1.0))))


def _edge_cost(t1: Node, t2: Node, s1: Node, s2: Node, cfg: MatchConfig) -> float | None:
    """How different the relation t1-t2 is from s1-s2 (None: not similar)."""
    da = abs(_angle_deg(t1.axis, t2.axis) - _angle_deg(s1.axis, s2.axis))
    if da > cfg.angle_tol_deg:
        return None
    dt = float(np.linalg.norm(t1.center - t2.center))
    ds = float(np.linalg.norm(s1.center - s2.center))
    allowance = 0.5 * (max(t1.length_m - s1.length_m, 0) + max(t2.length_m - s2.length_m, 0))
    dd = abs(dt - ds)
    if dd > cfg.distance_tol_m + allowance:
        return None
    if not (_junction_agrees(t1, t2, s1, s2) and _junction_agrees(t2, t1, s2, s1)):
        return None
    return da / cfg.angle_tol_deg + dd / (cfg.distance_tol_m + allowance)


def _junction_offset(a: Node, b: Node) -> float | None:
    """Where b's axis meets a's: the offset along a's axis from a's centre (None if parallel)."""
    n = np.cross(a.axis, b.axis)
    if np.linalg.norm(n) < np.sin(np.radians(30.0)):
        return None
    w = b.center - a.center
    c = float(a.axis @ b.axis)
    return float((w @ a.axis - c * (w @ b.axis)) / (1.0 - c * c))


def _junction_agrees(t1: Node, t2: Node, s1: Node, s2: Node) -> bool:
    """A part that the template joins in its middle (a T's run) must be seen joined in its middle.

    This is what tells a T from an elbow: both are two perpendicular cylinders, but the elbow's
    arms meet at their ends. (A T whose run is hidden on one side of the junction is then not
    recognised until a view shows more of it.)
    """
    jt = _junction_offset(t1, t2)
    js = _junction_offset(s1, s2)
    if jt is None or js is None:
        return True
    interior_t = abs(jt) < 0.5 * t1.length_m - 2.0 * t2.radius_m
    interior_s = abs(js) < 0.5 * s1.length_m - 1.5 * s2.radius_m
    return interior_s or not interior_t


def _grow(
    template: CylinderGraph, scene: CylinderGraph, start: int, used: set[int], cfg: MatchConfig, rank: int = 0
) -> tuple[dict[int, int], float]:
    """One run of Algorithm 1 from template node ``start``: template index -> scene index.

    ``rank`` picks the rank-th most similar scene node for the start (0: the most similar), so
    that repeated runs do not all begin at the same look-alike.
    """
    costs = []
    for s, node in enumerate(scene.nodes):  # step 2: the most similar scene node
        if s in used:
            continue
        c = _node_cost(template.nodes[start], node, cfg)
        if c is not None:
            costs.append((c, s))
    if rank >= len(costs):
        return {}, 0.0
    best_cost, best = sorted(costs)[rank]
    match = {start: best}
    cost = best_cost
    frontier = [start]
    while frontier:  # step 3: similar edges of the matched nodes, breadth first
        t = frontier.pop(0)
        for t2, _ in template.neighbours(t):
            if t2 in match:
                continue
            cand, cand_cost = None, np.inf
            for s2, node in enumerate(scene.nodes):
                if s2 in used or s2 in match.values():
                    continue
                nc = _node_cost(template.nodes[t2], node, cfg)
                if nc is None:
                    continue
                # the new pair must relate like the template to every pair matched so far
                ecs = [
                    _edge_cost(template.nodes[ta], template.nodes[t2], scene.nodes[sa], node, cfg)
                    for ta, sa in match.items()
                ]
                if any(e is None for e in ecs):
                    continue
                total = nc + sum(ecs)
                if total < cand_cost:
                    cand, cand_cost = s2, total
            if cand is not None:
                match[t2] = cand
                cost += cand_cost
                frontier.append(t2)
    return match, cost


def _kabsch(P: np.ndarray, Q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotation R minimising sum w |R p - q|^2 over row vectors (no centring: directions)."""
    H = (P * w[:, None]).T @ Q
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    return Vt.T @ D @ U.T


def pose_from_matches(
    t_nodes: Sequence[Node], s_nodes: Sequence[Node], scale_m: float = 0.1
) -> tuple[np.ndarray, float, list[np.ndarray]]:
    """``T_scene_template`` from matched primitives.

    Rotation: Kabsch on the axis directions, each axis's sign unknown, so every sign combination
    is tried (with only parallel axes, the vectors between centres join in). Translation: each
    template axis line is put onto its scene axis line (least squares across the lines, weakly
    along them, since occlusion moves centres along axes). A combination's residual counts the
    misfit across the axes, the shift along them beyond what the missing lengths allow, and the
    axis angles. With one primitive, rotation about and translation along its axis are unknown.

    Returns:
        (pose (4, 4), residual (m, the RMS misfit of posed centres across axes plus
        ``scale_m`` x axis misfit), every other pose with a residual as small (symmetries)).
    """
    k = len(t_nodes)
    tc = np.array([n.center for n in t_nodes])
    sc = np.array([n.center for n in s_nodes])
    ta = np.array([n.axis for n in t_nodes])
    sa = np.array([n.axis for n in s_nodes])
    # occlusion shortens a cylinder and moves its centre along its axis by up to half the loss
    allowance = np.array([max(t.length_m - s.length_m, 0.0) / 2 for t, s in zip(t_nodes, s_nodes, strict=True)])
    # two non-parallel axes fix the rotation; centre vectors (moved by occlusion) only when they do not
    gram = np.abs(ta @ ta.T)
    axes_suffice = bool((gram < np.cos(np.radians(10.0))).any())
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
    results = []
    for signs in itertools.product((1.0, -1.0), repeat=min(k, 8)):
        sg = np.ones(k)
        sg[: len(signs)] = signs
        P, Q, w = [ta], [sa * sg[:, None]], [np.ones(k)]
        if pairs and not axes_suffice:
            P.append(np.array([tc[j] - tc[i] for i, j in pairs]) / scale_m)
            Q.append(np.array([sc[j] - sc[i] for i, j in pairs]) / scale_m)
            w.append(np.full(len(pairs), 0.5))
        R = _kabsch(np.vstack(P), np.vstack(Q), np.concatenate(w))
        # translation: sum_i |(I - a a^T)(R tc_i + t - sc_i)|^2 + eps |R tc_i + t - sc_i|^2
        A = np.zeros((3, 3))
        b = np.zeros(3)
        for i in range(k):
            M = np.eye(3) - np.outer(sa[i], sa[i]) + 1e-3 * np.eye(3)
            A += M
            b += M @ (sc[i] - R @ tc[i])
        t = np.linalg.solve(A, b)
        d = tc @ R.T + t - sc
        along = (d * sa).sum(axis=1)
        across = d - along[:, None] * sa
        excess = np.maximum(np.abs(along) - allowance, 0.0)
        ang = np.arccos(np.clip(np.abs(((ta @ R.T) * sa).sum(axis=1)), 0, 1))
        res = float(np.sqrt(np.mean((across**2).sum(axis=1) + excess**2 + (scale_m * ang) ** 2)))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        results.append((res, T))
    results.sort(key=lambda x: x[0])
    best_res, best_T = results[0]
    tol = max(2.0 * best_res, best_res + 2e-3)
    others = [T for r, T in results[1:] if r <= tol]
    return best_T, best_res, others


def _verify(t_nodes, s_nodes, T, cfg: MatchConfig) -> float | None:
    """Score 0-1 of the posed template against the scene's primitives, None if they disagree."""
    R, t = T[:3, :3], T[:3, 3]
    quality = []
    for tn, sn in zip(t_nodes, s_nodes, strict=True):
        a = R @ tn.axis
        c = R @ tn.center + t
        ang = _angle_deg(a, sn.axis)
        d = sn.center - c
        across = float(np.linalg.norm(d - (d @ sn.axis) * sn.axis))
        along = abs(float(d @ a))
        # the observed piece must lie within the template cylinder's extent
        overhang = max(along + 0.5 * sn.length_m - 0.5 * tn.length_m, 0.0)
        if ang > cfg.angle_tol_deg or across > cfg.line_tol_m or overhang > cfg.length_tol_m:
            return None
        quality.append(
            1.0
            - 0.5 * (ang / cfg.angle_tol_deg + across / cfg.line_tol_m) / 2
            - 0.5 * overhang / max(cfg.length_tol_m, 1e-9)
        )
    return float(np.clip(np.mean(quality), 0.0, 1.0))


def match_graph(
    template: CylinderGraph,
    scene: CylinderGraph,
    cfg: MatchConfig,
    rng: np.random.Generator,
    template_name: str = "template",
    object_id: int = 0,
) -> list[Detection]:
    """Detections of a template graph in one scene object's graph (Algorithm 1, repeated).

    Returns:
        Up to ``cfg.max_per_object`` detections, best first, on disjoint scene nodes.
    """
    detections: list[Detection] = []
    used: set[int] = set()
    n_t = len(template)
    if n_t == 0:
        return detections
    # a multi-part template is never found from one matched node: one cylinder fixes neither the
    # rotation about its axis nor the shift along it, and any pipe of that radius would match
    need = 1 if n_t == 1 else max(2, min(cfg.min_matches, n_t))
    for _ in range(cfg.max_per_object):
        best = None
        starts = rng.permutation(n_t)
        for trial in range(cfg.trials):
            # each template node in a random order, then again with the next look-alike scene node
            start = int(starts[trial % n_t])
            match, _ = _grow(template, scene, start, used, cfg, rank=trial // n_t)
            if len(match) < need:
                continue
            ti = sorted(match)
            t_nodes = [template.nodes[i] for i in ti]
            s_nodes = [scene.nodes[match[i]] for i in ti]
            T, _, others = pose_from_matches(t_nodes, s_nodes)
            score = _verify(t_nodes, s_nodes, T, cfg)
            if score is None:
                continue
            key = (len(match), score)
            if best is None or key > best[0]:
                best = (key, match, T, others)
        if best is None:
            break
        (count, score), match, T, others = best
        completeness = count / n_t
        if completeness < cfg.min_completeness:
            break
        pairs = tuple((t, scene.nodes[s].cylinder_id) for t, s in sorted(match.items()))
        detections.append(
            Detection(template_name, object_id, T, score, completeness, pairs, np.array(others).reshape(-1, 4, 4))
        )
        used |= set(match.values())
    return detections
