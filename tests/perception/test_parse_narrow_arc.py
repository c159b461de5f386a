"""Cylinders seen along a narrow strip of their circle: accepted with more inliers, not on a flat strip."""

from dataclasses import replace

import numpy as np
import pytest

from perception.cylinders import (
    CylinderFit,
    arc_coverage_deg,
    arc_supported,
    narrow_arc_factor,
    narrow_duplicates,
    perpendicular_basis,
    point_line_distance,
)

AXIS = np.array([0.2, 1.0, 0.1]) / np.linalg.norm([0.2, 1.0, 0.1])


def _strip(radius, arc_deg, length, n, sigma, rng):
    """``n`` points on ``arc_deg`` of a cylinder about AXIS through the origin, radial noise ``sigma``."""
    e1, e2 = perpendicular_basis(AXIS)
    phi = np.radians(rng.uniform(-arc_deg / 2, arc_deg / 2, n))
    t = rng.uniform(-length / 2, length / 2, n)
    rho = radius + rng.normal(0, sigma, n)
    return (rho * np.cos(phi))[:, None] * e1 + (rho * np.sin(phi))[:, None] * e2 + t[:, None] * AXIS


def test_factor_is_one_from_min_arc_and_grows_as_arc_to_minus_four_below():
    assert narrow_arc_factor(90, 90, 60) == 1.0
    assert narrow_arc_factor(200, 90, 60) == 1.0
    assert narrow_arc_factor(70, 90, 60) == pytest.approx((90 / 70) ** 4, rel=1e-12)
    assert narrow_arc_factor(50, 90, 60) == float("inf")
    assert narrow_arc_factor(80, 90, None) == float("inf")


@pytest.mark.parametrize("seed", range(5))
def test_occluded_pipe_strip_of_70_degrees_is_supported(seed):
    # an occluded 27 mm pipe seen along 70 degrees at 0.19 px: what the bench measured for real
    # pipes lost to the 90 degree arc minimum (270-520 voxel inliers; 2.2 mm RMS on one of them)
    rng = np.random.default_rng(seed)
    p = _strip(0.027, 70.0, 0.14, 520, 0.002, rng)
    center = np.zeros(3)
    arc = arc_coverage_deg(p, center, AXIS, 0.008)
    assert 60 <= arc < 90
    band = 0.0105  # 2.5 deviations of the raw points' noise there
    assert arc_supported(p, center, AXIS, arc, 150, 90, 60, band)
    assert not arc_supported(p, center, AXIS, arc, 150, 90, None, band)  # the old rule refused it
    # with fewer points than the narrow arc's factor asks for, it is refused
    assert not arc_supported(p[:200], center, AXIS, arc, 150, 90, 60, band)
    # ... and so is a model the points stray from by more than half the band
    assert not arc_supported(p, center, AXIS, arc, 150, 90, 60, 0.003)


@pytest.mark.parametrize("seed", range(5))
def test_flat_strip_under_a_large_cylinder_is_refused(seed):
    # a 6 cm wide, 50 cm long border of a table at 0.3 px of noise (~7 mm) that a 55 mm cylinder
    # covers along 80 degrees within its inlier band: what came back as false cylinders
    rng = np.random.default_rng(seed)
    r, half = 0.055, np.radians(34.0)
    e1, e2 = perpendicular_basis(AXIS)
    n = 1500
    x = rng.uniform(-r * np.sin(half), r * np.sin(half), n)
    t = rng.uniform(-0.25, 0.25, n)
    h = rng.normal(0, 0.007, n)
    sagitta = r * (1 - np.cos(half))
    center = -(r - sagitta / 2) * e1  # the cylinder straddles the strip: the best one of that radius
    p = h[:, None] * e1 + x[:, None] * e2 + t[:, None] * AXIS
    # as the bench's false ones covered (the noise scatters the measured arc by +-10 degrees)
    arc = 80.0
    band = 0.0175
    assert not arc_supported(p, center, AXIS, arc, 200, 90, 60, band)
    # the same strip curved like the cylinder is one
    d = np.sqrt(np.maximum(r**2 - x**2, 0)) - (r - sagitta / 2)
    curved = (h + d)[:, None] * e1 + x[:, None] * e2 + t[:, None] * AXIS
    assert arc_supported(curved, center, AXIS, arc, 200, 90, 60, band)


@pytest.mark.parametrize("seed", range(3))
def test_strip_shorter_than_its_radius_is_refused(seed):
    # the outer wall of a 30 mm elbow's bend: a 60 degree strip of a cylinder of the bend's 80 mm
    # radius, as long as the pipe's diameter; the same strip along a longer pipe is one
    rng = np.random.default_rng(seed)
    center = np.zeros(3)
    short = _strip(0.08, 60.0, 0.065, 600, 0.001, rng)
    assert not arc_supported(short, center, AXIS, 60.0, 100, 90, 60, 0.005)
    long = _strip(0.08, 60.0, 0.2, 600, 0.001, rng)
    assert arc_supported(long, center, AXIS, 60.0, 100, 90, 60, 0.005)


def _shifted(fit, offset):
    """The fit with its inliers' indices moved into a stacked cloud."""
    return replace(fit, inliers=fit.inliers + offset)


def _fit(points, center, radius, arc_deg):
    return CylinderFit(
        center=np.asarray(center, float),
        axis=AXIS,
        radius_m=radius,
        length_m=0.1,
        inliers=np.arange(len(points)),
        arc_deg=arc_deg,
        rms_m=0.001,
    )


def test_narrow_piece_on_a_wider_fits_surface_is_a_duplicate():
    rng = np.random.default_rng(0)
    # a pipe's piece beyond an occluder, 20 cm along its axis, seen along 70 degrees and fitted
    # with its radius 5.4 mm too large and its axis 6 mm off (the bench's case at 0.16 px)
    piece = _strip(0.036, 70.0, 0.08, 300, 0.001, rng) + 0.2 * AXIS
    pipe = _strip(0.036, 180.0, 0.15, 900, 0.001, rng)
    pts = np.vstack([pipe, piece])
    e1, _ = perpendicular_basis(AXIS)
    wide = _fit(pts, np.zeros(3), 0.036, 190.0)
    narrow = _shifted(_fit(piece, 0.2 * AXIS - 0.006 * e1, 0.0414, 70.0), offset=len(pipe))
    assert narrow_duplicates([wide, narrow], pts, 90.0, 0.004) == [1]
    # a narrow strip of another pipe beside it is not
    other = _strip(0.036, 70.0, 0.08, 300, 0.001, rng) + 0.1 * e1
    pts2 = np.vstack([pipe, other])
    narrow2 = _shifted(_fit(other, 0.1 * e1, 0.036, 70.0), offset=len(pipe))
    assert narrow_duplicates([wide, narrow2], pts2, 90.0, 0.004) == []


def test_a_cylinder_bends_as_its_radius_and_one_over_thinner_pipes_faster():
    """Exact normals: points on a cylinder give a bend ratio of 1; the tops of 15 mm pipes side by
    side, taken as one 45 mm cylinder (its inliers among them), bend with the pipes: 3 = 45 / 15."""
    from perception.cylinders import bend_ratio

    e1, e2 = perpendicular_basis(AXIS)
    t, phi = np.meshgrid(np.arange(-0.1, 0.1, 0.004), np.radians(np.arange(-80, 80, 8)))
    radial = np.cos(phi.ravel())[:, None] * e1 + np.sin(phi.ravel())[:, None] * e2
    pts = 0.03 * radial + t.ravel()[:, None] * AXIS
    assert bend_ratio(pts, radial, np.zeros(3), AXIS, 0.03, 0.004) == pytest.approx(1.0, abs=1e-9)

    tops = [0.015 * radial + t.ravel()[:, None] * AXIS + x * e2 for x in (-0.03, 0.0, 0.03)]
    pts, normals = np.vstack(tops), np.vstack([radial] * 3)
    centre = -0.03 * e1  # a 45 mm cylinder on the middle one's top
    # its inliers: within 3 mm of it, normals within 30 degrees of its radial directions
    rel = np.cross(AXIS, np.cross(pts - centre, AXIS))
    dist = np.linalg.norm(rel, axis=1)
    near = (np.abs(dist - 0.045) < 0.003) & (np.einsum("ij,ij->i", normals, rel) > np.cos(np.radians(30)) * dist)
    assert near.sum() > 300
    assert bend_ratio(pts[near], normals[near], centre, AXIS, 0.045, 0.004) == pytest.approx(3.0, rel=0.05)


@pytest.mark.parametrize("seed", range(5))
def test_wall_a_small_cylinder_touches_within_its_band_is_flatter_than_it(seed):
    """A 28 mm cylinder whose 13 mm band (0.3 px) reaches a flat wall takes its points across
    more than 90 degrees of its circle: the arc check passes it, a plane explains them better."""
    from perception.cylinders import flatter_than_cylinder

    rng = np.random.default_rng(seed)
    e1, e2 = perpendicular_basis(AXIS)
    r, band, sigma = 0.028, 0.013, 0.005
    wall = (
        rng.normal(0, sigma, 4000)[:, None] * e1
        + rng.uniform(-0.06, 0.06, 4000)[:, None] * e2
        + rng.uniform(-0.15, 0.15, 4000)[:, None] * AXIS
    )
    center = -r * e1  # the cylinder's top touches the wall
    inside = np.abs(point_line_distance(wall, center, AXIS) - r) < band
    wall = wall[inside]
    assert arc_coverage_deg(wall, center, AXIS, 0.008) >= 90
    assert flatter_than_cylinder(wall, center, AXIS)


@pytest.mark.parametrize(
    ("radius", "arc_deg", "length"), [(0.015, 180.0, 0.1), (0.025, 120.0, 0.1), (0.04, 120.0, 0.04)]
)
def test_pipes_at_the_noise_of_0_3_px_are_not_flatter_than_their_cylinder(radius, arc_deg, length):
    """The thinnest pipe seen from above, the T's 25 mm seen along 120 degrees, and a short piece
    of a fat one, with 5 mm of radial noise (0.3 px at 1 m): the best plane leaves their sagitta
    (residual ratios 1.2-1.5, 1.2-1.4 and 2.0-2.3; a 20 mm pipe seen along 90 degrees only,
    0.89-0.98, is at the limit of what this noise tells from a plane)."""
    from perception.cylinders import flatter_than_cylinder

    for seed in range(5):
        rng = np.random.default_rng(seed)
        p = _strip(radius, arc_deg, length, 500, 0.005, rng)
        assert not flatter_than_cylinder(p, np.zeros(3), AXIS)
