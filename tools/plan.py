"""``activepick plan --scene SCENE --target ID|TEMPLATE --arm sim|dynamixel --json OUT``: plan a pick.

SCENE is the JSON written by ``activepick parse`` (its cylinders; detected objects are targets),
a recording folder (parsed here like ``activepick parse`` does), or the simulator's truth
(``truth.json`` of a simulated recording, or a scene's ``truth_dict``). The plan (grasp, key
configurations, trajectories, timings) is written to OUT. With ``--execute`` the trajectories
run on the arm: the simulated one (and the tool checks that it followed them) or the real one
through ``DynamixelArm`` on ``--port``.

Parsed planes have no extent: each becomes a 1 cm slab behind the plane, limited to the
cylinders' footprint plus ``--plane-margin``, so that the box floor and walls are obstacles.
With ``--cell`` the bin and the table are known instead, as in the loop: they are the
obstacles, and the planes' slabs are not used (each is as wide as the scene: a wall's reaches
far above the real wall and shuts out the approaches over it).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tools.argtypes import non_negative_number, ompl_planner, rng_seed
from tools.errors import ToolError, check_output


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", type=Path, required=True, help="parse JSON, recording folder or truth JSON")
    parser.add_argument("--target", required=True, help="target object id, or a template name (best detection)")
    parser.add_argument("--arm", choices=("sim", "dynamixel"), default="sim", help="which arm to plan for / run on")
    parser.add_argument("--port", default="/dev/ttyUSB0", help="serial port of the Dynamixel bus")
    parser.add_argument("--execute", action="store_true", help="run the trajectories on the arm")
    parser.add_argument("--json", type=Path, required=True, help="where to write the plan")
    parser.add_argument("--robot", default="cyton", help="robot model (load_robot)")
    parser.add_argument("--planner", type=ompl_planner, default="RRTConnect", help="OMPL geometric planner")
    parser.add_argument("--timeout", type=float, default=1.0, help="planner budget, seconds")
    parser.add_argument(
        "--plane-margin",
        type=non_negative_number,
        default=0.15,
        help="extent of plane slabs beyond the cylinders, m",
    )
    parser.add_argument(
        "--cell",
        type=Path,
        default=None,
        help="the bin and table (tools/config/cell_example.yaml is the simulated cell): obstacles in place of the "
        "parsed planes' slabs; a recording is parsed inside the bin only, as the loop does",
    )
    parser.add_argument(
        "--mobile-base",
        action="store_true",
        help="add the mobile base under the arm (a Pioneer P3-DX class body) as an obstacle",
    )
    parser.add_argument("--seed", type=rng_seed, default=0, help="seed of every random choice")


def _read_scene(path: Path) -> dict:
    if path.is_dir():
        truth = path / "truth.json"
        if (path / "meta.json").is_file():
            return {"_recording": str(path)}
        if truth.is_file():
            return json.loads(truth.read_text())
        raise ToolError(f"{path}: neither a recording (meta.json) nor a folder with truth.json")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ToolError(f"{path}: not JSON ({e})") from None


def _parse_recording(folder: Path, seed: int, cell=None) -> dict:
    from perception.parse import parse_scene
    from perception.parse_config import load_parse_config
    from tools.parse import load_recording_cloud

    cfg = load_parse_config(None).model_copy(update={"seed": seed})
    points, viewpoint = load_recording_cloud(folder)
    if cell is not None:  # the walls and the table are known: the loop parses the bin's inside alone
        from planning.active import ActiveConfig

        inside = cell.inside(points, ActiveConfig().wall_clearance_m)
        points = points[inside]
        viewpoint = viewpoint if np.shape(viewpoint) == (3,) else viewpoint[inside]
    return parse_scene(points, cfg, viewpoint=viewpoint).to_json()


def _plane_slabs(scene: dict, margin_m: float):
    """Each parsed plane as a 1 cm slab behind it, bounded by the cylinders' extent + margin."""
    from planning.world import Obstacle

    cyl = scene.get("cylinders", [])
    if not cyl:
        return []
    centres = np.array([c["center"] for c in cyl], dtype=float)
    half_len = max(float(c["length_m"]) for c in cyl) / 2
    lo, hi = centres.min(axis=0) - half_len - margin_m, centres.max(axis=0) + half_len + margin_m
    mid = (lo + hi) / 2
    out = []
    for k, p in enumerate(scene.get("planes", [])):
        n = np.asarray(p["normal"], dtype=float)
        n /= np.linalg.norm(n)
        d = float(p["d"])
        if np.dot(n, mid) + d < 0:  # the normal faces the objects
            n, d = -n, -d
        foot = mid - (np.dot(n, mid) + d) * n  # the objects' centre projected on the plane
        extent = float(np.linalg.norm(hi - lo))
        T = np.eye(4)
        helper = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, n)
        x /= np.linalg.norm(x)
        T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(n, x), n
        T[:3, 3] = foot - 0.005 * n
        out.append(Obstacle(f"plane_{k}", "box", (extent, extent, 0.01), T, role="box"))
    return out


def _world(scene: dict, args, cell=None):
    from planning.world import world_from_parse, world_from_truth

    if "_recording" in scene:
        scene = _parse_recording(Path(scene["_recording"]), args.seed, cell)
    if "cylinders" in scene:
        if cell is not None:
            return world_from_parse(scene, box=cell.box_dict(), table=cell.table_dict()), "parse"
        world = world_from_parse(scene, box=scene.get("box"), table=scene.get("table"))
        return world.with_obstacles(_plane_slabs(scene, args.plane_margin)), "parse"
    if "objects" in scene or "scene" in scene:
        if cell is not None:
            raise ToolError(f"--cell: {args.scene} is the simulator's truth, which holds its own bin and table")
        return world_from_truth(scene), "truth"
    raise ToolError(f"{args.scene}: not a parse JSON (cylinders), a recording or a simulator truth (objects)")


def _open_arm(args, robot):
    if args.arm == "sim":
        from robot import SimulatedArm

        return SimulatedArm(robot, seed=args.seed)
    from robot.dynamixel import DynamixelArm

    return DynamixelArm(args.port, joint_names=robot.joint_names)


def _execute(arm, trajectory) -> float | None:
    """Run ``trajectory``; on the simulated arm, return the largest deviation (rad) of its TRUE
    positions (as its encoders would read them) from the trajectory over the execution."""
    history = getattr(arm, "history", None)
    n0 = len(history()[0]) if history else 0
    arm.execute(trajectory)
    if history is None:
        return None
    t, q = history()
    t, q = t[max(n0 - 1, 0) :], q[max(n0 - 1, 0) :]
    expected = trajectory.sample(t - t[0])
    return float(np.max(np.abs(q + arm.offset_rad - expected)))


def run(args: argparse.Namespace) -> int:
    if not args.scene.exists():
        raise FileNotFoundError(f"no such scene: {args.scene}")
    if args.timeout <= 0:
        raise ToolError(f"--timeout must be > 0 seconds, got {args.timeout}")
    check_output("--json", args.json, inputs=[args.scene, *([args.cell] if args.cell else [])])

    from planning.grasp_planner import GraspPlanConfig, plan_grasp
    from planning.motion import MotionConfig
    from planning.timing import TimingConfig
    from robot import load_robot

    cell = None
    if args.cell is not None:
        from tools.cell import load_cell

        if not args.cell.is_file():
            raise FileNotFoundError(f"--cell file not found: {args.cell}")
        cell = load_cell(args.cell)
    robot = load_robot(args.robot)
    world, kind = _world(_read_scene(args.scene), args, cell)
    if args.mobile_base:
        from planning.world import mobile_base_obstacle

        world = world.with_obstacles([mobile_base_obstacle()])
    arm = _open_arm(args, robot)
    report = None
    try:
        q_start = np.asarray(arm.read_q(), dtype=float)
        timing = TimingConfig()
        arm_v = getattr(arm, "velocity_limits", None)
        if arm_v is not None:  # the driver may allow less than the model: time within both
            scale = float(min(1.0, np.min(np.asarray(arm_v) / robot.velocity_limits)))
            timing = timing.model_copy(update={"velocity_scale": timing.velocity_scale * scale})
        cfg = GraspPlanConfig(
            motion=MotionConfig(
                planner=args.planner, timeout_s=args.timeout, edge_step_m=0.03, range_rad=0.5, seed=args.seed
            ),
            timing=timing,
            seed=args.seed,
        )
        plan = plan_grasp(robot, world, args.target, cfg, q_start=q_start)
        report = {
            "scene": str(args.scene),
            "scene_kind": kind,
            "robot": robot.name,
            "target": plan.grasp.target,
            "grasp": {
                "part": plan.grasp.part,
                "T_base_grasp": plan.grasp.T_base_grasp.tolist(),
                "T_base_pregrasp": plan.grasp.T_base_pregrasp.tolist(),
                "score": plan.grasp.score,
                "radius_m": plan.grasp.radius_m,
            },
            "q_start": plan.q_start.tolist(),
            "q_pregrasp": plan.q_pregrasp.tolist(),
            "q_grasp": plan.q_grasp.tolist(),
            "q_lift": plan.q_lift.tolist(),
            "approach": {"t_s": plan.approach.t_s.tolist(), "q": plan.approach.q.tolist()},
            "retreat": {"t_s": plan.retreat.t_s.tolist(), "q": plan.retreat.q.tolist()},
            "timings_s": dict(plan.timings_s),
            "stats": {k: (v if isinstance(v, int | float | str) else str(v)) for k, v in plan.stats.items()},
            "config": cfg.model_dump(mode="json"),
        }
        _write(args.json, report)  # the plan is kept whatever happens on the arm
        if args.execute:
            report["execution"] = {"arm": args.arm, "error": "did not finish"}
            arm.gripper_open()
            dev_approach = _execute(arm, plan.approach)
            arm.gripper_close()
            dev_retreat = _execute(arm, plan.retreat)
            final = np.asarray(arm.read_q(), dtype=float)
            report["execution"] = {
                "arm": args.arm,
                "final_q": final.tolist(),
                "final_error_rad": float(np.max(np.abs(final - plan.q_lift))),
                "tracking_error_rad": None if dev_approach is None else max(dev_approach, dev_retreat),
            }
    finally:
        arm.close()
        if report is not None:  # written again: with the execution, or with how far it got
            _write(args.json, report)
    t = plan.timings_s
    print(
        f"{args.scene}: grasp of {plan.grasp.target} ({plan.grasp.part}) planned in {t['total_s'] * 1e3:.0f} ms, "
        f"motion {plan.stats['duration_s']:.2f} s"
        + (f"; executed on {args.arm}" if args.execute else "")
        + f" -> {args.json}"
    )
    if args.execute:
        ex = report["execution"]
        tracking = ex["tracking_error_rad"]
        if ex["final_error_rad"] > 0.02 or (tracking is not None and tracking > 0.01):
            print(
                f"activepick plan: the arm did not follow the plan (end {ex['final_error_rad']:.3f} rad, "
                f"tracking {tracking} rad)"
            )
            return 1
    return 0


def _write(path, report: dict) -> None:
    path.write_text(json.dumps(report, indent=1) + "\n")
