"""The active-perception loop: look, align, parse, detect; look again where it matters; pick.

One loop drives a simulated rig and a real one: it sees the arm and the camera only through
:class:`robot.Arm` and :class:`perception.DepthCamera`. Per view it

1. captures a frame where the arm holds the camera and integrates it into the occupancy grid,
2. aligns all views so far in one graph (FK priors + hand-eye + ICP edges),
3. parses the fused cloud inside the box, with settings the target's smallest part can meet
   (:func:`perception.target.parse_config_for`), and matches the target's template; a match whose surface
   stands in space seen free, or one of its parts going on through a junction in the points
   (a cross whose fourth arm was seen but not fitted, :func:`perception.target.goes_on_through`), is dropped;
   a part fitted on one side of a junction only but seen past it in the points counts whole
   (:func:`perception.target.seen_across_junctions`); with no match at all, one fitted part and
   enough unfitted points on the others at a pose that part allows are a detection
   (:func:`perception.target.from_one_part`: a T's run, its branch under another pipe),
4. stops when the best detection is complete enough, and the place where a look-alike would
   differ (a cross's fourth arm beside a T's run) has been seen, or one view went to see it, or
   (next best view) no reachable view would show enough of it; or when the view budget is
   spent; else
5. chooses the next view (next best view, or a baseline), plans a collision-free path there
   through known free space and executes it.

The next best view predicts where the rest of the target is: the template at the detection's
pose, or, with no detection yet, the template at every pose a seen part of it allows, minus
the poses that would stand in space seen free or outside the box. Candidates look at those
predicted parts and at the box; each is scored by the predicted surface it would see through
the grid (the box's walls and floor, known from the cell, hide what is behind them).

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

from perception.target import (
    from_one_part,
    goes_on_through,
    look_alike_axes,
    parse_config_for,
    part_hypotheses,
    seen_across_junctions,
)
from planning.errors import PlanningError, PlanningInputError
from planning.nbv import NBVConfig, ViewScore, ViewScorer, posed, rank_views, template_surface, views_around
from planning.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

Strategy = Literal["nbv", "random", "circle"]
_SURFACE_SPACING_M = 0.004  # template surface samples tested against the depth images
_MIN_FACING = 0.3  # only samples facing a view this much (cosine) are tested: grazing ones see past the pipe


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
    circle_elevations_deg: tuple[float, ...] = Field(
        (50.0, 65.0, 80.0), min_length=1, description="the circle's view per azimuth: the first reachable of these"
    )
    circle_distance_m: float = Field(0.45, gt=0)
    ik_restarts: int = Field(2, ge=0, description="IK restarts per candidate view")
    match_radius_tol_m: float = Field(
        0.002,
        gt=0,
        description="template and scene cylinders match within this radius: the fits of a 1.2 cm T's parts on "
        "the loop's fused clouds (bench active's scenes, 84 fits) err by 0.09 mm median, 0.47 mm p95; at 3 mm a "
        "1.45 cm cross with a hidden arm passed for the T",
    )
    max_free_fraction: float = Field(
        0.1, ge=0, le=1, description="a part hypothesis whose surface lies this much in seen-free voxels is dropped"
    )
    max_seen_through: float = Field(
        0.1,
        ge=0,
        le=1,
        description="a detection whose template surface the depth images see through at this share of the rays "
        "that reach it is dropped: on bench active's scenes (seeds 0-59, 79 raw detections) true ones reach "
        "0.053, wrong complete ones 0.13-0.42 (the grid's voxels gave 0.099 and from 0.11)",
    )
    seen_through_margin_m: float = Field(
        0.01, gt=0, description="a return this far beyond a template surface point sees through it (noise, pose error)"
    )
    max_look_alike_unseen: float = Field(
        0.5,
        ge=0,
        le=1,
        description="a complete detection ends the search only when no more than this share of the place a "
        "look-alike's extra part would take (a cross's fourth arm beside a T) is still unknown, or once one view "
        "went to see it",
    )
    part_radius_tol_m: float = Field(
        0.004, gt=0, description="a seen cylinder this close to a template radius may be part of the target"
    )
    hypothesis_angles: int = Field(12, ge=1, description="turns about a seen part's axis tried for the rest")
    max_outside_box_fraction: float = Field(
        0.05, ge=0, le=1, description="a part hypothesis with more of its surface outside the box is dropped"
    )
    min_view_change_m: float = Field(
        0.05, ge=0, description="a candidate this close to a view taken (and looking within the angle) is not new"
    )
    min_view_change_deg: float = Field(15.0, ge=0, le=180)
    grasp_clearance_m: float = Field(
        0.08, gt=0, description="when unknown space blocks every grasp, the next view looks this far around the target"
    )
    sigma_q_rad: float = Field(0.002, gt=0, description="joint-encoder noise for the FK priors")
    depth_edge_jump: float | None = Field(
        None,
        gt=0,
        lt=1,
        description="drop the depth pixels at a jump of this share of their depth from every frame (e.g. 0.01 on "
        "a real camera, whose silhouette pixels mix two surfaces: perception.depth.depth_edges). Off by "
        "default: the simulated cameras have no mixed pixels, and on bench active's scenes 0.01 took the "
        "rims of the partly hidden parts too (NBV 2.70 -> 3.37 views, found in 4 views 90 -> 77 %)",
    )
    align: bool = True
    speed_scale: float = Field(0.5, gt=0, le=1)
    wall_clearance_m: float = Field(
        0.006,
        ge=0,
        description="the parse sees only points inside the box's inner walls by at least this (the walls are "
        "known; left in, a wall the plane search misses joins every pipe touching it in one cluster)",
    )
    min_part_seen: float = Field(
        0.5,
        gt=0,
        le=1,
        description="with the parser's defaults, a cylinder (and a cluster) needs no more points than this share "
        "of the template's smallest part's camera-facing side gives (see parse_config_for)",
    )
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

    def inside(self, points: np.ndarray, wall_clearance_m: float = 0.0) -> np.ndarray:
        """Mask of points inside the box's inner walls by ``wall_clearance_m``, above its floor's underside.

        The loop parses only these: the target lies in the box, and the walls and the table are
        known. Left in the cloud, a wall the parser's plane search misses (it may find two walls
        of five) is one surface with every pipe touching it: a cluster so large that the cylinder
        search gives up on it, and the target's cylinders are never fitted. The floor stays: its
        plane is found reliably, and pipes lie on it.
        """
        T = self.T_base_box
        local = (np.asarray(points, float) - T[:3, 3]) @ T[:3, :3]
        half = np.array(self.box_inner_m[:2]) / 2 - wall_clearance_m
        return np.all(np.abs(local[:, :2]) < half, axis=1) & (local[:, 2] > -self.wall_m)

    @property
    def box_center_base(self) -> np.ndarray:
        """Centre of the box's inner volume."""
        return self.T_base_box[:3, 3] + self.T_base_box[:3, 2] * self.box_inner_m[2] / 2


def hypothesis_surface(template, detection, spacing_m: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples and outward normals of the template's cylinders at the detection's pose."""
    return posed(*template_surface(template, spacing_m), np.asarray(detection.pose))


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
        parse_config: the parser's settings (default: its defaults with point minimums the
            template's smallest part can meet, :func:`perception.target.parse_config_for`).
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
        # the defaults are for thicker pipes than a thin target's short parts (see parse_config_for)
        self.parse_config = parse_config or parse_config_for(template, min_part_seen=self.cfg.min_part_seen)
        self.progress = progress or (lambda line: None)
        self.rng = np.random.default_rng(self.cfg.seed)
        lo = workcell.box_center_base - np.array(workcell.box_inner_m) / 2 - workcell.wall_m
        hi = workcell.box_center_base + np.array(workcell.box_inner_m) / 2 + workcell.wall_m
        hi[2] += self.cfg.grid_margin_m
        self.grid = OccupancyGrid(lo, hi, self.cfg.grid_voxel_m)
        self._clouds_camera: list[np.ndarray] = []
        self._depths: list[tuple[np.ndarray, object]] = []  # (depth image, intrinsics) per view
        self._alignment = None  # the views' incremental alignment (estimation.align.IncrementalAlignment)
        self._alignment_failed = False
        self._q: list[np.ndarray] = []
        self._views: list[ViewRecord] = []
        self._timings: dict[str, float] = {}
        self._last_score: ViewScore | None = None
        self._circle_next = 1  # the circle's next azimuth (0 is where the first view stands)
        self._box_shell, self._box_inside = self._box_voxels()
        # no flange pose farther from the base than any configuration reaches: skip its IK (the
        # sampled farthest reach plus 2 cm, as samples fall short of the true farthest)
        reach = robot.fk_batch(robot.random_q(np.random.default_rng(0), 4000), "flange")[:, :3, 3]
        self._max_reach_m = float(np.linalg.norm(reach, axis=1).max()) + 0.02

    # -- the loop -------------------------------------------------------------------------------

    @property
    def views(self) -> tuple[ViewRecord, ...]:
        """The views taken so far (what a report keeps when the loop stops on an error)."""
        return tuple(self._views)

    def run(self, pick: bool = True) -> ActiveResult:
        """Look until the target is complete or the budget is spent, then (optionally) pick it."""
        score: ViewScore | None = None
        looked = False  # whether the last view went to see where a look-alike would differ
        while True:
            state = self._look(score)
            detection = state["detection"]
            complete = self._complete(detection, looked)
            if complete or len(self._views) >= self.cfg.max_views:
                stop = "complete" if complete else "budget"
                break
            looked = self._reaches_goal(detection)
            score = self._next_view(detection)
            if score is None:
                # complete, and no view can show where a look-alike would differ: taken as it is
                stop = "complete" if looked else "no reachable view"
                break
        result = self._result(state, stop)
        self.progress(f"stopped: {stop} after {len(self._views)} view(s), completeness {result.completeness:.2f}")
        if not pick:
            return result
        result = self._pick(result)
        # unknown space around the target blocks every grasp: look there, while the budget lasts
        while result.grasp is None and result.detection is not None and len(self._views) < self.cfg.max_views:
            score = self._next_view(result.detection, around_target=True)
            if score is None:
                break
            state = self._look(score)
            detection = state["detection"]
            if not self._complete(detection, looked=True):
                break  # the target is no longer complete: keep the pick that was tried
            result = self._pick(self._result(state, stop))
        return result

    def effective_config(self) -> dict:
        """The loop's and its parser's settings as they run (JSON types): for the report beside the results."""
        return {"loop": self.cfg.model_dump(mode="json"), "parse": self.parse_config.model_dump(mode="json")}

    def _complete(self, detection, looked: bool) -> bool:
        """Whether the detection is complete and the place where a look-alike would differ is seen enough.

        One view goes to see that place (``looked``: the last one did); the place may be hidden
        from every view (under another pipe), so after it the detection is taken as it is. The
        next best view does not go when no reachable view would show enough of the place to
        settle it (:meth:`_next_view`).
        """
        if not self._reaches_goal(detection):
            return False
        if looked:
            return True
        if self._look_alike_to_see(detection) > 0:
            self.progress(f"{self.template.name} complete, but where a look-alike would go on is not seen yet")
            return False
        return True

    def _reaches_goal(self, detection) -> bool:
        """Whether there is a detection and its completeness reaches the goal."""
        return detection is not None and detection.completeness >= self.cfg.completeness_goal

    def _look_alike_to_see(self, detection) -> float:
        """How many of the unknown samples of the place a look-alike would take a view must show
        for the place to count as seen (``max_look_alike_unseen``); 0 or less: it is seen."""
        points, unknown = self._look_alike_place(detection)
        return float(unknown.sum() - np.floor(self.cfg.max_look_alike_unseen * len(points)))

    def _look_alike_place(self, detection) -> tuple[np.ndarray, np.ndarray]:
        """Points (N, 3) inside the grid along where a look-alike's extra part would be, and which are unknown.

        A T whose branch's mirror place through its run is hidden may be a cross whose fourth arm
        lies under another pipe: only a view of that place tells (seen free; or its points show
        the arm, :func:`perception.target.goes_on_through`).
        """
        axis = look_alike_axes(self.template, detection.pose, self.grid.voxel_m)
        flat, inside = self.grid.index(axis)
        return axis[inside], self._seen_states().reshape(-1)[flat[inside]] == UNKNOWN

    def _result(self, state: dict, stop: str) -> ActiveResult:
        return ActiveResult(
            views=tuple(self._views),
            scene_model=state["scene"],
            detection=state["detection"],
            stop_reason=stop,
            fused_base=state["fused"],
            T_base_camera=state["T_base_camera"],
            T_flange_camera=state["X"],
            grid=self.grid,
            timings_s=dict(self._timings),
        )

    # -- one view -------------------------------------------------------------------------------

    def _timed(self, stage: str, t0: float) -> float:
        dt = time.perf_counter() - t0
        self._timings[stage] = self._timings.get(stage, 0.0) + dt
        return dt

    def _look(self, score: ViewScore | None) -> dict:
        from perception.depth import depth_to_cloud, drop_depth_edges
        from perception.parse import parse_scene
        from perception.parse_config import MatchConfig
        from perception.templates import detect

        times: dict[str, float] = {}
        t0 = time.perf_counter()
        frame = self.camera.capture()
        q = np.asarray(self.arm.read_q(), float)
        times["capture"] = self._timed("capture", t0)
        jump = self.cfg.depth_edge_jump
        depth = frame.depth if jump is None else drop_depth_edges(frame.depth, jump)
        cloud_camera = depth_to_cloud(depth, frame.intrinsics)
        self._clouds_camera.append(cloud_camera)
        self._depths.append((depth, frame.intrinsics))
        self._q.append(q)

        t0 = time.perf_counter()
        T_base_camera, fused, X = self._align()
        times["align"] = self._timed("align", t0)

        t0 = time.perf_counter()
        self.grid.integrate_depth(depth, frame.intrinsics, T_base_camera[-1], stride=4, seed=self.cfg.seed)
        times["grid"] = self._timed("grid", t0)

        t0 = time.perf_counter()
        scene = parse_scene(fused[self.workcell.inside(fused, self.cfg.wall_clearance_m)], self.parse_config)
        self._last_scene = scene
        times["parse"] = self._timed("parse", t0)
        t0 = time.perf_counter()
        # one-sided matches are kept (completeness counts their hidden side half): the free-space check
        # tells a T seen on one side of its junction from an elbow, and NBV aims at the rest. A
        # part seen past a junction in the points, too little for a fit, counts whole: with the
        # pose known, half the points a free fit needs show the surface is there. The review runs
        # inside the matcher, so that of a T's run and branch seen equally long the right
        # assignment wins
        match = MatchConfig(radius_tol_m=self.cfg.match_radius_tol_m)
        min_points = self.parse_config.cylinders.min_inliers // 2

        def review(d):
            if not self._consistent_with_free_space(d, T_base_camera) or goes_on_through(self.template, d, scene):
                return None
            return seen_across_junctions(self.template, d, scene, min_points)

        detections = detect(self.template, scene, match, self.cfg.seed, one_sided=True, review=review)
        if not detections:
            detections = from_one_part(self.template, scene, min_points, self.cfg.match_radius_tol_m, review)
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
        """Camera poses of all views so far, the fused cloud and the hand-eye.

        Each view is one iSAM2 update of the alignment graph (its scan registered onto the earlier
        scans near it), not a new batch solve of every view.
        """
        from estimation.align import IncrementalAlignment, fuse
        from estimation.errors import EstimationError
        from estimation.kinematics import flange_poses

        if self.cfg.align and not self._alignment_failed:
            if self._alignment is None:
                k = self.camera.intrinsics
                self._alignment = IncrementalAlignment(
                    self.X, hand_eye_cov=self.X_cov, intrinsics=(k.fx, k.fy, k.cx, k.cy, k.width, k.height)
                )
            try:  # only the new view: the earlier ones are in the graph
                T_flange, cov = flange_poses(self.robot, self._q[-1], self.cfg.sigma_q_rad)
                est = self._alignment.add_view(self._clouds_camera[-1], T_flange[0], cov[0])
                return est.T_base_camera, self._alignment.fused(), est.T_flange_camera
            except EstimationError as e:  # keep the FK poses: a view is never lost to a failed edge
                self.progress(f"alignment failed ({e}); forward kinematics from here on")
                self._alignment_failed = True
        T_flange, _ = flange_poses(self.robot, np.array(self._q), self.cfg.sigma_q_rad)
        T = tuple(Tf @ self.X for Tf in T_flange)
        return T, fuse(self._clouds_camera, T, 0.002), self.X

    # -- choosing the next view -----------------------------------------------------------------

    def _candidates(self, detection, hidden_centres=()) -> np.ndarray:
        """Views around the detection, around where each part's rest may be, and around the box."""
        cfg = self.cfg
        az = np.linspace(-np.pi, np.pi, cfg.view_azimuths, endpoint=False)
        el = np.radians(cfg.view_elevations_deg)
        centres = [*hidden_centres, self.workcell.box_center_base]
        if detection is not None:
            centres.insert(0, np.asarray(detection.pose)[:3, 3])
        return np.concatenate([views_around(c, cfg.view_distances_m, el, az) for c in centres])

    def _hidden_centres(self, parts, states: np.ndarray, most: int = 2) -> list[np.ndarray]:
        """Where the rest of each part may be: the centre of its hypotheses' still-unknown samples.

        Only the ``most`` parts with the most unknown samples get their own candidates.
        """
        found = []
        for pts, _ in parts:
            p = pts.reshape(-1, 3)
            flat, inside = self.grid.index(p)
            unknown = ~inside | (states.reshape(-1)[flat] == UNKNOWN)
            if unknown.any():
                found.append((int(unknown.sum()), p[unknown].mean(axis=0)))
        found.sort(key=lambda f: -f[0])
        return [c for _, c in found[:most]]

    def _is_new(self, T_base_camera: np.ndarray) -> bool:
        """A view not already taken: away from every view so far, or looking another way."""
        cos_min = np.cos(np.radians(self.cfg.min_view_change_deg))
        for v in self._views:
            near = np.linalg.norm(v.T_base_camera[:3, 3] - T_base_camera[:3, 3]) < self.cfg.min_view_change_m
            if near and float(v.T_base_camera[:3, 2] @ T_base_camera[:3, 2]) > cos_min:
                return False
        return True

    def _circle(self) -> list[np.ndarray]:
        """The fixed circle of views around the box (the baseline), from the azimuth after the last one taken.

        The circle's azimuths start at the first view's; per azimuth, the views at the circle's
        elevations in order (the first reachable one is taken).
        """
        cfg, c = self.cfg, self.workcell.box_center_base
        d = self._views[0].T_base_camera[:3, 3] - c
        step = 2 * np.pi / cfg.view_azimuths
        order = [(self._circle_next + k) % cfg.view_azimuths for k in range(cfg.view_azimuths)]
        az0 = np.arctan2(d[1], d[0])
        el = np.radians(cfg.circle_elevations_deg)
        return [views_around(c, [cfg.circle_distance_m], el, [az0 + k * step]) for k in order]

    def _box_voxels(self) -> tuple[np.ndarray, np.ndarray]:
        """Voxels of the box's floor and walls (known before looking, they hide what is behind
        them), and those inside it below the walls' top (where unseen pipes may lie)."""
        wc, v = self.workcell, self.grid.voxel_m
        T = wc.T_base_box
        local = (self.grid.centers(np.arange(int(np.prod(self.grid.shape)))) - T[:3, 3]) @ T[:3, :3]
        hx, hy, h = wc.box_inner_m[0] / 2, wc.box_inner_m[1] / 2, wc.box_inner_m[2]
        out = (
            (np.abs(local[:, 0]) <= hx + wc.wall_m + v / 2)
            & (np.abs(local[:, 1]) <= hy + wc.wall_m + v / 2)
            & (local[:, 2] >= -wc.wall_m - v / 2)
            & (local[:, 2] <= h + v / 2)
        )
        inner = (
            (np.abs(local[:, 0]) < hx - v / 2)
            & (np.abs(local[:, 1]) < hy - v / 2)
            & (local[:, 2] > v / 2)
            & (local[:, 2] <= h + v / 2)
        )
        return (out & ~inner).reshape(self.grid.shape), inner.reshape(self.grid.shape)

    def _seen_states(self) -> np.ndarray:
        """The grid's states with the box's floor and walls occupied (for lines of sight)."""
        states = self.grid.states()
        states[self._box_shell] = OCCUPIED
        return states

    def _consistent_with_free_space(self, detection, T_base_camera: tuple[np.ndarray, ...]) -> bool:
        """A detection whose template would stand in space the camera has seen through is wrong.

        Each view's depth image is read where the template's surface (facing that view) projects:
        a return well beyond the surface saw through it. A detection seen through on more than
        ``max_seen_through`` of the rays that reach its surface is dropped (e.g. a T placed on a
        cross or on two crossing pipes, its branch where there is nothing). Pixels, not voxels:
        a 1 cm voxel straddles a 12 mm pipe's surface, and rays grazing past it carve it free.
        """
        from perception.visibility import depth_evidence

        pts, normals = hypothesis_surface(self.template, detection, spacing_m=_SURFACE_SPACING_M)
        frames = [(depth, k, T) for (depth, k), T in zip(self._depths, T_base_camera, strict=True)]
        ev = depth_evidence(pts, normals, frames, depth_margin_m=self.cfg.seen_through_margin_m, min_facing=_MIN_FACING)
        return ev.free_fraction <= self.cfg.max_seen_through

    def _free_fraction(self, points: np.ndarray, normals: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Share of each hypothesis' surface samples ((H, S, 3) or (S, 3)) inside seen-free voxels.

        The samples are moved half a voxel inward: the true object's surface lies behind every
        surface the camera saw, so its inner side is never carved free.
        """
        inner = np.asarray(points).reshape(-1, np.shape(points)[-2], 3)
        inner = inner - 0.5 * self.grid.voxel_m * np.asarray(normals).reshape(inner.shape)
        flat, inside = self.grid.index(inner)
        free = inside & (states.reshape(-1)[flat] == FREE)
        return free.sum(axis=1) / np.maximum(inside.sum(axis=1), 1)

    def _outside_box_fraction(self, points: np.ndarray) -> np.ndarray:
        """Share of each hypothesis' samples (H, S, 3) below the box's floor or beyond its walls."""
        wc, tol = self.workcell, self.grid.voxel_m / 2
        T = wc.T_base_box
        local = (np.asarray(points) - T[:3, 3]) @ T[:3, :3]
        half = np.array(wc.box_inner_m[:2]) / 2 + tol
        out = (local[..., 2] < -tol) | np.any(np.abs(local[..., :2]) > half, axis=-1)
        return out.mean(axis=-1)

    def _part_hypotheses(self, states: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per seen part of the target, the template's surface at every pose that part allows.

        A part is a seen cylinder of one of the template's radii; its poses
        (:func:`perception.target.part_hypotheses`) are kept only when their surface does not stand in
        space seen free, nor outside the box. Returns, per part with poses left, the samples
        and normals (H, S, 3) each.
        """
        cfg = self.cfg
        pts0, normals0 = template_surface(self.template, self.grid.voxel_m)
        out = []
        for c in self._last_scene.cylinders:
            poses = part_hypotheses(
                self.template,
                c.center,
                c.axis,
                c.length_m,
                c.radius_m,
                radius_tol_m=cfg.part_radius_tol_m,
                angles=cfg.hypothesis_angles,
            )
            if not len(poses):
                continue
            pts, normals = posed(pts0, normals0, poses)
            ok = (self._free_fraction(pts, normals, states) <= cfg.max_free_fraction) & (
                self._outside_box_fraction(pts) <= cfg.max_outside_box_fraction
            )
            if ok.any():
                out.append((pts[ok], normals[ok]))
        return out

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

    def _scorer(
        self, detection, states: np.ndarray, around_target: bool = False
    ) -> tuple[ViewScorer, list[np.ndarray]]:
        """The score of views for what is hidden now, and the centres where the hidden rest may be.

        ``around_target``: what is hidden is the unknown space within ``grasp_clearance_m`` of the
        detected target (where the gripper must pass), not the target itself.
        """
        k, nbv = self.camera.intrinsics, self.cfg.nbv
        if around_target:
            from scipy.spatial import cKDTree

            surface, _ = hypothesis_surface(self.template, detection, spacing_m=self.grid.voxel_m)
            unknown = self.grid.centers(np.flatnonzero((states == UNKNOWN).reshape(-1)))
            dist, _ = cKDTree(surface).query(unknown, distance_upper_bound=self.cfg.grasp_clearance_m)
            near = unknown[np.isfinite(dist)]
            return ViewScorer(self.grid, k, near, None, nbv, states, self._box_inside), [
                np.asarray(detection.pose)[:3, 3]
            ]
        if self._reaches_goal(detection):
            points, unknown = self._look_alike_place(detection)  # complete, but it may be a look-alike
            return ViewScorer(self.grid, k, points[unknown], None, nbv, states, self._box_inside), [points.mean(axis=0)]
        if detection is not None:
            return ViewScorer(
                self.grid, k, *hypothesis_surface(self.template, detection), nbv, states, self._box_inside
            ), []
        parts = self._part_hypotheses(states)
        if not parts:
            return ViewScorer(self.grid, k, self._where_the_rest_may_be(), None, nbv, states, self._box_inside), []
        pts = np.concatenate([p.reshape(-1, p.shape[-2], 3) for p, _ in parts])
        normals = np.concatenate([n.reshape(-1, n.shape[-2], 3) for _, n in parts])
        # each seen part is as likely to be the target's, however many poses it allows
        weights = np.concatenate([np.full(len(p), 1.0 / len(p)) for p, _ in parts])
        scorer = ViewScorer(self.grid, k, pts, normals, nbv, states, self._box_inside, weights)
        return scorer, self._hidden_centres(parts, states)

    def reachable_box_views(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(T_base_camera, q) of every candidate view around the box the arm can reach from where
        it stands (IK, collision-free against the cell alone: nothing seen yet blocks it).

        These are the views every strategy draws from; what none of them sees, no strategy can.
        """
        return list(self._reachable(self._candidates(None), self._q_now(), self._checker(with_unknown=False)))

    def _reachable(self, candidates, q_now: np.ndarray, checker):
        """(T, q) of the candidates that are new, reachable (IK) and collision-free, lazily, in order."""
        X_inv = np.linalg.inv(self.X)
        for T in candidates:
            if np.linalg.norm((T @ X_inv)[:3, 3]) > self._max_reach_m or not self._is_new(T):
                continue
            q = self._reach(T, q_now)
            if q is not None and checker.is_valid(q):
                yield T, q

    def _next_view(self, detection, around_target: bool = False) -> ViewScore | None:
        """Choose, plan to and move to the next view; None when no candidate can be reached.

        ``nbv`` scores every reachable candidate and goes to the best one it can plan a path
        to; the baselines take, among the same kind of views, ``random``: a uniformly random
        reachable one around the box, ``circle``: the next reachable one on the circle. Every
        strategy skips views already taken and needs a planned path. ``around_target``: the
        score is for the unknown space around the detected target (see :meth:`_scorer`).

        For a complete detection, whose look-alike's place is still unknown, ``nbv`` returns None
        when no reachable view would show enough of that place to count it seen: the place lies
        under another pipe, and the view the baselines take there shows next to nothing (``bench
        active``, seeds 0-89: 10 such views saved, the T still found where it is in each).
        """
        from planning.motion import MotionConfig, MotionPlanner

        t0 = time.perf_counter()
        q_now = self._q_now()
        states = self._seen_states()
        scorer, centres = self._scorer(detection, states, around_target)
        checker = self._checker(with_unknown=True)
        planner = MotionPlanner(checker, MotionConfig(timeout_s=1.0, seed=self.cfg.seed))
        strategy = self.cfg.strategy
        if strategy == "nbv":
            reachable = list(self._reachable(self._candidates(detection, centres), q_now, checker))
            scores = [scorer.score(T, float(np.linalg.norm(q - q_now))) for T, q in reachable]
            best = max((s.hypothesis_unknown_seen for s in scores), default=0.0)
            if not around_target and self._reaches_goal(detection) and best < self._look_alike_to_see(detection):
                self.progress(f"no reachable view shows enough of where a look-alike would go on ({best:.1f} samples)")
                self._timed("nbv", t0)
                return None
            order = rank_views(scores, [T for T, _ in reachable], [v.T_base_camera for v in self._views], self.cfg.nbv)
            self._timed("nbv", t0)
            return next((scores[i] for i in order if self._go(planner, q_now, reachable[i][1], scores[i])), None)
        if strategy == "random":
            box_views = self._candidates(None)
            chosen = self._reachable(box_views[self.rng.permutation(len(box_views))], q_now, checker)
            self._timed("nbv", t0)
            for T, q in chosen:
                if self._go(planner, q_now, q, scorer.score(T, float(np.linalg.norm(q - q_now)))):
                    return self._last_score
            return None
        for i, ring in enumerate(self._circle()):  # the next azimuth with a view that can be reached
            for T, q in self._reachable(ring, q_now, checker):
                if self._go(planner, q_now, q, scorer.score(T, float(np.linalg.norm(q - q_now)))):
                    self._circle_next += i + 1
                    self._timed("nbv", t0)
                    return self._last_score
        self._timed("nbv", t0)
        return None

    def _go(self, planner, q_now: np.ndarray, q_goal: np.ndarray, score: ViewScore) -> bool:
        """Plan a path to ``q_goal`` and move there; False when no path is found."""
        from planning.timing import time_path

        t1 = time.perf_counter()
        try:
            plan = planner.plan(q_now, q_goal)
        except PlanningError:
            self._timed("path", t1)
            return False
        traj = time_path(plan.path, self.robot.velocity_limits * self.cfg.speed_scale, self.robot.acceleration_limits)
        self._timed("path", t1)
        t1 = time.perf_counter()
        self.arm.execute(traj)
        self._timed("move", t1)
        self._last_score = score
        self.progress(
            f"next view ({self.cfg.strategy}): score {score.score:.1f}, {score.hypothesis_unknown_seen:.0f} unknown "
            f"target samples, {score.unknown_voxels_seen} unknown voxels in view, {score.motion_rad:.2f} rad away"
        )
        return True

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
