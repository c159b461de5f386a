"""Parallel-jaw grasp candidates on cylinders, and their scores.

A grasp puts the tcp on a line through the cylinder's axis, the approach (tcp z) perpendicular
to the axis, the fingers closing (tcp y) across the diameter and the tcp x along the axis.
Candidates are sampled around the axis (approach angle) and along it, away from the cylinder's
free ends and from junctions with the object's other cylinders, for radii the open gripper can
straddle with clearance. The grasp depth puts the axis between the finger pads with the palm
clear of the surface. Scores favour clearance, an approach from above and distance from walls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from planning.errors import PlanningInputError
from planning.world import Obstacle, World


class GraspConfig(BaseModel):
    """Grasp sampling and scoring.

    Attributes:
        n_around: approach directions sampled around the axis (full circle).
        step_along_m: spacing of grasp points along the axis.
        clearance_m: free space wanted between each finger pad (open) and the surface, and
            between the palm and the surface.
        end_margin_m: extra distance kept from a free end (beyond half the finger width), and
            between the surface under the pads and the object's other cylinders (junctions).
        pregrasp_m: distance of the pre-grasp pose back along the approach.
        n_depth: grasp depths sampled, from the deepest (palm ``clearance_m`` off the surface) to
            the shallowest (fingertips ``min_overlap`` radii past the axis): a shallow grasp keeps
            the fingertips off what the pipe rests on and the wrist (camera) off the pipe.
        min_overlap: how far the fingertips reach past the axis at the shallowest, in radii.
        max_from_vertical_rad: approaches further than this from straight down are dropped.
        w_above, w_clearance, w_walls: weights of the score terms (each in [0, 1]).
        clearance_scale_m: clearance at which the clearance term saturates.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    n_around: int = Field(16, ge=1, le=360)
    step_along_m: float = Field(0.01, gt=0)
    clearance_m: float = Field(0.002, ge=0)
    end_margin_m: float = Field(0.005, ge=0)
    pregrasp_m: float = Field(0.05, gt=0, le=0.5)
    n_depth: int = Field(3, ge=1, le=20)
    min_overlap: float = Field(0.25, ge=0, le=1)
    max_from_vertical_rad: float = Field(np.deg2rad(100.0), gt=0, le=np.pi)
    w_above: float = Field(1.0, ge=0)
    w_clearance: float = Field(1.0, ge=0)
    w_walls: float = Field(0.5, ge=0)
    clearance_scale_m: float = Field(0.05, gt=0)


@dataclass(frozen=True)
class GripperGeometry:
    """What grasp sampling needs of a parallel gripper, in the tcp frame (approach = +z, close = y).

    Attributes:
        opening_m: distance between the finger pads when open.
        finger_width_m: extent of a finger along the tcp x axis.
        palm_z_m: z of the palm face (where the fingers start), negative: behind the tcp.
        tip_z_m: z of the fingertips.
    """

    opening_m: float
    finger_width_m: float
    palm_z_m: float
    tip_z_m: float

    @property
    def max_radius_m(self) -> float:
        return self.opening_m / 2


def gripper_geometry(robot, tcp_frame: str = "tcp") -> GripperGeometry:
    """The gripper's numbers read from the robot's model: finger boxes relative to the tcp frame."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    T_tcp = data.oMf[robot.frame_id(tcp_frame)]
    corners = []
    for g in robot.collision_model.geometryObjects:
        if "finger" not in g.name or not hasattr(g.geometry, "halfSide"):
            continue
        h = np.asarray(g.geometry.halfSide)
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        T = T_tcp.actInv(data.oMi[g.parentJoint] * g.placement).homogeneous
        corners.append(local @ T[:3, :3].T + T[:3, 3])
    if not corners:
        raise PlanningInputError(f"robot {robot.name!r} has no box-shaped finger geometry to grasp with")
    pts = np.vstack(corners)
    return GripperGeometry(
        opening_m=float(robot.gripper_opening_m),
        finger_width_m=float(np.ptp(pts[:, 0])),
        palm_z_m=float(pts[:, 2].min()),
        tip_z_m=float(pts[:, 2].max()),
    )


@dataclass(frozen=True)
class Grasp:
    """One grasp of a target cylinder.

    Attributes:
        target: the target object's id; part: name of the cylinder obstacle.
        T_base_grasp: tcp pose at the grasp (4, 4); T_base_pregrasp: ``pregrasp_m`` back.
        score: higher is better; terms: its components (above, clearance, walls).
        radius_m: the cylinder's; depth_m: the axis lies at tcp + depth_m * approach.
    """

    target: str
    part: str
    T_base_grasp: np.ndarray
    T_base_pregrasp: np.ndarray
    score: float
    terms: tuple[float, float, float]
    radius_m: float
    depth_m: float

    @property
    def approach(self) -> np.ndarray:
        return self.T_base_grasp[:3, 2].copy()


def _depth_range(radius_m: float, gripper: GripperGeometry, cfg: GraspConfig) -> tuple[float, float]:
    """Depths (axis at tcp + depth * z) from the palm ``clearance_m`` off the surface to the tips
    ``min_overlap`` radii past the axis."""
    deepest = max(0.0, radius_m + cfg.clearance_m + gripper.palm_z_m)
    return deepest, gripper.tip_z_m - cfg.min_overlap * radius_m


def max_graspable_radius(gripper: GripperGeometry, config: GraspConfig | None = None) -> float:
    """The largest cylinder radius the open gripper straddles with ``clearance_m`` to spare on
    each side and whose axis its fingers reach ``min_overlap`` radii past, palm clear."""
    cfg = config or GraspConfig()
    stroke = gripper.opening_m / 2 - cfg.clearance_m
    # Depth range non-empty: max(0, r + clearance + palm_z) <= tip_z - min_overlap * r.
    reach = (gripper.tip_z_m - gripper.palm_z_m - cfg.clearance_m) / (1 + cfg.min_overlap)
    if reach + cfg.clearance_m + gripper.palm_z_m < 0:  # the palm is never the limit below it
        reach = gripper.tip_z_m / cfg.min_overlap if cfg.min_overlap > 0 else np.inf
    return float(min(stroke, reach))


def fits_gripper(radius_m: float, gripper: GripperGeometry, config: GraspConfig | None = None) -> bool:
    """Whether a cylinder of ``radius_m`` is within :func:`max_graspable_radius`."""
    return radius_m <= max_graspable_radius(gripper, config) + 1e-12


def _pad_ring(T_base_part: np.ndarray, s: np.ndarray, radius_m: float, width_m: float, n: int = 24) -> np.ndarray:
    """Points (A, 3 n, 3) on a cylinder's surface under the pads of grasps centred at axial
    positions ``s`` (A,): three rings (the pads' two edges and their middle) of ``n`` points."""
    u, v, axis, c = (T_base_part[:3, k] for k in range(4))
    ang = np.arange(n) * 2 * np.pi / n
    around = radius_m * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)  # (n, 3)
    along = s[:, None] + np.array([-width_m / 2, 0.0, width_m / 2])[None, :]  # (A, 3)
    pts = c + along[:, :, None, None] * axis + around[None, None]  # (A, 3, n, 3)
    return pts.reshape(len(s), -1, 3)


def point_obstacle_distance(points: np.ndarray, ob: Obstacle) -> np.ndarray:
    """Distance (M,) from points (M, 3) to an obstacle's surface; 0 inside it."""
    T = ob.T_base_obstacle
    local = (points - T[:3, 3]) @ T[:3, :3]
    if ob.kind == "box":
        q = np.abs(local) - np.asarray(ob.size_m) / 2
        return np.linalg.norm(np.maximum(q, 0.0), axis=1)
    if ob.kind == "sphere":
        return np.maximum(np.linalg.norm(local, axis=1) - ob.size_m[0], 0.0)
    r, length = ob.size_m
    radial = np.maximum(np.linalg.norm(local[:, :2], axis=1) - r, 0.0)
    along = np.maximum(np.abs(local[:, 2]) - length / 2, 0.0)
    return np.hypot(radial, along)


def grasp_candidates(
    world: World, target: str, gripper: GripperGeometry, config: GraspConfig | None = None
) -> list[Grasp]:
    """Candidate grasps of ``target`` (an id or a template name), best score first.

    Returns an empty list when no part of the target fits the gripper.
    """
    cfg = config or GraspConfig()
    tid = world.resolve_target(target)
    parts = world.target_parts(tid)
    others = [o for o in world.obstacles if o.target != tid]
    walls = [o for o in others if o.role in ("box", "table")]
    out: list[Grasp] = []
    for part in parts:
        if part.kind != "cylinder":
            continue
        r, length = part.size_m
        if not fits_gripper(r, gripper, cfg):
            continue
        deepest, shallowest = _depth_range(r, gripper, cfg)
        depths = np.linspace(deepest, shallowest, cfg.n_depth) if cfg.n_depth > 1 else np.array([deepest])
        half = length / 2 - gripper.finger_width_m / 2 - cfg.end_margin_m
        if half < 0:
            continue
        n_along = int(np.floor(2 * half / cfg.step_along_m)) + 1
        s = (np.arange(n_along) - (n_along - 1) / 2) * cfg.step_along_m if n_along > 1 else np.zeros(1)
        T = part.T_base_obstacle
        axis, c = T[:3, 2], T[:3, 3]
        centres = c + s[:, None] * axis  # (A, 3)
        # Junctions: the pipe's surface under the pads (the finger width along the axis, all the
        # way round) must be real surface, ``end_margin_m`` off the object's other cylinders. (The
        # fingers and the hand themselves are checked against those cylinders exactly, later.)
        keep = np.ones(len(centres), dtype=bool)
        others_of_object = [o for o in parts if o is not part]
        if others_of_object:
            ring = _pad_ring(T, s, r, gripper.finger_width_m)  # (A, 3 * 24, 3)
            flat = ring.reshape(-1, 3)
            for o in others_of_object:
                d = point_obstacle_distance(flat, o).reshape(ring.shape[:2])
                keep &= d.min(axis=1) > cfg.end_margin_m
        centres = centres[keep]
        if not len(centres):
            continue
        # Approaches toward the axis, the first straight down as far as the axis allows (so that
        # the approach from above is always sampled, whatever the pipe's tilt).
        down = np.array([0.0, 0.0, -1.0]) - axis * -axis[2]
        u = down / np.linalg.norm(down) if np.linalg.norm(down) > 1e-6 else T[:3, 0]
        v = np.cross(axis, u)
        ang = np.arange(cfg.n_around) * 2 * np.pi / cfg.n_around
        dirs = np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v
        down = -dirs[:, 2]
        dirs = dirs[np.arccos(np.clip(down, -1, 1)) <= cfg.max_from_vertical_rad]
        if not len(dirs):
            continue
        # Every (centre, direction, flip of x about the axis, depth) combination, vectorised.
        m = 2 * len(depths)
        C = np.repeat(centres, len(dirs) * m, axis=0)
        Z = np.tile(np.repeat(dirs, m, axis=0), (len(centres), 1))
        X = np.tile(np.repeat(np.array([axis, -axis]), len(depths), axis=0), (len(centres) * len(dirs), 1))
        D = np.tile(depths, len(centres) * len(dirs) * 2)
        Y = np.cross(Z, X)
        P = C - D[:, None] * Z
        above = np.clip(-Z[:, 2], 0.0, 1.0)
        # distances depend on the centre only: once per centre, then repeated like C
        clearance = np.full(len(centres), np.inf)
        for o in others:
            clearance = np.minimum(clearance, point_obstacle_distance(centres, o) - r)
        wall_d = np.full(len(centres), np.inf)
        for o in walls:
            wall_d = np.minimum(wall_d, point_obstacle_distance(centres, o) - r)
        per_centre = len(dirs) * m
        clearance, wall_d = np.repeat(clearance, per_centre), np.repeat(wall_d, per_centre)
        clear_term = np.clip(clearance / cfg.clearance_scale_m, 0.0, 1.0)
        wall_term = np.clip(wall_d / cfg.clearance_scale_m, 0.0, 1.0)
        score = cfg.w_above * above + cfg.w_clearance * clear_term + cfg.w_walls * wall_term
        for k in range(len(C)):  # building the result objects, not a hot loop
            G = np.eye(4)
            G[:3, 0], G[:3, 1], G[:3, 2], G[:3, 3] = X[k], Y[k], Z[k], P[k]
            Pre = G.copy()
            Pre[:3, 3] = P[k] - cfg.pregrasp_m * Z[k]
            out.append(
                Grasp(
                    tid,
                    part.name,
                    G,
                    Pre,
                    float(score[k]),
                    (float(above[k]), float(clear_term[k]), float(wall_term[k])),
                    float(r),
                    float(D[k]),
                )
            )
    out.sort(key=lambda g: -g.score)
    return out
