"""``plan_grasp``: from a world and a target to timed, re-checked trajectories that pick it.

Steps: grasp candidates on the target's cylinders (best score first) -> candidates within reach
whose hand alone (gripper, fingers, camera) is free at the grasp and along the approach (one
batched check) -> IK of all of them at once (batched, seeded from a library of configurations
near each grasp, the start and random ones), several IK branches per grasp, the whole arm
checked in the world -> the straight approach from the pre-grasp by IK steps -> a joint-space
path from the start to the pre-grasp (OMPL) -> the straight lift with the target attached to the
hand -> TOPP-RA timing -> a dense re-check of every trajectory (steps <= 1 cm at any arm point)
before it is returned. When nothing works, one wider search (denser candidates, more seeds).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from planning.cartesian import cartesian_line
from planning.collision import CollisionChecker, CollisionConfig, HandChecker
from planning.errors import (
    CartesianPathError,
    GraspDoesNotFit,
    NoReachableGrasp,
    PlanningError,
    PlanningTimeout,
    StartInCollision,
    TrajectoryCheckError,
)
from planning.grasps import (
    Grasp,
    GraspConfig,
    fits_gripper,
    grasp_candidates,
    gripper_geometry,
    max_graspable_radius,
)
from planning.ik_batch import BatchIK
from planning.motion import EdgeResolution, MotionConfig, MotionPlanner
from planning.timing import TimingConfig, time_path
from planning.world import World


class GraspPlanConfig(BaseModel):
    """Every stage of grasp planning, with documented defaults.

    Attributes:
        tcp_frame: the frame between the fingertips.
        collision: self-collision filtering and the world's padding: 5 mm, half of
            ``check_step_m``, so that a trajectory that passes the dense re-check clears the
            real obstacles between its checked states too (the target is not padded).
        max_candidates: grasp candidates tried with IK, best score first.
        ik_seeds: IK starts per candidate, from the library configurations nearest the grasp
            (plus the start configuration and ``ik_random_seeds`` uniform ones).
        ik_library_size: configurations in the IK seed library (built once per robot).
        ik_solutions: distinct IK solutions (branches) of one grasp tried, closest to the start first.
        ik_batch: IK problems solved in one batch: when there are few candidates, random seeds
            fill the batch up to this size (an iteration costs about the same either way).
        max_motion_attempts: candidates given to the motion planner (with their refinements)
            before giving up.
        lift_m: height of the straight lift (base +z) after the grasp.
        min_lift_m: a lift that the arm cannot follow to ``lift_m`` stops where it can, if that
            is at least this high.
        rest_contact_m: how deep the target may start in what it rests on: the held target is
            checked as if lifted this far already, so the floor or the pipe under it does not
            hold it (a pipe lying on the floor touches it), while a pipe lying on it still does.
        approach_speed_scale: fraction of the limits used on the straight approach and the lift.
        check_step_m: largest travel of any arm point between two states of the dense re-check.
        refine_attempts: re-plans with a halved edge resolution when the re-check fails.
        fallback: when no candidate works, search once more with twice the sampling density
            around and along the axes, four times the candidates and more IK seeds.
        seed: seed of the IK restarts (OMPL's own seed is in ``motion``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    grasps: GraspConfig = GraspConfig()
    motion: MotionConfig = MotionConfig(edge_step_m=0.03, range_rad=0.5, timeout_s=1.0)
    timing: TimingConfig = TimingConfig()
    collision: CollisionConfig = CollisionConfig(padding_m=0.005)
    tcp_frame: str = "tcp"
    max_candidates: int = Field(64, ge=1)
    ik_seeds: int = Field(4, ge=1)
    ik_random_seeds: int = Field(4, ge=0)
    ik_library_size: int = Field(20000, ge=100)
    ik_batch: int = Field(600, ge=1)
    ik_solutions: int = Field(3, ge=1)
    max_motion_attempts: int = Field(3, ge=1)
    lift_m: float = Field(0.08, ge=0, le=1.0)
    min_lift_m: float = Field(0.04, ge=0, le=1.0)
    rest_contact_m: float = Field(0.002, ge=0, le=0.01)
    approach_speed_scale: float = Field(0.3, gt=0, le=1)
    check_step_m: float = Field(0.01, gt=0, le=0.05)
    refine_attempts: int = Field(2, ge=0)
    fallback: bool = True
    seed: int = 0

    def wider(self) -> GraspPlanConfig:
        """The fallback search: denser candidates, more of them, more IK seeds, no further fallback."""
        g = self.grasps
        grasps = g.model_copy(update={"n_around": 2 * g.n_around, "step_along_m": g.step_along_m / 2})
        return self.model_copy(
            update={
                "grasps": grasps,
                "max_candidates": 4 * self.max_candidates,
                "ik_seeds": 2 * self.ik_seeds,
                "ik_random_seeds": 4 * self.ik_random_seeds,
                "ik_batch": 2 * self.ik_batch,
                "fallback": False,
            }
        )


@dataclass(frozen=True)
class GraspPlan:
    """A pick, ready for an arm: move (start -> pre-grasp -> grasp), close, lift.

    Attributes:
        grasp: the chosen grasp.
        q_start, q_pregrasp, q_grasp, q_lift: key configurations (n,).
        approach: timed trajectory from the start through the pre-grasp to the grasp.
        retreat: timed trajectory of the lift with the target in the hand.
        timings_s: wall time of each stage and the total.
        stats: counts (candidates, IK attempts, states checked, planner, ...).
    """

    grasp: Grasp
    q_start: np.ndarray
    q_pregrasp: np.ndarray
    q_grasp: np.ndarray
    q_lift: np.ndarray
    approach: object
    retreat: object
    timings_s: Mapping[str, float] = field(default_factory=dict)
    stats: Mapping[str, object] = field(default_factory=dict)


def dense_check(checker: CollisionChecker, resolution: EdgeResolution, trajectory) -> None:
    """Re-check a timed trajectory between its samples, densely; raise on the first bad state.

    Raises:
        TrajectoryCheckError: with the time and the geometry pairs in contact.
    """
    Q = np.asarray(trajectory.q)
    n = resolution.counts(np.diff(Q, axis=0)) if len(Q) > 1 else np.zeros(0, int)
    dense = resolution.densify(Q)
    ok = checker.valid(dense)
    if ok.all():
        return
    k = int(np.argmin(ok))
    seg = int(np.searchsorted(np.cumsum(n), k, side="right")) if len(n) else 0
    t = trajectory.t_s[min(seg, len(trajectory.t_s) - 1)]
    raise TrajectoryCheckError(t, dense[k], checker.colliding_pairs(dense[k]))


def shoulder_reach(robot, tcp_frame: str = "tcp") -> tuple[np.ndarray, float]:
    """Origin of the second joint (fixed when the first turns about its own axis) and the most
    the tcp can be away from it (sum of the link offsets), base frame, metres."""
    import pinocchio as pin

    model = robot.model
    if model.njoints < 3:
        return np.zeros(3), np.inf
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    resolution = EdgeResolution(robot, 0.01, 0.05, tcp_frame, margin_m=0.0)
    return np.array(data.oMi[2].translation), float(resolution.reach_m[1])


@dataclass(frozen=True)
class IKSeedLibrary:
    """Configurations (N, n), their frame poses (N, 4, 4) and a KD-tree of the positions."""

    q: np.ndarray
    poses: np.ndarray
    tree: object

    def nearest(self, T: np.ndarray, k: int, pool: int = 64) -> np.ndarray:
        """The ``k`` configurations whose pose is nearest ``T``: the ``pool`` nearest positions,
        ranked by position error plus orientation error (Frobenius ~ angle, 10 cm per rad)."""
        _, idx = self.tree.query(T[:3, 3], k=min(pool, len(self.q)))
        idx = np.atleast_1d(idx)
        P = self.poses[idx]
        d = np.linalg.norm(P[:, :3, 3] - T[:3, 3], axis=1) + 0.1 * np.linalg.norm(
            (P[:, :3, :3] - T[:3, :3]).reshape(len(idx), 9), axis=1
        )
        return self.q[idx[np.argsort(d)[:k]]]


_SEEDS: dict[tuple, IKSeedLibrary] = {}


def ik_seeds(robot, frame: str, n: int = 20000, seed: int = 0) -> IKSeedLibrary:
    """A library of random configurations and their ``frame`` poses, built once per robot.

    IK from the library's nearest pose converges where random restarts rarely land (the edges of
    the workspace, e.g. pointing down into a box below the base).
    """
    from scipy.spatial import cKDTree

    key = (robot.name, robot.nq, frame, n, seed)
    if key not in _SEEDS:
        Q = robot.random_q(np.random.default_rng(seed), n)
        poses = robot.fk_batch(Q, frame)
        _SEEDS[key] = IKSeedLibrary(Q, poses, cKDTree(poses[:, :3, 3]))
    return _SEEDS[key]


_IK: dict[tuple, BatchIK] = {}


def _batch_ik(robot, frame: str) -> BatchIK:
    key = (robot.name, robot.nq, frame, id(robot.model))
    if key not in _IK:
        _IK[key] = BatchIK(robot, frame)
    return _IK[key]


def _hand_free(
    robot, world: World, candidates: list[Grasp], cfg: GraspPlanConfig
) -> tuple[list[Grasp], Mapping[str, int]]:
    """The candidates whose hand is free at the grasp and along the approach, and, when none is,
    what the hand hits: obstacle name (hand geometry) -> candidates blocked by it (a sample)."""
    if not candidates:
        return candidates, {}
    hand = HandChecker(
        robot,
        world,
        cfg.tcp_frame,
        cfg.collision.padding_m,
        exact=tuple(o.name for o in world.target_parts(candidates[0].target)),
    )
    n = max(1, int(np.ceil(cfg.grasps.pregrasp_m / cfg.check_step_m)))
    a = np.linspace(0.0, 1.0, n + 1)[:-1]  # the approach's states before the grasp (a = 1)
    G = np.array([g.T_base_grasp for g in candidates])
    Pre = np.array([g.T_base_pregrasp for g in candidates])
    # The grasp poses first (most blocked candidates are blocked there), then the approach of the rest.
    at_grasp = hand.free(G)
    k_free = np.flatnonzero(at_grasp)
    T = np.repeat(G, len(a), axis=0).reshape(len(G), len(a), 4, 4)
    T[:, :, :3, 3] = a[None, :, None] * G[:, None, :3, 3] + (1 - a)[None, :, None] * Pre[:, None, :3, 3]
    approach = np.ones((len(G), len(a)), dtype=bool)
    approach[k_free] = hand.free(T[k_free].reshape(-1, 4, 4)).reshape(len(k_free), len(a))
    free = at_grasp & approach.all(axis=1)
    blockers: dict[str, int] = {}
    if not free.any():  # only on failure: what blocks the best-scored ones (at the grasp, else first)
        for k in range(min(len(G), 20)):
            Tk = G[k] if not at_grasp[k] else T[k, int(np.argmin(approach[k]))]
            for ob, geom in sorted({(o, h.removesuffix("_0")) for h, o in hand.colliding_pairs(Tk)}):
                key = f"{ob} ({geom})"
                blockers[key] = blockers.get(key, 0) + 1
    return [g for g, ok in zip(candidates, free, strict=True) if ok], blockers


def _diverse(candidates: list[Grasp], n: int) -> list[Grasp]:
    """Up to ``n`` candidates, round-robin over approach directions (each direction best first),
    so a direction the arm cannot reach does not fill the whole budget."""
    groups: dict[tuple, list[Grasp]] = {}
    for g in candidates:  # already sorted by score
        key = (*np.round(g.approach, 1), g.part)
        groups.setdefault(key, []).append(g)
    order = sorted(groups.values(), key=lambda gs: -gs[0].score)
    out: list[Grasp] = []
    depth = 0
    while len(out) < n and any(depth < len(gs) for gs in order):
        out += [gs[depth] for gs in order if depth < len(gs)][: n - len(out)]
        depth += 1
    out.sort(key=lambda g: -g.score)
    return out


def _solve_candidates(ik: BatchIK, library: IKSeedLibrary, candidates, q_start, n_near: int, n_random: int, rng):
    """Per candidate, its successful IK solutions (m, n) from all its seeds, in one batch."""
    if not candidates:
        return []
    T = np.array([g.T_base_grasp for g in candidates])
    seeds = [
        np.vstack(
            [library.nearest(Tk, n_near), q_start[None], rng.uniform(ik.lower, ik.upper, (n_random, len(q_start)))]
        )
        for Tk in T
    ]
    per = len(seeds[0])
    res = ik.solve(
        np.repeat(T, per, axis=0), np.vstack(seeds), max_iterations=25, stall_iteration=8, stall_position_m=0.03
    )
    Q = res.q.reshape(len(T), per, -1)
    ok = res.success.reshape(len(T), per)
    return [Q[k][ok[k]] for k in range(len(T))]


def _no_candidates(world: World, tid: str, gripper, grasps: GraspConfig) -> NoReachableGrasp:
    """Why ``grasp_candidates`` gave nothing: too thick for the gripper, or too short once the
    free ends and junctions are kept clear of the fingers."""
    parts = [p for p in world.target_parts(tid) if p.kind == "cylinder"]
    widest = max_graspable_radius(gripper, grasps)
    radii = sorted({round(p.size_m[0], 4) for p in parts})
    fits = [p for p in parts if fits_gripper(p.size_m[0], gripper, grasps)]
    if not fits:
        return GraspDoesNotFit(
            f"no cylinder of {tid!r} fits the gripper: radii {radii} m, the open gripper grasps radii "
            f"up to {widest:.4f} m ({grasps.clearance_m:.4f} m clearance each side)"
        )
    lengths = sorted({round(p.size_m[1], 4) for p in fits})
    return NoReachableGrasp(
        f"no grasp point on {tid!r}: its cylinders that fit the gripper (lengths {lengths} m) have no "
        f"point with the fingers ({gripper.finger_width_m:.4f} m wide) {grasps.end_margin_m:.4f} m clear of "
        f"their free ends and of the object's other cylinders at step {grasps.step_along_m:.4f} m"
    )


def _concat(a, b):
    from robot import JointTrajectory

    t = np.concatenate([a.t_s, a.t_s[-1] + b.t_s[1:]])
    return JointTrajectory(t, np.vstack([a.q, b.q[1:]]))


def plan_grasp(
    robot,
    world: World,
    target: str,
    config: GraspPlanConfig | None = None,
    *,
    q_start: np.ndarray | None = None,
    checker: CollisionChecker | None = None,
) -> GraspPlan:
    """Plan a pick of ``target`` (an object id or a template name) in ``world``.

    Args:
        robot: a :class:`robot.RobotModel` (kinematics, limits, collision geometry).
        world: obstacles and targets in the robot's base frame.
        q_start: where the arm is; default its neutral configuration.
        checker: a collision checker of ``robot`` in ``world`` to reuse; built otherwise, with the
            world padded by ``config.collision.padding_m`` except the target itself.

    Raises:
        StartInCollision: the start is in collision or out of limits.
        NoReachableGrasp: no candidate has a collision-free IK solution with a straight approach.
        PlanningTimeout: candidates were reachable but no path to their pre-grasp was found.
        TrajectoryCheckError: the dense re-check kept failing after the refinements.
    """
    cfg = config or GraspPlanConfig()
    t0 = time.perf_counter()
    q_start = robot.neutral_q() if q_start is None else np.asarray(q_start, dtype=float)
    tid = world.resolve_target(target)
    exact = tuple(o.name for o in world.target_parts(tid))
    checker = checker or CollisionChecker(robot, world, cfg.collision, exact=exact)
    world_s = time.perf_counter() - t0
    try:
        return _plan(robot, world, tid, cfg, q_start, checker, t0, world_s)
    except GraspDoesNotFit:
        raise
    except NoReachableGrasp:
        if not cfg.fallback:
            raise
    return _plan(robot, world, tid, cfg.wider(), q_start, checker, t0, world_s, fallback=True)


def _plan(
    robot,
    world: World,
    tid: str,
    cfg: GraspPlanConfig,
    q_start: np.ndarray,
    checker: CollisionChecker,
    t0: float,
    world_s: float,
    fallback: bool = False,
) -> GraspPlan:
    timings: dict[str, float] = {"world_s": world_s}
    if not checker.valid(q_start)[0]:
        raise StartInCollision(q_start, checker.colliding_pairs(q_start))

    t = time.perf_counter()
    gripper = gripper_geometry(robot, cfg.tcp_frame)
    candidates = grasp_candidates(world, tid, gripper, cfg.grasps)
    timings["grasps_s"] = time.perf_counter() - t
    if not candidates:
        raise _no_candidates(world, tid, gripper, cfg.grasps)

    # Reachability first (cheap, vectorised): grasps beyond the arm's reach are skipped.
    resolution = EdgeResolution(robot, cfg.check_step_m, 0.05, cfg.tcp_frame, margin_m=0.1)
    shoulder, reach = shoulder_reach(robot, cfg.tcp_frame)
    P = np.array([g.T_base_grasp[:3, 3] for g in candidates])
    n_sampled = len(candidates)
    candidates = [g for g, ok in zip(candidates, np.linalg.norm(P - shoulder, axis=1) <= reach, strict=True) if ok]
    # The hand alone (gripper, fingers, camera: rigid with the tcp) must be free at the grasp and
    # along its straight approach: checked for every candidate at once, before any IK.
    n_reach = len(candidates)
    t = time.perf_counter()
    candidates, blockers = _hand_free(robot, world, candidates, cfg)
    n_hand = len(candidates)
    timings["hand_s"] = time.perf_counter() - t
    candidates = _diverse(candidates, cfg.max_candidates)

    # IK of every candidate at once, from the library's nearest configurations and the start.
    t = time.perf_counter()
    ik = _batch_ik(robot, cfg.tcp_frame)
    library = ik_seeds(robot, cfg.tcp_frame, cfg.ik_library_size, cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    n_random = cfg.ik_random_seeds
    if candidates:
        n_random = max(n_random, cfg.ik_batch // len(candidates) - cfg.ik_seeds - 1)
    solutions = _solve_candidates(ik, library, candidates, q_start, cfg.ik_seeds, n_random, rng)
    stats: dict[str, object] = {
        "fallback": fallback,
        "grasp_candidates": n_sampled,
        "reachable_candidates": n_reach,
        "hand_free_candidates": n_hand,
        "candidates": len(candidates),
        "ik_solved": 0,
        "grasp_in_collision": 0,
        "approach_failed": 0,
        "lift_failed": 0,
        "motion_attempts": 0,
    }
    feasible = []
    for k, Qk in enumerate(solutions):  # per candidate: its successful, collision-free solutions
        if len(Qk):
            stats["ik_solved"] += 1
            free = Qk[checker.valid(Qk)]
            if len(free):
                # Distinct solutions (IK branches), closest to the start first: the approach and
                # the lift may be free on one branch and not on another.
                free = free[np.argsort(np.abs(free - q_start).sum(axis=1))]
                kept: list[np.ndarray] = []
                for q in free:
                    if all(np.max(np.abs(q - p)) > 0.1 for p in kept):
                        kept.append(q)
                    if len(kept) == cfg.ik_solutions:
                        break
                feasible += [(candidates[k], q) for q in kept]
            else:
                stats["grasp_in_collision"] += 1
    stats["free_arm_poses"] = len(feasible)  # the approach and lift counts below are of these
    t_ik = time.perf_counter() - t
    t_motion = 0.0
    motion_cfg = cfg.motion
    planner = None
    last_error: PlanningError | None = None
    target_parts = world.target_parts(tid)
    lift_world = world.without(o.name for o in target_parts)
    lift_checker = None  # the arm holding the target, against the rest
    for grasp, q_grasp in feasible:
        t = time.perf_counter()
        try:  # the approach, solved backwards from the grasp so it stays on the grasp's IK branch
            back = cartesian_line(
                robot, q_grasp, grasp.T_base_pregrasp, frame=cfg.tcp_frame, step_m=cfg.check_step_m, ik=ik
            )
            approach = back[::-1]
            if not checker.valid(resolution.densify(approach)).all():
                raise CartesianPathError("the straight approach collides")
        except CartesianPathError as e:
            stats["approach_failed"] += 1
            last_error = e
            t_ik += time.perf_counter() - t
            continue
        try:
            T_lift = grasp.T_base_grasp.copy()
            T_lift[2, 3] += cfg.lift_m
            lift = cartesian_line(
                robot,
                q_grasp,
                T_lift,
                frame=cfg.tcp_frame,
                step_m=cfg.check_step_m,
                ik=ik,
                min_distance_m=cfg.min_lift_m,
            )
            if lift_checker is None:
                lift_checker = CollisionChecker(
                    robot,
                    lift_world,
                    cfg.collision,
                    attached=target_parts,
                    attach_q=q_grasp,
                    attach_frame=cfg.tcp_frame,
                    attached_rest_m=cfg.rest_contact_m,
                )
            else:  # built once: a world with the unknown space's boxes takes ~0.15 s to build
                lift_checker.reattach(q_grasp)
            if not lift_checker.valid(resolution.densify(lift)).all():
                raise CartesianPathError("the lift collides")
        except CartesianPathError as e:
            stats["lift_failed"] += 1
            last_error = e
            t_ik += time.perf_counter() - t
            continue
        t_ik += time.perf_counter() - t

        q_pre = approach[0]
        stats["candidates_planned"] = stats.get("candidates_planned", 0) + 1
        timing_cfg = cfg.timing
        for _ in range(cfg.refine_attempts + 1):
            t = time.perf_counter()
            if planner is None or planner.config is not motion_cfg:
                planner = MotionPlanner(checker, motion_cfg)
            stats["motion_attempts"] += 1
            try:
                plan = planner.plan(q_start, q_pre)
            except PlanningTimeout as e:
                last_error = e
                t_motion += time.perf_counter() - t
                break
            t_motion += time.perf_counter() - t
            t = time.perf_counter()
            vel, acc, limits = robot.velocity_limits, robot.acceleration_limits, (robot.lower, robot.upper)
            slow = timing_cfg.model_copy(
                update={
                    "velocity_scale": cfg.approach_speed_scale * timing_cfg.velocity_scale,
                    "acceleration_scale": cfg.approach_speed_scale * timing_cfg.acceleration_scale,
                }
            )
            traj = _concat(
                time_path(plan.path, vel, acc, timing_cfg, limits), time_path(approach, vel, acc, slow, limits)
            )
            retreat = time_path(lift, vel, acc, slow, limits)
            timings["timing_s"] = timings.get("timing_s", 0.0) + time.perf_counter() - t
            t = time.perf_counter()
            try:
                dense_check(checker, resolution, traj)
                dense_check(lift_checker, resolution, retreat)
            except TrajectoryCheckError as e:
                last_error = e
                stats["recheck_failed"] = stats.get("recheck_failed", 0) + 1
                timings["check_s"] = timings.get("check_s", 0.0) + time.perf_counter() - t
                # Finer edges for the planner, a tighter spline around the checked path for the timing.
                motion_cfg = motion_cfg.model_copy(update={"edge_step_m": motion_cfg.edge_step_m / 2})
                timing_cfg = timing_cfg.model_copy(update={"max_joint_step_rad": timing_cfg.max_joint_step_rad / 2})
                continue
            timings["check_s"] = timings.get("check_s", 0.0) + time.perf_counter() - t
            timings["ik_s"], timings["motion_s"] = t_ik, t_motion
            timings["total_s"] = time.perf_counter() - t0
            stats.update(
                planner=plan.planner,
                waypoints=len(plan.path),
                raw_waypoints=plan.raw_waypoints,
                states_checked=checker.states_checked,
                plan_time_s=plan.plan_time_s,
                simplify_time_s=plan.simplify_time_s,
                duration_s=traj.duration_s + retreat.duration_s,
                lift_m=float(robot.fk(lift[-1], cfg.tcp_frame)[2, 3] - grasp.T_base_grasp[2, 3]),
            )
            return GraspPlan(grasp, q_start, q_pre, q_grasp, lift[-1], traj, retreat, timings, stats)
        if stats["candidates_planned"] >= cfg.max_motion_attempts:
            break
    if isinstance(last_error, PlanningTimeout | TrajectoryCheckError):
        raise last_error
    hits = sorted(blockers.items(), key=lambda kv: (-kv[1], kv[0]))[:4]
    blocked = ""
    if hits:
        blocked = f" (the hand hits, over the {min(n_reach, 20)} best: " + ", ".join(f"{k} {v}" for k, v in hits) + ")"
    raise NoReachableGrasp(
        f"no reachable grasp of {tid!r}: {n_sampled} candidates, {n_reach} within the arm's reach, {n_hand} with "
        f"the hand free along the approach{blocked}; {stats['candidates']} tried with IK, {stats['ik_solved']} "
        f"solved, {stats['grasp_in_collision']} of those with the arm in collision; of the "
        f"{stats['free_arm_poses']} free arm poses (up to {cfg.ik_solutions} IK branches a candidate), "
        f"{stats['approach_failed']} without a free straight approach, {stats['lift_failed']} without a free lift"
    )
