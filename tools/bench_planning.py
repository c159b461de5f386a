"""``activepick bench planning``: Cyton bin picking on generated scenes, and MotionBenchMaker (Panda).

(1) Bin picking: ``--scenes`` box scenes with 3-6 pipes from the simulator's generator; for each,
the targets are tried (highest first) until one yields a plan. Time = scene truth -> world ->
timed, re-checked trajectories. Scenes where the default planner finds nothing are searched
exhaustively (every candidate, many IK seeds, long planner budgets) to tell "no grasp exists
(as far as exhaustive search finds)" from "missed". Every returned approach trajectory is
re-checked again here, with a fresh checker of the real (unpadded) geometry at half the planner's
step (the lift, which carries the pipe, is checked by the planner's own held-object checker).

(2) MotionBenchMaker: the valid problems of ``--problems`` with the example-robot-data Panda
(convex link hulls, fingers as the problems assume them), RRTConnect with a 1 s budget: raw,
simplified, and simplified with every path verified at 1 cm (re-planned finer when it fails).
Edges are checked so that no arm point moves more than 5 cm between checked states; each
solved path is re-checked at 1 cm and the failures counted.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from tools.argtypes import add_radius_range, ompl_planner, positive, radius_range_setting
from tools.errors import ToolError


def _default_problems() -> Path:
    root = Path(__file__).resolve().parents[1]
    return Path(os.environ.get("ACTIVEPICK_DATA", root.parent / "shared" / "data")) / "planning" / "mbm_panda"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--problems", type=Path, default=None, help="MotionBenchMaker folder (problems.json)")
    parser.add_argument("--part", choices=("all", "bin", "mbm"), default="all", help="which benchmark to run")
    parser.add_argument("--scenes", type=positive, default=100, help="bin-picking scenes")
    parser.add_argument(
        "--limit", type=positive, default=None, help="run only the first N MBM problems (spread over the sets)"
    )
    parser.add_argument("--no-exhaustive", action="store_true", help="skip the exhaustive search of failed scenes")
    parser.add_argument("--planner", type=ompl_planner, default="RRTConnect", help="OMPL planner for both parts")
    add_radius_range(parser)


def _stats(x) -> dict:
    x = np.asarray(x, dtype=float)
    if not len(x):
        return {"n": 0}
    return {
        "n": len(x),
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
        "max": float(np.max(x)),
        "mean": float(np.mean(x)),
    }


def _bin_picking(args) -> dict:
    from tqdm import tqdm

    from perception.sim.scene import SceneConfig, generate_scene
    from planning.collision import CollisionChecker
    from planning.errors import PlanningError
    from planning.grasp_planner import GraspPlanConfig, dense_check, plan_grasp
    from planning.grasps import GraspConfig
    from planning.motion import EdgeResolution, MotionConfig
    from planning.timing import time_path
    from planning.world import world_from_truth
    from robot import load_robot

    robot = load_robot("cyton")
    cfg = GraspPlanConfig(motion=MotionConfig(planner=args.planner, edge_step_m=0.03, range_rad=0.5, seed=args.seed))
    exhaustive = GraspPlanConfig(
        grasps=GraspConfig(n_around=32, step_along_m=0.005),
        motion=MotionConfig(planner=args.planner, edge_step_m=0.02, range_rad=0.5, timeout_s=5.0, seed=args.seed),
        max_candidates=100000,
        ik_seeds=10,
        ik_random_seeds=30,
        max_motion_attempts=20,
        fallback=False,
    )
    quick = cfg.model_copy(update={"fallback": False})
    recheck_res = EdgeResolution(robot, 0.005, 0.02)
    extra = radius_range_setting(args)
    # Warm-up (imports, self-collision pairs, the IK seed library): not part of any scene's time.
    warm = world_from_truth(generate_scene(SceneConfig(n_objects=3, **extra), seed=10_000 + args.seed).truth_dict())
    for tid in warm.target_ids:
        try:
            plan_grasp(robot, warm, tid, cfg)
            break
        except PlanningError:
            pass
    time_path(np.stack([robot.neutral_q(), robot.neutral_q() + 0.1]), robot.velocity_limits, robot.acceleration_limits)

    rows = []
    for k in tqdm(range(args.scenes), desc="bin scenes", unit="scene"):
        scene_cfg = SceneConfig(n_objects=3 + k % 4, **extra)
        truth = generate_scene(scene_cfg, seed=args.seed + k).truth_dict()
        t0 = time.perf_counter()
        world = world_from_truth(truth)
        # Highest targets first: the top of the pile is the most likely to be free.
        targets = sorted(world.target_ids, key=lambda t: -max(o.center[2] for o in world.target_parts(t)))
        plan, errors = None, []
        # Every target with the quick search first, then every target with the wider one.
        for stage_name, stage in (("quick", quick), ("wider", cfg.wider())):
            for tid in targets:
                try:
                    plan = plan_grasp(robot, world, tid, stage)
                    stage_used = stage_name
                    break
                except PlanningError as e:
                    errors.append(type(e).__name__)
            if plan is not None:
                break
        total = time.perf_counter() - t0
        row = {"scene": k, "pipes": scene_cfg.n_objects, "found": plan is not None, "time_s": total, "errors": errors}
        if plan is not None:
            row["target"] = plan.grasp.target
            row["timings_s"] = dict(plan.timings_s)
            row["fallback"] = stage_used == "wider"
            row["duration_s"] = plan.stats["duration_s"]
            fresh = CollisionChecker(robot, world)  # the real geometry: no padding
            try:
                dense_check(fresh, recheck_res, plan.approach)
                row["recheck_ok"] = True
            except PlanningError:
                row["recheck_ok"] = False
        elif not args.no_exhaustive:
            t1 = time.perf_counter()
            for tid in targets:
                try:
                    plan_grasp(robot, world, tid, exhaustive)
                    row["exhaustive_found"] = True
                    row["exhaustive_target"] = tid
                    break
                except PlanningError:
                    continue
            row.setdefault("exhaustive_found", False)
            row["exhaustive_s"] = time.perf_counter() - t1
        rows.append(row)

    found = [r for r in rows if r["found"]]
    missed = [r for r in rows if not r["found"] and r.get("exhaustive_found")]
    none = [r for r in rows if not r["found"] and not r.get("exhaustive_found")]
    have = len(found) + len(missed)
    return {
        "scenes": len(rows),
        "scenes_with_plan_default": len(found),
        "scenes_missed_found_by_exhaustive": len(missed),
        "scenes_without_grasp_exhaustive": len(none),
        "found_rate_of_scenes_with_grasp": (len(found) / have) if have else None,
        "total_time_s_found": _stats([r["time_s"] for r in found]),
        "total_time_s_all": _stats([r["time_s"] for r in rows]),
        "stage_median_s": {
            k: float(np.median([r["timings_s"].get(k, 0.0) for r in found]))
            for k in ("world_s", "grasps_s", "ik_s", "motion_s", "timing_s", "check_s", "total_s")
        }
        if found
        else {},
        "recheck_failures": sum(1 for r in found if not r["recheck_ok"]),
        "found_by_fallback_search": sum(1 for r in found if r.get("fallback")),
        "trajectory_duration_s": _stats([r["duration_s"] for r in found]),
        "exhaustive_time_s": _stats([r["exhaustive_s"] for r in rows if "exhaustive_s" in r]),
        "scene_generator": "perception.sim.scene.generate_scene, n_objects 3-6, radius_range_m "
        + str(SceneConfig(**extra).radius_range_m),
        "gripper_opening_m": robot.gripper_opening_m,
        "rows": rows,
    }


def _capsule_panda():
    """example-robot-data's ``panda_collision.urdf`` (one capsule-like cylinder + spheres per link)."""
    import importlib.metadata

    import pinocchio as pin

    from robot.model import RobotModel

    urdf = next(
        Path(f.locate())
        for f in importlib.metadata.files("example-robot-data")
        if str(f).endswith("panda_description/urdf/panda_collision.urdf")
    )
    full, collision, visual = pin.buildModelsFromUrdf(str(urdf), package_dirs=[str(urdf.parents[4])])
    q = pin.neutral(full)
    lock = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    for j in lock:
        q[full.joints[j].idx_q] = 0.04
    model, (collision, visual) = pin.buildReducedModel(full, [collision, visual], lock, q)
    return RobotModel("panda_capsules", model, collision, visual)


def _geometry_validity(problems) -> dict:
    """How many of the valid problems' starts and goals each Panda collision model calls colliding,
    and its check cost on random states."""
    from planning.collision import CollisionChecker
    from planning.mbm import mbm_panda

    models = {
        "capsules_erd_panda_collision_urdf": _capsule_panda(),
        "meshes_fingers_0.04": mbm_panda(finger_m=0.04, convex=False),
        "convex_fingers_0.04": mbm_panda(finger_m=0.04),
        "meshes_fingers_0.065": mbm_panda(convex=False),
        "convex_fingers_0.065": mbm_panda(),
    }
    rng = np.random.default_rng(0)
    out = {}
    for name, robot in models.items():
        bad_start = bad_goal = 0
        t_check, n_check = 0.0, 0
        for k, p in enumerate(problems):
            lo = np.minimum(robot.lower, np.minimum(p.start, p.goals[0]))
            hi = np.maximum(robot.upper, np.maximum(p.start, p.goals[0]))
            checker = CollisionChecker(robot, p.world, limits=(lo, hi))
            ok = checker.valid(np.stack([p.start, *p.goals]))
            bad_start += not ok[0]
            bad_goal += not ok[1:].all()
            if k % 10 == 0:
                Q = rng.uniform(lo, hi, (500, len(lo)))
                t0 = time.perf_counter()
                checker.collision_free(Q)
                t_check += time.perf_counter() - t0
                n_check += len(Q)
        out[name] = {
            "starts_in_collision": bad_start,
            "goals_in_collision": bad_goal,
            "us_per_random_state_batched": t_check / n_check * 1e6,
        }
    return out


def _mbm(args) -> dict:
    from tqdm import tqdm

    from planning.collision import CollisionChecker
    from planning.errors import PlanningError
    from planning.mbm import load_mbm, mbm_panda
    from planning.motion import EdgeResolution, MotionConfig, MotionPlanner

    folder = args.problems or _default_problems()
    if not (Path(folder) / "problems.json").is_file() and not Path(folder).is_file():
        return {"skipped": f"no MotionBenchMaker problems at {folder}"}
    problems = load_mbm(folder)
    if args.limit:
        problems = problems[:: max(1, len(problems) // args.limit)][: args.limit]
    robot = mbm_panda()
    dense = EdgeResolution(robot, 0.01, 0.05, "panda_hand_tcp")
    out = {
        "problems": len(problems),
        "robot": "example-robot-data panda, convex hulls, fingers 0.065 m",
        "geometry_validity": _geometry_validity(problems),
    }
    variants = {"raw": (False, None), "simplified": (True, None), "simplified_verified_1cm": (True, 0.01)}
    for key, (simplify, verify) in variants.items():
        cfg = MotionConfig(
            planner=args.planner,
            timeout_s=1.0,
            edge_step_m=0.05,
            range_rad=0.5,
            simplify=simplify,
            verify_step_m=verify,
            seed=args.seed,
        )
        times, solved, recheck_bad, lengths, states = [], 0, 0, [], []
        failures: dict[str, int] = {}
        for p in tqdm(problems, desc=f"MBM {key}", unit="problem"):
            # Four goals lie up to 0.086 rad outside the URDF's limits: bounds widened to hold them.
            lo = np.minimum(robot.lower, np.minimum(p.start, p.goals[0]))
            hi = np.maximum(robot.upper, np.maximum(p.start, p.goals[0]))
            checker = CollisionChecker(robot, p.world, limits=(lo, hi))
            planner = MotionPlanner(checker, cfg)
            try:
                plan = planner.plan(p.start, p.goals)
            except PlanningError as e:
                failures[p.set_name] = failures.get(p.set_name, 0) + 1
                times.append(np.inf)
                del e
                continue
            t = plan.plan_time_s + plan.simplify_time_s
            times.append(t)
            solved += t <= 1.0
            lengths.append(plan.length_rad)
            states.append(plan.states_checked)
            recheck_bad += not bool(checker.valid(dense.densify(plan.path)).all())
        finite = np.array([t for t in times if np.isfinite(t)])
        out[key] = {
            "solved_within_1s": solved,
            "solved_rate": solved / len(problems),
            "median_time_ms": float(np.median(np.where(np.isfinite(times), times, 1e9)) * 1e3),
            "time_ms_solved": {k: v * 1e3 if k != "n" else v for k, v in _stats(finite).items()},
            "failures_by_set": failures,
            "median_length_rad": float(np.median(lengths)) if lengths else None,
            "median_states_checked": float(np.median(states)) if states else None,
            "paths_failing_1cm_recheck": recheck_bad,
        }
    return out


def run(args: argparse.Namespace) -> dict:
    given = args.problems
    if given is not None and args.part != "bin" and not ((given / "problems.json").is_file() or given.is_file()):
        # asked for by name: its absence is an error, not the skip that absent shared data is
        raise ToolError(f"--problems {given}: no MotionBenchMaker problems there (problems.json or its folder)")
    load = os.getloadavg()
    out: dict = {"load_average_at_start": load}
    if args.part in ("all", "mbm"):
        out["mbm_panda"] = _mbm(args)
    if args.part in ("all", "bin"):
        out["bin_picking_cyton"] = _bin_picking(args)
    out["load_average_at_end"] = os.getloadavg()
    return out
