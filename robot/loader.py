"""``load_robot(name)``: the project's Cyton or any robot that example-robot-data ships.

example-robot-data has no Python module: its robots are URDF files under the installed
distribution's ``share/example-robot-data/robots/``; they are found from the distribution's
file list, never from a fixed path or the network.
"""

from __future__ import annotations

import functools
import importlib.metadata
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from robot.errors import ConfigurationError, RobotDescriptionError, UnknownRobotError
from robot.model import RobotModel

CYTON_URDF = Path(__file__).parent / "urdf" / "cyton_gamma_1500.urdf"


@dataclass(frozen=True)
class _Spec:
    """How to build one robot: its URDF, and the gripper joints held at a fixed opening."""

    urdf: Path
    package_dirs: tuple[str, ...] = ()
    gripper_joints: tuple[str, ...] = ()  # prismatic fingers, each at half the opening
    max_opening_m: float = 0.0
    acceleration_limits: tuple[float, ...] | None = None
    extra: dict = field(default_factory=dict)


@functools.cache
def _erd_share() -> Path | None:
    """The ``share`` folder of the installed example-robot-data, or None."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in files:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            p = Path(f.locate())
            while p.name != "example-robot-data":
                p = p.parent
            return p.parent
    return None


@functools.cache
def _erd_catalogue() -> dict[str, Path]:
    """Robot name -> URDF for every robot example-robot-data ships (``ur5_robot`` is also ``ur5``)."""
    share = _erd_share()
    if share is None:
        return {}
    out: dict[str, Path] = {}
    urdfs = sorted((share / "example-robot-data" / "robots").glob("*/*/*.urdf"))
    for urdf in urdfs:
        out.setdefault(urdf.stem, urdf)
    for urdf in urdfs:  # as example-robot-data's own loaders: "ur5" is ur5_robot.urdf
        if urdf.stem.endswith("_robot"):
            out[urdf.stem.removesuffix("_robot")] = urdf
    return out


def _spec(name: str) -> _Spec:
    if name == "cyton":
        # Acceleration limits are not published: 4 rad/s^2 keeps an MX servo well inside its torque
        # with the arm stretched out (estimated from the link masses in the URDF).
        return _Spec(
            CYTON_URDF,
            gripper_joints=("gripper_finger_left", "gripper_finger_right"),
            max_opening_m=0.030,
            acceleration_limits=(4.0,) * 7,
        )
    catalogue = _erd_catalogue()
    if name not in catalogue:
        raise UnknownRobotError(name, ["cyton", *catalogue])
    share = str(_erd_share() / "example-robot-data" / "robots")
    if name == "panda":
        # The Panda's datasheet limits (rad/s^2) and its two fingers (0.04 m each side).
        return _Spec(
            catalogue[name],
            (share, str(Path(share).parent.parent)),
            gripper_joints=("panda_finger_joint1", "panda_finger_joint2"),
            max_opening_m=0.08,
            acceleration_limits=(15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
        )
    return _Spec(catalogue[name], (share, str(Path(share).parent.parent)))


def robot_names() -> list[str]:
    """Every name :func:`load_robot` accepts."""
    return sorted({"cyton", *_erd_catalogue()})


def load_robot(name: str, gripper_opening_m: float | None = None) -> RobotModel:
    """Build the model of robot ``name`` with its gripper held at ``gripper_opening_m``.

    Args:
        name: ``"cyton"`` (the project's Cyton Gamma 1500) or a robot of example-robot-data
            (``"panda"``, ``"ur5"``, ...; see :func:`robot_names`).
        gripper_opening_m: distance between the fingers; default fully open. Gripper joints are
            not part of ``q``: the arm's joints are.

    Raises:
        UnknownRobotError: the name is not known (the message lists those that are).
        ConfigurationError: the opening is outside the gripper's stroke.
    """
    spec = _spec(name)
    dirs = list(spec.package_dirs)
    try:
        full = pin.buildModelFromUrdf(str(spec.urdf))
        collision = pin.buildGeomFromUrdf(full, str(spec.urdf), pin.COLLISION, package_dirs=dirs)
        visual = pin.buildGeomFromUrdf(full, str(spec.urdf), pin.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError) as e:  # Pinocchio's words, with the file they are about
        raise RobotDescriptionError(f"cannot build robot {name!r} from {spec.urdf}: {e}") from e
    q_ref = pin.neutral(full)
    lock = []
    opening = 0.0
    if spec.gripper_joints:
        opening = spec.max_opening_m if gripper_opening_m is None else float(gripper_opening_m)
        if not 0.0 <= opening <= spec.max_opening_m:
            raise ConfigurationError(
                f"gripper_opening_m must be within [0, {spec.max_opening_m}] for {name}, got {opening}"
            )
        for jname in spec.gripper_joints:
            jid = full.getJointId(jname)
            lock.append(jid)
            q_ref[full.joints[jid].idx_q] = opening / 2
    elif gripper_opening_m is not None:
        raise ConfigurationError(f"robot {name!r} has no gripper to open")
    if lock:
        model, (collision, visual) = pin.buildReducedModel(full, [collision, visual], lock, q_ref)
    else:
        model = full
    acc = None if spec.acceleration_limits is None else np.array(spec.acceleration_limits)
    return RobotModel(
        name,
        model,
        collision,
        visual,
        acceleration_limits=acc,
        urdf_path=str(spec.urdf),
        gripper_opening_m=opening if spec.gripper_joints else 0.0,
        max_gripper_opening_m=spec.max_opening_m,
    )
