"""The active-perception loop: look, align, parse, detect; look again where it matters; pick.

One loop drives a simulated rig and a real one: it sees the arm and the camera only through
:class:`robot.Arm` and :class:`perception.DepthCamera`. Per view it

1. captures a frame where the arm holds the camera and integrates it into the occupancy grid,
2. aligns all views so far in one graph (FK priors + hand-eye + ICP edges),
3. parses the fused cloud and matches the target's template,
4. stops when the best detection is complete enough or the view budget is spent, else
5. chooses the next view (next best view, or a baseline), plans a collision-free path there
   through known free space and executes it.

Then it plans the grasp on the detected object, treating still-unknown space in the box as an
obstacle, and executes it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from planning.errors import PlanningError, PlanningInputError
from planning.nbv import NBVConfig, ViewScore, cylinder_surface, score_view, views_around
from planning.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

Strategy = Literal["nbv", "random", "circle"]


class ActiveConfig(BaseModel):
    """The loop's settings; lengths in metres, angles in degrees where the name says so."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    strategy: Strategy = "nbv"
    completeness_goal: float = Field(0.9, gt=0, le=1, description="stop when the target's detection reaches it")
    max_views: int = Field(4, ge=1, description="view budget, the first view included")
    grid_voxel_m: float = Field(0.01, gt=0)
    grid_margin_m: float = Field(0.08, ge=0, description="grid reaches this far above the box's walls")
    view_distances_m: tuple[float, ...] = (0.40, 0.47)
    view_elevations_deg: tuple[float, ...] = (35.0, 50.0, 65.0, 80.0)
    view_azimuths: int = Field(12, ge=3, description="candidate azimuths around each centre")
    circle_elevation_deg: float = 50.0
    circle_distance_m: float = 0.45
    ik_restarts: int = Field(2, ge=0, description="IK restarts per candidate view")
    match_radius_tol_m: float = Field(
        0.003, gt=0, description="template and scene cylinders match within this radius (measured to ~1 mm)"
    )
    max_free_fraction: float = Field(
        0.1, ge=0, le=1, description="a detection whose template surface lies this much in seen-free space is dropped"
    )
    part_radius_tol_m: float = Field(
        0.004, gt=0, description="a seen cylinder this close to a template radius may be part of the target"
    )
    sigma_q_rad: float = Field(0.002, gt=0, description="joint-encoder noise for the FK priors")
    align: bool = True
    speed_scale: float = Field(0.5, gt=0, le=1)
    nbv: NBVConfig = NBVConfig()
    seed: int = 0


@dataclass(frozen=True, eq=False)
class ViewRecord:
    """One view taken: where the arm was, where the camera was estimated, why it was chosen."""

    index: int
    q: np.ndarray
    T_base_camera: np.ndarray
    score: ViewScore | None
    completeness: float
    detected: bool
    times_s: dict[str, float]


@dataclass(frozen=True, eq=False)
class ActiveResult:
    """What the loop did and found.

    Attributes:
        views: every view taken, in order.
        scene_model: the last parse (with the target's detections).
        detection: the best detection of the target template (None if never found).
        stop_reason: ``"complete"``, ``"budget"`` or ``"no reachable view"``.
        fused_base: the fused cloud (N, 3) in the base frame.
        T_base_camera: the aligned camera poses, one per view.
        T_flange_camera: the hand-eye after the last alignment.
        grasp: the grasp plan (None when not planned or it failed; see ``grasp_error``).
        timings_s: seconds per stage, summed over views.
    """

    views: tuple[ViewRecord, ...]
    scene_model: object
    detection: object | None
    stop_reason: str
    fused_base: np.ndarray
    T_base_camera: tuple[np.ndarray, ...]
    T_flange_camera: np.ndarray
    grid: OccupancyGrid
    grasp: object | None = None
    grasp_error: str | None = None
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def completeness(self) -> float:
        return 0.0 if self.detection is None else float(self.detection.completeness)


@dataclass(frozen=True)
class Workcell:
    """What is known of the cell before looking: the bin and the table (base frame).

    Attributes:
        T_base_box: pose of the box's inner floor centre; ``box_inner_m`` its inner size
            (x, y, wall height) and ``wall_m`` the wall thickness.
        T_base_table: pose of the table top's centre; ``table_size_m`` (x, y).
    """

    T_base_box: np.ndarray
    box_inner_m: tuple[float, float, float]
    wall_m: float
    T_base_table: np.ndarray
    table_size_m: tuple[float, float]

    def box_dict(self) -> dict:
        return {"T_base_box": self.T_base_box, "size_m": self.box_inner_m, "wall_m": self.wall_m}

    def table_dict(self) -> dict:
        return {"T_base_table": self.T_base_table, "size_m": self.table_size_m}

    @property
    def box_center_base(self) -> np.ndarray:
        """Centre of the box's inner volume."""
        return self.T_base_box[:3, 3] + self.T_base_box[:3, 2] * self.box_inner_m[2] / 2


def hypothesis_surface(template, detection, spacing_m: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples and outward normals of the template's cylinders at the detection's pose."""
    T = np.asarray(detection.pose)
    pts, normals = [], []
    for node in template.graph.nodes:
        c = T[:3, :3] @ node.center + T[:3, 3]
        a = T[:3, :3] @ node.axis
        p, n = cylinder_surface(c, a, node.radius_m, node.length_m, spacing_m)
        pts.append(p)
        normals.append(n)
    return np.concatenate(pts), np.concatenate(normals)


class ActivePerception:
    """The loop over one arm, one camera and one target template (see the module docstring).

    Args:
        robot: the arm's model (kinematics, limits, collision geometry).
        arm: any :class:`robot.Arm`.
        camera: any :class:`perception.DepthCamera` held by the arm.
        T_flange_camera: the hand-eye (calibrated, or the nominal one to be refined).
        hand_eye_cov: its (6, 6) covariance (GTSAM tangent order), e.g. the calibration's.
        template: the target's :class:`perception.templates.Template`.
        workcell: the bin and the table.
        config: the loop's settings.
        parse_config: the parser's settings (default: its defaults).
        progress: called with one line of text per step, for a terminal or a log.
    """

    def __init__(
        self,
        robot,
        arm,
        camera,
        T_flange_camera: np.ndarray,
        template,
        workcell: Workcell,
        config: ActiveConfig | None = None,
        parse_config=None,
        progress: Callable[[str], None] | None = None,
        hand_eye_cov: np.ndarray | None = None,
    ):
        if arm.joint_names != robot.joint_names:
            raise PlanningInputError(f"arm joints {arm.joint_names} differ from the model's {robot.joint_names}")
        self.robot, self.arm, self.camera = robot, arm, camera
        self.X = np.array(T_flange_camera, float)
        self.X_cov = None if hand_eye_cov is None else np.asarray(hand_eye_cov, float)
        self.template, self.workcell = template, workcell
        self.cfg = config or ActiveConfig()
        self.parse_config = parse_config
        self.progress = progress or (lambda line: None)
        self.rng = np.random.default_rng(self.cfg.seed)
        lo = workcell.box_center_base - np.array(workcell.box_inner_m) / 2 - workcell.wall_m
        hi = workcell.box_center_base + np.array(workcell.box_inner_m) / 2 + workcell.wall_m
        hi[2] += self.cfg.grid_margin_m
        self.grid = OccupancyGrid(lo, hi, self.cfg.grid_voxel_m)
        self._clouds_camera: list[np.ndarray] = []
        self._q: list[np.ndarray] = []
        self._views: list[ViewRecord] = []
        self._timings: dict[str, float] = {}

    # -- the loop -------------------------------------------------------------------------------

    def run(self, pick: bool = True) -> ActiveResult:
        """Look until the target is complete or the budget is spent, then (optionally) pick it."""
        score: ViewScore | None = None
        while True:
            state = self._look(score)
            detection = state["detection"]
            complete = detection is not None and detection.completeness >= self.cfg.completeness_goal
            if complete or len(self._views) >= self.cfg.max_views:
                stop = "complete" if complete else "budget"
                break
            score = self._next_view(detection)
            if score is None:
                stop = "no reachable view"
                break
        result = ActiveResult(
            views=tuple(self._views),
            scene_model=state["scene"],
            detection=detection,
            stop_reason=stop,
            fused_base=state["fused"],
            T_base_camera=state["T_base_camera"],
            T_flange_camera=state["X"],
            grid=self.grid,
            timings_s=dict(self._timings),
        )
        self.progress(f"stopped: {stop} after {len(self._views)} view(s), completeness {result.completeness:.2f}")
        if pick:
            result = self._pick(result)
        return result

    # -- one view -------------------------------------------------------------------------------

    def _timed(self, stage: str, t0: float) -> float:
        dt = time.perf_counter() - t0
        self._timings[stage] = self._timings.get(stage, 0.0) + dt
        return dt

    def _look(self, score: ViewScore | None) -> dict:
        from perception.depth import depth_to_cloud
        from perception.parse import parse_scene
        from perception.parse_config import MatchConfig
        from perception.templates import detect

        times: dict[str, float] = {}
        t0 = time.perf_counter()
        frame = self.camera.capture()
        q = np.asarray(self.arm.read_q(), float)
        times["capture"] = self._timed("capture", t0)
        cloud_camera = depth_to_cloud(frame.depth, frame.intrinsics)
        self._clouds_camera.append(cloud_camera)
        self._q.append(q)

        t0 = time.perf_counter()
        T_base_camera, fused, X = self._align()
        times["align"] = self._timed("align", t0)

        t0 = time.perf_counter()
        self.grid.integrate_depth(frame.depth, frame.intrinsics, T_base_camera[-1], stride=4, seed=self.cfg.seed)
        times["grid"] = self._timed("grid", t0)

        t0 = time.perf_counter()
        scene = parse_scene(fused, self.parse_config)
        self._last_scene = scene
        times["parse"] = self._timed("parse", t0)
        t0 = time.perf_counter()
        detections = detect(self.template, scene, MatchConfig(radius_tol_m=self.cfg.match_radius_tol_m), self.cfg.seed)
        detections = [d for d in detections if self._consistent_with_free_space(d)]
        scene = scene.with_detections(detections, time.perf_counter() - t0)
        times["detect"] = self._timed("detect", t0)
        best = max(detections, key=lambda d: (d.completeness, d.score), default=None)

        k = len(self._views)
        self._views.append(
            ViewRecord(
                k, q, T_base_camera[-1], score, 0.0 if best is None else best.completeness, best is not None, times
            )
        )
        found = "no detection" if best is None else f"{self.template.name} completeness {best.completeness:.2f}"
        self.progress(
            f"view {k + 1}: {len(fused)} fused points, {len(scene.cylinders)} cylinders, {found} "
            f"(parse {times['parse']:.2f} s, align {times['align']:.2f} s)"
        )
        return {"scene": scene, "detection": best, "fused": fused, "T_base_camera": T_base_camera, "X": X}

    def _align(self) -> tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray]:
        """Camera poses of all views so far, the fused cloud and the hand-eye."""
        from estimation.align import align_scans, fuse
        from estimation.errors import EstimationError
        from estimation.kinematics import flange_poses

        T_flange, cov = flange_poses(self.robot, np.array(self._q), self.cfg.sigma_q_rad)
        if self.cfg.align and len(self._q) >= 2:
            try:
                k = self.camera.intrinsics
                res = align_scans(
                    self._clouds_camera,
                    list(T_flange),
                    list(cov),
                    self.X,
                    hand_eye_cov=self.X_cov,
                    intrinsics=(k.fx, k.fy, k.cx, k.cy, k.width, k.height),
                )
                return res.T_base_camera, res.fused, res.T_flange_camera
            except EstimationError as e:  # keep the FK poses: a view is never lost to a failed edge
                self.progress(f"alignment failed ({e}); using forward kinematics")
        T = tuple(Tf @ self.X for Tf in T_flange)
        return T, fuse(self._clouds_camera, T, 0.002), self.X

    # -- choosing the next view -----------------------------------------------------------------

    def _candidates(self, detection) -> np.ndarray:
        cfg = self.cfg
        az = np.linspace(-np.pi, np.pi, cfg.view_azimuths, endpoint=False)
        el = np.radians(cfg.view_elevations_deg)
        centres = [self.workcell.box_center_base]
        if detection is not None:
            centres.insert(0, np.asarray(detection.pose)[:3, 3])
        return np.concatenate([views_around(c, cfg.view_distances_m, el, az) for c in centres])

    def _circle(self) -> np.ndarray:
        """The fixed circle of views around the box (the baseline), in order."""
        az = np.pi + np.linspace(0, 2 * np.pi, self.cfg.view_azimuths, endpoint=False)
        return views_around(
            self.workcell.box_center_base, [self.cfg.circle_distance_m], [np.radians(self.cfg.circle_elevation_deg)], az
        )

    def _consistent_with_free_space(self, detection) -> bool:
        """A detection whose template would stand in space the camera has seen through is wrong.

        The template's surface, moved half a voxel inward, lies behind every surface the camera
        saw; for the true object those points are never carved free. A hypothesis with more than
        ``max_free_fraction`` of them in free space is dropped (e.g. a T placed on a cross or on
        two crossing pipes, its branch where there is nothing).
        """
        pts, normals = hypothesis_surface(self.template, detection, spacing_m=self.grid.voxel_m)
        inner = pts - 0.5 * self.grid.voxel_m * normals
        flat, inside = self.grid.index(inner)
        if not inside.any():
            return True
        free = self.grid.states().reshape(-1)[flat[inside]] == FREE
        return float(free.mean()) <= self.cfg.max_free_fraction

    def _where_the_rest_may_be(self) -> np.ndarray:
        """Unknown voxels within the template's reach of every seen cylinder that could be part of it.

        Without a detection there is no pose to predict a surface from; but a cylinder of one of
        the template's radii may be a visible part of the target, and the rest of it must lie
        within the template's extent of that part.
        """
        nodes = self.template.graph.nodes
        radii = np.array([n.radius_m for n in nodes])
        ends = np.array([n.center + s * n.axis * n.length_m / 2 for n in nodes for s in (-1, 1)])
        reach = float(np.max(np.linalg.norm(ends[:, None] - ends[None], axis=-1)))
        parts = [
            c for c in self._last_scene.cylinders if np.min(np.abs(radii - c.radius_m)) <= self.cfg.part_radius_tol_m
        ]
        if not parts:
            return np.zeros((0, 3))
        unknown = self.grid.unknown_voxels()
        near = np.zeros(len(unknown), bool)
        for c in parts:
            near |= np.linalg.norm(unknown - np.asarray(c.center), axis=1) <= reach
        return unknown[near]

    def _q_now(self) -> np.ndarray:
        """The arm's reading, inside the joint limits (encoder noise can read past a limit)."""
        return np.clip(np.asarray(self.arm.read_q(), float), self.robot.lower, self.robot.upper)

    def _reach(self, T_base_camera: np.ndarray, q_seed: np.ndarray) -> np.ndarray | None:
        T_base_flange = T_base_camera @ np.linalg.inv(self.X)
        res = self.robot.ik(
            T_base_flange,
            "flange",
            q_seed=q_seed,
            seed=self.rng,
            max_restarts=self.cfg.ik_restarts,
            position_tol_m=1e-3,
            orientation_tol_rad=np.radians(0.5),
        )
        return res.q if res.success else None

    def _checker(self, with_unknown: bool):
        from planning.collision import CollisionChecker
        from planning.world import World, bin_obstacles, box, occupancy_obstacles

        wc = self.workcell
        obstacles = list(bin_obstacles(wc.T_base_box, wc.box_inner_m, wc.wall_m))
        obstacles.append(box("table", (*wc.table_size_m, 0.02), wc.T_base_table[:3, 3] - [0, 0, 0.01], role="table"))
        states = self.grid.states()
        blocked = (states == OCCUPIED) | ((states == UNKNOWN) if with_unknown else False)
        obstacles += occupancy_obstacles(blocked, self.grid.lower, self.grid.voxel_m)
        return CollisionChecker(self.robot, World(tuple(obstacles)))

    def _next_view(self, detection) -> ViewScore | None:
        """Choose, plan to and move to the next view; None when no candidate can be reached."""
        from planning.motion import MotionConfig, MotionPlanner
        from planning.timing import time_path

        t0 = time.perf_counter()
        q_now = self._q_now()
        if self.cfg.strategy == "circle":
            candidates = self._circle()
            taken = len(self._views) - 1  # the first view is not on the circle
            candidates = np.roll(candidates, -taken, axis=0)
        else:
            candidates = self._candidates(detection)
        checker = self._checker(with_unknown=True)
        states = self.grid.states()
        if detection is not None:
            hyp = hypothesis_surface(self.template, detection)
        else:
            hyp = (self._where_the_rest_may_be(), None)
        scored: list[tuple[float, np.ndarray, ViewScore]] = []
        for T in candidates:
            q = self._reach(T, q_now)
            if q is None or not checker.is_valid(q):
                continue
            motion = float(np.linalg.norm(q - q_now))
            s = score_view(self.grid, T, self.camera.intrinsics, *hyp, motion, self.cfg.nbv, states)
            scored.append((s.score, q, s))
            if self.cfg.strategy == "circle":
                break  # the next reachable view on the circle
        self._timed("nbv", t0)
        if not scored:
            return None
        if self.cfg.strategy == "random":
            order = list(self.rng.permutation(len(scored)))
        else:
            order = list(np.argsort([-s for s, _, _ in scored], kind="stable"))
        planner = MotionPlanner(checker, MotionConfig(timeout_s=1.0, seed=self.cfg.seed))
        for i in order:
            _, q_goal, s = scored[i]
            t1 = time.perf_counter()
            try:
                plan = planner.plan(q_now, q_goal)
            except PlanningError:
                self._timed("path", t1)
                continue
            traj = time_path(
                plan.path, self.robot.velocity_limits * self.cfg.speed_scale, self.robot.acceleration_limits
            )
            self._timed("path", t1)
            t1 = time.perf_counter()
            self.arm.execute(traj)
            self._timed("move", t1)
            self.progress(
                f"next view ({self.cfg.strategy}): score {s.score:.1f}, {s.hypothesis_unknown_seen} unknown target "
                f"samples, {s.unknown_voxels_seen} unknown voxels in view, {s.motion_rad:.2f} rad away"
            )
            return s
        return None

    # -- the pick -------------------------------------------------------------------------------

    def _pick(self, result: ActiveResult) -> ActiveResult:
        from dataclasses import replace

        from planning.grasp_planner import plan_grasp
        from planning.world import occupancy_obstacles, world_from_parse

        if result.detection is None:
            return replace(result, grasp_error="the target was never detected")
        t0 = time.perf_counter()
        world = world_from_parse(
            result.scene_model.to_json(), box=self.workcell.box_dict(), table=self.workcell.table_dict()
        )
        unknown = self.grid.states() == UNKNOWN
        # unknown space is an obstacle, except where the target's own cylinders are
        world = world.with_obstacles(
            occupancy_obstacles(unknown & ~self._near_target(world, result), self.grid.lower, self.grid.voxel_m)
        )
        try:
            plan = plan_grasp(self.robot, world, str(result.detection.object), q_start=self._q_now())
        except PlanningError as e:
            self._timed("grasp_plan", t0)
            self.progress(f"no grasp: {e}")
            return replace(result, grasp_error=f"{type(e).__name__}: {e}", timings_s=dict(self._timings))
        self._timed("grasp_plan", t0)
        t0 = time.perf_counter()
        self.arm.gripper_open()
        self.arm.execute(plan.approach)
        self.arm.gripper_close()
        self.arm.execute(plan.retreat)
        self._timed("grasp_execute", t0)
        self.progress(
            f"picked object {result.detection.object}: grasp planned in {plan.timings_s.get('total_s', 0):.2f} s"
        )
        return replace(result, grasp=plan, timings_s=dict(self._timings))

    def _near_target(self, world, result: ActiveResult) -> np.ndarray:
        """Voxels within 2 voxels of the target's cylinders (they are the target, not unknown)."""
        mask = np.zeros(self.grid.shape, bool)
        for ob in world.target_parts(str(result.detection.object)):
            r, length = ob.size_m[:2]
            centres = self.grid.centers(np.arange(mask.size))
            T = ob.T_base_obstacle
            local = (centres - T[:3, 3]) @ T[:3, :3]
            radial = np.linalg.norm(local[:, :2], axis=1)
            near = (radial < r + 2 * self.grid.voxel_m) & (np.abs(local[:, 2]) < length / 2 + 2 * self.grid.voxel_m)
            mask |= near.reshape(self.grid.shape)
        return mask
