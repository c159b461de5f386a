"""Finding one target template in a pile: parser settings its parts can meet, and a check of a match.

The parser's defaults suit pipes of 1.5-4.5 cm radius; a thin target's short parts show fewer
points than they ask for (:func:`parse_config_for`). And a match is a set of fitted cylinders: a
part of a cross left unfitted can let the cross pass for a T, which the points tell
(:func:`goes_on_through`). The points also tell where a part is seen beyond what was fitted: a
T's run seen past its branch on one flank only, too little for a fit of its own
(:func:`seen_across_junctions`), or a T's branch under another pipe, seen on too few points for
any fit, at the poses its fitted run allows (:func:`from_one_part`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from perception.matching import JUNCTION_REACH_RADII, interior_junction

__all__ = [
    "facing_points",
    "from_one_part",
    "goes_on_through",
    "look_alike_axes",
    "parse_config_for",
    "part_hypotheses",
    "points_on_parts",
    "seen_across_junctions",
]

_PAIR_BLOCK = 500_000  # points_on_parts: (pose, point) pairs a block (~12 MB a float64 triple)


def facing_points(template, voxel_m: float) -> float:
    """Voxels of ``voxel_m`` on the camera-facing side of the template's smallest part.

    A part's facing side is half its circumference times its exposed length: the node's length
    less, at each end where another node's axis meets it (a T's branch at its run), that node's
    radius (inside the other node there is no surface).
    """
    nodes = template.graph.nodes
    least = np.inf
    for i, n in enumerate(nodes):
        exposed = n.length_m
        for j, m in enumerate(nodes):
            c = float(n.axis @ m.axis)
            if j == i or abs(c) > 0.9:  # near parallel axes do not meet
                continue
            w = m.center - n.center
            at = float((w @ n.axis - c * (w @ m.axis)) / (1.0 - c * c))  # where m's axis meets n's
            if abs(abs(at) - n.length_m / 2) <= m.radius_m:
                exposed -= m.radius_m
        least = min(least, np.pi * n.radius_m * max(exposed, 0.0) / voxel_m**2)
    return float(least)


def parse_config_for(template, base=None, min_part_seen: float = 0.5, band_radii: float = 0.3, max_cylinders: int = 24):
    """The parser's settings for finding ``template`` in a fused cloud of a pile.

    ``base`` (default: the parser's defaults) with, where it asks for more:

    - the cluster and cylinder point minimums no higher than ``min_part_seen`` of what the
      template's smallest part shows (:func:`facing_points` at the parser's voxel). The
      defaults (80 points of 4 mm, ~13 cm2) suit pipes of 1.5-4.5 cm radius; a 1.2 cm T's
      branch, 3.2 cm beyond its run, shows ~75 such points when fully in sight, so with them its
      cylinder is never found, however well it is seen;
    - the cylinder inlier band no wider than ``band_radii`` of the template's smallest radius
      (the noise still widens it, see :class:`perception.parse_config.CylinderConfig`): the
      default 5 mm is 40 % of a 1.2 cm radius, and a first fit across a neighbour's surface
      takes a short part's points with it;
    - at least ``max_cylinders`` a cluster: in a fused cloud a pile's touching pipes are one
      cluster, 3-6 pipes of up to two cylinders each, and the cap counts pieces before they are
      merged (a pipe half hidden under another comes out as two). On ``activepick bench
      active``'s scene 23, a pile of five pipes and the T in one cluster, 12 was spent on 14
      pieces before the T's branch was tried: of 120 fusions of its first view with two others
      around the box, 24 completed the T in 14 more and in none fewer.
    """
    from perception.parse_config import ParseConfig

    base = base or ParseConfig()
    need = max(6, int(min_part_seen * facing_points(template, base.voxel.voxel_m)))
    r_min = min(n.radius_m for n in template.graph.nodes)
    clusters = base.clusters.model_copy(update={"min_points": min(base.clusters.min_points, need)})
    yc = base.cylinders
    cylinders = yc.model_copy(
        update={
            "min_inliers": min(yc.min_inliers, need),
            "distance_m": min(yc.distance_m, band_radii * r_min),
            "max_cylinders": max(yc.max_cylinders, max_cylinders),
        }
    )
    return base.model_copy(update={"clusters": clusters, "cylinders": cylinders})


def _open_sides(template, pose: np.ndarray):
    """Per template part ending in another's middle (a T's branch at its run), posed by ``pose``:
    (its centre, axis, radius, length, the other's centre, axis and radius, its mirror image's
    centre through the other's axis: where a look-alike, a cross, goes on)."""
    nodes = template.graph.nodes
    T = np.asarray(pose, float)
    for i, n in enumerate(nodes):
        for j, m in enumerate(nodes):
            at = interior_junction(m, n) if j != i else None  # where n's axis meets m's, along m's
            if at is None:
                continue  # n does not end in m's middle
            a_n, c_n = T[:3, :3] @ n.axis, T[:3, :3] @ n.center + T[:3, 3]
            a_m, c_m = T[:3, :3] @ m.axis, T[:3, :3] @ m.center + T[:3, 3]
            yield c_n, a_n, n.radius_m, n.length_m, c_m, a_m, m.radius_m, 2 * (c_m + at * a_m) - c_n


def look_alike_axes(template, pose: np.ndarray, spacing_m: float) -> np.ndarray:
    """Points (N, 3) every ``spacing_m`` along the axis of each part a look-alike adds, from the
    surface of the part it joins outward: a cross's fourth arm, the template's part that ends at
    another's axis (a T's branch) mirrored through that axis.

    Where none of them has been seen yet, the target at ``pose`` may still be that look-alike.
    """
    out = [np.zeros((0, 3))]
    for c_n, _, _, l_n, _, _, r_m, mirror in _open_sides(template, pose):
        junction = 0.5 * (c_n + mirror)
        d = mirror - junction
        reach = float(np.linalg.norm(d)) + 0.5 * l_n
        s = np.arange(r_m + 0.5 * spacing_m, reach, spacing_m)
        out.append(junction + np.outer(s, d / np.linalg.norm(d)))
    return np.concatenate(out)


def _on_surface(pts, normals, centre, axis, radius_m, band_m) -> tuple[np.ndarray, np.ndarray]:
    """Which points lie on a cylinder's surface (within ``band_m``, normals radial within 30
    degrees), whatever its extent, and each point's offset along its axis: (N,) each, or (B, N)
    for B cylinders of one radius (``centre`` and ``axis`` (B, 3)); points and normals (B, N, 3)
    give each cylinder points of its own."""
    centre, axis = np.asarray(centre, float), np.asarray(axis, float)
    rel = pts - centre[..., None, :]
    u = np.einsum("...ni,...i->...n", rel, axis)
    radial = rel - u[..., None] * axis[..., None, :]
    d = np.linalg.norm(radial, axis=-1)
    facing = np.abs(np.einsum("...ni,...ni->...n", normals, radial)) > np.cos(np.radians(30.0)) * np.maximum(d, 1e-12)
    return (np.abs(d - radius_m) < band_m) & facing, u


def _off_axis(pts, centre, axis, radius_m, band_m) -> np.ndarray:
    """Which points lie outside a cylinder's surface band (not inside a junction's other part)."""
    return np.linalg.norm(np.cross(pts - centre, axis), axis=1) > radius_m + band_m


def goes_on_through(template, detection, scene, band_m: float = 0.003, max_ratio: float = 0.5) -> bool:
    """Whether the scene's points show a part the template ends at another's axis going on through it.

    A T's branch ends at its run; a cross's second run goes on beyond it. The matcher tells
    them apart by the cylinders (:func:`perception.matching.match_objects`), but a cross's
    fourth arm, well in sight, may not have been fitted (its points taken by its neighbours'
    fits, or left over): then a cross with the T's radius passes for a complete T. So the points
    are counted: on the part's surface beyond the other's (within ``band_m``, normals radial,
    off every plane), and on its mirror image through the other's axis. A T has nothing there;
    when the mirror holds ``max_ratio`` or more of the part's own count, it is not a T.
    """
    keep = scene.point_plane < 0
    pts, normals = scene.points[keep], scene.normals[keep]

    def count(centre, axis, radius_m, length_m, other_centre, other_axis, other_radius_m) -> int:
        on, u = _on_surface(pts, normals, centre, axis, radius_m, band_m)
        off_other = _off_axis(pts, other_centre, other_axis, other_radius_m, band_m)
        return int((on & (np.abs(u) < length_m / 2) & off_other).sum())

    for c_n, a_n, r_n, l_n, c_m, a_m, r_m, mirror in _open_sides(template, detection.pose):
        own = count(c_n, a_n, r_n, l_n, c_m, a_m, r_m)
        if own > 0 and count(mirror, a_n, r_n, l_n, c_m, a_m, r_m) >= max_ratio * own:
            return True
    return False


def seen_across_junctions(template, detection, scene, min_points: int, band_m: float = 0.003):
    """The detection with each part it saw on one side of a junction only checked in the points.

    A T's run hidden in its middle (under another pipe) beyond its branch may still show a strip
    on one flank past the hidden stretch: too little for a fit of its own (a narrow arc, few
    points), so the match sees the run on one side of the branch only and counts it half. With the
    pose known from the rest of the match, the points need only show that the surface is there:
    at least ``min_points`` on the part's posed surface beyond the junction's reach on each side
    (within ``band_m``, normals radial, off every plane, in no other fitted cylinder, outside the
    joining part). Such a part counts whole.
    """
    if not detection.one_sided:
        return detection
    mine = {i: [c for t, c in detection.matches if t == i] for i in detection.one_sided}  # its fitted pieces
    nodes, T = template.graph.nodes, np.asarray(detection.pose, float)
    R, t0 = T[:3, :3], T[:3, 3]
    keep = scene.point_plane < 0
    pts, normals, cyl_of = scene.points[keep], scene.normals[keep], scene.point_cylinder[keep]
    confirmed = []
    for i in detection.one_sided:
        n = nodes[i]
        free = (cyl_of < 0) | np.isin(cyl_of, mine[i])
        on, u = _on_surface(pts, normals, R @ n.center + t0, R @ n.axis, n.radius_m, band_m)
        on &= free & (np.abs(u) < n.length_m / 2)
        both = True
        for j, m in enumerate(nodes):
            at = interior_junction(n, m) if j != i else None
            if at is None:
                continue
            on_j = on & _off_axis(pts, R @ m.center + t0, R @ m.axis, m.radius_m, band_m)
            reach = JUNCTION_REACH_RADII * m.radius_m
            both &= (on_j & (u < at - reach)).sum() >= min_points and (on_j & (u > at + reach)).sum() >= min_points
        if both:
            confirmed.append(i)
    if not confirmed:
        return detection
    half = tuple(i for i in detection.one_sided if i not in confirmed)
    completeness = detection.completeness + 0.5 * len(confirmed) / len(nodes)
    return replace(detection, completeness=float(min(completeness, 1.0)), one_sided=half)


def points_on_parts(template, poses: np.ndarray, scene, cylinder_id: int, band_m: float = 0.003) -> np.ndarray:
    """Points (H, nodes) on each template part's surface at each of H poses (H, 4, 4) that no fit explains.

    The poses stand on one fitted cylinder (``cylinder_id``, e.g. poses from
    :func:`part_hypotheses`); a point counts for a part as in
    :func:`seen_across_junctions`: within ``band_m`` of its posed surface, normal radial, inside its
    extent, off every plane, in no fitted cylinder but that one and outside that one's surface.
    The part the poses stand on so counts nearly nothing; the others count what the points
    show of them where no fit could be made.
    """
    poses = np.asarray(poses, float).reshape(-1, 4, 4)
    base = next(c for c in scene.cylinders if c.id == cylinder_id)
    cyl_of = scene.point_cylinder
    keep = (scene.point_plane < 0) & ((cyl_of < 0) | (cyl_of == cylinder_id))
    pts, normals = scene.points[keep], scene.normals[keep]
    nodes = template.graph.nodes
    # only points the template can reach: at any pose on the fitted part, within twice its extent
    ends = np.array([np.asarray(n.center) + s * np.asarray(n.axis) * n.length_m / 2 for n in nodes for s in (-1, 1)])
    extent = float(np.max(np.linalg.norm(ends[:, None] - ends[None], axis=-1)))
    keep = _off_axis(pts, base.center, base.axis, base.radius_m, band_m)
    keep &= np.linalg.norm(pts - base.center, axis=1) <= 2 * extent
    pts, normals = pts[keep], normals[keep]
    out = np.zeros((len(poses), len(nodes)), np.int64)
    if not len(pts):
        return out
    from scipy.spatial import cKDTree

    tree = cKDTree(pts)
    R, t = poses[:, :3, :3], poses[:, :3, 3]
    for j, n in enumerate(nodes):
        centres, axes = R @ np.asarray(n.center, float) + t, R @ np.asarray(n.axis, float)
        # a point on a posed part lies within reach of the centre of its slice of the part: slices
        # about as long as the part is wide keep the (pose, point) pairs to look at few
        slices = max(1, int(np.ceil(n.length_m / (2 * (n.radius_m + band_m)))))
        length = n.length_m / slices
        along = (np.arange(slices) + 0.5) * length - n.length_m / 2
        slice_centres = (centres[:, None] + along[:, None] * axes[:, None]).reshape(-1, 3)
        reach = 1.001 * np.hypot(length / 2, n.radius_m + band_m)  # a point where two slices meet: in both
        pairs = cKDTree(slice_centres).sparse_distance_matrix(tree, reach, output_type="ndarray")
        for b in range(0, len(pairs), _PAIR_BLOCK):  # a block at a time: the arrays stay small
            (k, m), i = np.divmod(pairs["i"][b : b + _PAIR_BLOCK], slices), pairs["j"][b : b + _PAIR_BLOCK]
            on, u = _on_surface(pts[i, None], normals[i, None], centres[k], axes[k], n.radius_m, band_m)
            on, u = on[:, 0] & (np.abs(u[:, 0]) < n.length_m / 2), u[:, 0]
            own = np.clip((u + n.length_m / 2) // length, 0, slices - 1) == m  # counted in its own slice only
            out[:, j] += np.bincount(k[on & own], minlength=len(poses))
    return out


def from_one_part(template, scene, min_points: int, radius_tol_m: float, review, band_m: float = 0.003) -> list:
    """Detections of the template from one fitted cylinder and the unfitted points on its other parts.

    A T's branch under another pipe may show points enough to tell it is there but too few for a
    fit: the T is then one fitted cylinder, which the matcher cannot place. A fitted cylinder of
    one of the template's radii places the template at every pose that part allows
    (:func:`part_hypotheses`, in 5 degree turns and 5 mm shifts); the pose whose other parts each
    hold ``min_points`` unexplained points or more (:func:`points_on_parts`), most in all, is a
    detection with those parts counted whole, if ``review`` (detection -> detection or None)
    passes it: the points alone do not tell a T's hidden branch from clutter beside a pipe. A
    point is on a part within ``band_m`` of its surface, or one noise deviation of the scene's.
    """
    from perception.matching import Detection

    nodes = template.graph.nodes
    if len(nodes) < 2:
        return []  # a one-part template is the matcher's: one cylinder places it
    found = []
    for c in scene.cylinders:
        poses = part_hypotheses(
            template, c.center, c.axis, c.length_m, c.radius_m, radius_tol_m, angles=72, shift_step_m=0.005
        )
        if not len(poses):
            continue
        support = points_on_parts(template, poses, scene, c.id, max(band_m, scene.noise_sigma_m))
        ok = np.flatnonzero((support >= min_points).sum(axis=1) >= len(nodes) - 1)
        if not len(ok):
            continue
        h = ok[np.argmax(support[ok].sum(axis=1))]
        node = int(np.argmin(support[h]))  # the part the pose stands on: its points are the fit's
        score = 1.0 - abs(c.radius_m - nodes[node].radius_m) / radius_tol_m
        d = review(Detection(template.name, c.object, poses[h], score, 1.0, ((node, c.id),), np.zeros((0, 4, 4))))
        if d is not None:
            found.append(d)
    return found


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``u`` to unit vector ``v``."""
    c = float(np.dot(u, v))
    w = np.cross(u, v)
    s = float(np.linalg.norm(w))
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        p = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.9 else [0, 1.0, 0])  # half turn about any normal of u
        p /= np.linalg.norm(p)
        return 2 * np.outer(p, p) - np.eye(3)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / s
    return np.eye(3) + s * K + (1 - c) * K @ K


def _about(axis: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """Rotations (A, 3, 3) by ``angles_rad`` about the unit ``axis`` (Rodrigues)."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(angles_rad)[:, None, None], np.cos(angles_rad)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def part_hypotheses(
    template,
    center_m: np.ndarray,
    axis: np.ndarray,
    length_m: float,
    radius_m: float,
    radius_tol_m: float = 0.004,
    length_tol_m: float = 0.02,
    angles: int = 12,
    shift_step_m: float = 0.02,
) -> np.ndarray:
    """Template poses (H, 4, 4) under which one seen cylinder is a part of the template.

    The seen cylinder (centre, axis, seen length, radius; base frame) may be any template node
    of its radius (within ``radius_tol_m``) at least as long as it (within ``length_tol_m``).
    The node's axis lies on the seen one, either way round; its centre slides along the axis as
    far as the unseen length allows (in steps of about ``shift_step_m``); and the template turns
    about the axis in ``angles`` even steps. Nothing about the rest of the scene is checked here.
    """
    c = np.asarray(center_m, float)
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    turns = _about(a, np.linspace(0, 2 * np.pi, angles, endpoint=False))
    poses = []
    for node in template.graph.nodes:
        slack = node.length_m - length_m
        if abs(node.radius_m - radius_m) > radius_tol_m or slack < -length_tol_m:
            continue
        n_shift = max(1, int(np.ceil(max(slack, 0.0) / shift_step_m)) + 1)
        shifts = np.linspace(-max(slack, 0.0) / 2, max(slack, 0.0) / 2, n_shift)
        u = np.asarray(node.axis, float) / np.linalg.norm(node.axis)
        for sign in (1.0, -1.0):
            R = turns @ _rotation_between(u, sign * a)  # (A, 3, 3)
            for s in shifts:
                T = np.tile(np.eye(4), (angles, 1, 1))
                T[:, :3, :3] = R
                T[:, :3, 3] = c + s * a - R @ np.asarray(node.center, float)
                poses.append(T)
    return np.concatenate(poses) if poses else np.zeros((0, 4, 4))
