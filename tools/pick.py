"""``activepick pick``: the active pick on a real rig: a Cyton on a Dynamixel bus and a RealSense camera.

The same loop as ``activepick demo``, through the same arm and camera protocols: look from where
the arm stands (place it so that the camera sees the bin), align, parse, detect, take next best
views until the target is complete, then plan the grasp and execute it. The hand-eye comes from
``activepick calibrate --json``, the bin and the table from a cell file
(``tools/config/cell_example.yaml``). ``report.json`` holds the views, the detection, the grasp and
the loop's and parser's settings as run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tools.argtypes import positive, rng_seed
from tools.errors import ToolError, make_folder
from tools.rig import TEE_SPEC


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", required=True, help="the Dynamixel bus's serial device, e.g. /dev/ttyUSB0")
    parser.add_argument("--arm-config", type=Path, default=None, help="servo table YAML (default: the shipped one)")
    parser.add_argument("--serial", default=None, help="the RealSense camera's serial (default: the first found)")
    parser.add_argument("--calibration", type=Path, required=True, help="hand-eye JSON from `activepick calibrate`")
    parser.add_argument(
        "--cell", type=Path, required=True, help="the bin and table (see tools/config/cell_example.yaml)"
    )
    parser.add_argument(
        "--template",
        default=TEE_SPEC,
        help="the pipe to pick: a kind (straight, elbow, tee, cross) with its sizes in metres, e.g. "
        "tee:radius_m=0.012,length_m=0.16,branch_length_m=0.08 (the default, the demo's T), or a mesh file",
    )
    parser.add_argument("--max-views", type=positive, default=4, help="view budget, the first view included")
    parser.add_argument("--look-only", action="store_true", help="stop after looking: plan no grasp, move nothing")
    parser.add_argument(
        "--depth-edge-jump",
        type=float,
        default=None,
        help="drop the depth pixels at a jump of this share of their depth, e.g. 0.01 (silhouette pixels that "
        "mix two surfaces; they also take the rims of partly hidden parts). Default: keep them",
    )
    parser.add_argument("--out", type=Path, default=Path("out/pick"), help="folder for report.json")
    parser.add_argument("--seed", type=rng_seed, default=0, help="seed of every random choice")


def run(args: argparse.Namespace) -> int:
    from perception.realsense import RealSenseCamera
    from perception.templates import template_from_name
    from planning.active import ActiveConfig, ActivePerception
    from robot import load_robot
    from robot.dynamixel import DynamixelArm, DynamixelConfig
    from tools.cell import load_cell
    from tools.rig import load_calibration

    for name in ("calibration", "cell"):
        if not getattr(args, name).is_file():
            raise FileNotFoundError(f"--{name} file not found: {getattr(args, name)}")
    # everything that can be wrong with the files is found before any hardware is touched
    cal = load_calibration(args.calibration)
    workcell = load_cell(args.cell)
    template = template_from_name(args.template)
    robot = load_robot("cyton")
    cal.check_joints(robot)
    _check_in_reach(workcell, robot, args.cell)
    if not args.look_only:
        _check_graspable(template, robot)
    # in the model's joint order, which also checks the servo table's joints before the camera opens
    arm_config = DynamixelConfig.from_yaml(args.arm_config).reordered(robot.joint_names)
    # before the hardware is opened: a setting it refuses ends the pick here (the command line prints it)
    loop_config = ActiveConfig(max_views=args.max_views, seed=args.seed, depth_edge_jump=args.depth_edge_jump)
    make_folder("--out", args.out)
    t_start = time.perf_counter()

    def progress(line: str) -> None:
        print(f"[{time.perf_counter() - t_start:5.1f} s] {line}", flush=True)

    with (
        RealSenseCamera(args.serial) as camera,
        DynamixelArm(args.port, arm_config, joint_names=robot.joint_names) as arm,
    ):
        arm, robot = cal.corrected(arm, robot)
        loop = ActivePerception(
            robot,
            arm,
            camera,
            cal.T_flange_camera,
            template,
            workcell,
            loop_config,
            progress=progress,
            hand_eye_cov=cal.cov,
        )
        try:
            result = loop.run(pick=not args.look_only)
        except BaseException as e:  # the views taken are kept: a report of how far it got
            report = {
                "error": f"{type(e).__name__}: {e}",
                "views": _views_json(loop.views),
                "config": loop.effective_config(),
            }
            (args.out / "report.json").write_text(json.dumps(report, indent=2))
            raise
    report = {
        "stop_reason": result.stop_reason,
        "completeness": result.completeness,
        "views": _views_json(result.views),
        "detection_pose_base": None if result.detection is None else np.asarray(result.detection.pose).tolist(),
        "T_flange_camera": result.T_flange_camera.tolist(),
        "grasp_planned": result.grasp is not None,
        "grasp_error": result.grasp_error,
        "timings_s": result.timings_s,
        "config": loop.effective_config(),
    }
    (args.out / "report.json").write_text(json.dumps(report, indent=2))
    progress(f"report: {args.out / 'report.json'}")
    return 0 if result.detection is not None and (args.look_only or result.grasp is not None) else 1


def _check_in_reach(cell, robot, path) -> None:
    """Refuse a bin no part of which the arm reaches: a cell file in millimetres, or in another frame."""
    from planning.grasp_planner import shoulder_reach

    shoulder, reach = shoulder_reach(robot)
    T = cell.T_base_box
    local = (shoulder - T[:3, 3]) @ T[:3, :3]  # in the box's frame: its inner volume is a box from z = 0
    lo = np.array([-cell.box_inner_m[0] / 2, -cell.box_inner_m[1] / 2, 0.0])
    hi = np.array([cell.box_inner_m[0] / 2, cell.box_inner_m[1] / 2, cell.box_inner_m[2]])
    gap = float(np.linalg.norm(local - np.clip(local, lo, hi)))
    if gap > reach:
        raise ToolError(
            f"--cell {path}: the bin's nearest point is {gap:.2f} m from the arm's shoulder, which reaches "
            f"{reach:.2f} m: is the cell in metres, in the arm's base frame?"
        )


def _check_graspable(template, robot) -> None:
    """Refuse a target that no part of can fit between the open fingers, before the rig moves."""
    from planning.grasps import gripper_geometry, max_graspable_radius

    widest = max_graspable_radius(gripper_geometry(robot))
    radii = sorted(n.radius_m for n in template.graph.nodes)
    if radii[0] > widest:
        mm = ", ".join(f"{1e3 * r:.1f}" for r in radii)
        raise ToolError(
            f"--template {template.name}: its cylinders' radii are {mm} mm; the {robot.name} gripper takes at most "
            f"{1e3 * widest:.1f} mm: give the pipe's sizes (e.g. tee:radius_m=0.012) or --look-only"
        )


def _views_json(views) -> list[dict]:
    return [{"q": v.q.tolist(), "T_base_camera": v.T_base_camera.tolist()} for v in views]
