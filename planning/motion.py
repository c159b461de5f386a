"""Collision-free joint-space paths with OMPL: any geometric planner by name, batched edge checks.

The state space is a ``RealVectorStateSpace`` bounded by the joint limits. An edge is checked
by a Python ``MotionValidator`` that interpolates all its states with numpy and checks them in ONE
call to the collision checker (C++ broad phase, first collision stops the batch). The number of
states an edge gets comes from a bound on how far any point of the arm can move: a joint turning
by dq moves a point at most (distance from the joint to the tcp) * dq, so a weighted L1 norm of the
joint step bounds the tcp's travel (:class:`EdgeResolution`).
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from planning.collision import CollisionChecker
from planning.errors import GoalInCollision, PlanningInputError, PlanningTimeout, StartInCollision, UnknownPlannerError
from planning.timing import subdivide

_SEEDED: list[int] = []


def seed_ompl(seed: int) -> None:
    """Seed OMPL's process-global random generator, once per process (later calls are ignored).

    OMPL derives every planner's generator from this first seed, so a process that runs the same
    sequence of queries gets the same paths.
    """
    from ompl import util as ou

    if not _SEEDED:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL refuses 0
        ou.setLogLevel(ou.LOG_WARN)
        _SEEDED.append(int(seed))


def planner_names() -> list[str]:
    """Names of the OMPL geometric planners the installed bindings provide."""
    from ompl import base as ob
    from ompl import geometric as og

    return sorted(n for n in dir(og) if isinstance(getattr(og, n), type) and issubclass(getattr(og, n), ob.Planner))


class MotionConfig(BaseModel):
    """Joint-space planning.

    Attributes:
        planner: an OMPL geometric planner (see :func:`planner_names`).
        timeout_s: time budget of the planner.
        range_rad: the planner's maximum edge length in joint space; None = OMPL's default
            (0.2 of the space's extent: 2.6 rad for the Panda, which solved fewer MBM problems).
        edge_step_m: largest travel of any arm point between two checked states of an edge.
        edge_step_rad: and largest joint step between them.
        simplify: shorten the path with OMPL's PathSimplifier.
        simplifier: ``"shortcut"`` (vertex reduction then rope shortcutting: one pass, fast) or
            ``"full"`` (OMPL's ``simplify``: shortcuts, smoothing, repeated within the budget).
        simplify_timeout_s: time budget of the ``"full"`` simplification.
        verify_step_m: the returned path is re-checked with this step (any arm point); when it
            fails, the query is planned again with the edge step halved (``verify_retries`` times).
        seed: OMPL's process-global seed (applied once per process).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    planner: str = "RRTConnect"
    timeout_s: float = Field(1.0, gt=0, le=3600)
    range_rad: float | None = Field(0.5, gt=0)
    edge_step_m: float = Field(0.02, gt=0, le=1.0)
    edge_step_rad: float = Field(0.1, gt=0, le=1.0)
    simplify: bool = True
    simplifier: Literal["shortcut", "full"] = "shortcut"
    simplify_timeout_s: float = Field(0.1, gt=0, le=60)
    verify_step_m: float | None = Field(0.01, gt=0)
    verify_retries: int = Field(3, ge=0)
    seed: int = 0


@dataclass(frozen=True)
class MotionPlan:
    """A collision-free joint path and how it was found.

    Attributes:
        path: (K, n) waypoints from start to goal, straight lines in joint space between them.
        goal_index: which goal was reached.
        planner: the OMPL planner's name.
        plan_time_s, simplify_time_s: wall times.
        raw_waypoints: waypoints before simplification.
        states_checked: collision checks made (states) while planning, simplifying, verifying.
        replans: plans discarded because the verification found a collision between edge states.
    """

    path: np.ndarray
    goal_index: int
    planner: str
    plan_time_s: float
    simplify_time_s: float
    raw_waypoints: int
    states_checked: int
    replans: int = 0

    @property
    def length_rad(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))


class EdgeResolution:
    """How many states a joint-space segment needs so that no arm point moves more than a step.

    ``reach[j]`` bounds the distance from joint j's axis to any point of the arm beyond it (sum of
    the link offsets from the joint to the tcp, plus ``margin_m`` for the geometry around the tcp).
    """

    def __init__(self, robot, step_m: float, step_rad: float, tcp_frame: str = "tcp", margin_m: float = 0.1):
        import pinocchio as pin

        model = robot.model
        data = model.createData()
        fid = model.getFrameId(tcp_frame) if model.existFrame(tcp_frame) else model.nframes - 1
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        reach = np.zeros(model.nv)
        # Chain of joints from the tcp's parent joint down to the root.
        j = model.frames[fid].parentJoint
        tail = float(np.linalg.norm(model.frames[fid].placement.translation))
        while j > 0:
            reach[model.joints[j].idx_v] = tail
            tail += float(np.linalg.norm(model.jointPlacements[j].translation))
            j = model.parents[j]
        # Joints not on the tcp's chain (none for a serial arm) get the whole arm's length.
        reach[reach == 0] = tail
        self.margin_m = float(margin_m)
        self.reach_m = reach + margin_m
        self.step_m = float(step_m)
        self.step_rad = float(step_rad)

    def counts(self, dQ: np.ndarray) -> np.ndarray:
        """Segments needed for each joint step in ``dQ`` (K, n): >= 1."""
        dQ = np.abs(np.atleast_2d(dQ))
        travel = dQ @ self.reach_m
        return np.maximum(1, np.ceil(np.maximum(travel / self.step_m, dQ.max(axis=1) / self.step_rad))).astype(int)

    def densify(self, path: np.ndarray) -> np.ndarray:
        """Every state of ``path`` plus interpolated ones so no arm point moves more than the step."""
        path = np.asarray(path, dtype=float)
        if len(path) < 2:
            return path.copy()
        return subdivide(path, self.counts(np.diff(path, axis=0)))


def _van_der_corput(n: int) -> np.ndarray:
    """Order of the interior states 1..n-1 of an edge that bisects (finds collisions early)."""
    if n <= 1:
        return np.zeros(0, dtype=int)
    k = np.arange(1, n)
    frac = k / n
    # Sort by the bit-reversed position (midpoint first, then quarters, ...).
    bits = int(np.ceil(np.log2(n))) + 1
    scaled = np.round(frac * (1 << bits)).astype(np.int64)
    rev = np.zeros_like(scaled)
    for b in range(bits):  # bits of an int, not a loop over states
        rev |= ((scaled >> b) & 1) << (bits - 1 - b)
    return k[np.argsort(rev, kind="stable")]


class _Space:
    """OMPL objects for one checker: space, space information, validity and motion checks."""

    def __init__(self, checker: CollisionChecker, resolution: EdgeResolution, lower, upper):
        from ompl import base as ob

        n = checker.nq
        self.n = n
        self.space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i in range(n):
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
        self.space.setBounds(bounds)
        self.si = ob.SpaceInformation(self.space)
        self.checker = checker
        self.resolution = resolution
        self._orders: dict[int, np.ndarray] = {}
        self.si.setStateValidityChecker(lambda s: checker.is_valid(s[0:n]))

        # A weak reference: OMPL keeps the validator, the validator must not keep this object, or
        # the cycle runs through C++ where the garbage collector cannot see it (a leak of the
        # whole checker per planner, measured ~200 MB with an occupancy world).
        space = weakref.ref(self)

        class _BatchMotionValidator(ob.MotionValidator):
            def checkMotion(self, s1, s2) -> bool:
                return space().edge_valid(np.array(s1[0:n]), np.array(s2[0:n]))

        self.mv = _BatchMotionValidator(self.si)  # keep referenced: OMPL holds a raw pointer
        self.si.setMotionValidator(self.mv)
        self.si.setup()

    def edge_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """End and interior states of the edge a -> b (``a`` is known valid), one batched check.

        Both ends lie within the bounds, so every state between them does: no limit check here.
        """
        d = b - a
        ad = np.abs(d)
        res = self.resolution
        k = int(max(ad.dot(res.reach_m) / res.step_m, ad.max() / res.step_rad)) + 1
        frac = self._orders.get(k)
        if frac is None:
            order = np.concatenate([[k], _van_der_corput(k)])  # the end state first, then bisection
            frac = (order / k)[:, None]
            self._orders[k] = frac
        return self.checker.all_collision_free(a + frac * d)

    def state(self, q):
        s = self.space.allocState()
        for i in range(self.n):
            s[i] = float(q[i])
        return s


class MotionPlanner:
    """Plans joint paths for one (robot, world) checker; reuse it across queries.

    Args:
        checker: the collision checker of the robot in its world.
        config: planner, budgets, resolutions.
        lower, upper: joint bounds of the search; default the checker's joint limits.
    """

    def __init__(self, checker: CollisionChecker, config: MotionConfig | None = None, lower=None, upper=None):
        from ompl import geometric as og

        self.config = config or MotionConfig()
        names = planner_names()
        if self.config.planner not in names:
            raise UnknownPlannerError(self.config.planner, names)
        self._og = og
        self.checker = checker
        self.resolution = EdgeResolution(checker.robot, self.config.edge_step_m, self.config.edge_step_rad)
        self.lower = checker.lower if lower is None else np.asarray(lower, dtype=float)
        self.upper = checker.upper if upper is None else np.asarray(upper, dtype=float)
        seed_ompl(self.config.seed)
        self._space = _Space(checker, self.resolution, self.lower, self.upper)

    def _check_endpoint(self, q, name: str, error) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.checker.nq,) or not np.all(np.isfinite(q)):
            raise PlanningInputError(f"{name} must be a finite ({self.checker.nq},) array, got shape {q.shape}")
        inside = np.all(q >= self.lower - 1e-9) and np.all(q <= self.upper + 1e-9)
        if not inside or not self.checker.collision_free(q)[0]:
            raise error(q, self.checker.colliding_pairs(q) if inside else [])
        return q

    def plan(self, start, goals, timeout_s: float | None = None) -> MotionPlan:
        """A collision-free path from ``start`` to one of ``goals`` ((n,) or (G, n)).

        The path is verified at ``verify_step_m``; a path that fails is planned again with a
        finer edge step, within the same overall budget.

        Raises:
            StartInCollision, GoalInCollision: an endpoint is in collision or out of bounds
                (with several goals: when all of them are).
            PlanningTimeout: no path within the budget.
        """
        cfg = self.config
        budget = cfg.timeout_s if timeout_s is None else float(timeout_s)
        t0 = time.perf_counter()
        checked0 = self.checker.states_checked
        plan = self._plan_once(self._space, start, goals, budget)
        if cfg.verify_step_m is None:
            return plan
        verify = EdgeResolution(self.checker.robot, cfg.verify_step_m, cfg.edge_step_rad)
        step = cfg.edge_step_m
        retries = 0
        while not self.checker.valid(verify.densify(plan.path)).all():
            remaining = budget - (time.perf_counter() - t0)
            if retries >= cfg.verify_retries or remaining <= 0:
                raise PlanningTimeout(cfg.planner, budget)
            retries += 1
            step /= 2
            finer = EdgeResolution(self.checker.robot, step, cfg.edge_step_rad / 2)
            plan = self._plan_once(_Space(self.checker, finer, self.lower, self.upper), start, goals, remaining)
        elapsed = time.perf_counter() - t0
        return MotionPlan(
            plan.path,
            plan.goal_index,
            plan.planner,
            elapsed - plan.simplify_time_s,
            plan.simplify_time_s,
            plan.raw_waypoints,
            self.checker.states_checked - checked0,
            retries,
        )

    def _plan_once(self, sp: _Space, start, goals, budget: float) -> MotionPlan:
        from ompl import base as ob

        cfg = self.config
        start = self._check_endpoint(start, "start", StartInCollision)
        G = np.atleast_2d(np.asarray(goals, dtype=float))
        valid_goals, valid_index, first_error = [], [], None  # goal_index counts the caller's goals
        for gi, g in enumerate(G):
            try:
                valid_goals.append(self._check_endpoint(g, "goal", GoalInCollision))
                valid_index.append(gi)
            except GoalInCollision as e:
                first_error = first_error or e
        if not valid_goals:
            raise first_error
        checked0 = self.checker.states_checked
        t0 = time.perf_counter()
        # Straight line first: free in open space, and the planners would find it anyway.
        for gi, g in zip(valid_index, valid_goals, strict=True):
            if sp.edge_valid(start, g):
                return MotionPlan(
                    np.stack([start, g]),
                    gi,
                    "direct",
                    time.perf_counter() - t0,
                    0.0,
                    2,
                    self.checker.states_checked - checked0,
                )
        pdef = ob.ProblemDefinition(sp.si)
        s = sp.state(start)
        if len(valid_goals) == 1:
            pdef.setStartAndGoalStates(s, sp.state(valid_goals[0]))
        else:
            pdef.addStartState(s)
            goal = ob.GoalStates(sp.si)
            for g in valid_goals:
                goal.addState(sp.state(g))
            pdef.setGoal(goal)
        planner = getattr(self._og, cfg.planner)(sp.si)
        if cfg.range_rad is not None and hasattr(planner, "setRange"):
            planner.setRange(cfg.range_rad)
        planner.setProblemDefinition(pdef)
        planner.setup()
        status = planner.solve(ob.timedPlannerTerminationCondition(budget))
        plan_time = time.perf_counter() - t0
        if not pdef.hasExactSolution():
            raise PlanningTimeout(cfg.planner, budget)
        del status
        path = pdef.getSolutionPath()
        raw = path.getStateCount()
        simplify_time = 0.0
        if cfg.simplify and raw > 2:
            t1 = time.perf_counter()
            simplifier = self._og.PathSimplifier(sp.si)
            if cfg.simplifier == "full":
                simplifier.simplify(path, ob.timedPlannerTerminationCondition(cfg.simplify_timeout_s))
            else:
                simplifier.reduceVertices(path)
                simplifier.ropeShortcutPath(path)
            simplify_time = time.perf_counter() - t1
        Q = np.array([st[0 : sp.n] for st in path.getStates()])
        d = np.linalg.norm(valid_goals - Q[-1], axis=1)
        return MotionPlan(
            Q,
            valid_index[int(np.argmin(d))],
            cfg.planner,
            plan_time,
            simplify_time,
            raw,
            self.checker.states_checked - checked0,
        )
