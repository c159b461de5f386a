"""Finding one target template in a pile: parser settings its parts can meet, and a check of a match.

The parser's defaults suit pipes of 1.5-4.5 cm radius; a thin target's short parts show fewer
points than they ask for (:func:`parse_config_for`). And a match is a set of fitted cylinders: a
part of a cross left unfitted can let the cross pass for a T, which the points tell
(:func:`goes_on_through`).
"""

from __future__ import annotations

import numpy as np

from perception.matching import interior_junction

__all__ = ["facing_points", "goes_on_through", "parse_config_for"]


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


def parse_config_for(template, base=None, min_part_seen: float = 0.5, band_radii: float = 0.3, max_cylinders: int = 12):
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
      cluster, 3-6 pipes of up to two cylinders each.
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
            if j == i or interior_junction(m, n) is None:
                continue  # n does not end in m's middle
            a_n, c_n = T[:3, :3] @ n.axis, T[:3, :3] @ n.center + T[:3, 3]
            a_m, c_m = T[:3, :3] @ m.axis, T[:3, :3] @ m.center + T[:3, 3]
            w = c_n - c_m
            c = float(a_m @ a_n)
            junction = c_m + float((w @ a_m - c * (w @ a_n)) / (1.0 - c * c)) * a_m  # where n's axis meets m's
            yield c_n, a_n, n.radius_m, n.length_m, c_m, a_m, m.radius_m, 2 * junction - c_n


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
    cos_radial = np.cos(np.radians(30.0))

    def on_surface(centre, axis, radius_m, length_m, other_centre, other_axis, other_radius_m) -> int:
        rel = pts - centre
        u = rel @ axis
        radial = rel - u[:, None] * axis
        d = np.linalg.norm(radial, axis=1)
        off_other = np.linalg.norm(np.cross(pts - other_centre, other_axis), axis=1)
        facing = np.abs(np.einsum("ij,ij->i", normals, radial)) > cos_radial * np.maximum(d, 1e-12)
        return int(
            (
                (np.abs(u) < length_m / 2)
                & (np.abs(d - radius_m) < band_m)
                & facing
                & (off_other > other_radius_m + band_m)
            ).sum()
        )

    for c_n, a_n, r_n, l_n, c_m, a_m, r_m, mirror in _open_sides(template, detection.pose):
        own = on_surface(c_n, a_n, r_n, l_n, c_m, a_m, r_m)
        if own > 0 and on_surface(mirror, a_n, r_n, l_n, c_m, a_m, r_m) >= max_ratio * own:
            return True
    return False
