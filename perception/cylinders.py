"""Cylinders by sample consensus, the way PCL's SACMODEL_CYLINDER hypothesises them, done in batches.

A hypothesis comes from two points with normals: the axis is ``n1 x n2``, the axis line passes
through the closest points of the two normal lines, the radius is the distance of ``p1`` to that
line. Hundreds of hypotheses are scored at once against a subsample (distance to the surface and
agreement of the point normal with the radial direction) with a few matrix products; the winner
is refined by robust least squares on every candidate point, its radius corrected for the outward
bias that noise gives a geometric fit, and accepted only if its inliers cover enough arc of the
circle. Several cylinders are taken out of one cluster in turn.

Once every cluster's cylinders are known, the parse merges the pieces of one pipe
(:func:`merge_collinear`), extends pipes over what an occluder cut off (:func:`extend_along_axes`),
refits the parts that meet without each other's points (:func:`refit_at_junctions`), lets each
cylinder take the points of its surface nobody holds (:func:`claim_free_points`), and drops the
floor past their ends (:func:`drop_ends_on_planes`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from perception._kernels import dot3
from perception.filters import normal_turn

if TYPE_CHECKING:
    from perception.planes import Plane

__all__ = [
    "CylinderFit",
    "arc_coverage_deg",
    "arc_supported",
    "claim_free_points",
    "closest_offsets",
    "cylinder_hypotheses",
    "drop_ends_on_planes",
    "extend_along_axes",
    "extract_cylinders",
    "flatter_than_cylinder",
    "merge_collinear",
    "narrow_arc_factor",
    "narrow_duplicates",
    "perpendicular_basis",
    "point_line_distance",
    "refine_cylinder",
    "refit_at_junctions",
]


@dataclass(frozen=True)
class CylinderFit:
    """A cylinder fitted to points.

    Attributes:
        center: (3,) point on the axis, middle of the inliers' extent along it, metres.
        axis: (3,) unit direction (sign arbitrary).
        radius_m: radius, bias-corrected.
        length_m: extent of the inliers along the axis.
        inliers: indices of the inlier points in the cloud the fit was made on.
        arc_deg: how much of the circle the inliers cover, degrees.
        rms_m: RMS of the inliers' radial residuals.
        withheld: indices of the points that had left the extraction's pool before this fit was
            found (an earlier fit's band took them, or a failed try): points it never had.
    """

    center: np.ndarray
    axis: np.ndarray
    radius_m: float
    length_m: float
    inliers: np.ndarray
    arc_deg: float
    rms_m: float
    withheld: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


def perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing ``axis`` to a right-handed orthonormal frame."""
    # in Python floats: called per refinement step, where numpy's 3-vector calls cost 10x this
    x, y, z = (float(v) for v in axis)
    n = math.sqrt(x * x + y * y + z * z)
    x, y, z = x / n, y / n, z / n
    # e1 = a x helper, helper the x axis unless a is near it, then the y axis
    e1 = (0.0, z, -y) if abs(x) < 0.9 else (-z, 0.0, x)
    m = math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
    u, v, w = e1[0] / m, e1[1] / m, e1[2] / m
    return np.array([u, v, w]), np.array([y * w - z * v, z * u - x * w, x * v - y * u])


def closest_offsets(c1: np.ndarray, a1: np.ndarray, c2: np.ndarray, a2: np.ndarray) -> tuple[float, float]:
    """Where two lines (points ``c``, unit axes ``a``) pass closest: the offset along each from its point."""
    w, b = c2 - c1, float(a1 @ a2)
    den = max(1.0 - b * b, 1e-9)  # parallel lines: any pair of points, taken far off
    return (w @ a1 - b * (w @ a2)) / den, (b * (w @ a1) - w @ a2) / den


def _junction(f: CylinderFit, g: CylinderFit) -> tuple[float, float, np.ndarray]:
    """Where two cylinders' axes pass closest: the offset along each from its centre, and the
    point midway between the two closest points (the junction)."""
    tf, tg = closest_offsets(f.center, f.axis, g.center, g.axis)
    return tf, tg, 0.5 * (f.center + tf * f.axis + g.center + tg * g.axis)


def point_line_distance(points: np.ndarray, point: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Distances of (N, 3) points to the line through ``point`` along unit ``axis``."""
    v = points - point
    t = v @ axis
    return np.sqrt(np.maximum(np.einsum("ij,ij->i", v, v) - t * t, 0.0))


def cylinder_hypotheses(p1, n1, p2, n2):
    """Cylinders through two oriented points (PCL's SampleConsensusModelCylinder::computeModelCoefficients).

    Args:
        p1, n1, p2, n2: (H, 3) points and unit normals.

    Returns:
        (point on axis (H, 3), unit axis (H, 3), radius (H,), valid (H,) bool).
    """
    axis = np.cross(n1, n2)
    an = np.linalg.norm(axis, axis=1)
    valid = an > 1e-6
    axis = axis / np.where(valid, an, 1.0)[:, None]
    # closest points of the lines p1 + s n1 and p2 + t n2
    w = p1 - p2
    b = np.einsum("ij,ij->i", n1, n2)
    d = np.einsum("ij,ij->i", n1, w)
    e = np.einsum("ij,ij->i", n2, w)
    den = 1.0 - b * b
    valid &= den > 1e-9
    den = np.where(valid, den, 1.0)
    s = (b * e - d) / den
    c = p1 + s[:, None] * n1
    r = np.linalg.norm(np.cross(p1 - c, axis), axis=1)
    return c, axis, r, valid


# A point its sensor saw faces the sensor: on a cylinder, its outward radial direction points
# against its viewing ray, up to the silhouette. Depth noise moves a point along its ray, which
# at the silhouette turns its radial direction toward the ray by (displacement / r) while
# keeping it inside the band (the radial distance changes by displacement^2 / 2r only). A point
# whose radial direction makes a cosine with its ray above this many inlier bands (2.5 noise
# deviations each) over r, five deviations at 2 (more than noise does: a margin as large again
# for the model's own error and a voxel centroid's), lies on the side of the cylinder its sensor
# could not see: the cylinder would hide it, so it is not on it. It is another surface inside the
# band: the other arm beyond an elbow's bend, a pipe underneath, a larger cylinder laid across
# two pipes. Measured on the ``activepick bench perception`` scenes (fused two-view clouds), with
# the junction refit's significance test: cylinders found 93.0 -> 94.4 % at 0.19 px and 83.7 ->
# 87.2 % at 0.3 px, false ones 0.20 -> 0.10 and 0.50 -> 0.45 a scene; 97.2 -> 96.5 % at 0.1 px
# and 96.5 -> 95.8 % at 0.16 px (each a narrow strip at the edge of the arc check). The factor
# was chosen among 1, 1.5 and 2 on those scenes; on the next 20 (``--seed 1``) 1.5 and 2 gave
# 96.3 % both at 0.19 px, 87.5 and 80.9 % at 0.3 px.
_BACK_FACING_BANDS = 2.0
_RESCORED = 8  # hypotheses of a batch re-scored with that check


def _faces_sensor(ray_dot_radial, d, r, distance_m):
    """Whether points whose radial vector (length ``d``) makes ``ray_dot_radial`` with their unit
    viewing ray can lie on a cylinder of radius ``r`` seen by their sensor (see _BACK_FACING_BANDS)."""
    return ray_dot_radial < (_BACK_FACING_BANDS * distance_m / np.maximum(r, 1e-9)) * d


def _score(ps, ns, c, a, r, distance_m, cos_min, rays=None):
    """(H,) scores of H hypotheses on S points: a few (S, H) float32 products.

    The score is MSAC's truncated quadratic, sum of 1 - (residual / distance)^2 over inliers, so
    that of two hypotheses with as many inliers the tighter one wins (a wide inlier band on a
    noisy cloud otherwise lets a too-large cylinder lie across a fat pipe's flank). With
    ``rays`` (S, 3), the points' unit viewing directions, points on the side of a hypothesis
    their sensor could not see are no inliers of it (see ``_BACK_FACING_BANDS``).
    """
    ps, ns = ps.astype(np.float32), ns.astype(np.float32)
    c, a, r = c.astype(np.float32), a.astype(np.float32), r.astype(np.float32)
    pa = dot3(ps, a)
    pa -= np.einsum("ij,ij->i", c, a)  # axial coordinate
    d2 = dot3(ps, -2.0 * c)
    d2 += np.einsum("ij,ij->i", ps, ps)[:, None]
    d2 += np.einsum("ij,ij->i", c, c)
    d2 -= pa * pa  # squared distance to the axis
    np.maximum(d2, 1e-12, out=d2)
    nv = dot3(ns, -c)
    nv += np.einsum("ij,ij->i", ns, ps)[:, None]
    na = dot3(ns, a)
    na *= pa
    nv -= na  # normal . radial vector
    nv *= nv
    ok = nv > np.float32(cos_min**2) * d2
    d = np.sqrt(d2, out=d2)  # distance to the axis
    if rays is not None:
        rays = rays.astype(np.float32)
        rv = dot3(rays, -c)
        rv += np.einsum("ij,ij->i", rays, ps)[:, None]
        ra = dot3(rays, a)
        ra *= pa
        rv -= ra  # ray . radial vector
        ok &= _faces_sensor(rv, d, r, np.float32(distance_m))
    d -= r
    d *= np.float32(1.0 / distance_m)
    d *= d
    ok &= d < 1.0
    return np.where(ok, 1.0 - d, 0.0).sum(axis=0)


def _inliers(points, normals, c, a, r, distance_m, cos_min, rays=None):
    v = points - c
    t = v @ a
    radial = v - t[:, None] * a
    d = np.linalg.norm(radial, axis=1)
    cos_radial = np.abs(np.einsum("ij,ij->i", normals, radial)) / np.maximum(d, 1e-12)
    ok = (np.abs(d - r) < distance_m) & (cos_radial > cos_min)
    if rays is not None:
        ok &= _faces_sensor(np.einsum("ij,ij->i", rays, radial), d, r, distance_m)
    return ok, t, radial, d


def arc_coverage_deg(
    points: np.ndarray,
    center: np.ndarray,
    axis: np.ndarray,
    spacing_m: float = 0.0,
    bin_deg: float = 10.0,
    min_per_bin: int = 2,
) -> float:
    """Degrees of the longest unbroken arc around the axis covered by points.

    The circle is cut in bins of ``bin_deg``; a bin is covered with ``min_per_bin`` points.
    Runs of empty bins narrower than the angle that ``spacing_m`` (the largest expected distance
    between neighbouring points, e.g. two voxel edges) subtends at the points' radius are no
    break: voxel centroids of a thin pipe aligned with the voxel grid lie on a few lines along
    its axis, a voxel apart (19 degrees on a 12 mm radius), with empty bins between them, and
    would otherwise cover no arc at all. Only the longest run of covered bins counts: a big
    cylinder laid over the tops of two pipes side by side covers two narrow strips, a pipe one
    wide arc.
    """
    if len(points) == 0:
        return 0.0
    e1, e2 = perpendicular_basis(axis)
    v = points - center
    x, y = v @ e1, v @ e2
    ang = np.degrees(np.arctan2(y, x)) % 360.0
    nbins = round(360.0 / bin_deg)
    covered = np.bincount(np.minimum((ang / bin_deg).astype(np.int64), nbins - 1), minlength=nbins) >= min_per_bin
    if not covered.any():
        return 0.0
    radius = float(np.median(np.hypot(x, y)))
    bridge = int(np.degrees(spacing_m / max(radius, 1e-9)) // bin_deg)  # empty bins that are no break
    if bridge > 0 and not covered.all():
        c = np.roll(covered, -int(np.argmax(covered)))  # starts covered: every empty run is whole
        edges = np.diff(np.r_[0, (~c).astype(np.int8), 0])
        lo, hi = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for a, b in zip(lo, hi, strict=True):  # a few runs at most
            if b - a <= bridge:
                c[a:b] = True
        covered = c
    if covered.all():
        return 360.0
    # unroll the circle at an empty bin so that the longest run does not wrap around
    start = int(np.argmin(covered))
    c = np.roll(covered, -start).astype(np.int8)
    edges = np.diff(np.r_[0, c, 0])
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    return float(runs.max() * bin_deg)


def narrow_arc_factor(arc_deg: float, min_arc_deg: float, narrow_arc_deg: float | None) -> float:
    """How many times the inlier minimum a cylinder covering ``arc_deg`` of its circle needs.

    1 from ``min_arc_deg`` up; below it, down to ``narrow_arc_deg`` (None: no narrower arc is
    accepted), ``(min_arc_deg / arc_deg) ** 4``; infinite below. What tells a strip of a circle
    from a plane or a larger cylinder is its sagitta, ``r (1 - cos(arc / 2))``, about
    ``r arc^2 / 8``: it shrinks with the square of the arc, and the noise on its estimate with the
    square root of the points, so keeping the same confidence takes ``arc^-4`` as many points.
    """
    if arc_deg >= min_arc_deg:
        return 1.0
    if narrow_arc_deg is None or arc_deg < narrow_arc_deg or arc_deg <= 0:
        return float("inf")
    return (min_arc_deg / arc_deg) ** 4


_FLAT_F = 10.0  # see _narrow_arc_fits
_NARROW_MIN_LENGTH_RADII = 1.2  # see _narrow_arc_fits


def _narrow_arc_fits(points: np.ndarray, center: np.ndarray, axis: np.ndarray, band_m: float) -> bool:
    """Whether a cylinder covering a narrow arc explains its inliers, and better than a plane.

    Three ways a wrong model covers a narrow arc within its inlier band. A large cylinder laid on
    a strip of a noisy flat surface (a table's border): the residual sums of squares of the two
    models (5 and 3 parameters) must differ by an F statistic of ``_FLAT_F`` (odds below 1e-4 on
    a plane). A cylinder about an elbow's bend axis, on the outer wall of its bend: that strip is
    as long as the pipe's diameter and its radius is the bend's (more than the pipe's diameter),
    so the inliers must extend over ``_NARROW_MIN_LENGTH_RADII`` radii along the axis (measured
    on noise-free bench scenes: 0.87-1.0 radii on bends, 1.3 and 5.2 on two occluded pipes). A
    model across two surfaces: the RMS about the cylinder must be within half the band (the band
    is 2.5 noise deviations: a surface the model matches has an RMS near one).
    """
    n = len(points)
    if n <= 6:
        return False
    t = (points - center) @ axis
    d = point_line_distance(points, center, axis)
    if np.ptp(t) < _NARROW_MIN_LENGTH_RADII * np.median(d):
        return False
    rss_cyl, rss_plane = _rss_cylinder_and_plane(points, d)
    if rss_cyl > n * (0.5 * band_m) ** 2:
        return False
    return (rss_plane - rss_cyl) / 2.0 >= _FLAT_F * rss_cyl / (n - 5)


def _rss_cylinder_and_plane(points: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """Residual sums of squares of points about a cylinder they lie at distances ``d`` from the
    axis of (its radius re-estimated on them, their median distance) and about their best plane."""
    q = points - points.mean(axis=0)
    return float(np.sum((d - np.median(d)) ** 2)), float(np.linalg.eigvalsh(q.T @ q)[0])


_PLANE_RSS_RATIO = 0.9  # see flatter_than_cylinder


def flatter_than_cylinder(points: np.ndarray, center: np.ndarray, axis: np.ndarray) -> bool:
    """Whether a plane explains a cylinder's inliers ``points`` better than the cylinder does.

    A cylinder of radius r whose inlier band b reaches a flat surface it touches takes the
    surface's points across ``2 acos(r / (r + b))`` of its circle: 94 degrees for r = 28 mm and
    a 13 mm band (0.3 px of noise), enough for the arc check. A piece of box wall or table border
    the plane stage left is then a cylinder. On a cylinder's own surface the best plane leaves
    the sagitta on top of the noise, so it never fits clearly better: its residual sum of squares
    below ``_PLANE_RSS_RATIO`` times the cylinder's is a flat surface. Measured on the final fits
    of 70 bench scenes at 0.3 px (seeds 1, 3, 4): 0.05-0.98 on half the false ones on the box and
    the table, 0.99 and up on true pipes (1.6-2.0 on the thinnest). Not a test for thin pipes
    seen along a narrow arc: a 20 mm one seen along 90 degrees with 5 mm of noise gives 0.89-0.98.
    """
    if len(points) < 4:
        return False
    rss_cyl, rss_plane = _rss_cylinder_and_plane(points, point_line_distance(points, center, axis))
    return rss_plane < _PLANE_RSS_RATIO * rss_cyl


def bend_ratio(
    points: np.ndarray, normals: np.ndarray, center: np.ndarray, axis: np.ndarray, radius_m: float, spacing_m: float
) -> float:
    """How fast the points' normals turn across the axis, against a cylinder of ``radius_m``:
    :func:`perception.filters.normal_turn` (outward normals, pairs within 3 ``spacing_m`` whose
    offset across the axis is over 1.5 ``spacing_m``) times the radius.

    A cylinder's surface gives 1 with exact normals, less with estimated ones (a local plane fit
    smooths the bend; noise adds no bias): at most 0.96 noise-free and 0.67 at 0.3 px on the
    bench's fits (medians 0.88 and 0.56). A larger cylinder laid over the tops of thinner pipes
    side by side gets more, its inliers bending with the thin pipes: 1.04-1.61 measured, 9 of 11
    above 1.1 (36-68 mm fits over three or five 15-20 mm pipes).
    """
    step = max(1, len(points) // _BEND_POINTS)  # a sample is enough for a mean over pairs
    points, normals = points[::step], normals[::step]
    rel = points - center
    radial = rel - np.outer(rel @ axis, axis)
    outward = normals * np.sign(np.einsum("ij,ij->i", normals, radial))[:, None]
    return normal_turn(points, outward, 3.0 * spacing_m, across_axis=axis, min_pair_m=1.5 * spacing_m) * radius_m


def arc_supported(
    points: np.ndarray,
    center: np.ndarray,
    axis: np.ndarray,
    arc_deg: float,
    min_inliers: float,
    min_arc_deg: float,
    narrow_arc_deg: float | None,
    band_m: float,
) -> bool:
    """Whether a cylinder's inliers ``points`` are evidence enough for it, given the arc they cover.

    From ``min_arc_deg`` up, ``min_inliers`` of them; narrower arcs (down to ``narrow_arc_deg``)
    need :func:`narrow_arc_factor` times as many, and must fit the cylinder well, and
    significantly better than a plane (:func:`_narrow_arc_fits`; ``band_m`` is the inlier band).
    """
    if len(points) < min_inliers * narrow_arc_factor(arc_deg, min_arc_deg, narrow_arc_deg):
        return False
    return arc_deg >= min_arc_deg or _narrow_arc_fits(points, center, axis, band_m)


def narrow_duplicates(fits: list[CylinderFit], points: np.ndarray, min_arc_deg: float, band_m: float) -> list[int]:
    """Indices of the fits narrower than ``min_arc_deg`` whose surface is a wider fit's.

    A narrow strip's radius is its least determined parameter, so the piece of a found pipe
    beyond an occluder, seen along a narrow strip, comes out with a radius off by more than the
    merge tolerance (measured at 0.16 px: +5.4 mm, 6 mm off the axis) and stays beside it: when
    half its inliers or more lie within ``band_m`` of a wider fit's surface (its whole axis
    line), it is that one's.
    """
    wide = [g for g in fits if g.arc_deg >= min_arc_deg]
    out = []
    for k, f in enumerate(fits):  # narrow fits are few
        if f.arc_deg >= min_arc_deg:
            continue
        p = points[f.inliers]
        for g in wide:
            if np.mean(np.abs(point_line_distance(p, g.center, g.axis) - g.radius_m) < band_m) >= 0.5:
                out.append(k)
                break
    return out


_OFF_SURFACE_BANDS = 0.4  # see _consistent_extent
_STEP_BANDS = 0.8  # see _residual_step
_NARROW_SLICE = 0.5  # see _full_arc_extent
_NARROW_KEEP = 0.8  # see _full_arc_extent
_DENSE_RUN, _SPARSE_SHARE = 8, 0.25  # see _dense_extent
_COS_TANGENT = np.cos(np.radians(60.0))
_ARC_GAP_SPACINGS = 2.0  # neighbouring voxel centroids on a surface are up to ~1.5 voxel edges apart
# _refit_shared: a cylinder is refitted when the points it lost to the others and won from them
# are this share of its inliers or more, starting from its fit
_REFIT_CHANGE = 0.1
# a fit whose inliers bend faster than this lies over thinner pipes side by side (see bend_ratio;
# on the bench at 0.3 px: found 90.8 -> 92.2 %, the T 85 -> 90 %, the paper's levels unchanged)
_MAX_BEND = 1.1
_BEND_POINTS = 600
_CANDIDATES = 3  # distinct hypotheses tried in turn, best first, before a draw counts as failed ...
_CANDIDATE_SUPPORT = 3.0  # ... when the first one that failed held this many times min_inliers
_REFIT_ITERATIONS = 4
# a few points a cylinder's model explains, gained or lost, cannot turn it by much: a refit
# turned by more than this is one whose axis its points do not determine (a short patch under
# noise: measured at 0.3 px, fits 40-78 mm long turned 2-6.5 degrees by 2-9 % more points, 0.6-3.9
# degrees from the truth -> 3.1-6.1), and is not kept
_SMALL_CHANGE_MIN_COS = np.cos(np.radians(2.0))
_PARTNER_SE = 1.0  # see refit_at_junctions
_ELBOW_ANGLE_TOL_DEG = 10.0  # see _elbow
_ELBOW_MAX_COS = np.sin(np.radians(_ELBOW_ANGLE_TOL_DEG))
_SEEN_THROUGH = 0.1  # see extend_along_axes


def _radial_residuals(points, c, a, r):
    return point_line_distance(points, c, a) - r


def _ray_residuals(points, rays, c, a, r):
    """Signed distance along each viewing ray from the cylinder's near surface to the point."""
    return -_near_surface(points, rays, c, a, r)[0]


def _near_surface(points, rays, c, a, r):
    """``(s, hit)``: where each point's viewing ray line meets the cylinder's near surface,
    ``p + s v``, and whether it meets it at all (rays that miss: their closest approach)."""
    w = points - c
    wp = w - (w @ a)[:, None] * a
    vp = rays - (rays @ a)[:, None] * a
    A = np.maximum(np.einsum("ij,ij->i", vp, vp), 1e-12)
    B = np.einsum("ij,ij->i", wp, vp)
    C = np.einsum("ij,ij->i", wp, wp) - r * r
    disc = B * B - A * C
    return (-B - np.sqrt(np.maximum(disc, 0.0))) / A, disc > 0.0


def refine_cylinder(
    points: np.ndarray,
    center: np.ndarray,
    axis: np.ndarray,
    radius: float,
    loss_scale_m: float,
    rays: np.ndarray | None = None,
    iterations: int = 8,
    max_lateral: float = 0.9,
    weights: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Robust Gauss-Newton fit of a cylinder (5 parameters: two axis tilts, two axis offsets, r).

    Depth noise displaces a point along its viewing ray, not toward the axis. Fitting radial
    distances then shrinks the radius: measured here, about -1.3 mm for r = 3 cm at 4.2 mm depth
    noise, -2.9 mm at 6.6 mm. With ``rays`` (unit viewing directions, sensor to point) the
    residual is the distance along the ray from the surface to the point, the model that matches
    the noise; its fit is unbiased to within ~0.1 mm at those levels. Without rays the residual
    is radial (exact for noise-free data, biased under noise). Cauchy weights, scale
    ``loss_scale_m``.

    Returns:
        (point on axis, unit axis, radius_m, rms of the residuals, m).
    """
    c = np.asarray(center, float).copy()
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    r = float(radius)
    r0 = max(r, 1e-3)
    # coordinates as rows (3, N): the per-point arithmetic below then runs on contiguous arrays,
    # 2-5x faster than on the columns of (N, 3) at these sizes
    p_rows = np.ascontiguousarray(np.asarray(points, float).T)
    v_rows = None if rays is None else np.ascontiguousarray(np.asarray(rays, float).T)
    w_all = np.ones(len(points)) if weights is None else np.asarray(weights, float)
    use = slice(None)  # the points the last step used (all, without rays)
    for _ in range(iterations):
        e1, e2 = perpendicular_basis(a)
        frame = np.array([e1, e2, a])
        w = frame @ p_rows - (frame @ c)[:, None]  # points - c in the frame (e1, e2, a)
        v = None
        if v_rows is not None:
            v = frame @ v_rows
            # near the silhouette a ray grazes the surface: its residual is ill-conditioned and
            # would dominate the fit, so those points are left out. They are chosen by their
            # offset across the ray (|(p - c) . (a x v)| / r), which depth noise does not change:
            # choosing by the noisy incidence angle would bias the fit again.
            across = np.abs(w[0] * v[1] - w[1] * v[0])
            use = across < max_lateral * r * np.sqrt(v[0] * v[0] + v[1] * v[1])
            if use.sum() < 10:
                use[:] = True
            w, v = w[:, use], v[:, use]
        res, J = _residuals_and_jacobian(w, v, r)
        # Cauchy weights: redescending, so points of a neighbouring surface inside the band stop
        # pulling once they are clearly off (Huber's would keep pulling)
        jw = J * (w_all[use] / (1.0 + (res / loss_scale_m) ** 2))
        H, g = jw @ J.T, jw @ res
        H.flat[::6] *= 1.0 + 1e-3  # Levenberg-Marquardt damping keeps a badly conditioned fit
        H.flat[::6] += 1e-12  # from running off
        try:
            step = np.linalg.solve(H, -g).tolist()
        except np.linalg.LinAlgError:
            break
        # at most a fifth of the radius per iteration for offsets and radius, ~6 deg of tilt
        s0, s1, s2, s3, s4 = step
        scale = max(max(abs(s0), abs(s1), abs(s4)) / (0.2 * r0), max(abs(s2), abs(s3)) / 0.1, 1.0)
        s0, s1, s2, s3, s4 = (x / scale for x in step)
        c = c + s0 * e1 + s1 * e2
        a = a + s2 * e1 + s3 * e2
        a /= math.sqrt(a @ a)
        r += s4
        if max(abs(s0), abs(s1), abs(s2), abs(s3), abs(s4)) < 1e-6:
            break
    res = _residuals(points[use], None if rays is None else rays[use], c, a, r)
    core = np.abs(res) < 3.0 * loss_scale_m
    rms = float(np.sqrt(np.mean(res[core] ** 2))) if core.any() else 0.0
    return c, a, r, rms


def _residuals_and_jacobian(w, v, r):
    """Residuals of a cylinder of radius ``r`` and their (5, N) Jacobian, analytic.

    ``w`` (3, N): the points relative to a point on the axis, in the frame (e1, e2, axis); ``v``:
    their unit rays in the same frame (None: radial residuals). The parameters are those of
    :func:`refine_cylinder`'s step: the axis point moved along e1 and e2, the axis tilted toward
    e1 and e2, the radius. A ray's residual is (B + sqrt(D)) / A with A = |v_perp|^2,
    B = w_perp . v_perp, D = B^2 - A C, C = |w_perp|^2 - r^2 (see :func:`_ray_residuals`).
    """
    w1, w2, wa = w
    if v is None:
        d = np.sqrt(w1 * w1 + w2 * w2)
        neg_d = -np.maximum(d, 1e-12)
        u1, u2 = w1 / neg_d, w2 / neg_d
        return d - r, np.array([u1, u2, wa * u1, wa * u2, np.full(len(d), -1.0)])
    v1, v2, va = v
    A = np.maximum(v1 * v1 + v2 * v2, 1e-12)
    B = w1 * v1 + w2 * v2
    C = w1 * w1 + w2 * w2 - r * r
    D = B * B - A * C
    hit = D > 0.0  # rays that miss are measured to their closest approach (sqrt(D) = 0)
    sD = np.sqrt(np.where(hit, D, 0.0))
    res = (B + sD) / A
    q = np.where(hit, 1.0 / np.where(hit, sD, 1.0), 0.0)  # d sqrt(D) = q dD / 2
    # an axis offset moves B by -v and C by -2 w (A stays); a tilt toward e_k moves B, C and A by
    # wa times an offset's change plus va times (-w_k, 0, -2 v_k); the radius moves D by 2 A r
    p = (1.0 + q * B) / A
    j1, j2 = q * w1 - p * v1, q * w2 - p * v2
    s = (q * C + 2.0 * res) / A
    t1, t2 = wa * j1 + va * (s * v1 - p * w1), wa * j2 + va * (s * v2 - p * w2)
    return res, np.array([j1, j2, t1, t2, q * r])


def _residuals(points, rays, c, a, r):
    return _radial_residuals(points, c, a, r) if rays is None else _ray_residuals(points, rays, c, a, r)


def _refine_on(points, rays, weights, cand, cap, c, a, r, loss_scale_m, rng, iterations=8):
    """``refine_cylinder`` on the points ``cand`` (at most ``cap`` of them, drawn at random): (c, a, r)."""
    if len(cand) > cap:
        cand = np.sort(rng.choice(cand, cap, replace=False))
    ray, weight = (None if x is None else x[cand] for x in (rays, weights))
    return refine_cylinder(points[cand], c, a, r, loss_scale_m, ray, iterations=iterations, weights=weight)[:3]


def _refit_model(f: CylinderFit, points, idx, rays, weights, loss_scale_m):
    """``f``'s model refined on the points ``idx``, as the stages after the extraction refine.

    On all of them, not a random subset: measured per cylinder at 0.3 px on 130 ``bench
    perception`` scenes, with 1500 at most the axis error median was 0.27 degree, with all 0.22
    (p90 1.20 -> 1.18), at 0.19 px 0.12 -> 0.10, and the two-view parse took as long.
    """
    everything = len(idx)  # nothing to draw: no randomness
    return _refine_on(
        points, rays, weights, idx, everything, f.center, f.axis, f.radius_m, loss_scale_m, None, _REFIT_ITERATIONS
    )


def _small_change(f: CylinderFit, a: np.ndarray, r: float, radius_min_m: float, radius_max_m: float) -> bool:
    """Whether a refit of ``f`` to axis ``a`` and radius ``r`` is kept by the stages that move a
    few points: its radius in range and its axis turned by ``_SMALL_CHANGE_MIN_COS`` at most."""
    return radius_min_m <= r <= radius_max_m and abs(a @ f.axis) >= _SMALL_CHANGE_MIN_COS


def _largest_run(t: np.ndarray, max_gap_m: float, lowest: bool = False) -> np.ndarray:
    """Mask of the largest (``lowest``: the first) group of axial coordinates with no gap wider
    than ``max_gap_m``."""
    order = np.argsort(t)
    ts = t[order]
    breaks = np.flatnonzero(np.diff(ts) > max_gap_m)
    starts = np.r_[0, breaks + 1]
    ends = np.r_[breaks + 1, len(ts)]
    k = 0 if lowest else int(np.argmax(ends - starts))
    mask = np.zeros(len(t), bool)
    mask[order[starts[k] : ends[k]]] = True
    return mask


def _dense_extent(t: np.ndarray, keep_m: float) -> np.ndarray:
    """Mask of the axial coordinates ``t`` without their sparse ends.

    Stray points on a cylinder's extended surface (the floor along the line where it touches
    it) can follow one another within the gap that still counts as one run, and an extent taken
    lowest to highest runs on over them: in the active loop (bench seed 59) a T's 45 mm branch
    came out 89 mm long, through its run, on seven such points, and the T went unmatched. So
    each end is cut back to where ``_DENSE_RUN`` consecutive points first lie at a density along
    the axis of at least ``_SPARSE_SHARE`` of the central 80 % of them, unless the cut would
    span no more than ``keep_m``: where a branch leaves its run, its first millimetres are a
    strip along its top, as sparse as strays (cut, a T template's branch lost 4 mm).

    Used where points are shared out (:func:`_share_junctions`). Tried in the extraction's own
    extents (:func:`_finish`), it cut noisy clouds' sparse true ends (``bench perception`` at
    0.3 px: found 92.9 -> 91.5 %, the T 95 -> 90 %); so did cutting there at the largest dense
    stretch instead (a run had gone on over 5 cm of scattered points to a cross: 90.1 %, 90 %).
    """
    n = len(t)
    k = _DENSE_RUN
    if n < 4 * k:
        return np.ones(n, bool)
    ts = np.sort(t)
    core = ts[int(0.9 * n)] - ts[int(0.1 * n)]
    if core <= 0:
        return np.ones(n, bool)
    dense = ts[k:] - ts[:-k] <= k * core / (_SPARSE_SHARE * 0.8 * n)  # windows ts[i .. i + k]
    if not dense.any():
        return np.ones(n, bool)
    lo = ts[int(np.argmax(dense))]
    hi = ts[len(dense) - 1 - int(np.argmax(dense[::-1])) + k]
    lo = ts[0] if lo - ts[0] <= keep_m else lo
    hi = ts[-1] if ts[-1] - hi <= keep_m else hi
    return (t >= lo) & (t <= hi)


def _finish(points, normals, idx, c, a, r, distance_m, cos_min, max_gap_m, window=None, rays=None):
    """Inliers of a refined model among ``idx``, kept to one contiguous run along the axis (and
    to the axial ``window`` (lo, hi) from ``c`` when given; with ``rays``, facing their sensor)."""
    ray = None if rays is None else rays[idx]
    mask, t, _, _ = _inliers(points[idx], normals[idx], c, a, r, distance_m, cos_min, ray)
    if window is not None:
        mask &= (t >= window[0]) & (t <= window[1])
    sel = np.flatnonzero(mask)
    if len(sel) == 0:
        return None
    sel = sel[_largest_run(t[sel], max_gap_m)]
    ts = t[sel]
    lo, hi = float(ts.min()), float(ts.max())
    return idx[sel], c + a * 0.5 * (lo + hi), hi - lo, lo, hi


def _slice_of(t, slice_m):
    """Slices of ``slice_m`` along the axis from the lowest inlier (axial offsets ``t``): their
    start, their count and the slice of each inlier."""
    lo = float(t.min())
    nb = int((float(t.max()) - lo) // slice_m) + 1
    return lo, nb, np.minimum(((t - lo) / slice_m).astype(np.int64), nb - 1)


def _slices(t, outward, slice_m):
    """The slices' start (see :func:`_slice_of`), the inliers in each and their mean ``outward``
    residual (0 in an empty one)."""
    lo, nb, b = _slice_of(t, slice_m)
    n = np.bincount(b, minlength=nb)
    return lo, n, np.bincount(b, weights=outward, minlength=nb) / np.maximum(n, 1)


def _consistent_extent(t, outward, distance_m, slice_m, min_per_slice=8):
    """Axial window (lo, hi) without the parts whose inliers lie outside the surface on average.

    A cylinder's inliers have a mean residual near zero in every slice along its axis. Where
    another surface lies inside the band for a while (the other arm at an elbow's bend, a pipe
    touching the end of this one), the slices there have a mean residual of several millimetres
    (measured -4 to -6 mm along the rays at an elbow's bend, for a band of 11 mm) and, being at
    one end, tilt the axis. A surface the camera sees inside the band is outside the cylinder
    (inside, the cylinder's own front would hide it), so only outward means count: a slice (with
    ``min_per_slice`` points or more) whose mean ``outward`` residual exceeds 0.4 band is off.
    The window is the run of slices between off ones that holds the most points. None when no
    slice is off, or when that run holds less than half the inliers (then the fit as a whole is
    in question, not its ends). On the PCL mug a real cylinder's slices stray by up to ~2 mm
    (0.38 of its 5 mm band): a third of the band cut 40 % of it off.
    """
    lo, n, mean = _slices(t, outward, slice_m)
    if len(n) < 4:
        return None
    bad = (mean > _OFF_SURFACE_BANDS * distance_m) & (n >= min_per_slice)
    if not bad.any():
        return None
    # the run of good slices with the most points
    edges = np.diff(np.r_[0, (~bad).astype(np.int8), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if len(starts) == 0:
        return None
    cs = np.r_[0, np.cumsum(n)]
    k = int(np.argmax(cs[ends] - cs[starts]))
    if cs[ends[k]] - cs[starts[k]] < 0.5 * len(t):  # most of it is off: not a question of its ends
        return None
    return lo + starts[k] * slice_m, lo + ends[k] * slice_m


def _axial_and_angle(points, c, a):
    """Axial offsets from ``c`` and angles about axis ``a`` of ``points`` (N, 3)."""
    e1, e2 = perpendicular_basis(a)
    v = points - c
    return v @ a, np.arctan2(v @ e2, v @ e1)


def _full_arc_extent(t, angle_rad, slice_m, min_per_slice=8):
    """Axial window (lo, hi) without an end, beyond a gap, whose slices cover a narrow arc.

    Where another pipe crosses past this one's end, the top strip of the other lies in this one's
    inlier band (within 3 mm of its extended surface: measured at a T's branch beside an elbow's
    arm, 0.19 px): the fit runs on over it, and what it explains leaves the pool, the other pipe's
    points with it. Along the fit's own surface, slices cover 120-200 degrees; on the strip, 40-80,
    and between the two lie slices with few points (the pipes' flanks curve away from each other).
    So the slices are split into pieces at those with fewer than ``min_per_slice`` points, and an
    end piece whose slices cover on average (per point) less than ``_NARROW_SLICE`` of the median
    slice's arc is cut off, with whatever lies beyond it. An elbow's arm runs on over the other
    arm's flank too, but without a gap: that is how elbows are told from a T
    (:mod:`perception.matching`; cut without the gap test, a T was found on an elbow). None when
    nothing is cut, or when the window would keep less than ``_NARROW_KEEP`` of the inliers. The
    arc per slice is counted in 10-degree bins.
    """
    lo, nb, b = _slice_of(t, slice_m)
    bins = ((angle_rad + np.pi) * (36 / (2 * np.pi))).astype(np.int64) % 36
    occupied = np.zeros(nb * 36, bool)
    occupied[b * 36 + bins] = True
    arc = occupied.reshape(nb, 36).sum(axis=1)
    n = np.bincount(b, minlength=nb)
    full = np.flatnonzero(n >= min_per_slice)
    if len(full) < 4:
        return None
    piece = np.cumsum(np.r_[0, np.diff(full) > 1])  # pieces of consecutive full slices
    if piece[-1] == 0:
        return None
    narrow_arc = _NARROW_SLICE * np.median(arc[full])
    keep = np.ones(len(full), bool)
    for end in (piece == 0, piece == piece[-1]):
        if np.average(arc[full[end]], weights=n[full[end]]) < narrow_arc:
            keep &= ~end
    if keep.all() or not keep.any() or n[full[keep]].sum() < _NARROW_KEEP * len(t):
        return None
    first, last = full[keep][0], full[keep][-1]
    return (lo if keep[0] else lo + first * slice_m), (float(t.max()) if keep[-1] else lo + (last + 1) * slice_m)


def _residual_step(t, outward, distance_m, slice_m, min_per_slice=8):
    """Where along the axis the residuals of a fit step from one surface to another.

    One cylinder fitted over two coaxial ones of different radii (a cup stacked on a can) lies
    outside one and inside the other, tilted to split the difference: its slice means run as a
    sawtooth that jumps where the objects meet (measured on mOSD test40, a 41 mm can under a
    55 mm one: -4.3 to +4.2 mm across one slice, for a 5 mm band). A single cylinder's slice
    means change smoothly, by the tilt of its axis or the gradual bend of an elbow (see
    :func:`_consistent_extent`), so a jump of ``_STEP_BANDS`` bands between neighbouring slices
    (with ``min_per_slice`` points or more; emptier ones between are skipped) marks two
    surfaces, and the cut between them. None when there is no such step.
    """
    lo, n, mean = _slices(t, outward, slice_m)
    full = np.flatnonzero(n >= min_per_slice)
    if len(full) < 4:
        return None
    mean = mean[full]
    k = int(np.argmax(np.abs(np.diff(mean))))
    if abs(mean[k + 1] - mean[k]) <= _STEP_BANDS * distance_m:
        return None
    return lo + slice_m * 0.5 * (full[k] + 1 + full[k + 1])  # middle of the slices between the two


def _make_fit(points, rays, weights, idx, c, a, r, loss_scale_m, spacing_m=0.0):
    """Refine on ``idx`` and describe the result (extent, arc, rms)."""
    c, a, r, rms = refine_cylinder(
        points[idx],
        c,
        a,
        r,
        loss_scale_m,
        None if rays is None else rays[idx],
        weights=None if weights is None else weights[idx],
    )
    t = (points[idx] - c) @ a
    lo, hi = float(t.min()), float(t.max())
    center = c + a * 0.5 * (lo + hi)
    return CylinderFit(
        center=center,
        axis=a,
        radius_m=r,
        length_m=hi - lo,
        inliers=idx,
        arc_deg=arc_coverage_deg(points[idx], center, a, _ARC_GAP_SPACINGS * spacing_m),
        rms_m=rms,
    )


def _same_model(m1, m2) -> bool:
    """Whether two cylinder hypotheses (c, a, r) are one: radii within a quarter, axes within
    10 degrees, and each axis line within half a radius of the other's point."""
    (c1, a1, r1), (c2, a2, r2) = m1, m2
    if abs(r1 - r2) > 0.25 * max(r1, r2) or abs(float(a1 @ a2)) < np.cos(np.radians(10.0)):
        return False
    w = c2 - c1
    return float(np.linalg.norm(w - (w @ a1) * a1)) < 0.5 * max(r1, r2)


def _ranked_with(best: list, candidate: tuple, keep: int) -> list:
    """``best`` ((model, score) of distinct models, best first, at most ``keep``) with
    ``candidate`` ranked in: it replaces the same model scored lower, and is dropped for the
    same model scored as high."""
    model, score = candidate
    same = [x for x in best if _same_model(x[0], model)]
    if any(s >= score for _, s in same):
        return best
    rest = [x for x in best if all(x is not y for y in same)]
    return sorted([*rest, candidate], key=lambda x: -x[1])[:keep]


def _best_hypotheses(
    points,
    normals,
    sub,
    rng,
    *,
    batches,
    batch_size,
    radius_min_m,
    radius_max_m,
    pair_max_distance_m,
    distance_m,
    cos_min,
    rays=None,
    keep=1,
):
    """The ``keep`` best distinct hypotheses, ``[((c, a, r), score), ...]`` best first (none: [])."""
    cos_pair = np.cos(np.radians(8.0))  # nearly parallel normals give an ill-defined axis
    ps, ns = points[sub], normals[sub]
    best: list[tuple[tuple, float]] = []
    for _ in range(batches):
        m = 4 * batch_size
        i = rng.integers(0, len(sub), m)
        j = rng.integers(0, len(sub), m)
        dij = np.linalg.norm(ps[i] - ps[j], axis=1)
        ok = (dij < pair_max_distance_m) & (dij > 1e-4)
        ok &= np.abs(np.einsum("ij,ij->i", ns[i], ns[j])) < cos_pair
        i, j = i[ok][:batch_size], j[ok][:batch_size]
        if len(i) == 0:
            continue
        c, a, r, valid = cylinder_hypotheses(ps[i], ns[i], ps[j], ns[j])
        valid &= (r >= radius_min_m) & (r <= radius_max_m)
        if not valid.any():
            continue
        c, a, r = c[valid], a[valid], r[valid]
        score = _score(ps, ns, c, a, r, distance_m, cos_min)
        if rays is not None:
            # the best few re-scored without the points on their sides the sensor could not
            # see (all of them would add 4 % to a two-view parse, for the same cylinders)
            top = np.argsort(score)[-_RESCORED:]
            score = np.zeros_like(score)
            score[top] = _score(ps, ns, c[top], a[top], r[top], distance_m, cos_min, rays[sub])
        for k in np.argsort(score)[::-1][: 2 * keep]:
            if score[k] <= 0:
                break
            best = _ranked_with(best, ((c[k], a[k], float(r[k])), float(score[k])), keep)
        if best and best[0][1] > 0.6 * len(sub):  # a clear winner: more draws would not change it
            break
    return best


def extract_cylinders(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    radius_min_m: float,
    radius_max_m: float,
    distance_m: float,
    normal_angle_deg: float,
    min_inliers: int,
    min_arc_deg: float,
    max_cylinders: int,
    batches: int,
    batch_size: int,
    sample_size: int,
    pair_max_distance_m: float,
    max_gap_m: float,
    rng: np.random.Generator,
    rays: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    refine_points: int = 3000,
    min_length_m: float = 0.0,
    point_spacing_m: float = 0.0,
    low_noise: bool = False,
    trim_slice_m: float = 0.01,
    split_radius_m: float = 0.005,
    refit_shared: bool = True,
    narrow_arc_deg: float | None = None,
) -> list[CylinderFit]:
    """Take cylinders out of one cluster, best first, until none is good enough.

    Args:
        points, normals: (N, 3) the cluster's points and unit normals.
        radius_min_m, radius_max_m: accepted radii.
        distance_m: inlier distance to the surface.
        normal_angle_deg: inlier normals within this angle of the radial direction.
        min_inliers: a cylinder needs at least this many points.
        min_arc_deg: ... and must cover at least this much of its circle.
        narrow_arc_deg: ... or down to this much with more inliers (:func:`narrow_arc_factor`).
        max_cylinders: at most this many per cluster.
        batches, batch_size: RANSAC draws ``batches`` x ``batch_size`` hypotheses per cylinder.
        sample_size: hypotheses are scored on at most this many points.
        pair_max_distance_m: the two points of a hypothesis are at most this far apart.
        max_gap_m: inliers separated by a wider gap along the axis are not one cylinder.
        rng: randomness of the draws.
        rays: (N, 3) unit viewing directions (sensor to point), for the noise-aware refinement,
            and to leave out of a cylinder the points on its side their sensor could not see
            (``_BACK_FACING_BANDS``).
        weights: (N,) weight of each point in the refinement (the number of raw points a voxel
            centroid stands for, so that noise spread over several voxels is not over-counted).
        refine_points: the refinement uses at most this many points (a random subset).
        min_length_m: shorter pieces are not cylinders (their axis is ill-defined).
        point_spacing_m: distance between neighbouring points (the voxel edge): the arc check
            bridges gaps between inliers up to two of it.
        low_noise: the cloud's noise is small against ``distance_m``, so that its normals can
            be trusted near junctions: points near a found surface whose normal is more than 60
            degrees from its radial direction stay in the pool for the next cylinders (a
            branch's start), and once all are found, the points they took are shared out by
            best fit (:func:`_share_junctions`). On noisy clouds the former come back as
            spurious cylinders and the latter stretches cylinders over the wide inlier bands.
        trim_slice_m: ends of a fit whose slices of this length along the axis lie off its
            surface on average are cut off and the rest refitted (:func:`_consistent_extent`;
            0 = never); and a fit spanning two coaxial cylinders (a cup stacked on a can) is cut
            where its residuals step, when its sides' radii differ by more than ``split_radius_m``
            (pieces closer in radius are one pipe: :func:`merge_collinear` would join them).
        refit_shared: once a cluster's cylinders are found, refit each one whose points the
            others share on the points nearer its surface than theirs (:func:`_refit_shared`;
            noisy clouds: on a ``low_noise`` one :func:`_share_junctions` shares the points).
    """
    cos_min = np.cos(np.radians(normal_angle_deg))

    def refit(cand: np.ndarray, cap: int, c, a, r):
        return _refine_on(points, rays, weights, cand, cap, c, a, r, distance_m, rng)

    def stacked_window(idx, t_idx, out, c, a, r):
        """The larger side's window when the fit spans two coaxial cylinders whose radii differ
        by more than ``split_radius_m`` (:func:`_residual_step`); the other side stays in the
        pool for the next fit. Sides closer in radius are one pipe with a disturbance."""
        cut = _residual_step(t_idx, out, distance_m, trim_slice_m)
        if cut is None:
            return None
        below = t_idx < cut
        n_below = int(below.sum())
        if min(n_below, len(idx) - n_below) < min_inliers:
            return None
        r_below = refit(idx[below], refine_points, c, a, r)[2]
        r_above = refit(idx[~below], refine_points, c, a, r)[2]
        if abs(r_below - r_above) <= split_radius_m:
            return None
        return (float(t_idx.min()), cut) if 2 * n_below >= len(idx) else (cut, float(t_idx.max()))

    def trimmed(idx, t_idx, c, a, r, win):
        """Refit on the inliers inside the axial window ``win`` alone, then take the inliers inside it."""
        c, a, r = refit(idx[(t_idx >= win[0]) & (t_idx <= win[1])], refine_points, c, a, r)
        return c, a, r, _finish(points, normals, free, c, a, r, distance_m, cos_min, max_gap_m, window=win, rays=rays)

    def attempt(c, a, r):
        """One hypothesis refined, cut to its consistent extent and checked: ``(fit, None)`` when
        it stands, ``(None, its inliers)`` when it fails the checks, ``(None, None)`` when
        nothing is left of it."""
        # refine on a band wider than the inlier band (robust loss), then select the inliers
        for band, cap in ((2.0, refine_points // 2), (1.5, refine_points)):
            ray = None if rays is None else rays[free]
            mask, _, _, _ = _inliers(points[free], normals[free], c, a, r, band * distance_m, cos_min, ray)
            cand = free[mask]
            if len(cand) < 6:
                break
            c, a, r = refit(cand, cap, c, a, r)
        fin = _finish(points, normals, free, c, a, r, distance_m, cos_min, max_gap_m, rays=rays)
        if fin is None:
            return None, None
        idx = fin[0]
        t_idx = (points[idx] - c) @ a
        # residuals signed outward (a ray residual is negative in front of the surface)
        if rays is not None:
            out = -_ray_residuals(points[idx], rays[idx], c, a, r)
        else:
            out = _radial_residuals(points[idx], c, a, r)
        if trim_slice_m > 0:
            win = _consistent_extent(t_idx, out, distance_m, trim_slice_m)
            if win is None:
                win = stacked_window(idx, t_idx, out, c, a, r)
            if win is not None:
                c, a, r, fin = trimmed(idx, t_idx, c, a, r, win)
            if fin is not None:
                t_fin, angle = _axial_and_angle(points[fin[0]], c, a)
                win = _full_arc_extent(t_fin, angle, trim_slice_m)
                if win is not None:
                    c, a, r, fin = trimmed(fin[0], t_fin, c, a, r, win)
            if fin is None:
                return None, None
        idx, center, length, lo, hi = fin
        arc = arc_coverage_deg(points[idx], center, a, _ARC_GAP_SPACINGS * point_spacing_m)
        ok = (
            arc_supported(points[idx], center, a, arc, min_inliers, min_arc_deg, narrow_arc_deg, distance_m)
            and radius_min_m <= r <= radius_max_m
            and length >= min_length_m
            and bend_ratio(points[idx], normals[idx], center, a, r, point_spacing_m) <= _MAX_BEND
        )
        return ((c, a, r, idx, center, length, lo, hi, arc), None) if ok else (None, idx)

    free = np.arange(len(points))
    taken = np.zeros(len(points), bool)  # points that accepted cylinders took out of the pool
    left_pool_at = np.full(len(points), np.inf)  # fit k never had the points with values below k
    fits: list[CylinderFit] = []
    failures = 0
    # a cluster that yields nothing at the first try is given up (clutter); one with cylinders
    # gets a few more tries for the rest. A try takes the best hypothesis that passes the checks
    # of the few best distinct ones: the best can fail where a good one is next (a cylinder laid
    # across the tops of two pipes side by side, 40 degrees of arc, took both tops with it: two
    # clean pipes gave no cylinder)
    while len(fits) < max_cylinders and len(free) >= min_inliers and failures < (3 if fits else 2):
        sub = free if len(free) <= sample_size else rng.choice(free, sample_size, replace=False)
        ranked = _best_hypotheses(
            points,
            normals,
            sub,
            rng,
            batches=batches,
            batch_size=batch_size,
            radius_min_m=radius_min_m,
            radius_max_m=radius_max_m,
            pair_max_distance_m=pair_max_distance_m,
            distance_m=distance_m,
            cos_min=cos_min,
            rays=rays,
            keep=_CANDIDATES,
        )
        # an MSAC score is about half the inlier count for noise filling the band
        ranked = [(m, score) for m, score in ranked if 2.0 * score * len(free) / len(sub) >= min_inliers]
        if not ranked:
            break
        found, refused = None, None
        for model, _ in ranked:
            found, rejected = attempt(*model)
            if found is not None:
                break
            refused = rejected if refused is None else refused
            if refused is None or len(refused) < _CANDIDATE_SUPPORT * min_inliers:
                break  # clutter fails with about a cylinder's least support: its next ones do too
        if found is None:
            failures += 1
            if refused is not None:  # never draw from the same points again
                left_pool_at[refused] = np.minimum(left_pool_at[refused], len(fits) - 0.5)
                free = np.setdiff1d(free, refused, assume_unique=True)
            continue
        c, a, r, idx, center, length, lo, hi, arc = found
        # points this surface explains (a wider band, any normal, within its extent) leave the pool
        # with it, so that its noisy fringe does not come back as a spurious cylinder
        v = points[free] - c
        t = v @ a
        radial = v - t[:, None] * a
        d = np.linalg.norm(radial, axis=1)
        explained = (np.abs(d - r) < 1.5 * distance_m) & (t >= lo - distance_m) & (t <= hi + distance_m)
        if low_noise:
            # ... except, where normals can be trusted, points whose normal is far from radial: where
            # a branch leaves its run, the branch's first centimetres lie inside the band, and
            # taking them leaves a short branch (4 cm on a 12 mm T) a stub too short to fit
            cos_radial = np.abs(np.einsum("ij,ij->i", normals[free], radial)) / np.maximum(d, 1e-12)
            explained &= cos_radial > _COS_TANGENT
        explained[np.searchsorted(free, idx)] = True
        res = _residuals(points[idx], None if rays is None else rays[idx], c, a, r)
        fits.append(
            CylinderFit(
                center=center,
                axis=a,
                radius_m=r,
                length_m=length,
                inliers=idx,
                arc_deg=arc,
                rms_m=float(np.sqrt(np.mean(res**2))),
            )
        )
        taken[free[explained]] = True
        left_pool_at[free[explained]] = len(fits) - 1
        free = free[~explained]
    if refit_shared and not low_noise and len(fits) > 1:
        fits = _refit_shared(
            points,
            normals,
            rays,
            weights,
            fits,
            distance_m,
            cos_min,
            max_gap_m,
            min_inliers=min_inliers,
            min_arc_deg=min_arc_deg,
            radius_min_m=radius_min_m,
            radius_max_m=radius_max_m,
            point_spacing_m=point_spacing_m,
        )
    if low_noise and len(fits) > 1:
        fits = _share_junctions(points, normals, np.flatnonzero(taken), fits, distance_m, cos_min, max_gap_m)
    return [replace(f, withheld=np.flatnonzero(left_pool_at < k)) for k, f in enumerate(fits)]


def _refit_shared(
    points,
    normals,
    rays,
    weights,
    fits,
    distance_m,
    cos_min,
    max_gap_m,
    *,
    min_inliers,
    min_arc_deg,
    radius_min_m,
    radius_max_m,
    point_spacing_m,
):
    """Each cylinder of a cluster refitted on the points that fit it better than any other.

    Cylinders are taken out in turn: the first of an elbow's arms or a cross's runs takes the
    points of the bend or the crossing inside its band, and the ones found after it are fitted
    on what is left, or pulled by the other's surface inside their band. Once all are known, each
    point goes to the surface nearest it (among those it is an inlier of, distance and normal,
    within their extents), each cylinder is refitted on its own points and keeps the refit when
    it still passes the checks. Those that lost and won (almost) nothing keep their fit.
    """
    owner, _ = _nearest_surface(points, normals, fits, 1.5 * distance_m, cos_min, extent_margin_m=distance_m)
    out = []
    for k, f in enumerate(fits):
        own = np.flatnonzero(owner == k)
        kept = int(np.count_nonzero(owner[f.inliers] == k))
        # points lost to the others and points won from them: with (almost) none the fit stands
        changed = (len(f.inliers) - kept) + (len(own) - kept)
        if len(own) < min_inliers or changed < _REFIT_CHANGE * len(f.inliers):
            out.append(f)
            continue
        ck, ak, rk = _refit_model(f, points, own, rays, weights, distance_m)
        fin = _finish(points, normals, own, ck, ak, rk, distance_m, cos_min, max_gap_m, rays=rays)
        if fin is None:
            out.append(f)
            continue
        idx, center, length, _, _ = fin
        arc = arc_coverage_deg(points[idx], center, ak, _ARC_GAP_SPACINGS * point_spacing_m)
        if len(idx) < min_inliers or arc < min_arc_deg or not radius_min_m <= rk <= radius_max_m:
            out.append(f)
            continue
        rres = _residuals(points[idx], None if rays is None else rays[idx], ck, ak, rk)
        rms = float(np.sqrt(np.mean(rres**2)))
        out.append(
            CylinderFit(center=center, axis=ak, radius_m=rk, length_m=length, inliers=idx, arc_deg=arc, rms_m=rms)
        )
    return out


def _nearest_surface(points, normals, fits, band_m, cos_min, extent_margin_m=None):
    """Each point's owner: the cylinder whose surface is nearest it among those it is an inlier of.

    An inlier lies within ``band_m`` of the surface, with its normal within the angle of
    ``cos_min`` of the radial direction, and (when ``extent_margin_m`` is given) within the
    cylinder's extent plus that margin. Returns ``(owner (N,), -1 for none; t (N, K) the points'
    coordinates along each axis from its centre)``.
    """
    c = np.array([f.center for f in fits])
    a = np.array([f.axis for f in fits])
    r = np.array([f.radius_m for f in fits])
    v = points[:, None, :] - c[None]  # (N, K, 3), K <= max_cylinders
    t = np.einsum("nkj,kj->nk", v, a)
    radial = v - t[..., None] * a[None]
    d = np.linalg.norm(radial, axis=2)
    res = np.abs(d - r)
    cos_radial = np.abs(np.einsum("nj,nkj->nk", normals, radial)) / np.maximum(d, 1e-12)
    ok = (res < band_m) & (cos_radial > cos_min)
    if extent_margin_m is not None:
        ok &= np.abs(t) <= np.array([0.5 * f.length_m for f in fits]) + extent_margin_m
    res = np.where(ok, res, np.inf)
    owner = np.argmin(res, axis=1)
    owner[~np.isfinite(res[np.arange(len(points)), owner])] = -1
    return owner, t


def _share_junctions(points, normals, taken, fits, distance_m, cos_min, max_gap_m):
    """Inliers and extents of a cluster's cylinders, with each point going to the surface nearest it.

    Cylinders are taken out in turn, and each takes the points its surface explains with it, a
    band wider than its inliers: where a branch meets its run, the band swallows the branch's
    first centimetres (r + 1.5 band along its sides), so that the branch, measured on what was
    left, came out 2-3 cm short of its length. Once every cylinder is known, each point that
    some cylinder took (``taken``, indices) and that is an inlier of one or more of them
    (distance and normal) goes to the one it fits best, and each cylinder's extent is that of its
    points (one contiguous run along its axis, without sparse ends: :func:`_dense_extent`).
    Points no cylinder took stay out: on a noisy cloud they would stretch a cylinder along
    whatever surface its band grazes.
    """
    owner, t = _nearest_surface(points[taken], normals[taken], fits, distance_m, cos_min)
    a = np.array([f.axis for f in fits])
    out = []
    for k, f in enumerate(fits):
        sel = np.flatnonzero(owner == k)
        if len(sel) < len(f.inliers) // 2:  # the others took most of it: keep it as it was found
            out.append(f)
            continue
        sel = sel[_largest_run(t[sel, k], max_gap_m)]
        sel = sel[_dense_extent(t[sel, k], f.radius_m)]
        lo, hi = float(t[sel, k].min()), float(t[sel, k].max())
        out.append(replace(f, center=f.center + a[k] * 0.5 * (lo + hi), length_m=hi - lo, inliers=taken[sel]))
    return out


def _moved(f: CylinderFit, points: np.ndarray, idx: np.ndarray, c, a, r) -> CylinderFit:
    """``f`` refitted to the model (c, a, r) on the inliers ``idx``, centred on their extent along ``a``."""
    t = (points[idx] - c) @ a
    lo, hi = float(t.min()), float(t.max())
    return replace(f, center=c + a * 0.5 * (lo + hi), axis=a, radius_m=r, length_m=hi - lo, inliers=idx)


def _past_mitre(p: np.ndarray, f: CylinderFit, g: CylinderFit, band_m: float) -> np.ndarray:
    """Which of the points ``p`` are evidence for ``f``'s junction partner ``g``, not ``f``: inside
    ``g``'s volume (its radius and ``band_m`` of its axis, within its extent and up to its radius
    past the junction: a part fitted short of the bend still closes it), on its side of the mitre
    planes (from the junction, farther along ``g``'s axis than along ``f``'s)."""
    _, tj, o = _junction(f, g)
    lo = min(-0.5 * g.length_m, tj - g.radius_m) - band_m
    hi = max(0.5 * g.length_m, tj + g.radius_m) + band_m
    t = (p - g.center) @ g.axis
    d = point_line_distance(p, g.center, g.axis)
    beyond = np.abs((p - o) @ f.axis) < np.abs((p - o) @ g.axis)
    return (d < g.radius_m + band_m) & (t >= lo) & (t <= hi) & beyond


def _partners(pairs: list[tuple[int, int]]) -> dict[int, list[int]]:
    """Each cylinder's junction partners (indices), from the index pairs of cylinders that meet."""
    partners: dict[int, list[int]] = {}
    for i, j in pairs:
        partners.setdefault(i, []).append(j)
        partners.setdefault(j, []).append(i)
    return partners


def _past_partners(p: np.ndarray, f: CylinderFit, partners: list[CylinderFit], band_m: float) -> np.ndarray:
    """Which of the points ``p`` lie past the mitre planes of any of ``f``'s junction ``partners``."""
    past = np.zeros(len(p), bool)
    for g in partners:
        past |= _past_mitre(p, f, g, band_m)
    return past


def refit_at_junctions(
    fits: list[CylinderFit],
    points: np.ndarray,
    pairs: list[tuple[int, int]],
    *,
    band_m: float,
    loss_scale_m: float,
    min_inliers: int,
    radius_min_m: float,
    radius_max_m: float,
    rays: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    normals: np.ndarray | None = None,
    cos_min: float = 0.0,
    same_size_m: float = 0.005,
) -> list[CylinderFit]:
    """Each cylinder of a junction refitted without its partner's points (inside the partner's
    volume, past the mitre planes).

    At an elbow's bend or a T's or cross's crossing the other part's surface (its wall emerging from
    this one, the end cap closing the bend, tangent to this wall along a line) passes both the
    inlier band and the normal check of this cylinder for a centimetre or two, and being at one end
    tilts the axis toward the other part (measured on the bench's elbows: 1-3 degrees, 0.3 on the
    true surface alone). Once both parts are found, a point within the partner's radius plus
    ``band_m`` (the inlier band: its surface with the noise) of its axis, inside its extent (and up
    to its radius beyond the junction), and on the partner's side of the mitre planes, is no
    evidence for this one. Two cylinders of one radius whose axes meet intersect in the two planes
    that bisect their axes (Steinmetz): past them this one's wall is inside the partner, hidden, and
    the partner's outside; short of them this one's wall is its own, inside the partner's band or
    not. (Leaving out the whole band instead took that wall too: ``bench perception``'s elbow arms'
    axis p90 0.69 / 1.54 / 1.44 / 2.58 degrees at 0.1 / 0.16 / 0.19 / 0.3 px, with the planes 0.36 /
    0.69 / 0.95 / 1.86; 0.01 -> 0.09 noise-free. A T's run seen on both flanks loses its wall across
    from the branch too, where the branch's reach behind the junction takes it: refits that stay
    within 0.2 degree.) Each part is refitted without those points, and the refit is kept only when
    they lie significantly outside its refitted surface, in front of it as the camera sees it: the
    partner's wall does, this one's own wall does not, and then the points left out were evidence,
    not contamination. The refit starts from the current fit, and keeps the inliers and the
    acceptance that the extraction gave (but at an elbow, whose arms trade the points left out);
    it is kept when at least ``min_inliers`` points remain outside and its radius stays in range.

    Args:
        fits: accepted cylinders; inliers index ``points``.
        pairs: index pairs of cylinders that meet (axes crossing within both extents).
        rays, weights: per point, as in :func:`extract_cylinders`.
        normals, cos_min: the points' unit normals and the inlier normal check; with them, at an
            elbow the points left out of one arm go to the other (:func:`_hand_over_at_elbows`),
            whose arms are of one size: radii within ``same_size_m``.

    Returns:
        The fits, those with a partner refitted (center the middle of the inliers' extent).
    """
    partners = _partners(pairs)
    out = list(fits)
    lost: dict[int, np.ndarray] = {}
    for i, js in partners.items():
        f = fits[i]
        p = points[f.inliers]
        inside = _past_partners(p, f, [fits[j] for j in js], band_m)
        keep = f.inliers[~inside]
        if len(keep) < min_inliers or not inside.any():
            continue
        c, a, r = _refit_model(f, points, keep, rays, weights, loss_scale_m)
        if not radius_min_m <= r <= radius_max_m:
            continue
        res = _residuals(p, None if rays is None else rays[f.inliers], c, a, r)
        # the points inside may be the partner's (an arm leaning into the bend, a run holding a
        # branch's base) or this one's own wall (an arm or a branch fitted on its own wall, whose
        # base a cut would only take off: measured 0.1-0.3 -> 1.1-1.5 degrees on short arms; a
        # fat elbow's arm, fitted right through the bend, of which the partner's volume holds
        # more than half: 0.5 -> 2.9 degrees at 0.3 px). They are the partner's when they lie
        # outside the refitted surface, in front of it as the camera sees them (its own wall
        # would be hidden behind its front), by a standard error of their mean (measured on the
        # bench's elbows at 0.19 px: the refits whose left-out points lay 1-3 errors outside were
        # all nearer the true axis, 1.2-2.0 -> 0.2-1.4 degrees; those with the points inside, a
        # fat elbow's own wall, mostly farther)
        outward = -res if rays is not None else res
        se = np.std(outward[~inside]) / np.sqrt(inside.sum())
        if outward[inside].mean() <= _PARTNER_SE * se:
            continue
        lost[i] = f.inliers[inside]
        out[i] = replace(_moved(f, points, f.inliers, c, a, r), rms_m=float(np.sqrt(np.mean(res**2))))
    if normals is None or not lost:
        return out
    return _hand_over_at_elbows(
        out, lost, partners, points, normals=normals, rays=rays, weights=weights, band_m=band_m, cos_min=cos_min,
        loss_scale_m=loss_scale_m, min_inliers=min_inliers, radius_min_m=radius_min_m, radius_max_m=radius_max_m,
        same_size_m=same_size_m,
    )  # fmt: skip


def _hand_over_at_elbows(
    fits, lost, partners, points, *, normals, rays, weights, band_m, cos_min, loss_scale_m, min_inliers,
    radius_min_m, radius_max_m, same_size_m,
) -> list[CylinderFit]:  # fmt: skip
    """At an elbow, the points one arm's junction refit left out (``lost``, per fit) go to the other.

    The arm found first is often fitted through the corner and takes the other arm's wall there;
    the other, fitted on what was left, stops short of the corner and its axis, on a shorter
    stretch, is off by degrees under noise (measured at 0.3 px: arms fitted on 54-72 mm of
    94-114 mm at 1.6-2.6 degrees, their partner holding 100-300 of their points). The points
    past the mitre planes that :func:`refit_at_junctions` left out of one arm are the other's:
    it takes those that pass its inlier checks and is refitted with them, and neither keeps
    the points left out of it. Only between two arms of one size (radii within ``same_size_m``)
    whose inliers both end at the junction (none reaching past it by more than the other's
    radius and the band): a T's or a cross's run goes on through it, and what its refit left out
    there is its own wall across from the branch (handed over, the bench's T branches, 110 mm,
    fitted 88-97 mm long came out 126-149).
    """
    none = np.zeros(0, np.int64)
    gains, givers = {}, set()
    for i, js in partners.items():
        f = fits[i]
        arms = [j for j in js if j in lost and _elbow(f, fits[j], points, band_m, same_size_m)]
        givers.update(arms)
        if not arms:
            continue
        pool = np.unique(np.concatenate([lost[j] for j in arms]))
        ray = None if rays is None else rays[pool]
        ok, _, _, _ = _inliers(points[pool], normals[pool], f.center, f.axis, f.radius_m, band_m, cos_min, ray)
        gains[i] = pool[ok]
    out = list(fits)
    for k in set(gains) | givers:
        f, gain = fits[k], gains.get(k, none)
        idx = np.union1d(np.setdiff1d(f.inliers, lost.get(k, none)), gain)
        if len(idx) < min_inliers:
            continue
        c, a, r = f.center, f.axis, f.radius_m
        if len(gain):
            c, a, r = _refit_model(f, points, idx, rays, weights, loss_scale_m)
            if not radius_min_m <= r <= radius_max_m:
                continue
        out[k] = _moved(f, points, idx, c, a, r)
    return out


def _elbow(f: CylinderFit, g: CylinderFit, points, band_m: float, same_size_m: float) -> bool:
    """Whether two cylinders whose axes meet are an elbow's arms: of one size, at a right angle
    (within ``_ELBOW_ANGLE_TOL_DEG``), and the inliers of neither reaching past the junction by more
    than the other's radius and ``band_m``.

    The angle keeps apart two pipes of one size that merely point at one place: at 0.3 px (``bench
    perception``, seeds 0 and 1) two such pipes of different objects, 74 degrees apart, counted as an
    elbow, and one was handed the other's wall: 168 mm long where it is 102, 1.55 degrees off
    (1.31 without it). Of the 60 hand-overs on those 50 scenes, 52 were between arms 85-90 degrees
    apart, 5 at 80-85 and 3 at 74-76. A 45-degree elbow's arms are not handed over either (the
    pipe models have none).
    """
    if abs(f.radius_m - g.radius_m) > same_size_m or abs(f.axis @ g.axis) > _ELBOW_MAX_COS:
        return False
    o = _junction(f, g)[2]
    for h, other in ((f, g), (g, f)):
        t = (points[h.inliers] - o) @ h.axis
        reach = other.radius_m + band_m
        if t.min() < -reach and t.max() > reach:
            return False
    return True


def claim_free_points(
    fits: list[CylinderFit],
    points: np.ndarray,
    normals: np.ndarray,
    candidates: list[np.ndarray],
    pairs: list[tuple[int, int]],
    *,
    band_m: float,
    cos_min: float,
    loss_scale_m: float,
    radius_min_m: float,
    radius_max_m: float,
    rays: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    min_gain: int = 10,
    surface_share: float | None = None,
    neighbour_radius_m: float = 0.0,
) -> list[CylinderFit]:
    """Each cylinder takes the points of its own surface that nobody holds, and is refitted.

    The extraction takes out of the pool, with each cylinder it accepts, every point its surface
    explains (a wider band, any normal), so that its noisy fringe does not come back as a spurious
    cylinder; what of that belonged to another part stays nobody's. Under noise the band is wide
    (14-22 mm at 0.3 px) and the arm of an elbow found second, or a cross's run, loses its wall
    near the first one's there for good (``bench perception`` at 0.3 px, an elbow arm of 1514
    voxels: 386 of them nobody's, its axis 2.3 degrees off, 0.5 fitted on all of its own, 0.6 once
    it took them). Once every cylinder and junction is known, each takes, of ``candidates[i]``
    (points nobody holds, of its clusters), those inside its extent that pass its inlier checks
    (band, normal, facing the sensor) and do not lie past a junction partner's mitre planes
    (:func:`_past_mitre`); a point two want goes to the surface nearer it. With ``surface_share``,
    a point whose normal fails the check passes it when that share of its neighbours (within
    ``neighbour_radius_m``, the normals' radius: the neighbourhood its normal came from) lies
    within the band of the surface (:func:`_surface_share`). Under noise a normal is a plane fit
    to a patch as wide as a thin pipe: at 0.3 px the true voxels the fits above 1 degree lacked
    were mostly of their camera-facing tops, their normals 30-80 degrees off radial; of the free
    points in their bands that the normal check refused, 79 % of the part's own and 13 % of the
    rest had 80 % of their neighbours on the surface. A cylinder that gains
    ``min_gain`` points or more is refitted, as :func:`refit_at_junctions` does, on its points but
    those past its partners' mitre planes, and keeps the refit when its radius stays in range and
    its axis turned by 2 degrees at most (``_SMALL_CHANGE_MIN_COS``).

    Returns:
        The fits, those that gained refitted (center the middle of the inliers' extent).
    """
    if surface_share is not None and neighbour_radius_m <= 0:
        raise ValueError(f"neighbour_radius_m must be > 0 with surface_share, got {neighbour_radius_m}")
    partners = _partners(pairs)

    def past_partners(i: int, idx: np.ndarray) -> np.ndarray:
        return _past_partners(points[idx], fits[i], [fits[j] for j in partners.get(i, [])], band_m)

    none = np.zeros(0, np.int64)
    wants, residual, wanter = [none], [np.zeros(0)], [none]  # per cylinder: the points it wants
    for i, (f, cand) in enumerate(zip(fits, candidates, strict=True)):
        if len(cand) == 0:
            continue
        ray = None if rays is None else rays[cand]
        ok, t, radial, d = _inliers(points[cand], normals[cand], f.center, f.axis, f.radius_m, band_m, -1.0, ray)
        u = (points[f.inliers] - f.center) @ f.axis
        ok &= (t >= u.min()) & (t <= u.max())
        ok[ok] = ~past_partners(i, cand[ok])
        refused = ok & (np.abs(np.einsum("ij,ij->i", normals[cand], radial)) <= cos_min * np.maximum(d, 1e-12))
        if surface_share is not None and refused.any():
            share = _surface_share(points, rays, cand[refused], f, band_m, neighbour_radius_m)
            refused[refused] = share < surface_share
        ok &= ~refused
        wants.append(cand[ok])
        residual.append(np.abs(d[ok] - f.radius_m))
        wanter.append(np.full(ok.sum(), i))
    wants, residual, wanter = map(np.concatenate, (wants, residual, wanter))
    if len(wants) == 0:
        return list(fits)
    order = np.lexsort((residual, wants))  # by point, the nearest surface first
    first = np.r_[True, np.diff(wants[order]) != 0]
    wants, wanter = wants[order][first], wanter[order][first]
    out = list(fits)
    for i in np.unique(wanter).tolist():
        gain = wants[wanter == i]
        if len(gain) < min_gain:
            continue
        f = fits[i]
        idx = np.union1d(f.inliers, gain)
        c, a, r = _refit_model(f, points, idx[~past_partners(i, idx)], rays, weights, loss_scale_m)
        if _small_change(f, a, r, radius_min_m, radius_max_m):
            out[i] = _moved(f, points, idx, c, a, r)
    return out


def _surface_share(points, rays, idx, f: CylinderFit, band_m: float, radius_m: float) -> np.ndarray:
    """For each point ``idx``, the share of ``points`` within ``radius_m`` of it that lie within
    ``band_m`` of ``f``'s surface."""
    from scipy.spatial import cKDTree

    q = points[idx]
    lo, hi = q.min(axis=0) - radius_m, q.max(axis=0) + radius_m
    x, y, z = points.T  # per coordinate: 7x faster than comparing the (N, 3) rows
    near = np.flatnonzero((x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2]))
    res = _residuals(points[near], None if rays is None else rays[near], f.center, f.axis, f.radius_m)
    on = near[np.abs(res) < band_m]
    count = cKDTree(points[near]).query_ball_point(q, radius_m, return_length=True)  # each counts itself
    return cKDTree(points[on]).query_ball_point(q, radius_m, return_length=True) / count


def drop_ends_on_planes(
    fits: list[CylinderFit],
    points: np.ndarray,
    planes: Sequence[Plane],
    *,
    band_m: float,
    spacing_m: float,
    loss_scale_m: float,
    radius_min_m: float,
    radius_max_m: float,
    rays: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    min_points: int = 5,
) -> list[CylinderFit]:
    """Each cylinder without its inliers on a plane past the ends of the rest, refitted.

    A pipe lying on the floor touches it along a line, and past the pipe's open end the floor
    along that line lies inside the band of the cylinder's extended surface: under noise a fit
    runs on over those voxels, and a few centimetres of them tilt it (``bench perception`` at 0.3
    px: elbows' arms 1.36 and 1.38 degrees off with 5 and 11 such voxels past their ends, 0.77
    and 0.97 without). An inlier goes when it lies within ``band_m`` of one of ``planes`` (with
    ``distance(points)``) and beyond the extent of the inliers on none by more than ``spacing_m``:
    a pipe's lower flank inside its extent stays (every inlier nearer a plane than the cylinder
    dropped, the flanks of pipes lying on the floor went too: axis p90 at 0.3 px 1.39 -> 1.50 on
    ``--seed 1``). A fit that loses ``min_points`` or more is refitted, and kept when its radius
    stays in range and its axis turned by 2 degrees at most (an arm whose end lay on its
    partner's lower flank turned 4.5 degrees, 1.7 -> 3.1 from the truth). The extent is all of
    the other inliers': without their sparse ends (:func:`_dense_extent`), a pipe's flank on the
    floor went at its ends too (0.19 px: axis p90 0.47 -> 0.51, a cross's run 0.47 -> 1.39).

    Returns:
        The fits, those that lost points refitted (center the middle of the inliers' extent).
    """
    if not planes:
        return list(fits)
    out = list(fits)
    for i, f in enumerate(fits):
        p = points[f.inliers]
        on_plane = np.any([np.abs(q.distance(p)) < band_m for q in planes], axis=0)
        if on_plane.all() or not on_plane.any():
            continue
        t = (p - f.center) @ f.axis
        lo, hi = t[~on_plane].min() - spacing_m, t[~on_plane].max() + spacing_m
        past = on_plane & ((t < lo) | (t > hi))
        if np.count_nonzero(past) < min_points:
            continue
        keep = f.inliers[~past]
        c, a, r = _refit_model(f, points, keep, rays, weights, loss_scale_m)
        if _small_change(f, a, r, radius_min_m, radius_max_m):
            out[i] = _moved(f, points, keep, c, a, r)
    return out


def extend_along_axes(
    fits: list[CylinderFit],
    points: np.ndarray,
    normals: np.ndarray,
    free: np.ndarray,
    *,
    band_m: float,
    cos_min: float,
    reach_m: float,
    max_gap_m: float,
    min_inliers: int,
    min_arc_deg: float,
    loss_scale_m: float,
    rays: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    spacing_m: float = 0.0,
    radius_tol_m: float = math.inf,
) -> tuple[list[CylinderFit], list[np.ndarray]]:
    """Each cylinder extended over the rest of its pipe beyond an end: free points on its surface.

    An occluder (the other run of a cross, a pipe lying across) cuts a pipe in two, and the piece
    beyond it may be too small or too cluttered for a cylinder of its own: then the fit keeps
    half the pipe and its axis, fitted on a short stretch, is off by degrees under noise (measured
    on ``bench perception``'s crosses at 0.3 px: runs fitted on 55-115 mm of 145-220 mm at 1.1-3.9
    degrees, their true surface alone giving 0.02-0.5). A piece counts when, within ``reach_m``
    past an end and beyond a gap in the surface (wider than two point spacings, the farthest
    neighbouring voxel centroids lie apart), at least ``min_inliers`` of the ``free`` points
    (indices into ``points``: no cylinder's) pass the inlier checks of the cylinder (distance,
    normal, facing the sensor) in one run along its axis (no gap over ``max_gap_m``) covering
    ``min_arc_deg`` of its circle. Where the surface goes on without a gap, the extraction had
    the points and left them, except those it never had (the fit's ``withheld``: an earlier
    fit's band took them out of the pool); of these, the run from the end that lies on no other
    cylinder's surface is a piece (measured at 0.3 px, ``--seed 0`` and ``--seed 1``: a cross's
    run on 75 of 168 mm at 1.84 degrees took the rest and came within 0.32; without the
    ``withheld`` condition a T's branch ran 80 mm on past its end, without the other surfaces'
    an elbow's arm ran on over its partner's wall, 0.6 -> 3.4 degrees); the cylinder refitted
    with it explains it as well as its own points (the piece's
    mean residual within 0.2 of the band: a coaxial surface of another radius is not the same
    pipe); and the sensor did not see through the gap: a pipe cannot go on where the points
    behind its surface were seen (another pipe lying in line beyond an empty gap; measured at
    0.19 and 0.3 px on 100 scene-levels: of the rays meeting the gap's surface, 83-98 % passed
    behind it on the three pieces of other pipes, 0-1 % on the 43 pieces of the same pipe).
    Without ``rays`` nothing is extended.

    Returns:
        The fits, extended where a piece was found, and for each the points it took (indices).
    """
    out, taken = list(fits), [np.zeros(0, np.int64) for _ in fits]
    if rays is None:
        return out, taken

    spacing = _ARC_GAP_SPACINGS * spacing_m

    def pieces(c, a, r, own, free, withheld, others):
        """The free points past the ends of ``own`` (along the axis ``a``) that make a piece."""
        t_own = (points[own] - c) @ a
        ok, t, _, _ = _inliers(points[free], normals[free], c, a, r, band_m, cos_min, rays[free])
        found, near = [], None  # near: where every point's ray meets this surface, for both ends
        for side, end in ((1.0, t_own.max()), (-1.0, t_own.min())):
            past = side * (t - end)
            sel = np.flatnonzero(ok & (past > 0) & (past <= reach_m))
            if len(sel) < min_inliers:
                continue
            run = sel[_largest_run(t[sel], max_gap_m)]
            gap = float(past[run].min())
            if gap < spacing:  # no gap in the surface: only what the extraction never had
                sel = sel[np.isin(free[sel], withheld)]
                if others and len(sel):
                    on_other = _nearest_surface(points[free[sel]], normals[free[sel]], others, band_m, -1.0, band_m)[0]
                    sel = sel[on_other < 0]
                if not len(sel):
                    continue
                run = sel[_largest_run(past[sel], max_gap_m, lowest=True)]
            sel = run
            if len(sel) < min_inliers or arc_coverage_deg(points[free[sel]], c, a, spacing) < min_arc_deg:
                continue
            if near is None:
                s, hit = _near_surface(points, rays, c, a, r)
                near = (s, hit, (points + s[:, None] * rays - c) @ a)
            if _seen_through(*near, side, end, gap, band_m) <= _SEEN_THROUGH:
                found.append(free[sel])
        return np.concatenate(found) if found else None

    free = np.asarray(free, np.int64)
    for i in sorted(range(len(fits)), key=lambda k: -len(fits[k].inliers)):
        f = out[i]
        g, piece = f, None
        others = [h for k, h in enumerate(out) if k != i]
        # twice: the first refit brings a fit a degree or two off onto the far piece's edges
        for _ in range(2):
            more = pieces(g.center, g.axis, g.radius_m, f.inliers, free, f.withheld, others)
            if more is None:
                break
            piece = more
            g = _make_fit(
                points,
                rays,
                weights,
                np.union1d(f.inliers, piece),
                g.center,
                g.axis,
                g.radius_m,
                loss_scale_m,
                spacing_m,
            )
        # pieces of one pipe are of one size: a refit that changes the radius by more took in
        # another surface (at 0.3 px a 16 mm fit along the floor's edge came out 78 mm and 0.6 m long)
        if piece is None or abs(g.radius_m - f.radius_m) > radius_tol_m:
            continue
        offset = float(np.mean(_ray_residuals(points[piece], rays[piece], g.center, g.axis, g.radius_m)))
        if abs(offset) > 0.2 * band_m:
            continue
        out[i], taken[i] = g, piece
        free = np.setdiff1d(free, piece, assume_unique=True)
    return out, taken


def _seen_through(s, hit, t, side: float, end: float, gap_m: float, band_m: float) -> float:
    """Share of the points whose rays meet a cylinder in the ``gap_m`` past the axial coordinate
    ``end`` on ``side`` (+1: along its axis) that lie more than ``band_m`` behind it. ``s, hit``
    as :func:`_near_surface` gives them, ``t`` the axial coordinates where the rays meet it."""
    u = side * (t - end)
    in_gap = hit & (u > 0.0) & (u < gap_m)
    return float(np.count_nonzero(in_gap & (s < -band_m))) / max(np.count_nonzero(in_gap), 1)


def merge_collinear(
    fits: list[CylinderFit],
    points: np.ndarray,
    *,
    angle_deg: float,
    radius_tol_m: float,
    offset_m: float,
    max_gap_m: float,
    loss_scale_m: float,
    rays: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    point_spacing_m: float = 0.0,
) -> tuple[list[CylinderFit], list[list[int]]]:
    """Merge cylinders that are pieces of one (same radius, parallel, collinear, small gap between them).

    Occlusion splits a pipe into pieces (in one cluster or in several); this joins them back and
    refits the union of their inliers.

    Returns:
        The merged cylinders and, for each, the indices of the input fits it was made of.
    """
    groups = [[k] for k in range(len(fits))]
    current = list(fits)
    merged_any = True
    while merged_any:
        merged_any = False
        for i in range(len(current)):
            for j in range(i + 1, len(current)):
                if _collinear(current[i], current[j], angle_deg, radius_tol_m, offset_m, max_gap_m):
                    current[i] = _refit(current[i], current[j], points, loss_scale_m, rays, weights, point_spacing_m)
                    groups[i] = groups[i] + groups[j]
                    del current[j], groups[j]
                    merged_any = True
                    break
            if merged_any:
                break
    return current, groups


def _collinear(f, g, angle_deg, radius_tol_m, offset_m, max_gap_m) -> bool:
    if abs(f.radius_m - g.radius_m) > radius_tol_m:
        return False
    if abs(f.axis @ g.axis) < np.cos(np.radians(angle_deg)):
        return False
    if point_line_distance(g.center[None], f.center, f.axis)[0] > offset_m:
        return False
    if point_line_distance(f.center[None], g.center, g.axis)[0] > offset_m:
        return False
    gap = abs((g.center - f.center) @ f.axis) - 0.5 * (f.length_m + g.length_m)
    return gap <= max_gap_m


def _refit(f, g, points, loss_scale_m, rays, weights, spacing_m) -> CylinderFit:
    idx = np.union1d(f.inliers, g.inliers)
    w = len(f.inliers) / (len(f.inliers) + len(g.inliers))
    ga = g.axis if g.axis @ f.axis > 0 else -g.axis
    a = w * f.axis + (1 - w) * ga
    a /= np.linalg.norm(a)
    fit = _make_fit(
        points,
        rays,
        weights,
        idx,
        w * f.center + (1 - w) * g.center,
        a,
        w * f.radius_m + (1 - w) * g.radius_m,
        loss_scale_m,
        spacing_m,
    )
    return replace(fit, withheld=np.union1d(f.withheld, g.withheld))
