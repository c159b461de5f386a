"""MotionBenchMaker problems (Chamzas et al., RA-L 2022) as VAMP converts them: worlds, starts, goals.

The file is ``problems.json`` with keys ``robot``, ``joints`` and ``problems`` {set: [problem]};
each problem holds ``box`` (half_extents, position, orientation_quat_xyzw), ``cylinder``
(radius, length, position, orientation_quat_xyzw), ``sphere`` (radius, position), ``start``,
``goals`` and ``valid``. Obstacles are in the robot's base frame.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planning.errors import PlanningInputError
from planning.world import Obstacle, World


@dataclass(frozen=True)
class MBMProblem:
    """One motion planning problem: a world, a start and one or more joint-space goals."""

    set_name: str
    index: int
    world: World
    start: np.ndarray
    goals: tuple[np.ndarray, ...]
    valid: bool

    @property
    def name(self) -> str:
        return f"{self.set_name}/{self.index}"


def _pose(position, quat_xyzw) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(np.asarray(quat_xyzw, dtype=float)).as_matrix()
    T[:3, 3] = position
    return T


def _problem(set_name: str, p: dict) -> MBMProblem:
    obstacles = []
    for k, b in enumerate(p.get("box", [])):
        size = 2.0 * np.asarray(b["half_extents"], dtype=float)
        T = _pose(b["position"], b["orientation_quat_xyzw"])
        obstacles.append(Obstacle(f"box{k}_{b.get('name', '')}", "box", tuple(size), T, role="mbm"))
    for k, c in enumerate(p.get("cylinder", [])):
        T = _pose(c["position"], c["orientation_quat_xyzw"])
        obstacles.append(Obstacle(f"cyl{k}_{c.get('name', '')}", "cylinder", (c["radius"], c["length"]), T, role="mbm"))
    for k, s in enumerate(p.get("sphere", [])):
        T = _pose(s["position"], [0, 0, 0, 1])
        obstacles.append(Obstacle(f"sph{k}_{s.get('name', '')}", "sphere", (s["radius"],), T, role="mbm"))
    goals = tuple(np.asarray(g, dtype=float) for g in p["goals"])
    return MBMProblem(
        set_name,
        int(p["index"]),
        World(tuple(obstacles)),
        np.asarray(p["start"], float),
        goals,
        bool(p.get("valid", True)),
    )


def load_mbm(path: str | Path, sets: list[str] | None = None, valid_only: bool = True) -> list[MBMProblem]:
    """Problems of ``problems.json`` (a file, or the folder that holds it), sorted by set and index.

    Args:
        sets: restrict to these problem sets (error listing the valid ones otherwise).
        valid_only: drop the problems VAMP marks invalid (start or goal in collision).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "problems.json"
    if not path.is_file():
        raise PlanningInputError(f"no MotionBenchMaker problems at {path} (expected problems.json)")
    data = json.loads(path.read_text())
    if "problems" not in data:
        raise PlanningInputError(f"{path} has no 'problems' key: not VAMP's MotionBenchMaker format")
    known = sorted(data["problems"])
    chosen = known if sets is None else sets
    bad = sorted(set(chosen) - set(known))
    if bad:
        raise PlanningInputError(f"unknown problem sets {bad}; valid: {', '.join(known)}")
    out = []
    for name in sorted(chosen):
        for p in sorted(data["problems"][name], key=lambda p: p["index"]):
            if valid_only and not p.get("valid", True):
                continue
            if len(p["start"]) != len(data["joints"]):
                continue  # VAMP stores invalid problems with a truncated start
            out.append(_problem(name, p))
    return out


# The MotionBenchMaker problems were made with the Panda's fingers open 0.065 m each (VAMP's
# model); the URDF stops them at 0.04 m, which puts 72 goals' fingertips inside the grasped object.
MBM_FINGER_M = 0.065


def mbm_panda(finger_m: float = MBM_FINGER_M, convex: bool = True):
    """The example-robot-data Panda as the problems assume it: fingers ``finger_m`` open each.

    The finger collision geometry is moved out along the fingers' joint axes (the URDF's finger
    limit, 0.04 m, is below the problems' opening). ``convex`` replaces each link mesh by its
    convex hull (same valid problems as the meshes here, and faster checks).
    """
    import pinocchio as pin

    from robot import load_robot

    robot = load_robot("panda")
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    hand = data.oMf[model.getFrameId("panda_hand")]
    shift = finger_m - robot.gripper_opening_m / 2
    for g in robot.collision_model.geometryObjects:
        if "finger" not in g.name:
            continue
        frame = "panda_leftfinger" if "left" in g.name else "panda_rightfinger"
        finger = data.oMf[model.getFrameId(frame)]
        d_hand = hand.rotation.T @ (finger.translation - hand.translation)
        d_hand[2] = 0.0  # the fingers open along the hand's y axis, sideways from the palm
        u = hand.rotation @ (d_hand / np.linalg.norm(d_hand))  # in the model's frame at neutral
        joint = data.oMi[g.parentJoint]
        g.placement = pin.SE3(g.placement.rotation, g.placement.translation + joint.rotation.T @ u * shift)
    if convex:
        to_convex(robot)
    return robot


def to_convex(robot):
    """Replace every mesh of ``robot.collision_model`` by its convex hull, in place; returns ``robot``."""
    import coal

    for g in robot.collision_model.geometryObjects:
        if isinstance(g.geometry, coal.BVHModelBase):
            g.geometry.buildConvexHull(True, "Qt")
            g.geometry = g.geometry.convex
    return robot
