"""Template-graph matching, the paper's Algorithm 1, and the 6-D pose of a match.

1. pick a random template node; 2. find the most similar scene node (radius, length);
3. from each matched pair, follow the template's edges and find scene nodes whose relation to
the matched ones is similar (centre distance, angle between axes, where their axes meet);
4. repeat 2-3 until every template node is visited or nothing similar is left. Several random
starts are tried and the largest, best-fitting match is kept.

A match is then checked geometrically: the pose (least squares of the template's axis lines
onto the scene's, started from every sign choice of the axes) must put every matched scene
cylinder where the template has its node (axis angle, distance off the axis line, extent along
it, radius); a part the template joins in its middle (a T's run) must be seen on both sides of
the junction, and a part it ends at another's axis (a T's branch) must not be seen going on
beyond that axis (a cross's second run, an elbow's arm covering its corner). Completeness is the
share of template nodes matched with consistent geometry.

Partial views are expected: an occluded cylinder is shorter and its centre moves along its
axis, so lengths only bound from above, centre distances are compared with that allowance and
the pose uses axis lines, not centres. Occlusion also splits a part into collinear pieces, in
one object or in several: a template node may match a group of collinear scene nodes, and
:func:`match_objects` matches across objects what no single object explains.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from perception.graph import CylinderGraph, Node
from perception.parse_config import MatchConfig

__all__ = [
    "JUNCTION_REACH_RADII",
    "Detection",
    "exclusive_detections",
    "interior_junction",
    "match_graph",
    "match_objects",
    "pose_from_matches",
]

# axes closer than 30 degrees do not meet at a junction (sin 30 = 0.5)
_PARALLEL_SIN = 0.5
# A part joined in its middle is seen across the junction when it reaches this many radii of the
# joining part beyond it on each side: an elbow's arm covers its corner, one radius past the other
# arm's axis, and the fit of a noisy arm (its sparse tail cut, see templates._supported_node)
# reached up to 1.30 radii (bench perception's 40 scenes, Blensor 0-0.3 px); a T's run reaches far
# beyond, but one mostly hidden past its branch was seen 1.6 radii past it (bench active, seeds 47
# and 48, where 1.75 lost the T): the threshold lies between the two.
JUNCTION_REACH_RADII = 1.5
# A part the template ends at another's axis (a T's branch) is fitted at most this many radii of
# the other beyond that axis: its fit reaches the run's side surface, 0.5 radii at most in the
# generated scenes up to Blensor 0.19 px; a cross's second run goes on through.
_PAST_END_JUNCTION_RADII = 0.75
# collinear pieces of one part (split by occlusion) are grouped when their axes agree this well
_GROUP_ANGLE_DEG = 5.0


@dataclass(frozen=True)
class Detection:
    """A template found in the scene.

    Attributes:
        template: the template's name.
        object: id of the scene object holding most of the matched cylinders (by length).
        pose: (4, 4) ``T_scene_template`` (template frame into the scene's frame).
        score: 0-1, how well the matched primitives agree with the posed template (1 = exactly).
        completeness: share of template nodes matched with consistent geometry (a node seen on
            one side of its junction only counts half, see ``one_sided``).
        matches: (template node index, scene cylinder id) pairs; a template node split by
            occlusion into collinear pieces appears once per piece.
        symmetric_poses: other poses that explain the matched primitives equally well (the
            template's symmetries), (K, 4, 4).
        one_sided: template nodes joined in their middle but seen on one side of the junction
            only (reported only when asked for: such a view of a T is also what an elbow looks like).
    """

    template: str
    object: int
    pose: np.ndarray
    score: float
    completeness: float
    matches: tuple[tuple[int, int], ...]
    symmetric_poses: np.ndarray
    one_sided: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return {
            "template": self.template,
            "object": self.object,
            "pose": self.pose.tolist(),
            "score": self.score,
            "completeness": self.completeness,
            "matches": [[t, s] for t, s in self.matches],
        }


@dataclass(frozen=True)
class _Piece:
    """What a template node can match: one scene node, or collinear pieces of one part."""

    members: tuple[int, ...]  # scene node indices
    radius_m: float
    length_m: float  # the members' joint extent along the axis
    center: np.ndarray
    axis: np.ndarray


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(float(a @ b)), 0.0, 1.0))))


def _pieces(nodes: Sequence[Node], cfg: MatchConfig) -> list[_Piece]:
    """Every scene node, and every pair of scene nodes that are collinear pieces of one part."""
    out = [_Piece((i,), n.radius_m, n.length_m, n.center, n.axis) for i, n in enumerate(nodes)]
    for i, j in itertools.combinations(range(len(nodes)), 2):
        a, b = nodes[i], nodes[j]
        if abs(a.radius_m - b.radius_m) > cfg.radius_tol_m or _angle_deg(a.axis, b.axis) > _GROUP_ANGLE_DEG:
            continue
        axis = a.axis * a.length_m + np.sign(a.axis @ b.axis) * b.axis * b.length_m
        axis = axis / np.linalg.norm(axis)
        w = a.length_m + b.length_m
        point = (a.center * a.length_m + b.center * b.length_m) / w
        off = [n.center - point for n in (a, b)]
        if max(np.linalg.norm(d - (d @ axis) * axis) for d in off) > cfg.line_tol_m / 2:
            continue
        u = [float(d @ axis) for d in off]
        lo = min(u[0] - a.length_m / 2, u[1] - b.length_m / 2)
        hi = max(u[0] + a.length_m / 2, u[1] + b.length_m / 2)
        radius = (a.radius_m * a.length_m + b.radius_m * b.length_m) / w
        out.append(_Piece((i, j), radius, hi - lo, point + 0.5 * (lo + hi) * axis, axis))
    return out


def _node_cost(t: Node, s: _Piece, cfg: MatchConfig) -> float | None:
    dr = abs(t.radius_m - s.radius_m)
    if dr > cfg.radius_tol_m:
        return None
    # the extent is checked per side once posed (a fit may run on along a touching neighbour)
    if s.length_m > t.length_m + 2.0 * cfg.length_tol_m or s.length_m < cfg.min_length_fraction * t.length_m:
        return None
    return dr / cfg.radius_tol_m + 0.5 * max(t.length_m - s.length_m, 0.0) / max(t.length_m, 1e-9)


def _junction_offset(a_center, a_axis, b_center, b_axis) -> float | None:
    """Where b's axis meets a's: the offset along a's axis from a's centre (None if near parallel)."""
    n = np.cross(a_axis, b_axis)
    if np.linalg.norm(n) < _PARALLEL_SIN:
        return None
    w = b_center - a_center
    c = float(a_axis @ b_axis)
    return float((w @ a_axis - c * (w @ b_axis)) / (1.0 - c * c))


def interior_junction(t1: Node, t2: Node) -> float | None:
    """The offset along t1 where t2 joins it, when that is in t1's middle (a T's run), else None."""
    j = _junction_offset(t1.center, t1.axis, t2.center, t2.axis)
    if j is None or abs(j) >= 0.5 * t1.length_m - JUNCTION_REACH_RADII * t2.radius_m:
        return None
    return j


def _seen_across(t1: Node, t2: Node, s1: _Piece, s2: _Piece) -> bool:
    """False when the template joins t2 in t1's middle but s1 is seen on one side of s2's junction only.

    This is what tells a T from an elbow: both are two perpendicular cylinders, but the elbow's
    arms meet at their ends.
    """
    if interior_junction(t1, t2) is None:
        return True
    js = _junction_offset(s1.center, s1.axis, s2.center, s2.axis)
    if js is None:
        return True  # the angle test rejects the pair
    return abs(js) <= 0.5 * s1.length_m - JUNCTION_REACH_RADII * max(t2.radius_m, s2.radius_m)


def _edge_cost(t1: Node, t2: Node, s1: _Piece, s2: _Piece, cfg: MatchConfig) -> float | None:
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
    # a pair seen on one side of a junction the template has in a part's middle is kept (another
    # piece of that part may show the other side, see _extend) but ranks after one seen across
    across = _seen_across(t1, t2, s1, s2) and _seen_across(t2, t1, s2, s1)
    return da / cfg.angle_tol_deg + dd / (cfg.distance_tol_m + allowance) + (0.0 if across else 1.0)


def _grow(
    template: CylinderGraph,
    pieces: Sequence[_Piece],
    start: int,
    used: set[int],
    cfg: MatchConfig,
    rank: int,
) -> dict[int, _Piece]:
    """One run of Algorithm 1 from template node ``start``: template index -> scene piece.

    ``rank`` picks the rank-th most similar scene piece for the start (0: the most similar), so
    that repeated runs do not all begin at the same look-alike.
    """
    free = [p for p in pieces if not used.intersection(p.members)]
    costs = []
    for k, p in enumerate(free):  # step 2: the most similar scene node
        c = _node_cost(template.nodes[start], p, cfg)
        if c is not None:
            costs.append((c, k))
    if rank >= len(costs):
        return {}
    match = {start: free[sorted(costs)[rank][1]]}
    frontier = [start]
    while frontier:  # step 3: similar edges of the matched nodes, breadth first
        t = frontier.pop(0)
        for t2, _ in template.neighbours(t):
            if t2 in match:
                continue
            taken = {m for p in match.values() for m in p.members}
            cand, cand_cost = None, np.inf
            for p in free:
                if taken.intersection(p.members):
                    continue
                nc = _node_cost(template.nodes[t2], p, cfg)
                if nc is None:
                    continue
                # the new pair must relate like the template to every pair matched so far
                ecs = [_edge_cost(template.nodes[ta], template.nodes[t2], pa, p, cfg) for ta, pa in match.items()]
                if any(e is None for e in ecs):
                    continue
                total = nc + sum(ecs)
                if total < cand_cost:
                    cand, cand_cost = p, total
            if cand is not None:
                match[t2] = cand
                frontier.append(t2)
    return match


def _kabsch(P: np.ndarray, Q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotation R minimising sum w |R p - q|^2 over row vectors (no centring: directions)."""
    H = (P * w[:, None]).T @ Q
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    return Vt.T @ D @ U.T


def _skew(v: np.ndarray) -> np.ndarray:
    """(K, 3) vectors -> (K, 3, 3) cross-product matrices."""
    K = np.zeros((len(v), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return K


def _exp_so3(w: np.ndarray) -> np.ndarray:
    th = float(np.sqrt(w @ w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K


def _refine_on_lines(T: np.ndarray, ta, tc, sa, sc, lengths, iterations: int = 15) -> tuple[np.ndarray, float]:
    """Least squares of the posed template axis lines onto the scene cylinders' axis segments.

    Each scene cylinder is its axis segment: the squared distances of its inliers to a line
    are, summed, about N (d_c^2 + theta^2 L^2 / 12) for the centre distance d_c and the tilt
    theta, which is what two points at +-L/sqrt(12) on the segment, each weighted N/2, give
    (N taken proportional to L). Lines ignore where along them the pieces lie: occlusion moves
    that. Gauss-Newton on the pose (left increments), a few iterations from a good start.

    Returns:
        (pose, RMS distance of the points to the posed lines, m).
    """
    h = lengths / np.sqrt(12.0)
    pts = np.concatenate([sc + h[:, None] * sa, sc - h[:, None] * sa])
    a_t = np.concatenate([ta, ta])
    c_t = np.concatenate([tc, tc])
    w = np.sqrt(np.concatenate([lengths, lengths]) / 2.0)
    w = w / np.sqrt((w**2).sum())
    R, t = T[:3, :3].copy(), T[:3, 3].copy()
    eye = np.eye(3)

    def residuals(R, t):
        a = a_t @ R.T
        q = c_t @ R.T + t
        P = eye - a[:, :, None] * a[:, None, :]  # (K, 3, 3) projections across the posed axes
        d = pts - q
        return a, q, P, np.einsum("kij,kj->ki", P, d)

    a, q, P, r = residuals(R, t)
    cost = float((w[:, None] ** 2 * r**2).sum())
    for _ in range(iterations):
        # left increment R <- exp(dw) R, t <- t + dt, r = P d with d = p - q, P = I - a a^T:
        # dq = dw x (q - t) + dt and da = dw x a, so dr = P [q - t]x dw - P dt
        # + ((a.d) [a]x + a (d^T [a]x)) dw
        d = pts - q
        Jt = -P
        Jq = P @ _skew(q - t)
        ad = np.einsum("ki,ki->k", a, d)
        ska = _skew(a)
        Ja = (ska * ad[:, None, None]) + np.einsum("ki,kj,kjl->kil", a, d, ska)
        J = np.concatenate([Jq + Ja, Jt], axis=2) * w[:, None, None]
        Jm = J.reshape(-1, 6)
        rm = (r * w[:, None]).reshape(-1)
        A = Jm.T @ Jm + 1e-9 * np.eye(6)
        step = np.linalg.solve(A, -Jm.T @ rm)
        R_new = _exp_so3(step[:3]) @ R
        t_new = t + step[3:]
        a_n, q_n, P_n, r_n = residuals(R_new, t_new)
        new_cost = float((w[:, None] ** 2 * r_n**2).sum())
        if new_cost >= cost:
            break
        R, t, a, q, P, r, cost = R_new, t_new, a_n, q_n, P_n, r_n, new_cost
        if np.linalg.norm(step) < 1e-10:
            break
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = R, t
    return out, float(np.sqrt(cost))


def pose_from_matches(
    t_nodes: Sequence[Node], s_nodes: Sequence[Node], scale_m: float = 0.1
) -> tuple[np.ndarray, float, list[np.ndarray]]:
    """``T_scene_template`` from matched primitives (a template node may appear once per scene piece).

    Start: Kabsch on the axis directions, each axis's sign unknown, so every sign combination is
    tried (with only parallel axes, the vectors between centres join in); the translation puts
    each template axis line onto its scene axis line (least squares across the lines, weakly
    along them). A combination's residual counts the misfit across the axes, the shift along
    them beyond what the missing lengths allow, and the axis angles. When two axes are not
    parallel, the best start and each start as good (the template's symmetries) are refined by
    least squares of the template's axis lines onto the scene's axis segments, each weighted by
    its length (:func:`_refine_on_lines`). With one primitive, rotation about and translation
    along its axis are unknown.

    Returns:
        (pose (4, 4), residual (m: after refinement, the RMS distance of the scene axis segments to
        the posed template lines; else the RMS misfit across axes plus ``scale_m`` x axis
        misfit), every other pose with a residual as small (symmetries)).
    """
    k = len(t_nodes)
    tc = np.array([n.center for n in t_nodes])
    sc = np.array([n.center for n in s_nodes])
    ta = np.array([n.axis for n in t_nodes])
    sa = np.array([n.axis for n in s_nodes])
    lengths = np.array([max(n.length_m, 1e-3) for n in s_nodes])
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
        M = np.eye(3)[None] - sa[:, :, None] * sa[:, None, :] + 1e-3 * np.eye(3)[None]
        t = np.linalg.solve(M.sum(axis=0), np.einsum("kij,kj->i", M, sc - tc @ R.T))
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
    best_res = results[0][0]
    tol = max(2.0 * best_res, best_res + 2e-3)
    starts = [(r, T) for r, T in results if r <= tol]
    if axes_suffice:
        starts = [_refine_on_lines(T, ta, tc, sa, sc, lengths)[::-1] for _, T in starts]
        starts.sort(key=lambda x: x[0])
        best_res = starts[0][0]
        tol = max(2.0 * best_res, best_res + 1e-3)
    best_res, best_T = starts[0]
    others = [T for r, T in starts[1:] if r <= tol]
    return best_T, best_res, others


def _verify(
    template: CylinderGraph, match: dict[int, _Piece], nodes: Sequence[Node], T: np.ndarray, cfg: MatchConfig
) -> tuple[float, tuple[int, ...]] | None:
    """Check the posed template against the matched scene cylinders.

    Each scene cylinder must lie on its template node: axis within ``angle_tol_deg``, centre
    within ``line_tol_m`` of the posed axis line, extent within the node's (plus
    ``length_tol_m`` at each end), radius within ``radius_tol_m``; a node the template ends at
    another's axis must not be seen more than ``_PAST_END_JUNCTION_RADII`` beyond it.

    Returns:
        None if a cylinder disagrees; else (score 0-1, the template nodes joined in their middle
        whose pieces are seen on one side of that junction only).
    """
    R, t = T[:3, :3], T[:3, 3]
    quality, one_sided = [], []
    for ti, piece in match.items():
        tn = template.nodes[ti]
        a = R @ tn.axis
        c = R @ tn.center + t
        lo, hi = np.inf, -np.inf
        for m in piece.members:
            sn = nodes[m]
            ang = _angle_deg(a, sn.axis)
            d = sn.center - c
            u = float(d @ a)
            across = float(np.linalg.norm(d - u * a))
            # the observed piece must lie within the template cylinder's extent
            overhang = max(abs(u) + 0.5 * sn.length_m - 0.5 * tn.length_m, 0.0)
            if (
                ang > cfg.angle_tol_deg
                or across > cfg.line_tol_m
                or overhang > cfg.length_tol_m
                or abs(sn.radius_m - tn.radius_m) > cfg.radius_tol_m
            ):
                return None
            lo, hi = min(lo, u - 0.5 * sn.length_m), max(hi, u + 0.5 * sn.length_m)
            quality.append(
                1.0
                - 0.5 * (ang / cfg.angle_tol_deg + across / cfg.line_tol_m) / 2
                - 0.5 * overhang / max(cfg.length_tol_m, 1e-9)
            )
        for tj in match:
            if tj == ti:
                continue
            other = template.nodes[tj]
            end = _junction_offset(tn.center, tn.axis, other.center, other.axis)
            if end is not None and abs(end) >= 0.5 * tn.length_m - JUNCTION_REACH_RADII * other.radius_m:
                # a part ending at another's axis (a T's branch) is not seen beyond that axis: a
                # cross's second run is
                beyond = (end - lo) if end < 0 else (hi - end)
                if beyond > _PAST_END_JUNCTION_RADII * other.radius_m:
                    return None
        for tj in match:  # a junction in the node's middle must be seen on both sides
            j = interior_junction(tn, template.nodes[tj]) if tj != ti else None
            r_scene = float(np.mean([nodes[m].radius_m for m in match[tj].members]))
            reach = JUNCTION_REACH_RADII * max(template.nodes[tj].radius_m, r_scene)
            if j is not None and not (lo <= j - reach and hi >= j + reach):
                one_sided.append(ti)
                break
    return float(np.clip(np.mean(quality), 0.0, 1.0)), tuple(sorted(one_sided))


def _fits(tn: Node, sn: Node, T: np.ndarray, cfg: MatchConfig) -> float | None:
    """How far (m, across the axis) scene node ``sn`` lies from template node ``tn`` posed by ``T``; None if off it."""
    a = T[:3, :3] @ tn.axis
    d = sn.center - (T[:3, :3] @ tn.center + T[:3, 3])
    u = float(d @ a)
    across = float(np.linalg.norm(d - u * a))
    if (
        _angle_deg(a, sn.axis) > cfg.angle_tol_deg
        or across > cfg.line_tol_m
        or abs(u) + 0.5 * sn.length_m - 0.5 * tn.length_m > cfg.length_tol_m
        or abs(sn.radius_m - tn.radius_m) > cfg.radius_tol_m
    ):
        return None
    return across


def _extend(
    template: CylinderGraph, match: dict[int, _Piece], nodes: Sequence[Node], free: Sequence[int], T, cfg: MatchConfig
) -> dict[int, _Piece]:
    """``match`` with every free scene node that lies on a template node posed by ``T`` added to it.

    Occlusion splits a part into pieces whose axes, when short, are too noisy to be grouped
    beforehand, or puts them in another object; once the pose is known, a piece lying on the
    posed template node is one of its pieces (or the node itself, when it was not matched yet).
    """
    members = {ti: list(p.members) for ti, p in match.items()}
    for m in free:
        fits = [
            (d, ti) for ti in range(len(template)) if (d := _fits(template.nodes[ti], nodes[m], T, cfg)) is not None
        ]
        if fits:
            members.setdefault(min(fits)[1], []).append(m)
    out = {}
    for ti, ms in members.items():
        n = nodes[ms[0]]
        out[ti] = (
            match[ti]
            if ti in match and len(ms) == len(match[ti].members)
            else _Piece(tuple(ms), n.radius_m, sum(nodes[m].length_m for m in ms), n.center, n.axis)
        )
    return out


def _continues_through(
    template: CylinderGraph, match: dict[int, _Piece], nodes: Sequence[Node], free: Sequence[int], T, cfg: MatchConfig
) -> bool:
    """Whether a free scene node carries a matched part on through a junction where the template ends it.

    A T's branch ends at its run; a cross's second run goes on beyond the first. The T's
    surface lies on the cross's, so only this tells a T placed on a cross from a T: a piece on the
    posed branch's axis line, of its radius, on the far side of the run and reaching close to it.
    """
    R, t = T[:3, :3], T[:3, 3]
    for tj in match:
        tn = template.nodes[tj]
        a = R @ tn.axis
        c = R @ tn.center + t
        for ti in match:
            if ti == tj:
                continue
            other = template.nodes[ti]
            j = _junction_offset(tn.center, tn.axis, other.center, other.axis)
            if j is None or abs(j) < 0.5 * tn.length_m - JUNCTION_REACH_RADII * other.radius_m:
                continue  # no junction at this part's end
            side = np.sign(j)  # the junction's side of the part: beyond it is where the part must end
            for m in free:
                sn = nodes[m]
                d = sn.center - c
                u = float(d @ a) * side
                if (
                    abs(sn.radius_m - tn.radius_m) > cfg.radius_tol_m
                    or _angle_deg(a, sn.axis) > cfg.angle_tol_deg
                    or np.linalg.norm(d - (d @ a) * a) > cfg.line_tol_m
                ):
                    continue
                near, far = u - 0.5 * sn.length_m, u + 0.5 * sn.length_m
                if far > abs(j) + other.radius_m and near < abs(j) + 3.0 * other.radius_m:
                    return True
    return False


def _pose_and_check(template, match, nodes, cfg):
    """(pose, others, score, one-sided nodes) of a match, or None if its geometry disagrees."""
    t_nodes, s_nodes = [], []
    for ti, p in sorted(match.items()):
        for m in p.members:
            t_nodes.append(template.nodes[ti])
            s_nodes.append(nodes[m])
    ta = np.array([n.axis for n in t_nodes])
    if len(template) > 1 and not (np.abs(ta @ ta.T) < np.cos(np.radians(10.0))).any():
        return None  # only parallel parts matched: no rotation about them
    T, _, others = pose_from_matches(t_nodes, s_nodes)
    checked = _verify(template, match, nodes, T, cfg)
    return None if checked is None else (T, others, *checked)


def _detection(template_name, match, nodes, objects, T, others, score, completeness, half) -> Detection:
    pairs = tuple(sorted((t, nodes[m].cylinder_id) for t, p in match.items() for m in p.members))
    length_by_object: dict[int, float] = {}
    for p in match.values():
        for m in p.members:
            length_by_object[objects[m]] = length_by_object.get(objects[m], 0.0) + nodes[m].length_m
    obj = max(length_by_object, key=lambda o: length_by_object[o])
    return Detection(template_name, obj, T, score, completeness, pairs, np.array(others).reshape(-1, 4, 4), tuple(half))


def _search(
    template: CylinderGraph,
    nodes: Sequence[Node],
    objects: Sequence[int],
    grow_from: Sequence[int],
    used: set[int],
    cfg: MatchConfig,
    rng: np.random.Generator,
    template_name: str,
    one_sided: bool,
    max_detections: int,
    spans_objects: bool = False,
    check_one_sided: Callable[[Detection], bool] | None = None,
    review: Callable[[Detection], Detection | None] | None = None,
) -> list[Detection]:
    """Repeated Algorithm 1 from the scene nodes ``grow_from``, detections on disjoint nodes.

    ``nodes`` are every scene node (``objects``: the object of each); a match grows over
    ``grow_from`` and, once posed, is completed with any free node on its template nodes
    (:func:`_extend`). ``used`` holds the nodes of detections so far and is updated.
    ``spans_objects``: keep only matches over several objects. ``check_one_sided``: a one-sided
    match competes only if this accepts it (so one it refutes leaves its nodes to another match);
    ``review``: every match competes as this returns it, or not at all when it returns None.
    """
    detections: list[Detection] = []
    n_t = len(template)
    if n_t == 0 or not grow_from:
        return detections
    pieces = [
        _Piece(tuple(grow_from[m] for m in p.members), p.radius_m, p.length_m, p.center, p.axis)
        for p in _pieces([nodes[i] for i in grow_from], cfg)
    ]
    # a multi-part template is never found from one matched node: one cylinder fixes neither the
    # rotation about its axis nor the shift along it, and any pipe of that radius would match
    need = 1 if n_t == 1 else max(2, min(cfg.min_matches, n_t))
    for _ in range(max_detections):
        best = None
        seen: set[tuple] = set()
        starts = rng.permutation(n_t)
        for trial in range(cfg.trials):
            # each template node in a random order, then again with the next look-alike scene node
            start = int(starts[trial % n_t])
            match = _grow(template, pieces, start, used, cfg, trial // n_t)
            signature = tuple(sorted((t, p.members) for t, p in match.items()))
            if len(match) < need or signature in seen:  # runs from different starts often agree
                continue
            seen.add(signature)
            checked = _pose_and_check(template, match, nodes, cfg)
            if checked is None:
                continue
            taken = used | {m for p in match.values() for m in p.members}
            free = [m for m in range(len(nodes)) if m not in taken]
            wider = _extend(template, match, nodes, free, checked[0], cfg)
            if wider != match and (again := _pose_and_check(template, wider, nodes, cfg)) is not None:
                match, checked = wider, again
            T, others, score, half = checked
            if half and not one_sided:
                continue
            taken = used | {m for p in match.values() for m in p.members}
            if _continues_through(template, match, nodes, [m for m in range(len(nodes)) if m not in taken], T, cfg):
                continue
            if spans_objects and len({objects[m] for p in match.values() for m in p.members}) < 2:
                continue
            completeness = (len(match) - 0.5 * len(half)) / n_t
            # the checks cost more than the match: only a would-be best one pays for them (a review
            # may count a one-sided part whole)
            ceiling = completeness + (0.5 * len(half) / n_t if review is not None else 0.0)
            if best is not None and (ceiling, score) <= (best.completeness, best.score):
                continue
            det = _detection(template_name, match, nodes, objects, T, others, score, completeness, half)
            if half and check_one_sided is not None and not check_one_sided(det):
                continue
            if review is not None and (det := review(det)) is None:
                continue
            if best is None or (det.completeness, det.score) > (best.completeness, best.score):
                best, best_match = det, match
        if best is None or best.completeness < cfg.min_completeness:
            break
        detections.append(best)
        match = best_match
        used |= {m for p in match.values() for m in p.members}
    return detections


def match_graph(
    template: CylinderGraph,
    scene: CylinderGraph,
    cfg: MatchConfig,
    rng: np.random.Generator,
    template_name: str = "template",
    object_id: int = 0,
    *,
    one_sided: bool = False,
) -> list[Detection]:
    """Detections of a template graph in one scene object's graph (Algorithm 1, repeated).

    Args:
        one_sided: also report matches with a part joined in its middle seen on one side of the
            junction only (a T whose run is hidden beyond its branch), that node counting half
            in the completeness. Such a view is also what an elbow looks like: the caller must
            tell them apart (e.g. by space seen free where the hidden side would be).

    Returns:
        Up to ``cfg.max_per_object`` detections, best first, on disjoint scene nodes.
    """
    n = len(scene.nodes)
    return _search(
        template,
        scene.nodes,
        [object_id] * n,
        list(range(n)),
        set(),
        cfg,
        rng,
        template_name,
        one_sided,
        cfg.max_per_object,
    )


def exclusive_detections(detections: Sequence[Detection]) -> list[Detection]:
    """Detections of several templates with each scene cylinder in one of them at most, best first.

    Each template's matcher uses a cylinder once, but templates do not see each other's matches:
    each part of a T is also a straight pipe of its radius, and a T seen on one side of its
    branch is also an elbow. Of detections that share a cylinder the one that explains more is
    kept: more template nodes matched, then more complete (a part seen on one side counts half),
    then the better score.
    """

    def explains(d: Detection) -> tuple[int, float, float]:
        return len({t for t, _ in d.matches}), d.completeness, d.score

    kept: list[Detection] = []
    claimed: set[int] = set()
    for d in sorted(detections, key=explains, reverse=True):
        mine = {c for _, c in d.matches}
        if not mine & claimed:
            kept.append(d)
            claimed |= mine
    return sorted(kept, key=lambda d: (d.completeness, d.score), reverse=True)


def match_objects(
    template: CylinderGraph,
    graphs: Sequence[tuple[int, CylinderGraph]],
    cfg: MatchConfig,
    rng: np.random.Generator,
    template_name: str = "template",
    *,
    one_sided: bool = False,
    check_one_sided: Callable[[Detection], bool] | None = None,
    review: Callable[[Detection], Detection | None] | None = None,
) -> list[Detection]:
    """Detections in a scene of several objects: within each object first, then across objects.

    The paper matches within an object's graph. Occlusion can cut one object into two clusters
    (a T whose branch is seen beyond an occluder); the graph rule joins each primitive to the
    closest one of its own cluster, so no edge crosses. So a match grown in one object is
    completed, once posed, by pieces of other objects lying on its template nodes, and a second
    pass grows matches over the primitives no detection explains, across all objects, keeping
    those that span objects. The geometric check is the same for both.

    Args:
        graphs: (object id, cylinder graph) of each scene object.
        one_sided: see :func:`match_graph`.
        check_one_sided: with ``one_sided``, a one-sided match is kept only if this accepts it
            (e.g. no view saw through its hidden side); a refuted one leaves its nodes to others.
        review: every match competes as this returns it (e.g. with a one-sided part the points
            confirm counted whole), or not at all when it returns None (e.g. refuted by the space
            seen free), likewise: of two assignments of look-alike parts (a T's run and branch
            seen equally long) the right one wins, where a review applied afterwards would see
            only the one the matcher preferred.

    Returns:
        Detections, best first (completeness, then score).
    """
    nodes = [n for _, g in graphs for n in g.nodes]
    objects = [obj for obj, g in graphs for _ in g.nodes]
    used: set[int] = set()
    found: list[Detection] = []
    for obj, _ in graphs:
        mine = [i for i, o in enumerate(objects) if o == obj and i not in used]
        found += _search(
            template,
            nodes,
            objects,
            mine,
            used,
            cfg,
            rng,
            template_name,
            one_sided,
            cfg.max_per_object,
            check_one_sided=check_one_sided,
            review=review,
        )
    rest = [i for i in range(len(nodes)) if i not in used]
    if len({objects[i] for i in rest}) > 1:
        found += _search(
            template,
            nodes,
            objects,
            rest,
            used,
            cfg,
            rng,
            template_name,
            one_sided,
            cfg.max_per_object * len(graphs),
            spans_objects=True,
            check_one_sided=check_one_sided,
            review=review,
        )
    return sorted(found, key=lambda d: (-d.completeness, -d.score))
