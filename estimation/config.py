"""Configuration of the estimation stages: one pydantic model per stage, gathered under one root.

Every field has a documented default and a validator that rejects bad values (never clamps).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

_DEG = math.pi / 180.0


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class NoiseConfig(_Model):
    """Sensor noise the graph's factors are weighted with (standard deviations)."""

    encoder_sigma_rad: float = Field(0.1 * _DEG, gt=0, description="joint-encoder noise a joint, rad")
    corner_sigma_px: float = Field(0.5, gt=0, description="detected checkerboard corner, pixels")
    hand_eye_prior_rot_rad: float = Field(
        10.0 * _DEG, gt=0, description="prior on the hand-eye around its nominal value: rotation, rad"
    )
    hand_eye_prior_trans_m: float = Field(0.05, gt=0, description="... and translation, m")
    target_pose_rot_rad: float = Field(
        0.2 * _DEG, gt=0, description="a target pose measured by the camera as a whole: rotation, rad"
    )
    target_pose_trans_m: float = Field(0.001, gt=0, description="... and translation, m")
    tracker_rot_rad: float = Field(0.1 * _DEG, gt=0, description="tracked marker or board pose: rotation, rad")
    tracker_trans_m: float = Field(0.0005, gt=0, description="... and translation, m")
    marker_prior_rot_rad: float = Field(
        5.0 * _DEG, gt=0, description="prior on the flange marker's pose around its nominal value, rad"
    )
    marker_prior_trans_m: float = Field(0.02, gt=0, description="... and translation, m")
    joint_offset_rad: float = Field(
        0.1 * _DEG,
        gt=0,
        description="prior on each joint's zero offset (reading minus truth, the same in every view), rad: "
        "used when the graph estimates the offsets (views with joint readings and a kinematic model)",
    )
    odometry_rot_rad: float = Field(1.0 * _DEG, gt=0, description="base odometry between placements, rad")
    odometry_trans_m: float = Field(0.01, gt=0, description="... and translation, m")
    edge_kernel: Literal["huber", "cauchy", "none"] = Field(
        "cauchy", description="robust M-estimator on scan-to-scan edges (one wrong edge must not pull the rest)"
    )
    edge_kernel_k: float = Field(
        3.5,
        gt=0,
        description="robust threshold on an edge's whitened error norm. An honest 6-D edge's whitened norm is "
        "chi-distributed (6 dof: median 2.3, 95 % below 3.5; measured on simulated ICP edges: median 2.6), so a "
        "smaller threshold down-weights good edges too; a 5 cm wrong edge sits near 100",
    )
    edge_information_scale: float = Field(
        0.5,
        gt=0,
        le=1,
        description="factor on an ICP edge's correspondence information: neighbouring points' errors "
        "are correlated, so the raw sum of N correspondences is far too confident",
    )


class SolverConfig(_Model):
    """Levenberg-Marquardt settings (batch), and iSAM2's (views added one by one)."""

    max_iterations: int = Field(100, ge=1)
    relative_error_tol: float = Field(1e-10, gt=0)
    absolute_error_tol: float = Field(1e-12, ge=0)
    isam_relinearize_threshold: float = Field(
        1e-6,
        gt=0,
        description="iSAM2 relinearises a variable whose update exceeds this (tangent norm): far below the "
        "accuracy wanted, or it stops on a stale linearisation (1e-3, GTSAM's usual, left 0.2 mm, measured)",
    )
    isam_extra_updates: int = Field(
        5, ge=0, description="extra iSAM2 iterations after adding a view (each relinearises what moved)"
    )


class ObservabilityConfig(_Model):
    """When an unknown counts as not determined by the data (from its marginal against its prior)."""

    max_std_ratio: float = Field(
        0.5,
        gt=0,
        lt=1,
        description="a direction whose marginal standard deviation is more than this share of its prior's "
        "learned almost nothing from the data: the unknown is not observable",
    )
    min_rotation_rad: float = Field(
        5.0 * _DEG, gt=0, description="relative rotations smaller than this do not count as a rotation axis"
    )


class GraphConfig(_Model):
    """The factor graph shared by calibration and alignment."""

    noise: NoiseConfig = NoiseConfig()
    solver: SolverConfig = SolverConfig()
    observability: ObservabilityConfig = ObservabilityConfig()


class IcpConfig(_Model):
    """Scan-to-scan edges: KISS-ICP coarse step (seeded), Open3D refinement, overlap check."""

    voxel_m: float = Field(0.008, ge=0.002, le=0.05, description="voxel of the KISS-ICP map and downsampling, m")
    sensor_sigma_m: float = Field(0.003, gt=0, description="depth noise at working range, m: ICP kernel")
    max_range_m: float = Field(3.0, gt=0, description="farthest point used, m")
    min_range_m: float = Field(0.1, ge=0, description="nearest point used, m")
    coarse_max_distance_m: float = Field(
        0.03,
        gt=0,
        description="KISS-ICP correspondence distance, m: must cover the seed's error (kinematics and "
        "hand-eye: a centimetre or two at the scene), not only the sensor noise",
    )
    kiss_iterations: int = Field(15, ge=1, description="KISS-ICP iterations (a coarse step: few suffice)")
    refine: Literal["point_to_plane", "generalized", "none"] = Field("point_to_plane")
    refine_voxel_m: float = Field(0.004, gt=0, description="voxel of the clouds the refinement uses, m")
    refine_source_voxel_m: float = Field(
        0.005, gt=0, description="voxel of the refinement's source points, m (sparser than the target: speed)"
    )
    refine_coarse_distance_m: float = Field(
        0.0, ge=0, description="correspondence distance of a first, wide Huber refinement pass, m (0: none)"
    )
    refine_max_distance_m: float = Field(0.01, gt=0, description="correspondence distance of the refinement, m")
    refine_iterations: int = Field(20, ge=1)
    refine_kernel_m: float = Field(
        0.005, ge=0, description="Tukey threshold of the point-to-plane refinement, m (0: plain least squares)"
    )
    normal_radius_m: float = Field(0.015, gt=0, description="radius of the normal estimate, m")
    normal_max_nn: int = Field(16, ge=3, description="most neighbours of the normal estimate")
    visibility_margin_px: int = Field(
        8, ge=0, description="source points projecting this close to the target image's border are left out"
    )
    visibility_tolerance_m: float = Field(
        0.02, gt=0, description="source points farther than this behind the target's surface count as hidden"
    )
    visibility_tolerance_fine_m: float = Field(
        0.005, gt=0, description="... once the pair is aligned (a second, tight culling pass), m"
    )
    min_facing_cos: float = Field(
        0.1, ge=-1, lt=1, description="source surfaces must face the target camera: cos of the angle, > this"
    )
    min_overlap: float = Field(
        0.15, gt=0, le=1, description="share of source points with a correspondence for an edge to count"
    )
    min_points: int = Field(500, ge=10, description="fewest points a cloud needs to be registered")
    max_pairs_distance_m: float = Field(1.0, gt=0, description="camera centres farther apart than this are not paired")
    threads: int = Field(2, ge=1)

    @model_validator(mode="after")
    def _ranges(self) -> IcpConfig:
        if self.min_range_m >= self.max_range_m:
            raise ValueError(f"min_range_m ({self.min_range_m}) must be < max_range_m ({self.max_range_m})")
        return self


class CalibrationConfig(_Model):
    """``calibrate_hand_eye``: the graph, and what to do when the hand-eye is not observable."""

    graph: GraphConfig = GraphConfig()
    icp: IcpConfig = IcpConfig()
    raise_if_not_observable: bool = Field(
        True, description="raise NotObservableError rather than return a result flagged not observable"
    )
    estimate_joint_offsets: bool = Field(
        True,
        description="calibrate_hand_eye: the arm's per-joint zero offsets are unknowns of the graph (from the "
        "recording's joint readings), not error the views average out",
    )


class AlignmentConfig(_Model):
    """``align_views``: the graph, the ICP edges and the fused cloud."""

    graph: GraphConfig = GraphConfig()
    icp: IcpConfig = IcpConfig()
    estimate_hand_eye: bool = Field(True, description="keep the hand-eye an unknown (else held at its prior)")
    fused_voxel_m: float = Field(0.002, ge=0, description="voxel of the fused cloud, m (0: no downsampling)")
    fused_sensors: bool = Field(
        False, description="also give each fused point its camera's position (its viewing ray; tenths of a second)"
    )
    estimate_joint_offsets: bool = Field(
        True, description="align_views: the arm's per-joint zero offsets are unknowns (see CalibrationConfig)"
    )
    relinearize_edges: int = Field(
        1, ge=0, le=5, description="times the down-weighted ICP edges are re-run seeded by the graph's estimate"
    )
