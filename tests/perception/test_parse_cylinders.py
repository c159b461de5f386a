"""Cylinder sample consensus and refinement on synthetic views (radius, axis, arc, merging)."""

import numpy as np
import pytest
from parse_synth import camera_rays, view_cylinder

from perception.cylinders import (
    _radial_residuals,
    _ray_residuals,
    _residuals_and_jacobian,
    arc_coverage_deg,
    cylinder_hypotheses,
    extract_cylinders,
    merge_collinear,
    perpendicular_basis,
    refine_cylinder,
)
from perception.filters import estimate_normals, voxel_downsample

PARAMS = dict(
    radius_min_m=0.008,
    radius_max_m=0.1,
    normal_angle_deg=30,
    min_inliers=40,
    min_arc_deg=90,
    max_cylinders=4,
    batches=2,
    batch_size=256,
    sample_size=600,
    pair_max_distance_m=0.08,
    max_gap_m=0.025,
)


# cups and cans, larger than pipes (as the mOSD benchmark's parse configuration)
HOUSEHOLD = dict(PARAMS, radius_max_m=0.15, pair_max_distance_m=0.15)


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(abs(a @ b), 0, 1)))


def _prepare(points, viewpoint, voxel=0.004):
    vox, inv = voxel_downsample(points, voxel)
    u = points - viewpoint
    u /= np.linalg.norm(u, axis=1)[:, None]
    rays = np.stack([np.bincount(inv, weights=u[:, k]) for k in range(3)], axis=1)
    rays /= np.linalg.norm(rays, axis=1)[:, None]
    return vox, estimate_normals(vox, 0.012), rays, np.bincount(inv).astype(float)


def test_hypothesis_from_two_oriented_points_is_exact():
    rng = np.random.default_rng(0)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    c0, r = np.array([0.1, 0.2, 1.0]), 0.03
    e1 = np.cross(axis, [1, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    ang = rng.uniform(0, 2 * np.pi, (50, 2))
    t = rng.uniform(-0.1, 0.1, (50, 2))
    n1 = np.cos(ang[:, :1]) * e1 + np.sin(ang[:, :1]) * e2
    n2 = np.cos(ang[:, 1:]) * e1 + np.sin(ang[:, 1:]) * e2
    p1, p2 = c0 + r * n1 + t[:, :1] * axis, c0 + r * n2 + t[:, 1:] * axis
    c, a, rad, valid = cylinder_hypotheses(p1, n1, p2, n2)
    assert valid.all()
    np.testing.assert_allclose(rad, r, atol=1e-9)
    np.testing.assert_allclose(np.abs(a @ axis), 1.0, atol=1e-9)
    # the axis point lies on the true axis line
    d = c - c0
    np.testing.assert_allclose(np.linalg.norm(d - (d @ axis)[:, None] * axis, axis=1), 0, atol=1e-9)


@pytest.mark.parametrize("radius", [0.015, 0.03, 0.045])
def test_fit_at_1mm_noise_within_1mm_radius_and_half_degree(radius):
    rng = np.random.default_rng(1)
    axis = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])
    pts, vp = view_cylinder([0.0, 0.0, 0.9], axis, radius, 0.25, 0.001, rng)
    vox, normals, rays, w = _prepare(pts, vp)
    fits = extract_cylinders(
        vox, normals, distance_m=0.005, rng=np.random.default_rng(0), rays=rays, weights=w, **PARAMS
    )
    assert len(fits) == 1
    f = fits[0]
    assert abs(f.radius_m - radius) < 0.001
    assert _angle_deg(f.axis, axis) < 0.5
    assert abs(f.length_m - 0.25) < 0.01
    assert np.linalg.norm(f.center - [0.0, 0.0, 0.9]) < 0.005  # middle of the extent, on the axis


def test_the_perpendicular_basis_completes_any_axis_to_a_right_handed_frame():
    # random directions, lengths and the two helper cases (|x| below and above 0.9 of the unit axis)
    rng = np.random.default_rng(0)
    axes = [*rng.normal(size=(50, 3)) * rng.uniform(0.1, 10, (50, 1)), [3.0, 0, 0], [0.9, 0.43, 0.0], [0, 0, -2.0]]
    for axis in axes:
        a = np.asarray(axis) / np.linalg.norm(axis)
        e1, e2 = perpendicular_basis(np.asarray(axis))
        frame = np.array([e1, e2, a])
        np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("with_rays", [True, False])
def test_the_refinements_jacobian_is_the_derivative_of_its_residuals(with_rays):
    # the step's parameters: axis point moved along e1, e2; axis tilted toward e1, e2; radius
    rng = np.random.default_rng(4)
    c, a, r = np.array([0.1, 0.2, 0.9]), np.array([0.3, 0.2, 0.9]) / np.linalg.norm([0.3, 0.2, 0.9]), 0.03
    e1, e2 = perpendicular_basis(a)
    frame = np.array([e1, e2, a])
    pts = c + rng.normal(size=(300, 3)) * 0.03
    rays = pts - [0.5, 0.4, -0.3]
    rays /= np.linalg.norm(rays, axis=1)[:, None]
    if with_rays:
        w, v = (pts - c) @ frame.T, rays @ frame.T
        # the fit leaves out the rays that graze or miss the surface (offset across >= 0.9 r)
        use = np.abs(w[:, 0] * v[:, 1] - w[:, 1] * v[:, 0]) < 0.9 * r * np.hypot(v[:, 0], v[:, 1])
        pts, rays, w, v = pts[use], rays[use], w[use], v[use]
        assert len(pts) > 100
        f = lambda c_, a_, r_: _ray_residuals(pts, rays, c_, a_, r_)  # noqa: E731
    else:
        w, v = (pts - c) @ frame.T, None
        f = lambda c_, a_, r_: _radial_residuals(pts, c_, a_, r_)  # noqa: E731
    res, J = _residuals_and_jacobian(w.T, None if v is None else v.T, r)
    np.testing.assert_allclose(res, f(c, a, r), atol=1e-12)
    h = 1e-7
    for k, (dc, da, dr) in enumerate([(e1, 0, 0), (e2, 0, 0), (0, e1, 0), (0, e2, 0), (0, 0, 1.0)]):
        ap, am = a + h * np.asarray(da), a - h * np.asarray(da)
        plus = f(c + h * np.asarray(dc), ap / np.linalg.norm(ap), r + h * dr)
        minus = f(c - h * np.asarray(dc), am / np.linalg.norm(am), r - h * dr)
        # central differences: exact to ~1e-8 relative at this step
        np.testing.assert_allclose(J[k], (plus - minus) / (2 * h), rtol=1e-5, atol=1e-5)


def test_ray_residuals_remove_the_radius_shrinkage_of_depth_noise():
    # 4.2 mm depth noise at 1 m (Blensor 0.19 px): radial residuals shrink r by ~1.3 mm, rays do not
    rng = np.random.default_rng(2)
    r = 0.03
    errs_ray, errs_radial = [], []
    for _ in range(4):
        pts, _ = view_cylinder([0.0, 0.0, 1.0], [1.0, 0, 0], r, 0.3, 0.0042, rng)
        rays = pts / np.linalg.norm(pts, axis=1)[:, None]
        _, _, r_ray, _ = refine_cylinder(pts, np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), r, 0.01, rays=rays)
        _, _, r_rad, _ = refine_cylinder(pts, np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), r, 0.01)
        errs_ray.append(r_ray - r)
        errs_radial.append(r_rad - r)
    assert abs(np.mean(errs_ray)) < 0.0005
    assert np.mean(errs_radial) < -0.0008  # the bias the ray model corrects is real


def test_arc_coverage_of_a_single_view_is_about_half_the_circle():
    rng = np.random.default_rng(3)
    pts, _ = view_cylinder([0.0, 0.0, 0.8], [1.0, 0, 0], 0.03, 0.2, 0.0, rng)
    arc = arc_coverage_deg(pts, np.array([0, 0, 0.8]), np.array([1.0, 0, 0]))
    assert 150 <= arc <= 190


def test_arc_of_a_thin_pipe_aligned_with_the_voxel_grid_is_whole():
    # a 12 mm pipe along x, densely sampled, then voxelised at 4 mm: its voxel centroids lie on a
    # few lines along the axis, up to ~20 degrees apart, with nothing in between
    ang, x = np.meshgrid(np.linspace(0, 2 * np.pi, 720, endpoint=False), np.linspace(-0.08, 0.08, 200))
    dense = np.column_stack([x.ravel(), 0.012 * np.cos(ang.ravel()), 0.012 * np.sin(ang.ravel())])
    vox, _ = voxel_downsample(dense, 0.004)
    axis, center = np.array([1.0, 0, 0]), np.zeros(3)
    assert arc_coverage_deg(vox, center, axis, spacing_m=0.008) == 360.0
    assert arc_coverage_deg(vox, center, axis) < 90.0  # a fixed 10-degree gap cuts it into slivers
    # half of it is half a circle, whatever the spacing
    half = vox[vox[:, 2] > 0.001]
    assert 150.0 <= arc_coverage_deg(half, center, axis, spacing_m=0.008) <= 200.0


def test_flat_patch_is_not_a_cylinder():
    rng = np.random.default_rng(4)
    xy = rng.uniform(-0.1, 0.1, (3000, 2))
    pts = np.column_stack([xy, 0.8 + 0.0005 * rng.standard_normal(3000)])
    normals = np.tile([0, 0, 1.0], (3000, 1))
    assert extract_cylinders(pts, normals, distance_m=0.004, rng=np.random.default_rng(0), **PARAMS) == []


def test_two_crossing_cylinders_in_one_cluster_are_both_found():
    rng = np.random.default_rng(5)
    a1, a2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    p1, vp = view_cylinder([0.0, 0.0, 0.9], a1, 0.02, 0.25, 0.001, rng)
    p2, _ = view_cylinder([0.0, 0.0, 0.93], a2, 0.025, 0.25, 0.001, rng)
    pts = np.vstack([p1, p2])
    vox, normals, rays, w = _prepare(pts, vp)
    fits = extract_cylinders(
        vox, normals, distance_m=0.005, rng=np.random.default_rng(0), rays=rays, weights=w, **PARAMS
    )
    radii = sorted(f.radius_m for f in fits if f.length_m > 0.1)
    assert len(radii) == 2
    assert abs(radii[0] - 0.02) < 0.0015 and abs(radii[1] - 0.025) < 0.0015
    # the one found second never had the points the first took out of the pool with it
    first, second = fits[:2]
    assert np.isin(first.inliers, second.withheld).mean() > 0.9
    assert not np.isin(second.inliers, first.withheld).any()


def test_pieces_of_one_pipe_split_by_an_occluder_are_merged():
    rng = np.random.default_rng(6)
    pts, vp = view_cylinder([0.0, 0.0, 0.9], [1.0, 0, 0], 0.025, 0.4, 0.001, rng)
    pts = pts[np.abs(pts[:, 0]) > 0.04]  # an 8 cm gap, as if something lay across the pipe
    vox, normals, rays, w = _prepare(pts, vp)
    fits = extract_cylinders(
        vox, normals, distance_m=0.005, rng=np.random.default_rng(0), rays=rays, weights=w, **PARAMS
    )
    assert len(fits) == 2  # the gap separates the inliers
    merged, groups = merge_collinear(
        fits,
        vox,
        angle_deg=5,
        radius_tol_m=0.005,
        offset_m=0.01,
        max_gap_m=0.15,
        loss_scale_m=0.005,
        rays=rays,
        weights=w,
    )
    assert len(merged) == 1 and sorted(groups[0]) == [0, 1]
    assert abs(merged[0].length_m - 0.4) < 0.01
    assert abs(merged[0].radius_m - 0.025) < 0.001


def test_same_seed_same_cylinders():
    rng = np.random.default_rng(7)
    pts, vp = view_cylinder([0.0, 0.0, 0.9], [1.0, 0.3, 0], 0.02, 0.2, 0.002, rng)
    vox, normals, rays, w = _prepare(pts, vp)
    f1 = extract_cylinders(vox, normals, distance_m=0.005, rng=np.random.default_rng(3), rays=rays, weights=w, **PARAMS)
    f2 = extract_cylinders(vox, normals, distance_m=0.005, rng=np.random.default_rng(3), rays=rays, weights=w, **PARAMS)
    assert len(f1) == len(f2) and all(a.radius_m == b.radius_m for a, b in zip(f1, f2, strict=True))


def test_a_surface_inside_the_band_at_a_pipe_end_is_cut_off_not_swallowed():
    # a 30 mm pipe whose last 5 cm carry a 36 mm sleeve: the sleeve lies inside the 9 mm band, with
    # no gap, so without the trim the pipe runs on over it (measured: 250 mm long, r + 0.5 mm)
    rng = np.random.default_rng(8)
    axis = np.array([1.0, 0.0, 0.0])
    pipe, vp = view_cylinder([0.0, 0.0, 0.9], axis, 0.03, 0.2, 0.002, rng)
    sleeve, _ = view_cylinder([0.125, 0.0, 0.9], axis, 0.036, 0.05, 0.002, rng)
    pts = np.vstack([pipe[pipe[:, 0] < 0.1], sleeve])
    vox, normals, rays, w = _prepare(pts, vp)

    def fits(trim):
        return extract_cylinders(
            vox,
            normals,
            distance_m=0.009,
            rng=np.random.default_rng(0),
            rays=rays,
            weights=w,
            trim_slice_m=trim,
            **PARAMS,
        )

    untrimmed = max(fits(0.0), key=lambda f: len(f.inliers))
    assert untrimmed.length_m > 0.23  # the effect the trim removes is real
    found = sorted(fits(0.01), key=lambda f: f.radius_m)
    assert len(found) == 2
    pipe_fit, sleeve_fit = found
    assert abs(pipe_fit.length_m - 0.2) < 0.01 and abs(pipe_fit.radius_m - 0.03) < 0.0005
    assert _angle_deg(pipe_fit.axis, axis) < 0.5
    assert abs(sleeve_fit.radius_m - 0.036) < 0.001 and sleeve_fit.length_m > 0.03


@pytest.mark.parametrize("seed", range(4))
def test_a_pipe_crossing_beyond_another_ones_end_is_not_swallowed_by_it(seed, monkeypatch):
    # a 23 mm pipe along y ending 1 cm short of a 25 mm one lying across it: the second's top strip
    # lies in the first's 11 mm band, so without the narrow-arc trim the first runs on over it
    # (measured: 247-249 mm for 200, seeds 0-3) and explains part of the second away
    import perception.cylinders as pc

    rng = np.random.default_rng(seed)
    run, vp = view_cylinder([0.0, -0.1, 0.9], [0, 1.0, 0], 0.023, 0.2, 0.004, rng)
    across, _ = view_cylinder([0.03, 0.035, 0.9], [1.0, 0, 0], 0.025, 0.1, 0.004, rng)
    vox, normals, rays, w = _prepare(np.vstack([run, across]), vp)

    def fits():
        found = extract_cylinders(
            vox, normals, distance_m=0.011, rng=np.random.default_rng(0), rays=rays, weights=w, **PARAMS
        )
        return sorted(found, key=lambda f: f.radius_m)

    monkeypatch.setattr(pc, "_full_arc_extent", lambda *args, **kwargs: None)
    assert fits()[0].length_m > 0.23  # the effect the trim removes is real
    monkeypatch.undo()
    found = fits()
    assert len(found) == 2
    first, second = found
    assert abs(first.length_m - 0.2) < 0.01 and abs(first.radius_m - 0.023) < 0.001
    assert abs(second.length_m - 0.1) < 0.01 and abs(second.radius_m - 0.025) < 0.002
    assert _angle_deg(first.axis, np.array([0, 1.0, 0])) < 1 and _angle_deg(second.axis, np.array([1.0, 0, 0])) < 1


def _first_hits(rays, center, axis, radius_m, length_m):
    """Ray parameter of each ray's first hit on a finite cylinder's side (inf: a miss)."""
    c, a = np.asarray(center, float), np.asarray(axis, float) / np.linalg.norm(axis)
    dp = rays - (rays @ a)[:, None] * a
    wp = -c - (-c @ a) * a
    A, B, C = np.einsum("ij,ij->i", dp, dp), dp @ wp, wp @ wp - radius_m**2
    disc = B * B - A * C
    t = np.where(disc > 0, (-B - np.sqrt(np.maximum(disc, 0.0))) / A, np.inf)
    along = (rays * np.where(np.isfinite(t), t, 0.0)[:, None] - c) @ a
    return np.where((np.abs(along) <= length_m / 2) & (t > 0), t, np.inf)


def test_cylinders_sharing_points_are_refitted_on_their_own():
    # a 25 mm run with a 35 mm branch across its end (a T seen from above), noise as at 0.19 px:
    # the run, found first, took the branch's first centimetres (inside its band) and leans
    # toward them, its radius fat; the refit gives each point to the surface nearer it
    from parse_synth import camera_rays

    from perception.cylinders import CylinderFit, _inliers, _refit_shared, point_line_distance

    rng = np.random.default_rng(0)
    a1, a2, r1, r2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 0.025, 0.035
    c1, c2 = np.array([0.0, 0, 0.9]), np.array([0.1, 0, 0.91])
    rays = camera_rays()
    t = np.minimum(_first_hits(rays, c1, a1, r1, 0.25), _first_hits(rays, c2, a2, r2, 0.25))
    d = rays[np.isfinite(t)]
    z = (d * t[np.isfinite(t), None])[:, 2]
    pts = d * (z + 0.004 * z**2 * rng.standard_normal(len(z)))[:, None]  # rays have z = 1
    vox, normals, vrays, w = _prepare(pts, np.zeros(3))
    normals = estimate_normals(vox, 0.016, 53)
    band, cos_min = 0.009, np.cos(np.radians(30))
    dist1 = np.abs(point_line_distance(vox, c1, a1) - r1)
    on_branch = np.abs(point_line_distance(vox, c2, a2) - r2) < dist1
    run = _inliers(vox, normals, c1, a1, r1, band, cos_min)[0] & ~on_branch
    taken = np.flatnonzero(run | (on_branch & (dist1 < 1.5 * band) & (np.abs((vox - c1) @ a1) < 0.125)))
    rest = np.setdiff1d(np.flatnonzero(_inliers(vox, normals, c2, a2, r2, band, cos_min)[0] & on_branch), taken)
    fits = []
    for idx, c, a, r in ((taken, c1, a1, r1), (rest, c2, a2, r2)):
        c, a, r, _ = refine_cylinder(vox[idx], c, a, r, band, vrays[idx], weights=w[idx])
        fits.append(CylinderFit(c, a, r, 0.25, idx, 180.0, 0.0))
    assert _angle_deg(fits[0].axis, a1) > 0.35 and fits[0].radius_m - r1 > 0.0006  # the effect is real
    run_fit, branch_fit = _refit_shared(
        vox, normals, vrays, w, fits, band, cos_min, 0.025,
        min_inliers=40, min_arc_deg=90, radius_min_m=0.008, radius_max_m=0.1, point_spacing_m=0.004,
    )  # fmt: skip
    # measured on seeds 0-4: the run's tilt 0.41-0.56 -> 0.13-0.25 degrees, its radius error
    # +0.8..+1.3 -> -0.2..-0.6 mm, the branch's share of its points 17 -> 2 %
    assert on_branch[run_fit.inliers].mean() < 0.05
    assert _angle_deg(run_fit.axis, a1) < 0.3 and abs(run_fit.radius_m - r1) < 0.0008
    assert _angle_deg(branch_fit.axis, a2) < 0.3 and abs(branch_fit.radius_m - r2) < 0.0008


def test_junction_refit_cuts_the_partner_out_of_a_run_not_off_a_branch():
    """A T's run, fitted with a 3-degree lean, is refitted on its points outside the branch's
    volume (back to within 0.05 degree); the branch ends at the run and is left as it is."""
    from perception.cylinders import CylinderFit, refit_at_junctions

    rng = np.random.default_rng(0)
    r = 0.025

    def surface(center, axis, length, n):
        e1 = np.cross(axis, [0, 0, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        phi, t = rng.uniform(0, 2 * np.pi, n), rng.uniform(-length / 2, length / 2, n)
        return center + t[:, None] * axis + r * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)

    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    run = surface(np.zeros(3), x, 0.22, 3000)
    run = run[~((np.abs(run[:, 0]) < r) & (run[:, 1] > 0))]  # hidden inside the branch
    branch = surface(0.055 * y, y, 0.11, 1500)
    branch = branch[np.hypot(branch[:, 1], branch[:, 2]) > r]  # hidden inside the run
    points = np.vstack([run, branch])
    n_run = len(run)
    lean = np.array([np.cos(np.radians(3)), np.sin(np.radians(3)), 0.0])
    fits = [
        CylinderFit(np.zeros(3), lean, r, 0.22, np.arange(len(points)), 360.0, 0.0),  # took the branch's base too
        CylinderFit(0.055 * y, y, r, 0.11, np.arange(n_run, len(points)), 360.0, 0.0),
    ]
    out = refit_at_junctions(
        fits,
        points,
        [(0, 1)],
        band_m=0.005,
        loss_scale_m=0.005,
        min_inliers=40,
        radius_min_m=0.008,
        radius_max_m=0.1,
    )
    assert _angle_deg(out[0].axis, x) < 0.05 and abs(out[0].radius_m - r) < 1e-4
    np.testing.assert_array_equal(out[0].inliers, fits[0].inliers)  # the inliers stay
    assert out[1] is fits[1]


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_junction_refit_keeps_a_run_fitted_on_its_own_wall_where_it_was(seed):
    """A T's run, seen all round, fitted on its own wall alone: past the mitre planes only its wall
    across from the branch lies in the branch's reach (a radius behind the junction, where an
    elbow's arm closes its bend). Without it the refit, kept on 7 of seeds 1-8, stays where the
    fit was: 0.02-0.19 degree, 0.07 mm (on a fat elbow's arm, refitting without the partner's
    whole volume had turned the axis 0.5 -> 2.9 degrees at 0.3 px)."""
    from perception.cylinders import CylinderFit, refit_at_junctions

    rng = np.random.default_rng(seed)
    r = 0.025
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    phi, t = rng.uniform(0, 2 * np.pi, 3000), rng.uniform(-0.11, 0.11, 3000)
    rho = r + 0.002 * rng.standard_normal(3000)
    run = np.column_stack([t, rho * np.cos(phi), rho * np.sin(phi)])
    run = run[~((np.abs(run[:, 0]) < r) & (run[:, 1] > 0))]  # hidden inside the branch
    phi, t = rng.uniform(0, 2 * np.pi, 1500), rng.uniform(0.0, 0.11, 1500)
    branch = np.column_stack([r * np.cos(phi), t, r * np.sin(phi)])
    branch = branch[np.hypot(branch[:, 1], branch[:, 2]) > r]  # hidden inside the run
    points = np.vstack([run, branch])
    fits = [
        CylinderFit(np.zeros(3), x, r, 0.22, np.arange(len(run)), 360.0, 0.002),
        CylinderFit(0.055 * y, y, r, 0.11, np.arange(len(run), len(points)), 360.0, 0.0),
    ]
    kw = dict(band_m=0.005, loss_scale_m=0.005, min_inliers=40, radius_min_m=0.008, radius_max_m=0.1)
    out = refit_at_junctions(fits, points, [(0, 1)], **kw)
    assert _angle_deg(out[0].axis, x) < 0.25
    assert abs(out[0].radius_m - r) < 2e-4 and np.linalg.norm(out[0].center) < 5e-4


def _fat_elbow(rng, r=0.04, arm=0.09, n=4000):
    """A fat elbow seen from above, arms along x and y meeting at the origin, depth noise 4 mm
    along the (vertical) rays: points, which are the second arm's, rays, each arm's radial normals."""
    from perception.cylinders import point_line_distance

    z = np.array([0, 0, 1.0])

    def wall(axis, other):
        """The visible (upper) wall of one arm, from r behind the corner to its end, outside the other."""
        phi, t = rng.uniform(0.15, np.pi - 0.15, n), rng.uniform(-r, arm, n)
        e = np.cross(z, axis)
        p = t[:, None] * axis + r * (np.cos(phi)[:, None] * e + np.sin(phi)[:, None] * z)
        return p[point_line_distance(p, np.zeros(3), other) > r]

    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    first, second = wall(x, y), wall(y, x)
    points = np.vstack([first, second])
    on_second = np.arange(len(points)) >= len(first)
    points[:, 2] += 0.004 * rng.standard_normal(len(points))
    rays = np.tile([0.0, 0.0, -1.0], (len(points), 1))
    radial = np.where(on_second[:, None], points * [1.0, 0, 1.0], points * [0, 1.0, 1.0])
    return points, on_second, rays, radial / np.linalg.norm(radial, axis=1)[:, None]


def test_junction_refit_leaves_out_the_partners_wall_past_the_mitre_planes_only():
    """A fat elbow seen from above, noise as at 0.3 px: an arm fitted with the other arm's wall
    near the corner (inside its wide band) leans toward it. The points past the mitre planes are
    the other arm's, and the refit without them is kept; the arm's own wall near the corner,
    inside the partner's band, stays evidence (leaving out the partner's whole band took it too,
    and the refit on the rest kept a 1.7-degree lean)."""
    from perception.cylinders import CylinderFit, _inliers, refit_at_junctions

    rng = np.random.default_rng(3)
    r, arm, band = 0.04, 0.09, 0.012
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    points, _, rays, _ = _fat_elbow(rng, r, arm)
    normals = points * [0, 1.0, 1.0]  # the first arm's radial directions pass its normal check
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    lean = np.array([np.cos(np.radians(2)), np.sin(np.radians(2)), 0.0])
    c0 = 0.5 * (arm - r) * x
    took = np.flatnonzero(_inliers(points, normals, c0, lean, r, band, 0.0, rays)[0] & (points @ x > -r))
    assert (points[took] @ y > r).sum() > 100  # the other arm's wall is in the first one's band
    fits = [
        CylinderFit(c0, lean, r, arm + r, took, 180.0, 0.0),
        CylinderFit(0.5 * (arm - r) * y, y, r, arm + r, np.flatnonzero(points @ y > r), 180.0, 0.0),
    ]
    kw = dict(band_m=band, loss_scale_m=band, min_inliers=40, radius_min_m=0.008, radius_max_m=0.1)
    out = refit_at_junctions(fits, points, [(0, 1)], rays=rays, **kw)
    assert _angle_deg(out[0].axis, x) < 0.5 and abs(out[0].radius_m - r) < 0.002


def test_at_an_elbow_the_points_one_arm_leaves_out_past_the_mitre_planes_go_to_the_other():
    """The fat elbow above, its second arm found short of the corner (the first one, found
    through it, had its wall there): the points the first arm's refit leaves out are the second
    one's, which takes them and reaches the corner; neither keeps the other's wall."""
    from perception.cylinders import CylinderFit, _inliers, refit_at_junctions

    rng = np.random.default_rng(3)
    r, arm, band = 0.04, 0.09, 0.012
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    points, on_second, rays, normals = _fat_elbow(rng, r, arm)
    lean = np.array([np.cos(np.radians(2)), np.sin(np.radians(2)), 0.0])
    c0 = 0.5 * (arm - r) * x
    took = np.flatnonzero(_inliers(points, normals, c0, lean, r, band, 0.0, rays)[0] & (points @ x > -r))
    short = np.flatnonzero(on_second & (points @ y > 2 * r))  # the rest of it was in the first's band
    assert np.isin(np.flatnonzero(on_second), took).sum() > 100
    fits = [
        CylinderFit(c0, lean, r, arm + r, took, 180.0, 0.0),
        CylinderFit(0.5 * (arm + 2 * r) * y, y, r, arm - 2 * r, short, 180.0, 0.0),
    ]
    kw = dict(band_m=band, loss_scale_m=band, min_inliers=40, radius_min_m=0.008, radius_max_m=0.1)
    out = refit_at_junctions(fits, points, [(0, 1)], rays=rays, normals=normals, cos_min=0.0, **kw)
    assert on_second[out[0].inliers].sum() < 0.1 * on_second[took].sum()  # the first gave the second's wall
    assert on_second[out[1].inliers].mean() > 0.95 and len(out[1].inliers) > len(short) + 100
    t = (points[out[1].inliers] - out[1].center) @ out[1].axis
    assert t.max() - t.min() > arm  # the second now reaches the corner (it was fitted from 2 r on)
    assert _angle_deg(out[1].axis, y) < 0.5 and _angle_deg(out[0].axis, x) < 0.5


@pytest.mark.parametrize("angle_deg", [74.0, 90.0])
def test_two_pipes_of_one_size_that_point_at_one_place_trade_no_points_unless_at_a_right_angle(angle_deg):
    """Pipe A ends 3 cm short of where pipe B's axis meets its own; B's wall near that place is
    what B's junction refit left out. At 74 degrees they are two pipes, not an elbow, and A gets
    none of it (``bench perception --seed 1``, scene 100027 at 0.3 px: A ran on 66 mm over B's
    wall); at 90 degrees they are taken for an elbow's arms and A takes B's corner, as it should."""
    from perception.cylinders import CylinderFit, _hand_over_at_elbows

    rng = np.random.default_rng(4)
    r, band, z = 0.025, 0.009, np.array([0, 0, 1.0])
    x = np.array([1.0, 0, 0])
    u = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg)), 0.0])

    def upper_wall(axis, lo, hi, n=3000):
        phi, t = rng.uniform(0.15, np.pi - 0.15, n), rng.uniform(lo, hi, n)
        e = np.cross(z, axis)
        return t[:, None] * axis + r * (np.cos(phi)[:, None] * e + np.sin(phi)[:, None] * z), t

    a_pts, _ = upper_wall(x, -0.15, -0.03)
    b_pts, b_t = upper_wall(u, -r, 0.12)
    points = np.vstack([a_pts, b_pts])
    on_b = np.arange(len(points)) >= len(a_pts)
    radial = np.where(on_b[:, None], points - np.outer(points @ u, u), points - np.outer(points @ x, x))
    normals = radial / np.linalg.norm(radial, axis=1)[:, None]
    fits = [
        CylinderFit(-0.09 * x, x, r, 0.12, np.flatnonzero(~on_b), 180.0, 0.0),
        CylinderFit((0.06 - r / 2) * u, u, r, 0.12 + r, np.flatnonzero(on_b), 180.0, 0.0),
    ]
    lost = {1: np.flatnonzero(on_b)[b_t < r]}
    out = _hand_over_at_elbows(
        fits, lost, {0: [1], 1: [0]}, points, normals=normals, rays=None, weights=None, band_m=band, cos_min=0.0,
        loss_scale_m=band, min_inliers=40, radius_min_m=0.008, radius_max_m=0.1, same_size_m=0.005,
    )  # fmt: skip
    gained = on_b[out[0].inliers].sum()
    if angle_deg == 90.0:
        assert gained > 100
    else:
        assert gained == 0
        assert np.array_equal(out[0].inliers, fits[0].inliers)


def _seen_pipe(rng, length_m, r=0.03, sigma_m=0.003):
    """A pipe along x 0.9 m in front of the camera: points, their rays and (true) radial normals."""
    c = np.array([0.0, 0.0, 0.9])
    points, _ = view_cylinder(c, [1.0, 0, 0], r, length_m, sigma_m / 0.81, rng)
    radial = (points - c) * [0, 1.0, 1.0]
    return points, points / np.linalg.norm(points, axis=1)[:, None], radial / np.linalg.norm(radial, axis=1)[:, None]


def test_a_cylinder_takes_the_points_of_its_surface_nobody_holds_inside_its_extent_and_is_refitted():
    """A pipe whose one flank over half its length another cylinder's band took out of the pool,
    its fit leaning 1.5 degrees: it takes those points back (none past its ends) and the refit
    comes within 0.3 degree and 1 mm of the truth."""
    from perception.cylinders import CylinderFit, claim_free_points

    rng = np.random.default_rng(5)
    points, rays, normals = _seen_pipe(rng, 0.3)
    t, y = points[:, 0], points[:, 1]
    inside = np.abs(t) < 0.1
    taken_away = inside & (t < 0) & (y > 0)
    lean = np.array([np.cos(np.radians(1.5)), np.sin(np.radians(1.5)), 0.0])
    fit = CylinderFit(np.array([0.0, 0, 0.9]), lean, 0.03, 0.2, np.flatnonzero(inside & ~taken_away), 180.0, 0.0)
    kw = dict(band_m=0.009, cos_min=np.cos(np.radians(30)), loss_scale_m=0.009, radius_min_m=0.008, radius_max_m=0.1)
    (out,) = claim_free_points([fit], points, normals, [np.flatnonzero(~inside | taken_away)], [], rays=rays, **kw)
    assert np.isin(np.flatnonzero(taken_away), out.inliers).mean() > 0.95
    # past its ends (by more than the lean and the depth noise move points along its axis) it takes none
    assert not np.isin(np.flatnonzero(np.abs(t) > 0.102), out.inliers).any()
    assert _angle_deg(out.axis, np.array([1.0, 0, 0])) < 0.3 and abs(out.radius_m - 0.03) < 0.001


def test_a_cylinder_takes_its_surface_where_the_normals_fail_but_not_a_wall_its_end_abuts():
    """A pipe whose camera-facing top (a third of its arc) has normals 50 degrees off radial, as a
    noisy patch's plane fit gives, and a wall its end abuts (normals along the axis, a ring of it
    inside the band): with ``surface_share`` 0.8 the top, its neighbourhood on the surface, is
    taken (over 95 %), and of the wall's 166 points in the band and extent at most 10 are (their
    neighbourhoods are mostly wall: at 0.5, 130 of them are); without it, none of either."""
    from perception.cylinders import CylinderFit, claim_free_points

    rng = np.random.default_rng(7)
    pipe, pipe_rays, pipe_normals = _seen_pipe(rng, 0.2)
    top = np.abs(pipe[:, 1]) < 0.015
    off = np.cos(np.radians(50)) * pipe_normals + np.sin(np.radians(50)) * np.cross(pipe_normals, [1.0, 0, 0])
    grid = np.mgrid[-0.08:0.08:0.002, 0.84:0.96:0.002].reshape(2, -1).T
    wall = np.c_[0.1 + 0.001 * rng.standard_normal(len(grid)), grid]
    wall = wall[np.hypot(wall[:, 1], wall[:, 2] - 0.9) > 0.03]  # where the pipe's end does not cover it
    points = np.vstack([pipe, wall])
    rays = np.vstack([pipe_rays, wall / np.linalg.norm(wall, axis=1)[:, None]])
    normals = np.vstack([np.where(top[:, None], off, pipe_normals), np.tile([-1.0, 0, 0], (len(wall), 1))])
    on_top, on_wall = np.flatnonzero(top), len(pipe) + np.arange(len(wall))
    fit = CylinderFit(np.array([0.0, 0, 0.9]), np.array([1.0, 0, 0]), 0.03, 0.2, np.flatnonzero(~top), 180.0, 0.0)
    kw = dict(band_m=0.009, cos_min=np.cos(np.radians(30)), loss_scale_m=0.009, radius_min_m=0.008, radius_max_m=0.1)
    taken = {}
    for share in (None, 0.8, 0.5):
        (out,) = claim_free_points(
            [fit], points, normals, [np.r_[on_top, on_wall]], [], rays=rays,
            surface_share=share, neighbour_radius_m=0.018, **kw,
        )  # fmt: skip
        taken[share] = (np.isin(on_top, out.inliers).mean(), np.isin(on_wall, out.inliers).sum())
        if share == 0.8:
            assert _angle_deg(out.axis, np.array([1.0, 0, 0])) < 0.2 and abs(out.radius_m - 0.03) < 0.001
    assert taken[None] == (0.0, 0)
    assert taken[0.8][0] > 0.95 and taken[0.8][1] <= 10
    assert taken[0.5][1] > 100  # the wall's ring is in the band: only the neighbourhood keeps it out
    with pytest.raises(ValueError, match="neighbour_radius_m"):
        claim_free_points([fit], points, normals, [on_top], [], surface_share=0.8, **kw)


def test_a_refit_on_free_points_that_turns_a_short_fit_by_more_than_2_degrees_is_not_kept():
    """A 3 cm patch of a pipe, its fit 4 degrees off: the points it would take turn it by more than
    the points of its own surface can (its axis is not determined by them): it stays as it was."""
    from perception.cylinders import CylinderFit, claim_free_points

    rng = np.random.default_rng(6)
    points, rays, normals = _seen_pipe(rng, 0.03)
    off = np.array([np.cos(np.radians(4)), np.sin(np.radians(4)), 0.0])
    fit = CylinderFit(np.array([0.0, 0, 0.9]), off, 0.03, 0.03, np.flatnonzero(points[:, 1] < 0), 180.0, 0.0)
    kw = dict(band_m=0.009, cos_min=0.0, loss_scale_m=0.009, radius_min_m=0.008, radius_max_m=0.1)
    (out,) = claim_free_points([fit], points, normals, [np.flatnonzero(points[:, 1] >= 0)], [], rays=rays, **kw)
    assert out is fit


def _floor_past_the_end(rng, pipe_points, x_from, x_to, floor_z=0.93, sigma_m=0.002):
    """Points of the floor the pipe along x lies on, along its line of contact from ``x_from`` to
    ``x_to``, appended to ``pipe_points``; and that floor as a plane. The noise is a voxel
    centroid's (two points of 3 mm noise averaged): inside a 9 mm band."""
    from perception.planes import Plane

    n = int(4000 * (x_to - x_from))
    strip = np.c_[rng.uniform(x_from, x_to, n), rng.uniform(-0.015, 0.015, n), np.full(n, floor_z)]
    strip[:, 2] += sigma_m * rng.standard_normal(n)
    return np.vstack([pipe_points, strip]), Plane(np.array([0.0, 0, -1]), floor_z, n)


def test_a_cylinder_drops_the_floor_past_its_end_and_is_refitted():
    """A pipe lying on the floor, its fit run on over 4 cm of the floor past the pipe's end and
    leaning 1.5 degrees toward it: the floor's points go, the pipe's stay, and the refit comes
    within 0.3 degree of the axis and 1 cm of the pipe's length."""
    from perception.cylinders import CylinderFit, drop_ends_on_planes

    rng = np.random.default_rng(9)
    pipe, _, _ = _seen_pipe(rng, 0.2)
    points, floor = _floor_past_the_end(rng, pipe, 0.1, 0.14)
    rays = points / np.linalg.norm(points, axis=1)[:, None]
    lean = np.array([np.cos(np.radians(1.5)), 0.0, np.sin(np.radians(1.5))])
    fit = CylinderFit(np.array([0.02, 0, 0.9]), lean, 0.03, 0.24, np.arange(len(points)), 180.0, 0.0)
    kw = dict(band_m=0.009, spacing_m=0.004, loss_scale_m=0.009, radius_min_m=0.008, radius_max_m=0.1)
    (out,) = drop_ends_on_planes([fit], points, [floor], rays=rays, **kw)
    # past the pipe's end by more than a voxel (and the lean's shift along the axis)
    on_floor = np.flatnonzero((np.abs(floor.distance(points)) < kw["band_m"]) & (points[:, 0] > 0.106))
    assert np.isin(np.arange(len(pipe)), out.inliers).all() and not np.isin(on_floor, out.inliers).any()
    assert _angle_deg(out.axis, np.array([1.0, 0, 0])) < 0.3 and abs(out.length_m - 0.2) < 0.01
    (same,) = drop_ends_on_planes([fit], points, [], rays=rays, **kw)  # no plane: nothing goes
    assert same is fit


def test_at_an_elbow_each_arm_takes_the_free_points_of_its_own_wall_not_the_other_arms():
    """The fat elbow of the junction tests, a third of each arm's points nobody's: near the corner
    they pass both arms' checks; each arm takes its own (past the other's mitre planes, or nearer its
    surface), over 95 % of them, and under 3 % of what it takes is the other's."""
    from perception.cylinders import CylinderFit, claim_free_points

    rng = np.random.default_rng(7)
    r, arm = 0.04, 0.09
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    points, on_second, rays, normals = _fat_elbow(rng, r, arm)
    free = rng.uniform(size=len(points)) < 1 / 3
    fits = [
        CylinderFit(0.5 * (arm - r) * axis, axis, r, arm + r, np.flatnonzero(~free & (on_second == k)), 180.0, 0.0)
        for k, axis in enumerate((x, y))
    ]
    kw = dict(band_m=0.012, cos_min=0.0, loss_scale_m=0.012, radius_min_m=0.008, radius_max_m=0.1)
    out = claim_free_points(fits, points, normals, [np.flatnonzero(free)] * 2, [(0, 1)], rays=rays, **kw)
    for k, f in enumerate(out):
        gained = np.setdiff1d(f.inliers, fits[k].inliers)
        assert (on_second[gained] == k).mean() > 0.97
        assert np.isin(np.flatnonzero(free & (on_second == k)), gained).mean() > 0.95


def test_points_on_the_side_of_a_cylinder_its_sensor_could_not_see_are_not_its_inliers():
    # a 30 mm pipe 0.9 m from the camera, 3 mm depth noise (band 2.5 sigma): every point the
    # camera saw stays an inlier; points on the far side (another surface inside the band there:
    # the other arm beyond an elbow's bend, a pipe underneath) are no inliers and score nothing
    from perception.cylinders import _inliers, _score, perpendicular_basis

    rng = np.random.default_rng(11)
    c, a, r, band, cos_min = np.array([0.0, 0.0, 0.9]), np.array([1.0, 0, 0]), 0.03, 0.0075, np.cos(np.radians(30))
    seen, _ = view_cylinder(c, a, r, 0.2, 0.003 / 0.81, rng)

    def radial_normals(p):
        v = p - c
        v -= (v @ a)[:, None] * a
        return v / np.linalg.norm(v, axis=1)[:, None]

    def rays_of(p):
        return p / np.linalg.norm(p, axis=1)[:, None]

    without = _inliers(seen, radial_normals(seen), c, a, r, band, cos_min)[0]
    with_rays = _inliers(seen, radial_normals(seen), c, a, r, band, cos_min, rays_of(seen))[0]
    assert without.mean() > 0.95
    assert np.count_nonzero(without & ~with_rays) <= 0.001 * len(seen)
    e1, e2 = perpendicular_basis(a)
    phi, t = rng.uniform(0, 2 * np.pi, 4000), rng.uniform(-0.1, 0.1, 4000)
    ring = c + t[:, None] * a + r * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    hidden = ring[np.einsum("ij,ij->i", radial_normals(ring), rays_of(ring)) > 0.7]
    assert _inliers(hidden, radial_normals(hidden), c, a, r, band, cos_min)[0].all()
    assert not _inliers(hidden, radial_normals(hidden), c, a, r, band, cos_min, rays_of(hidden))[0].any()
    args = (hidden, radial_normals(hidden), c[None], a[None], np.array([r]), band, cos_min)
    assert _score(*args)[0] > 0.9 * len(hidden) and _score(*args, rays_of(hidden))[0] == 0.0


def test_hypotheses_are_scored_without_the_points_their_sensor_could_not_see():
    # the whole circle of a 30 mm pipe within the band: a hypothesis's consensus counts the half
    # the camera faces (and a strip past the silhouette that noise could move there), not the rest
    from perception.cylinders import _best_hypotheses, perpendicular_basis

    rng = np.random.default_rng(12)
    c, a, r = np.array([0.0, 0.0, 0.9]), np.array([1.0, 0, 0]), 0.03
    e1, e2 = perpendicular_basis(a)
    phi, t = rng.uniform(0, 2 * np.pi, 1200), rng.uniform(-0.1, 0.1, 1200)
    normals = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    pts = c + t[:, None] * a + r * normals
    rays = pts / np.linalg.norm(pts, axis=1)[:, None]
    kw = dict(
        batches=2,
        batch_size=256,
        radius_min_m=0.008,
        radius_max_m=0.1,
        pair_max_distance_m=0.08,
        distance_m=0.005,
        cos_min=np.cos(np.radians(30)),
    )
    sub = np.arange(len(pts))
    ((_, blind),) = _best_hypotheses(pts, normals, sub, np.random.default_rng(0), **kw)
    ((best, seen),) = _best_hypotheses(pts, normals, sub, np.random.default_rng(0), rays=rays, **kw)
    assert blind > 0.95 * len(pts)
    assert 0.4 * len(pts) < seen < 0.7 * len(pts)
    assert abs(best[2] - r) < 0.001 and _angle_deg(best[1], a) < 1.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_cup_stacked_on_a_can_is_two_cylinders(seed):
    # coaxial 35 and 45 mm cylinders end to end, standing, seen from above at 35 degrees (mOSD
    # test40 holds such a stack): one 221 mm cylinder of 45 mm fits both within the 5 mm band,
    # tilted between them, unless it is cut where its residuals step
    rng = np.random.default_rng(seed)
    axis = np.array([0.0, 0.82, 0.57]) / np.linalg.norm([0.0, 0.82, 0.57])
    c0 = np.array([-0.08, 0.0, 0.7])
    small, vp = view_cylinder(c0 - 0.05 * axis, axis, 0.035, 0.1, 0.001, rng)
    big, _ = view_cylinder(c0 + 0.06 * axis, axis, 0.045, 0.12, 0.001, rng)
    vox, normals, rays, w = _prepare(np.vstack([small, big]), vp)

    def fits(split_radius_m):
        return extract_cylinders(
            vox,
            normals,
            distance_m=0.005,
            rng=np.random.default_rng(seed),
            rays=rays,
            weights=w,
            split_radius_m=split_radius_m,
            **HOUSEHOLD,
        )

    assert len(fits(1.0)) == 1  # the effect the cut removes is real
    found = sorted(fits(0.005), key=lambda f: f.radius_m)
    assert len(found) == 2
    for f, r, length in zip(found, (0.035, 0.045), (0.1, 0.12), strict=True):
        assert abs(f.radius_m - r) < 0.001 and abs(f.length_m - length) < 0.01
        assert _angle_deg(f.axis, axis) < 1.0


def test_one_long_cylinder_is_not_cut():
    rng = np.random.default_rng(4)
    axis = np.array([0.0, 0.82, 0.57]) / np.linalg.norm([0.0, 0.82, 0.57])
    pts, vp = view_cylinder([-0.08, 0.0, 0.7], axis, 0.045, 0.22, 0.001, rng)
    vox, normals, rays, w = _prepare(pts, vp)
    found = extract_cylinders(
        vox, normals, distance_m=0.005, rng=np.random.default_rng(0), rays=rays, weights=w, **HOUSEHOLD
    )
    assert len(found) == 1 and abs(found[0].length_m - 0.22) < 0.01 and abs(found[0].radius_m - 0.045) < 0.001


def _top_half(center, axis, radius_m, t_range, spacing_m):
    """Points and outward normals of a cylinder's upper half (z >= axis) over ``t_range`` along it."""
    _, e2 = perpendicular_basis(axis)
    if e2[2] < 0:
        e2 = -e2
    t, phi = np.meshgrid(np.arange(*t_range, spacing_m), np.arange(0.0, np.pi, spacing_m / radius_m))
    radial = np.cos(phi.ravel())[:, None] * np.cross(e2, axis) + np.sin(phi.ravel())[:, None] * e2
    return center + t.ravel()[:, None] * axis + radius_m * radial, radial


def test_sparse_stray_points_do_not_stretch_a_branch_through_its_run():
    # a T (12 mm run along x, branch along +y from its axis to 45 mm) and seven stray points 4 mm
    # apart on the branch's extended surface behind the run (the floor along the line where that
    # surface touches it): each within the run gap of the next, they stretched the branch through
    # the run (measured in the active loop, seed 59: 89 mm for 45, and the T went unmatched)
    import perception.cylinders as pc
    from perception.cylinders import CylinderFit, _share_junctions

    r, x, y = 0.012, np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    run, run_n = _top_half(np.zeros(3), x, r, (-0.07, 0.07), 0.002)
    branch, branch_n = _top_half(np.zeros(3), y, r, (0.0, 0.045), 0.002)
    run_keep = ~((run[:, 0] ** 2 + run[:, 2] ** 2 < r * r) & (run[:, 1] > 0))  # inside the branch
    branch_keep = branch[:, 1] ** 2 + branch[:, 2] ** 2 >= r * r  # outside the run
    branch, branch_n = branch[branch_keep], branch_n[branch_keep]
    phi = np.radians(200.0)  # low on the branch's flank, behind the run (y < -r)
    stray_y = np.arange(-0.037, -r, 0.004)
    stray = np.column_stack([np.full(len(stray_y), r * np.cos(phi)), stray_y, np.full(len(stray_y), r * np.sin(phi))])
    stray_n = np.tile([np.cos(phi), 0.0, np.sin(phi)], (len(stray), 1))
    pts = np.vstack([run[run_keep], branch, stray])
    normals = np.vstack([run_n[run_keep], branch_n, stray_n])
    n_run, n_branch = int(run_keep.sum()), len(branch)
    fits = [
        CylinderFit(np.zeros(3), x, r, 0.14, np.arange(n_run), 180.0, 0.0),
        CylinderFit(np.array([0, 0.0225, 0]), y, r, 0.045, np.arange(n_run, n_run + n_branch), 180.0, 0.0),
    ]

    def branch_extent():
        f = _share_junctions(pts, normals, np.arange(len(pts)), fits, 0.004, np.cos(np.radians(30)), 0.025)[1]
        return f.center[1] - f.length_m / 2, f.center[1] + f.length_m / 2

    with pytest.MonkeyPatch.context() as m:
        m.setattr(pc, "_dense_extent", lambda t, keep_m: np.ones(len(t), bool))
        assert branch_extent()[0] < -0.03  # the effect the trim removes is real
    lo, hi = branch_extent()
    # the branch's own extent: to 2 mm at its end, to 5 mm where it leaves the run (its first
    # millimetres there are a strip along its top, as sparse as the strays: 4 mm of it goes with
    # them; without strays the strip stays, being shorter than a radius)
    own = branch[:, 1]
    assert abs(lo - own.min()) < 0.005 and abs(hi - own.max()) < 0.002


@pytest.mark.parametrize("seed", range(3))
def test_a_uniformly_sampled_extent_keeps_all_its_points(seed):
    # the sparse-end trim cuts only where the points thin out: an evenly sampled piece loses none
    from perception.cylinders import _dense_extent

    t = np.random.default_rng(seed).uniform(-0.05, 0.03, 150)
    assert _dense_extent(t, keep_m=0.0).all()


def test_a_sparse_end_is_cut_only_when_it_spans_more_than_keep_m():
    # 15 cm evenly sampled, and 8 points 6 mm apart before it (4.8 cm at a sixth of its density):
    # the cut reaches back to where a window of 8 points is dense, half-way into the strays
    from perception.cylinders import _dense_extent

    t = np.r_[np.linspace(0.0, 0.15, 150), np.arange(-0.048, 0.0, 0.006)]
    assert t[_dense_extent(t, keep_m=0.012)].min() > -0.03
    assert _dense_extent(t, keep_m=0.06).all()


def _render(objects, floor_z, sigma_m, rng):
    """Depth-buffered first hits of the camera rays on cylinders ``(center, axis, r, length)`` and
    a floor at ``floor_z``: ``(points, index of what each hit: -1 the floor)``."""
    rays = camera_rays()
    t = np.stack([np.full(len(rays), floor_z)] + [_first_hits(rays, *o) for o in objects], axis=1)
    what = np.argmin(t, axis=1)
    z = t[np.arange(len(rays)), what]
    z = z + sigma_m * z**2 * rng.standard_normal(len(z))
    return rays * z[:, None], what - 1


def _extend_setup(objects, rng, first_x_max):
    """The cloud of ``objects`` on a floor, voxelised, and a fit of the first one's points at
    ``x < first_x_max`` leaning 1.5 degrees (a noisy fit of a short piece)."""
    from perception.cylinders import CylinderFit

    pts, _ = _render(objects, 0.925, 0.002, rng)
    vox, normals, rays, w = _prepare(pts, np.zeros(3))
    owner = np.full(len(vox), -1)
    for k, (c, a, r, length) in enumerate(objects):
        v = vox - c
        t = v @ np.asarray(a, float)
        owner[(np.abs(np.linalg.norm(v - np.outer(t, a), axis=1) - r) < 0.005) & (np.abs(t) <= length / 2)] = k
    own = np.flatnonzero((owner == 0) & (vox[:, 0] < first_x_max))
    lean = np.array([np.cos(np.radians(1.5)), 0.0, np.sin(np.radians(1.5))])
    x = vox[own, 0]
    c = np.array([0.5 * (x.min() + x.max()), 0.0, 0.9])
    fit = CylinderFit(c, lean, 0.025, float(np.ptp(x)), own, 180.0, 0.0)
    return vox, normals, rays, w, owner, fit


def _extend(fit, vox, normals, free, rays, w, **kw):
    return _extend_two(fit, None, vox, normals, free, rays, w, **kw)


def _extend_two(fit, other, vox, normals, free, rays, w, **kw):
    from perception.cylinders import extend_along_axes

    return extend_along_axes(
        [fit] if other is None else [fit, other],
        vox,
        normals,
        free,
        band_m=0.005,
        cos_min=np.cos(np.radians(30)),
        reach_m=0.15,
        max_gap_m=0.025,
        min_inliers=40,
        min_arc_deg=60,
        loss_scale_m=0.005,
        rays=rays,
        weights=w,
        spacing_m=0.004,
        **kw,
    )


def test_a_pipe_cut_by_an_occluder_is_extended_over_its_far_piece():
    """A pipe with another lying across it: the fit of the near piece, 1.5 degrees off, takes the
    far piece (too short for a cylinder of its own here) and comes out within 0.2 degree; the
    pipe across is not taken. Without rays nothing is extended."""
    pipe = (np.array([0.0, 0, 0.9]), np.array([1.0, 0, 0]), 0.025, 0.3)
    across = (np.array([0.05, 0, 0.845]), np.array([0, 1.0, 0]), 0.02, 0.2)
    vox, normals, rays, w, owner, fit = _extend_setup([pipe, across], np.random.default_rng(4), 0.02)
    far = np.flatnonzero((owner == 0) & (vox[:, 0] > 0.08))
    free = np.flatnonzero(((owner == 0) & (vox[:, 0] >= 0.02)) | (owner == 1))
    (out,), (took,) = _extend(fit, vox, normals, free, rays, w)
    assert np.isin(far, took).mean() > 0.9 and not np.isin(took, np.flatnonzero(owner == 1)).any()
    assert _angle_deg(out.axis, pipe[1]) < 0.2 and abs(out.radius_m - 0.025) < 0.001
    assert abs(out.length_m - 0.3) < 0.01
    (same,), (none,) = _extend(fit, vox, normals, free, None, w)
    assert same is fit and len(none) == 0


def test_an_extension_whose_refit_changes_the_radius_by_more_than_radius_tol_m_is_not_taken():
    """The same pipe, its near piece's fit 4 mm too wide (its band still holds the far piece):
    the refit over both comes out at the pipe's 25 mm, a change of 4 mm. Within a 5 mm tolerance
    it is taken; with 3 mm the fit stays as it was (pieces of one pipe are of one size)."""
    from dataclasses import replace

    pipe = (np.array([0.0, 0, 0.9]), np.array([1.0, 0, 0]), 0.025, 0.3)
    across = (np.array([0.05, 0, 0.845]), np.array([0, 1.0, 0]), 0.02, 0.2)
    vox, normals, rays, w, owner, fit = _extend_setup([pipe, across], np.random.default_rng(4), 0.02)
    wide = replace(fit, radius_m=0.029)
    free = np.flatnonzero(((owner == 0) & (vox[:, 0] >= 0.02)) | (owner == 1))
    (out,), (took,) = _extend(wide, vox, normals, free, rays, w, radius_tol_m=0.005)
    assert len(took) > 100 and abs(out.radius_m - 0.025) < 0.001
    (same,), (none,) = _extend(wide, vox, normals, free, rays, w, radius_tol_m=0.003)
    assert same is wide and len(none) == 0


def test_a_pipe_in_line_beyond_a_gap_the_camera_saw_through_is_not_taken():
    """Another pipe of the same size lying in line 6 cm beyond a pipe's end, the floor seen
    between them: a pipe cannot go on there, and its fit stays as it was."""
    near = (np.array([-0.065, 0, 0.9]), np.array([1.0, 0, 0]), 0.025, 0.17)
    beyond = (np.array([0.115, 0, 0.9]), np.array([1.0, 0, 0]), 0.025, 0.07)
    vox, normals, rays, w, owner, fit = _extend_setup([near, beyond], np.random.default_rng(5), 0.03)
    assert (owner == 1).sum() > 100  # the pipe beyond passes the other checks
    (out,), (took,) = _extend(fit, vox, normals, np.flatnonzero(owner == 1), rays, w)
    assert out is fit and len(took) == 0


def test_where_the_surface_goes_on_without_a_gap_a_pipe_takes_only_what_its_extraction_never_had():
    """The rest of a pipe right past its fit's end, no cylinder's: left as it is while the
    extraction had those points (it left them), taken once they are the fit's ``withheld``, and
    then only up to where they lie on another cylinder's surface."""
    from dataclasses import replace

    pipe = (np.array([0.0, 0, 0.9]), np.array([1.0, 0, 0]), 0.025, 0.3)
    vox, normals, rays, w, owner, fit = _extend_setup([pipe], np.random.default_rng(6), 0.02)
    rest = np.flatnonzero((owner == 0) & (vox[:, 0] >= 0.02))
    (out,), (took,) = _extend(fit, vox, normals, rest, rays, w)
    assert out is fit and len(took) == 0
    (out,), (took,) = _extend(replace(fit, withheld=rest), vox, normals, rest, rays, w)
    assert np.isin(rest, took).mean() > 0.9
    assert _angle_deg(out.axis, pipe[1]) < 0.2 and abs(out.length_m - 0.3) < 0.01

    # another cylinder on the pipe's surface from x = 0.1 to 0.15, holding half its points there
    # (the rest free, as a band's fringe is): the run stops at it
    on_other = rest[(vox[rest, 0] >= 0.1) & (vox[rest, 0] < 0.15)]
    other = replace(fit, center=np.array([0.125, 0, 0.9]), axis=pipe[1], length_m=0.05, inliers=on_other[::2])
    free = np.setdiff1d(rest, on_other[::2])
    _, (took, _) = _extend_two(replace(fit, withheld=free), other, vox, normals, free, rays, w)
    short = free[vox[free, 0] < 0.1]
    assert np.isin(short, took).mean() > 0.9 and vox[took, 0].max() < 0.1 + 0.005


def test_no_free_point_a_cylinder_wants_leaves_the_fits_as_they_are():
    from perception.cylinders import CylinderFit, claim_free_points

    rng = np.random.default_rng(8)
    points, _, normals = _seen_pipe(rng, 0.2)
    fit = CylinderFit(np.array([0.0, 0, 0.9]), np.array([1.0, 0, 0]), 0.03, 0.2, np.arange(len(points)), 180.0, 0.0)
    far = points + np.array([0.0, 0.0, 0.2])  # a surface 20 cm behind: no candidate passes the band
    kw = dict(band_m=0.009, cos_min=0.0, loss_scale_m=0.009, radius_min_m=0.008, radius_max_m=0.1)
    both = np.vstack([points, far])
    for candidates in ([np.zeros(0, np.int64)], [np.arange(len(points), len(both))]):
        (out,) = claim_free_points([fit], both, np.vstack([normals] * 2), candidates, [], **kw)
        assert out is fit
