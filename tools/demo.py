"""``activepick demo``: the main job end to end on built-in defaults, with a report.

Today it is the Cyton model, its kinematics and a simulated arm driven through IK
solutions; each later stage (simulated scan, alignment, parsing, grasp) joins it here.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="folder for report.json")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random choice")


def run(args: argparse.Namespace) -> int:
    from robot import SimulatedArm, load_robot
    from tools.robot_cmd import ik_round_trip, summary

    t0 = time.perf_counter()
    report: dict = {"seed": args.seed}
    robot = load_robot("cyton")
    print(summary(robot))
    report["robot"] = {
        "name": robot.name,
        "joints": list(robot.joint_names),
        "flange_at_zero_m": robot.fk(np.zeros(robot.nq), "flange")[:3, 3].tolist(),
        "T_flange_camera_nominal": robot.T_flange_camera_nominal.tolist(),
    }

    ok, worst_p, worst_r = ik_round_trip(robot, "tcp", 100, args.seed)
    print(f"[1/2] IK round trip: {ok}/100 random reachable tcp poses, worst {worst_p * 1e3:.3f} mm, {worst_r:.4f} deg")
    report["ik_round_trip"] = {"reached": ok, "trials": 100, "worst_mm": worst_p * 1e3, "worst_deg": worst_r}

    # A simulated arm with real-arm errors, sent to IK solutions of poses above a box.
    rng = np.random.default_rng(args.seed)
    arm = SimulatedArm(
        robot, encoder_noise_rad=np.radians(0.05), joint_offset_rad=rng.normal(0, 0.002, robot.nq), seed=args.seed
    )
    errors_mm = []
    for k in range(5):
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tcp pointing down
        T[:3, 3] = (0.22 + 0.04 * np.cos(k), 0.08 * np.sin(2 * k), 0.15)
        res = robot.ik(T, "tcp", seed=args.seed + k)
        if not res.success:
            continue
        arm.move_to(res.q)
        errors_mm.append(1e3 * np.linalg.norm(robot.fk(arm.true_q, "tcp")[:3, 3] - T[:3, 3]))
    print(
        f"[2/2] simulated arm: {len(errors_mm)}/5 poses reached in {arm.time_s:.2f} s of arm time; "
        f"tcp error from the joint offsets {np.median(errors_mm):.2f} mm median"
    )
    report["simulated_arm"] = {"poses": len(errors_mm), "arm_time_s": arm.time_s, "tcp_error_mm": errors_mm}

    report["wall_s"] = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"report: {args.out / 'report.json'} ({report['wall_s']:.1f} s)")
    return 0 if ok == 100 and len(errors_mm) == 5 else 1
