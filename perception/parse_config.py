"""Configuration of scene parsing and matching: one pydantic model per stage under :class:`ParseConfig`.

Defaults suit a Kinect-class camera 0.5-1.2 m from pipes of 1.5-4.5 cm radius. Lengths in
metres, angles in degrees (the names say so). Bad values are rejected, never clamped.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "ClusterConfig",
    "CylinderConfig",
    "MatchConfig",
    "NormalsConfig",
    "ParseConfig",
    "PlaneConfig",
    "VoxelConfig",
    "load_parse_config",
]


class _Stage(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class VoxelConfig(_Stage):
    """Voxel-grid averaging, the first stage."""

    voxel_m: float = Field(0.004, gt=0, le=0.1)
    """Cube edge: ~2 pixels at 1 m on a 640x480 Kinect; small against a 1.5 cm radius."""
    max_range_m: float | None = Field(1.5, gt=0)
    """Points farther than this from the sensor are left out, when the viewpoint is known (None:
    none are). The working range of a camera on the arm's wrist looking into a bin (the arm
    reaches 0.58 m; the next-best-view search uses the same 1.5 m): what lies beyond is not to be
    picked, and its depth noise, growing with the square of the range, is several times the
    bin's (PCL's cylinder-segmentation pipeline cuts its clouds at 1.5 m too)."""


class NormalsConfig(_Stage):
    """Normals from the covariance of neighbours (Open3D hybrid KD-tree search)."""

    radius_m: float = Field(0.012, gt=0)
    noise_sigmas: float = Field(4.5, ge=0)
    """The radius grows to this many noise standard deviations on noisy clouds: a normal's angle
    error goes as noise / (radius sqrt(neighbours)), and a cylinder hypothesis takes its axis and
    radius from two normals (measured, ``activepick bench perception`` at 0.3 px: 3 -> 4.5 with the
    cap below raised cylinders found from 75 to 79 % and cut false ones from 2.0 to 1.35 a
    scene; about neutral at 0.16-0.19 px; below ~0.12 px the radius stays at its floor)."""
    max_nn: int = Field(30, ge=3)
    """At most this many neighbours at ``radius_m``; the cap grows with the square of a widened
    radius (30 at 12 mm cut an 18 mm radius at 0.3 px back to ~12 mm)."""


class PlaneConfig(_Stage):
    """Iterative RANSAC plane removal (box floor, walls, table), on a coarse voxel grid."""

    coarse_voxel_m: float = Field(0.012, gt=0)
    """Planes are found on this coarser grid (normals there are cheap and steady)."""
    coarse_noise_sigmas: float = Field(1.5, ge=0)
    """... widened to this many noise standard deviations on noisy clouds."""
    distance_m: float = Field(0.005, gt=0)
    """Inlier distance to the plane on the coarse grid (its cells average the noise away; the
    box floor lies 1 cm above the table and must stay a plane of its own)."""
    normal_angle_deg: float = Field(20.0, gt=0, lt=90)
    """Inlier normals within this angle of the plane's normal."""
    min_area_m2: float = Field(0.015, gt=0)
    """A plane covers at least this area (inliers x coarse voxel area): more than a pipe's flank."""
    remove_distance_m: float = Field(0.005, gt=0)
    """Fine points of a plane's coarse cells within this distance of it are removed ..."""
    noise_sigmas: float = Field(2.5, ge=0)
    """... or within this many standard deviations of the measured noise."""
    max_convexity_per_m: float | None = Field(3.0, gt=0)
    """With a viewpoint, a plane whose coarse normals diverge toward the sensor by more than this
    mean curvature (1/m) is a fat pipe's top, not a plane (None = no check). A cylinder of radius
    r has 1/(2r) on average; measured on the coarse normals about half of it, 1/(4r): 5.8-5.9 on
    3.9-4.5 cm pipes, while tables, box floors and walls gave -2.6 to +2.0 (concave at their
    borders). 3 keeps pipes up to the cylinder stage's 8 cm radius off the planes (measured on
    the ``activepick bench perception`` scenes: cylinders found 93.0 -> 95.1 % at 0.16 px, the
    other levels unchanged)."""
    max_planes: int = Field(10, ge=0)
    hypotheses: int = Field(200, ge=1)
    sample_size: int = Field(1500, ge=10)
    """Hypotheses are scored on at most this many points."""


class ClusterConfig(_Stage):
    """Euclidean clustering with a normal-angle condition."""

    distance_m: float = Field(0.008, gt=0)
    """Neighbours closer than this are linked (2 voxels)."""
    normal_angle_deg: float = Field(35.0, gt=0, le=90)
    """... if their normals differ by less than this (neighbours 8 mm apart on a 1.5 cm radius
    differ by ~30 degrees)."""
    min_points: int = Field(80, ge=1)
    """Smaller clusters are dropped: 80 points of 4 mm voxels are ~13 cm2, too little to fit a
    cylinder to reliably."""


class CylinderConfig(_Stage):
    """Cylinders by sample consensus in each cluster."""

    radius_min_m: float = Field(0.008, gt=0)
    radius_max_m: float = Field(0.08, gt=0)
    distance_m: float = Field(0.005, gt=0)
    """Inlier distance to the surface (raised to ``noise_sigmas`` x the measured noise)."""
    noise_sigmas: float = Field(2.5, ge=0)
    """The inlier distance becomes at least this many standard deviations of the measured depth
    noise (0 = fixed ``distance_m``)."""
    normal_angle_deg: float = Field(30.0, gt=0, lt=90)
    """Inlier normals within this angle of the radial direction."""
    min_inliers: int = Field(80, ge=6)
    """... like a cluster (:attr:`ClusterConfig.min_points`): fewer 4 mm voxels (~13 cm2) fit a
    random cylinder too easily on a noisy cloud (measured at 0.16-0.19 px: half the false
    cylinders had 40-80 inliers, no true one). On noisy clouds it grows in proportion to the inlier
    distance (``noise_sigmas`` x noise over ``distance_m``): points within a wider band of a
    surface fit a wrong model too (measured on the ``activepick bench perception`` scenes at
    0.16-0.3 px: false cylinders had 86-250 inliers, true ones 245 or more; false cylinders a
    scene 0.25 -> 0.15, 0.45 -> 0.30, 0.65 -> 0.40 at 0.16, 0.19, 0.3 px, none found lost there,
    one of 80 inliers lost at 0.1 px)."""
    min_length_m: float = Field(0.0, ge=0)
    """Shorter pieces are not kept (0 = any length)."""
    min_arc_deg: float = Field(90.0, ge=0, le=360)
    """Inliers must cover at least this much of the circle (a flat patch covers little)."""
    narrow_arc_deg: float | None = Field(60.0, gt=0, le=360)
    """... or down to this much with ``(min_arc_deg / arc) ** 4`` times the inliers, an extent
    along the axis over 1.2 radii, an RMS within half the inlier band and a fit significantly
    better than a plane's: an occluded pipe's visible strip (measured at 0.19 px: two pipes seen
    along 70-80 degrees found, false cylinders unchanged; without the plane test table borders,
    without the extent elbows' bends came back; see :func:`perception.cylinders.arc_supported`;
    None, or ``min_arc_deg`` or more = no narrower arc)."""
    max_cylinders: int = Field(8, ge=1)
    """Per cluster: a pile of touching pipes is one cluster (measured on the ``activepick bench
    perception`` scenes: 6 -> 8 found the last arm of clusters of 3-4 pipes, cylinders found 94.4 ->
    95.1 % at 0.19 px; on the next 20 scenes (``--seed 100``) 96.3 -> 97.1 % and 94.1 -> 95.6 %
    at 0.16 and 0.19 px, the T 95 -> 100 % and 80 -> 85 %; false ones unchanged; 12 gave the
    same with more false ones at 0.3 px)."""
    batches: int = Field(2, ge=1)
    batch_size: int = Field(256, ge=1)
    sample_size: int = Field(600, ge=10)
    refine_points: int = Field(3000, ge=20)
    refit_shared: bool = True
    """On noisy clouds, once a cluster's cylinders are found, refit each on the points nearer its
    surface than any other's (:func:`perception.cylinders._refit_shared`): the one found first no
    longer keeps the bend or crossing it took, nor the ones after it the pull of its surface
    (measured on the ``activepick bench perception`` scenes: false cylinders 0.40 -> 0.30 a scene
    at 0.16 px and 0.65 -> 0.40 at 0.19 px, found 90 -> 92 % at 0.19 px and 79 -> 84 % at 0.3 px,
    axis p90 1.9 -> 1.5 degrees at 0.3 px; the same direction on two other seed ranges)."""
    refit_junctions: bool = True
    """Once every cylinder is found, refit each one that meets another (an elbow's arms, a T's or
    a cross's runs) without its points inside the other's volume
    (:func:`perception.cylinders.refit_at_junctions`): the other part's wall and end cap there
    pass the inlier checks and tilt the axis toward it (measured on the ``activepick bench
    perception`` scenes: axis error p90 0.55 -> 0.01 degree noise-free, 0.79 -> 0.36 at 0.1 px,
    1.23 -> 0.56 at 0.16 px, 1.21 -> 0.89 at 0.19 px; about neutral at 0.3 px). The refit is
    kept only when the points left out lie significantly outside it (else they were its own
    wall: a fat elbow's arm, fitted through the bend, turned 0.5 -> 2.9 degrees on what the
    partner's volume left of it; measured at 0.3 px: axis p90 1.58 -> 1.48 degrees, found 84.4 ->
    85.1 %, false 0.50 -> 0.45 a scene; p90 0.32 -> 0.38 and 0.59 -> 0.66 degree at 0.1 and 0.16
    px, medians unchanged or lower). Outside by one standard error of their mean, not three
    (measured on 40 scenes: axis p90 0.66 -> 0.60 and 1.08 -> 0.94 degree at 0.16 and 0.19 px,
    unchanged at 0, 0.1 and 0.3 px; on the ``--seed 100`` and ``200`` scenes 2.27 -> 2.08 and
    1.63 -> 1.53 degrees at 0.3 px, the rest within 0.01 degree and one cylinder). At an elbow the
    points left out of one arm go to the other, fitted short of the corner because the first had
    taken its wall there (measured on the ``activepick bench perception`` scenes: elbows' arms'
    axis p90 0.29 / 0.69 / 0.86 / 1.86 -> 0.26 / 0.57 / 0.56 / 1.83 degrees at 0.1 / 0.16 / 0.19 /
    0.3 px, every cylinder's 0.22 / 0.41 / 0.57 -> 0.19 / 0.36 / 0.50 at 0.1-0.19 px; on
    ``--seed 1 --scenes 30`` 1.08 -> 0.69 and 2.74 -> 2.12 at 0.19 and 0.3 px, 0.60 -> 0.67 at 0.16)."""
    pair_max_distance_m: float = Field(0.08, gt=0)
    max_gap_m: float = Field(0.025, gt=0)
    """Inliers further apart than this along the axis are different cylinders."""
    trim_slice_m: float = Field(0.01, ge=0)
    """The parts of a fit whose slices of this length lie outside its surface on average (mean
    outward residual over 0.4 inlier band: another pipe's surface inside the band at an elbow's
    bend or where two pipes touch) are cut off and the rest refitted (0 = never)."""
    merge_angle_deg: float = Field(5.0, gt=0)
    merge_radius_m: float = Field(0.005, ge=0)
    """Pieces of one pipe have radii within this (and axes within the angle and offset around it;
    an extension over a piece, ``extend_pieces``, changes a cylinder's radius by this at most).
    A fit over two coaxial cylinders (a cup stacked on a can) is cut where its residuals step
    only when its two sides differ by more (measured on mOSD: 13 -> 15 of 15 objects; the
    synthetic scenes' pipes unchanged at 0-0.19 px)."""
    merge_offset_m: float = Field(0.01, gt=0)
    merge_gap_m: float = Field(0.15, ge=0)
    """Pieces of one pipe split by an occluder are merged across gaps up to this long."""
    extend_pieces: bool = True
    """Extend each cylinder over the rest of its pipe beyond an occluder, the points on its
    surface past its ends (within ``merge_gap_m``) that no cylinder took
    (:func:`perception.cylinders.extend_along_axes`): a cross's run cut by the other one was
    fitted on its half (measured on the ``activepick bench perception`` scenes: axis p90 0.27 ->
    0.22, 0.68 -> 0.57, 1.49 -> 1.38 degrees at 0.1, 0.19, 0.3 px, crosses' 0.78 -> 0.46 and 1.68
    -> 1.42 at 0.19 and 0.3 px, found 95.8 -> 96.5 % at 0.16 px, the T 95 -> 100 % at 0.3 px; on
    ``--seed 1 --scenes 30`` 0.36 -> 0.32, 0.55 -> 0.51, 0.69 -> 0.62, 2.01 -> 1.68 degrees at 0.1
    to 0.3 px, on ``--seed 3`` 0.19 -> 0.16, 0.35 -> 0.30, 1.32 -> 1.21 at 0.1, 0.16, 0.3 px;
    unchanged noise-free, and the rest unchanged or better). Where the surface goes on past an end
    without a gap, only the points the extraction never had (another fit's band took them out of
    the pool first) that lie on no other cylinder: axis p90 at 0.3 px 1.27 -> 1.25 degrees
    (crosses' runs 1.21 -> 1.15), on ``--seed 1 --scenes 30`` 1.39 -> 1.27, on ``--seed 3``
    unchanged, the rest unchanged at every level."""
    claim_free: bool = True
    """Then each cylinder takes the points of its surface, inside its extent, that nobody holds,
    and is refitted (:func:`perception.cylinders.claim_free_points`): the extraction took them out
    of the pool with another cylinder's wide band (an elbow's second arm, a cross's run near the
    other one). Measured on the ``activepick bench perception`` scenes: axis p90 0.50 -> 0.47 and
    1.38 -> 1.27 degrees at 0.19 and 0.3 px (elbows' arms 1.83 -> 1.64, crosses' runs 1.42 ->
    1.21 at 0.3 px), the rest within 0.01; on ``--seed 1 --scenes 30`` 0.55 -> 0.50 and 1.58 ->
    1.39 at 0.16 and 0.3 px, found 89.7 -> 89.2 % at 0.3 px; on ``--seed 3`` 0.55 -> 0.48 and
    1.22 -> 0.95 at 0.19 and 0.3 px; the T and found otherwise unchanged, and so are the views
    ``bench active`` takes; 10-20 ms a parse."""
    claim_surface_share: float | None = Field(0.8, gt=0, le=1)
    """... and of the points inside its band whose normal fails the check, those with this share
    of their neighbours (within the normals' radius) on its surface (None: none of them). Under
    noise a normal is a plane fit to a patch as wide as a thin pipe, and fails on much of a
    pipe's camera-facing top. Measured on the ``activepick bench perception`` scenes: axis p90 at
    0.3 px 1.19 -> 0.92 degrees (crosses' runs 1.15 -> 0.50, elbows' arms 1.64 -> 1.04), 0.47 ->
    0.44 at 0.19 px, 0.18 -> 0.19 at 0.1 px; ``--seed 3`` 0.95 -> 0.84 at 0.3 px, ``--seed 1
    --scenes 30`` 1.27 -> 1.46 (fits of 100-200 mm of pipe on 500 true voxels move by half a degree
    with 30 more). Per cylinder at 0.3 px, 85 -> 70 of 554 above 1 degree on 90 scenes of seeds
    0-3, and 41 -> 31 of 231 on 40 held-out scenes of seeds 4 and 5, at 0.75 and 0.85 as well;
    two-view parse +25-45 ms."""
    drop_plane_ends: bool = True
    """Then each cylinder drops its inliers on a plane past the ends of the rest, and is refitted
    (:func:`perception.cylinders.drop_ends_on_planes`): the floor past an elbow arm's open end.
    Measured on the ``activepick bench perception`` scenes: axis p90 at 0.3 px 1.25 -> 1.19
    degrees (two elbows' arms 1.36 and 1.38 -> 0.77 and 0.97), radius p90 0.60 -> 0.67 mm; on
    ``--seed 1 --scenes 30`` and ``--seed 3`` the p90 unchanged (1.27, 0.95); the rest unchanged
    at every level."""
    drop_flat: bool = True
    """Last, a cylinder whose inliers a plane explains better is dropped
    (:func:`perception.cylinders.flatter_than_cylinder`): a piece of box wall or table border the
    plane stage left, which a cylinder touches within its noise-widened band across 90 degrees of
    its circle. Measured on 130 ``activepick bench perception`` scenes (seeds 0-5) at 0.3 px:
    false cylinders 75 -> 70 (0.58 -> 0.54 a scene), every found one unchanged. Refusing such
    fits already in the extraction dropped 20 false ones but lost pipes' first pieces (an
    elbow's short arm beside the bend: a plane fits a fragment as well)."""
    junction_gap_m: float = Field(0.01, ge=0)
    """Cylinders in different clusters whose axes pass within this of each other, inside both
    extents, are parts of one object (a T or an elbow cut at its junction by the normal check)."""
    junction_reach_m: float = Field(0.02, ge=0)
    """... each extent extended by the other's radius and this much."""

    @model_validator(mode="after")
    def _radii(self) -> CylinderConfig:
        if self.radius_min_m >= self.radius_max_m:
            raise ValueError(f"radius_min_m ({self.radius_min_m}) must be < radius_max_m ({self.radius_max_m})")
        return self


class MatchConfig(_Stage):
    """Template-graph matching (Algorithm 1)."""

    radius_tol_m: float = Field(0.003, gt=0)
    """Nodes are similar when their radii differ by less than this (over three times the fitted
    radius error's p90 at 0.3 px; 5 mm took a 29 mm elbow's arm for a 25 mm T's run, measured on the
    ``activepick bench perception --seed 100`` scenes at 0.19 px: T found 85 -> 90 %, one T on
    an elbow -> none; the default scenes unchanged) ..."""
    length_tol_m: float = Field(0.05, ge=0)
    """... and the observed length is at most the template's plus this (occlusion shortens,
    nothing lengthens)."""
    min_length_fraction: float = Field(0.25, ge=0, le=1)
    """... and at least this share of the template's length."""
    distance_tol_m: float = Field(0.02, gt=0)
    """Edges are similar when their centre distances differ by less than this plus the centre
    shift that the nodes' missing lengths allow."""
    angle_tol_deg: float = Field(10.0, gt=0, lt=90)
    """... and the angles between their axes differ by less than this."""
    line_tol_m: float = Field(0.015, gt=0)
    """A matched scene axis must pass within this of the posed template axis."""
    trials: int = Field(12, ge=1)
    """Runs of Algorithm 1 per object: every template node as the start (in a random order),
    with its most similar scene node, then its second most similar, ..."""
    min_completeness: float = Field(0.5, gt=0, le=1)
    """Share of template nodes matched for a detection."""
    min_matches: int = Field(2, ge=1)
    """Matched nodes a detection needs (at most the template's nodes); never fewer than two for
    a template of two or more nodes: a pose needs two non-parallel primitives (one suffices
    only for a one-node template)."""
    max_per_object: int = Field(2, ge=1)
    part_points: int = Field(40, ge=1)
    """With no match and the cloud's viewpoint known, one fitted part places the template when each
    other part's posed surface holds this many unfitted points (:func:`perception.target.from_one_part`;
    half the parser's default ``min_inliers``: a part seen too little for a fit)."""


class ParseConfig(_Stage):
    """Every stage of :func:`perception.parse_scene`."""

    seed: int = Field(0, ge=0, strict=True)
    """Seed of every random choice (a non-negative integer, as numpy's generators take)."""
    voxel: VoxelConfig = VoxelConfig()
    normals: NormalsConfig = NormalsConfig()
    planes: PlaneConfig = PlaneConfig()
    clusters: ClusterConfig = ClusterConfig()
    cylinders: CylinderConfig = CylinderConfig()
    matching: MatchConfig = MatchConfig()


def load_parse_config(path: str | Path | None) -> ParseConfig:
    """A :class:`ParseConfig` from a YAML file (missing keys take their defaults); defaults for None.

    Raises:
        FileNotFoundError: when the file does not exist.
        ValueError: when it is not YAML, or not a mapping of stages.
        pydantic.ValidationError: for unknown keys or bad values (the message names them).
    """
    if path is None:
        return ParseConfig()
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such config file: {path}" + (" (it is a folder)" if path.is_dir() else ""))
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not YAML: {str(e).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a parse configuration is a mapping of stages (voxel, planes, ...); got {data!r}")
    return ParseConfig.model_validate(data)
