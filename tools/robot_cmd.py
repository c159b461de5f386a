"""``activepick robot [NAME]``: a model summary and an IK round trip on random reachable poses."""

from __future__ import annotations

import argparse

import numpy as np

from tools.argtypes import positive, rng_seed
from tools.errors import ToolError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", nargs="?", default="cyton", help="robot name (cyton, panda, ur5, ...)")
    parser.add_argument("--frame", default=None, help="IK frame (default: tcp, else the last frame)")
    parser.add_argument("--trials", type=positive, default=20, help="IK round trips")
    parser.add_argument("--seed", type=rng_seed, default=0)


def summary(robot) -> str:
    lines = [f"robot {robot.name}: {robot.nq} joints ({robot.urdf_path})"]
    for k, name in enumerate(robot.joint_names):
        lines.append(
            f"  {name:<16} [{robot.lower[k]:+.3f}, {robot.upper[k]:+.3f}] rad   "
            f"v_max {robot.velocity_limits[k]:.2f} rad/s   a_max {robot.acceleration_limits[k]:.1f} rad/s^2"
        )
    mass = sum(inertia.mass for inertia in robot.model.inertias)
    lines.append(f"  mass {mass:.2f} kg, {len(robot.collision_model.geometryObjects)} collision shapes")
    if robot.max_gripper_opening_m:
        lines.append(
            f"  gripper opening {robot.gripper_opening_m * 1e3:.0f} of {robot.max_gripper_opening_m * 1e3:.0f} mm"
        )
    return "\n".join(lines)


def ik_round_trip(robot, frame: str, trials: int, seed: int) -> tuple[int, float, float]:
    """IK on FK of random q: (successes, worst position error m, worst angle error deg)."""
    rng = np.random.default_rng(seed)
    ok, worst_p, worst_r = 0, 0.0, 0.0
    for k, q in enumerate(robot.random_q(rng, trials)):
        T = robot.fk(q, frame)
        res = robot.ik(T, frame, seed=seed + k)
        ok += res.success
        worst_p, worst_r = max(worst_p, res.position_error_m), max(worst_r, np.degrees(res.orientation_error_rad))
    return ok, worst_p, worst_r


def run(args: argparse.Namespace) -> int:
    from robot import load_robot

    robot = load_robot(args.name)
    frame = args.frame or ("tcp" if "tcp" in robot.frame_names else robot.frame_names[-1])
    if frame not in robot.frame_names:
        raise ToolError(f"--frame {frame}: {args.name} has no such frame; its frames: {', '.join(robot.frame_names)}")
    print(summary(robot))
    q0 = robot.neutral_q()
    p = robot.fk(q0, frame)[:3, 3]
    print(f"  {frame} at the neutral pose: ({p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f}) m")
    ok, worst_p, worst_r = ik_round_trip(robot, frame, args.trials, args.seed)
    print(f"IK round trip on {frame}: {ok}/{args.trials} reached, worst {worst_p * 1e3:.3f} mm, {worst_r:.4f} deg")
    return 0 if ok == args.trials else 1
