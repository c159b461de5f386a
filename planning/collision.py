"""Collision checks of a robot against itself and a world, through Pinocchio's geometry model and coal.

The robot's collision geometry comes from its model (``robot.collision_model``); the world's
obstacles are added as geometry objects fixed to the universe joint. Self-collision pairs are
filtered once per robot (adjacent links that touch at their joint, and pairs that never touch over
seeded random samples) and cached. Checks run in C++ through a broad-phase manager pool: one call
checks a whole batch of states (one FK pass each), so a motion validator checks an edge with one
Python call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from planning.errors import PlanningInputError
from planning.world import Obstacle, World


class CollisionConfig(BaseModel):
    """How self-collision pairs are filtered, and how much the world is padded.

    Attributes:
        padding_m: every world obstacle is inflated by this much (except those named exact).
            States checked at most ``s`` apart (any arm point) then keep a path free of the real
            obstacles when ``padding_m >= s / 2``: between two checked states no point is
            farther than ``s / 2`` from where it was checked.
        self_collision_samples: random configurations used to find pairs that never touch
            (MoveIt's setup assistant uses thousands as well).
        self_collision_seed: seed of those samples.
        drop_always_colliding: also drop pairs that touch in every sample (geometry that overlaps
            by construction, not a collision the planner could avoid).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    padding_m: float = Field(0.0, ge=0.0, le=0.1)
    self_collision_samples: int = Field(5000, ge=100, le=1_000_000)
    self_collision_seed: int = 0
    drop_always_colliding: bool = True


@dataclass(frozen=True)
class SelfCollisionPairs:
    """The self-collision pairs kept for a robot, as geometry names, and why the others were dropped."""

    kept: tuple[tuple[str, str], ...]
    adjacent: int
    never: int
    always: int
    samples: int


_PAIR_CACHE: dict[tuple, SelfCollisionPairs] = {}


def _coal_shape(obstacle: Obstacle, pad_m: float = 0.0):
    import coal

    if obstacle.kind == "box":
        return coal.Box(*(s + 2 * pad_m for s in obstacle.size_m))
    if obstacle.kind == "cylinder":
        radius, length = obstacle.size_m
        return coal.Cylinder(radius + pad_m, length + 2 * pad_m)
    if obstacle.kind == "sphere":
        return coal.Sphere(obstacle.size_m[0] + pad_m)
    raise PlanningInputError(f"obstacle {obstacle.name!r} has kind {obstacle.kind!r}; valid: box, cylinder, sphere")


def _moving_geometries(geom_model) -> np.ndarray:
    """Which geometry objects move with a joint (not fixed to the universe)."""
    return np.array([g.parentJoint != 0 for g in geom_model.geometryObjects], dtype=bool)


def self_collision_pairs(robot, config: CollisionConfig | None = None) -> SelfCollisionPairs:
    """Self-collision pairs worth checking for ``robot``, computed once per robot and cached.

    Pairs on the same joint never move relative to each other. Pairs on adjacent joints that touch
    in the reference configuration (q = 0, clipped to the limits) meet at their joint by
    construction and are dropped; adjacent pairs apart there are kept, because a payload on the
    last link (a wrist camera) can swing into the link before it. Pairs that never touch (or
    always touch) over ``config.self_collision_samples`` seeded random configurations are dropped
    too.
    """
    import pinocchio as pin

    config = config or CollisionConfig()
    model, gm_robot = robot.model, robot.collision_model
    key = (
        robot.name,
        model.nq,
        tuple(
            (g.name, type(g.geometry).__name__, g.parentJoint, g.placement.homogeneous.tobytes())
            for g in gm_robot.geometryObjects
        ),
        config.self_collision_samples,
        config.self_collision_seed,
        config.drop_always_colliding,
    )
    if key in _PAIR_CACHE:
        return _PAIR_CACHE[key]

    gm = gm_robot.copy()
    gm.removeAllCollisionPairs()
    objs = gm.geometryObjects
    joints = np.array([g.parentJoint for g in objs])
    parents = np.array(list(model.parents))
    lower, upper = _finite_limits(model)
    touching_at_reference = _colliding_pairs_at(model, gm, np.clip(np.zeros(model.nq), lower, upper))
    candidates, adjacent = [], 0
    for i in range(len(objs)):
        for j in range(i + 1, len(objs)):
            a, b = joints[i], joints[j]
            if a == b:
                continue
            if (parents[a] == b or parents[b] == a) and (i, j) in touching_at_reference:
                adjacent += 1
                continue
            candidates.append((i, j))
    for i, j in candidates:
        gm.addCollisionPair(pin.CollisionPair(i, j))
    gd = pin.GeometryData(gm)
    data = model.createData()
    rng = np.random.default_rng(config.self_collision_seed)
    Q = rng.uniform(lower, upper, size=(config.self_collision_samples, model.nq))
    hits = np.zeros(len(candidates), dtype=np.int64)
    for q in Q:  # one-off per robot (cached); coal does the per-pair work
        pin.computeCollisions(model, data, gm, gd, q, False)
        hits += np.fromiter((r.isCollision() for r in gd.collisionResults), dtype=bool, count=len(hits))
    never = hits == 0
    always = (hits == len(Q)) & config.drop_always_colliding
    keep = ~(never | always)
    kept = tuple((objs[i].name, objs[j].name) for (i, j), k in zip(candidates, keep, strict=True) if k)
    result = SelfCollisionPairs(kept, adjacent, int(never.sum()), int(always.sum()), len(Q))
    _PAIR_CACHE[key] = result
    return result


def _colliding_pairs_at(model, geom_model, q: np.ndarray) -> set[tuple[int, int]]:
    """Index pairs (i < j) of ``geom_model``'s objects on different joints that collide at ``q``."""
    import pinocchio as pin

    gm = geom_model.copy()
    gm.removeAllCollisionPairs()
    gm.addAllCollisionPairs()
    gd = pin.GeometryData(gm)
    pin.computeCollisions(model, model.createData(), gm, gd, q, False)
    return {
        (min(p.first, p.second), max(p.first, p.second))
        for p, r in zip(gm.collisionPairs, gd.collisionResults, strict=True)
        if r.isCollision()
    }


def _finite_limits(model) -> tuple[np.ndarray, np.ndarray]:
    lower = np.asarray(model.lowerPositionLimit, dtype=float).copy()
    upper = np.asarray(model.upperPositionLimit, dtype=float).copy()
    unbounded = ~np.isfinite(lower) | ~np.isfinite(upper) | (upper - lower > 1e3)
    lower[unbounded], upper[unbounded] = -np.pi, np.pi
    return lower, upper


class CollisionChecker:
    """Collision checks of one robot in one world (robot-vs-world and filtered self-collision).

    Build once per (robot, world) and reuse: building copies the geometry into a broad-phase pool.
    World obstacles are inflated by ``config.padding_m``, except those named in ``exact`` (e.g. the
    pipe being grasped, which the fingers must straddle closely).
    The checker is not thread-safe (it owns one Pinocchio data and one manager).
    """

    def __init__(
        self,
        robot,
        world: World | None = None,
        config: CollisionConfig | None = None,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
        attached: tuple[Obstacle, ...] = (),
        attach_q: np.ndarray | None = None,
        attach_frame: str = "tcp",
        exact: tuple[str, ...] = (),
        attached_rest_m: float = 0.0,
    ):
        """See the class docstring.

        Args:
            attached: objects held by the hand (a grasped target), fixed to ``attach_frame``'s
                joint at their pose at ``attach_q``.
            attached_rest_m: the held objects are checked as if already this far above (base +z)
                their pose at ``attach_q``: what they rest on (a pipe lying on the floor touches
                it) does not hold them at the start of a lift; whatever lies on them still does.
        """
        import pinocchio as pin

        if not (np.isfinite(attached_rest_m) and 0.0 <= attached_rest_m <= 0.05):
            raise PlanningInputError(f"attached_rest_m must be in [0, 0.05] m, got {attached_rest_m}")

        self._pin = pin
        if robot.model.nq != robot.model.nv:
            raise PlanningInputError(f"robot {robot.name!r} has unbounded joints; planning needs bounded ones")
        self.robot = robot
        self.world = world or World(())
        self.config = config or CollisionConfig()
        model = robot.model
        gm = robot.collision_model.copy()
        gm.removeAllCollisionPairs()
        moving = _moving_geometries(gm)
        pairs = self_collision_pairs(robot, self.config)
        for a, b in pairs.kept:
            gm.addCollisionPair(pin.CollisionPair(gm.getGeometryId(a), gm.getGeometryId(b)))
        names = {g.name for g in gm.geometryObjects}
        for ob in self.world.obstacles:
            name = f"world/{ob.name}"
            if name in names:
                raise PlanningInputError(f"world holds two obstacles named {ob.name!r}; names must be unique")
            names.add(name)
            T = ob.T_base_obstacle
            pad = 0.0 if ob.name in exact else self.config.padding_m
            geom = pin.GeometryObject(name, 0, pin.SE3(T[:3, :3].copy(), T[:3, 3].copy()), _coal_shape(ob, pad))
            k = gm.addGeometryObject(geom)
            # Robot geometry fixed to the base cannot avoid the world: only moving links are checked.
            for i in np.flatnonzero(moving):
                gm.addCollisionPair(pin.CollisionPair(int(i), int(k)))
        self._attached, self._attached_rest_m, self._attached_ids = tuple(attached), attached_rest_m, []
        if attached:
            # A grasped object moves with the hand: fixed to the tcp's joint at its pose at attach_q.
            if attach_q is None:
                raise PlanningInputError("attached objects need attach_q, the configuration they were grasped at")
            self._attach_joint = joint = model.frames[model.getFrameId(attach_frame)].parentJoint
            # The held object leaves what it rested on: it is checked against the world's exact
            # shapes (a padded support would hold it at the start), the arm against the padded ones.
            n_arm = len(robot.collision_model.geometryObjects)
            others = [i for i in range(n_arm) if gm.geometryObjects[i].parentJoint != joint]
            if self.config.padding_m > 0:
                for ob in self.world.obstacles:
                    T = ob.T_base_obstacle
                    M = pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())
                    others.append(gm.addGeometryObject(pin.GeometryObject(f"exact/{ob.name}", 0, M, _coal_shape(ob))))
            else:
                others += list(range(n_arm, len(gm.geometryObjects)))
            for ob, T in zip(attached, self._held_placements(attach_q), strict=True):
                k = gm.addGeometryObject(pin.GeometryObject(f"attached/{ob.name}", joint, T, _coal_shape(ob)))
                self._attached_ids.append(k)
                for i in others:  # the hand holding it shares its joint and is skipped
                    gm.addCollisionPair(pin.CollisionPair(int(i), int(k)))
        self.n_pairs = len(gm.collisionPairs)
        self.self_pairs = pairs
        self._model = model
        self._data = model.createData()
        self._gm = gm
        self._gd = pin.GeometryData(gm)
        # The pool holds its own copies of model and geometry; keep ours referenced all the same.
        self._pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(model, gm, 1)
        lower, upper = (robot.lower, robot.upper) if limits is None else limits
        self.lower = np.array(lower, dtype=float)
        self.upper = np.array(upper, dtype=float)
        if self.lower.shape != (model.nq,) or self.upper.shape != (model.nq,) or np.any(self.lower > self.upper):
            raise PlanningInputError(f"limits must be two ({model.nq},) arrays with lower <= upper")
        self.states_checked = 0

    def _held_placements(self, attach_q) -> list:
        """The held objects' placements in the hand's joint frame, when grasped at ``attach_q``."""
        pin = self._pin
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, np.asarray(attach_q, dtype=float))
        oMi = data.oMi[self._attach_joint]
        lift = np.array([0.0, 0.0, self._attached_rest_m])
        return [
            oMi.actInv(pin.SE3(ob.T_base_obstacle[:3, :3].copy(), ob.T_base_obstacle[:3, 3] + lift))
            for ob in self._attached
        ]

    def reattach(self, attach_q) -> None:
        """Hold the attached objects as grasped at ``attach_q`` instead: the checker then answers as
        one built with that ``attach_q``, without the build (0.15 s for a world of 400 boxes, where
        a pick tries the lift of each grasp candidate in turn)."""
        if not self._attached:
            raise PlanningInputError("reattach needs a checker built with attached objects")
        for k, T in zip(self._attached_ids, self._held_placements(attach_q), strict=True):
            self._gm.geometryObjects[k].placement = T
            for gm in self._pool.getGeometryModels():  # the pool checks with its own copies
                gm.geometryObjects[k].placement = T

    @property
    def nq(self) -> int:
        return self._model.nq

    def _as_batch(self, Q) -> np.ndarray:
        Q = np.asarray(Q, dtype=float)
        if Q.ndim == 1:
            Q = Q[None, :]
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise PlanningInputError(f"states must have shape (K, {self.nq}), got {Q.shape}")
        return Q

    def within_limits(self, Q, tol: float = 1e-9) -> np.ndarray:
        """(K,) True where every joint lies within its limits (+ ``tol``)."""
        Q = self._as_batch(Q)
        return np.all((Q >= self.lower - tol) & (Q <= self.upper + tol), axis=1)

    def collision_free(self, Q) -> np.ndarray:
        """(K,) True where the state is collision-free (limits not checked). One C++ call."""
        Q = self._as_batch(Q)
        self.states_checked += len(Q)
        hit = self._pin.computeCollisionsInParallel(1, self._pool, np.asfortranarray(Q.T), True, False)
        return ~np.asarray(hit, dtype=bool)

    def valid(self, Q) -> np.ndarray:
        """(K,) True where the state is collision-free and within the joint limits."""
        Q = self._as_batch(Q)
        ok = self.within_limits(Q)
        if ok.any():
            ok[ok] = self.collision_free(Q[ok])
        return ok

    def all_valid(self, Q) -> bool:
        """True if every state is valid; stops at the first collision (edge checks)."""
        Q = self._as_batch(Q)
        if not self.within_limits(Q).all():
            return False
        self.states_checked += len(Q)
        hit = self._pin.computeCollisionsInParallel(1, self._pool, np.asfortranarray(Q.T), True, True)
        return not bool(np.any(hit))

    def all_collision_free(self, Q: np.ndarray) -> bool:
        """True if no state of ``Q`` (K, n) collides; stops at the first collision. Limits unchecked."""
        self.states_checked += len(Q)
        return not np.any(self._pin.computeCollisionsInParallel(1, self._pool, Q.T, True, True))

    def is_valid(self, q) -> bool:
        """One state: collision-free and within limits (OMPL's state validity callback)."""
        q = np.asarray(q, dtype=float)
        if np.any(q < self.lower - 1e-9) or np.any(q > self.upper + 1e-9):
            return False
        self.states_checked += 1
        return not self._pin.computeCollisionsInParallel(1, self._pool, q[:, None], True, True)[0]

    def colliding_pairs(self, q) -> list[tuple[str, str]]:
        """Names of the geometry pairs in contact at ``q`` (for error messages, not hot paths)."""
        pin = self._pin
        q = np.asarray(q, dtype=float)
        pin.computeCollisions(self._model, self._data, self._gm, self._gd, q, False)
        objs = self._gm.geometryObjects
        return [
            (objs[cp.first].name, objs[cp.second].name)
            for cp, r in zip(self._gm.collisionPairs, self._gd.collisionResults, strict=True)
            if r.isCollision()
        ]


class HandChecker:
    """Collision checks of the hand alone (every geometry rigid with the tcp) at given tcp poses.

    Grasp candidates whose hand (gripper, fingers, wrist camera) would hit the world at the grasp or
    along the approach are dropped before any IK: one batched C++ call for all of them.
    """

    def __init__(
        self, robot, world: World, tcp_frame: str = "tcp", padding_m: float = 0.0, exact: tuple[str, ...] = ()
    ):
        import pinocchio as pin
        from scipy.spatial.transform import Rotation

        self._pin = pin
        self._rotation = Rotation
        model = robot.model
        fid = model.getFrameId(tcp_frame)
        joint = model.frames[fid].parentJoint
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        oMtcp = data.oMf[fid]
        hand = pin.Model()
        jid = hand.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "hand")
        gm = pin.GeometryModel()
        n_hand = 0
        for g in robot.collision_model.geometryObjects:
            if g.parentJoint != joint:
                continue
            M = oMtcp.actInv(data.oMi[joint] * g.placement)  # the geometry in the tcp frame
            gm.addGeometryObject(pin.GeometryObject(g.name, jid, M, g.geometry))
            n_hand += 1
        for ob in world.obstacles:
            T = ob.T_base_obstacle
            k = gm.addGeometryObject(
                pin.GeometryObject(
                    f"world/{ob.name}",
                    0,
                    pin.SE3(T[:3, :3].copy(), T[:3, 3].copy()),
                    _coal_shape(ob, 0.0 if ob.name in exact else padding_m),
                )
            )
            for i in range(n_hand):
                gm.addCollisionPair(pin.CollisionPair(i, k))
        self.n_hand = n_hand
        self._model, self._gm = hand, gm
        self._data = self._gd = None  # for colliding_pairs, built on first use
        self._pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(hand, gm, 1)

    def _q(self, T: np.ndarray) -> np.ndarray:
        q = np.empty((7, len(T)), order="F")
        q[:3] = T[:, :3, 3].T
        q[3:] = self._rotation.from_matrix(T[:, :3, :3]).as_quat().T  # x, y, z, w: Pinocchio's order
        return q

    def free(self, T_base_tcp: np.ndarray) -> np.ndarray:
        """(K,) True where the hand at tcp pose T (K, 4, 4) touches nothing of the world."""
        T = np.asarray(T_base_tcp, dtype=float).reshape(-1, 4, 4)
        if not self._gm.collisionPairs or not len(T):
            return np.ones(len(T), dtype=bool)
        return ~np.asarray(self._pin.computeCollisionsInParallel(1, self._pool, self._q(T), True, False), dtype=bool)

    def colliding_pairs(self, T_base_tcp: np.ndarray) -> list[tuple[str, str]]:
        """(hand geometry, world obstacle) names in contact at one tcp pose (for error messages)."""
        pin = self._pin
        q = self._q(np.asarray(T_base_tcp, dtype=float).reshape(1, 4, 4))[:, 0]
        if self._data is None:
            self._data, self._gd = self._model.createData(), pin.GeometryData(self._gm)
        gd = self._gd
        pin.computeCollisions(self._model, self._data, self._gm, gd, q, False)
        objs = self._gm.geometryObjects
        return [
            (objs[cp.first].name, objs[cp.second].name.removeprefix("world/"))
            for cp, r in zip(self._gm.collisionPairs, gd.collisionResults, strict=True)
            if r.isCollision()
        ]
