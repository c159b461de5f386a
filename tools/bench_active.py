"""``activepick bench active``: views needed until the hidden T is complete, NBV against baselines.

On scenes whose target T is partly hidden from the first view (the same scenes and first view
for every strategy), the loop runs with each view strategy until the T's detection reaches the
completeness goal or the budget is spent: next best view, random reachable views, and a fixed
circle of views around the box. The hand-eye given to the loop is the true one moved by a
calibration-sized error (0.6 mm, 0.2 degree: what ``activepick demo`` measures after its
board calibration), so the views' poses are as good as a calibrated rig's, not perfect.

A run that never completes counts as the budget plus one view. The ``at_target`` figures count
a run as complete only when its complete detection lies within 3 cm of the true T: a wrong
detection that ends a run early is not a success there. Each run that fails gets a cause from
the simulator's truth (the share of each T part's camera-facing surface in sight, per view):
``false detection`` (complete, but not at the T), ``part never in sight`` (a part never more
than 30 % in sight in any view taken), ``seen, not detected`` (every part well in sight in some
view, yet no complete detection). Each strategy's figures are also given per kind of scene
(``by_scene``): those where every T part is at least half in sight from some reachable view,
and those where some part never is (see :func:`summarise`). ``--strategies oracle`` also runs
the loop with views chosen by the simulator's truth, for reference (``oracle_fewer_views_than_circle``).
``most_fewer_views_than_circle`` is the most any strategy could save against the circle on the
scenes run: every strategy shares the first view, so a scene that none of them ends with it
needs two views at the least (``views_needed_least_mean``).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from tools.argtypes import fraction, number_in, positive

STRATEGIES = ("nbv", "random", "circle")
# the bench can also choose views by the simulator's truth (a reference, not a method: _oracle_loop)
BENCH_STRATEGIES = (*STRATEGIES, "oracle")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenes", type=positive, default=30, help="scenes (seeds 0..N-1)")
    parser.add_argument("--budget", type=positive, default=6, help="views allowed per run, the first included")
    parser.add_argument(
        "--strategies",
        nargs="+",
        choices=BENCH_STRATEGIES,
        default=list(STRATEGIES),
        help="oracle: the next best view's candidates ranked by the simulator's truth (how much more of each "
        "T part a view shows than the views so far): a reference for what knowing the scene buys, not a method",
    )
    parser.add_argument(
        "--goal", type=number_in(0.0, 1.0, low_open=True), default=0.9, help="completeness that ends a run"
    )
    parser.add_argument(
        "--min-part-visible",
        type=fraction,
        default=0.3,
        help="keep a scene only if each T part is this much in sight from some reachable candidate view",
    )


class _Truth:
    """A camera that measures, per frame, how much of each of the target's parts is truly in sight."""

    def __init__(self, camera, scene, target_index: int):
        self.camera, self.scene, self.target_index = camera, scene, target_index
        self.visible_per_part: list[list[float]] = []

    @property
    def intrinsics(self):
        return self.camera.intrinsics

    def capture(self):
        from perception.sim.occlusion import target_visibility

        frame = self.camera.capture()
        truth = self.camera.last_truth
        vis = target_visibility(
            self.scene, self.target_index, truth.T_base_camera, self.intrinsics, render=truth.render
        )
        self.visible_per_part.append([float(v) for v in vis.per_part])
        return frame


class _TruthScorer:
    """Scores a view by the simulator's truth: how much more of each T part it shows than the views so far.

    The score is the sum over parts of the rise in the part's best in-sight share (a greedy
    view choice that knows the scene), less a thousandth per radian of motion to break ties.
    """

    def __init__(self, truth: _Truth, renderer):
        self.truth, self.renderer = truth, renderer
        self.best = np.max(truth.visible_per_part, axis=0)

    def score(self, T_base_camera: np.ndarray, motion_rad: float = 0.0):
        from perception.sim.occlusion import target_visibility
        from planning.nbv import ViewScore

        t = self.truth
        vis = target_visibility(t.scene, t.target_index, T_base_camera, t.intrinsics, renderer=self.renderer)
        gain = float(np.maximum(np.asarray(vis.per_part) - self.best, 0.0).sum())
        return ViewScore(gain - 1e-3 * motion_rad, gain, 0, motion_rad)


def _oracle_loop(truth: _Truth):
    """The loop with the next best view's candidates ranked by :class:`_TruthScorer` while the T is
    incomplete (its checks of a complete detection stay the loop's own).

    Greedy, and blind to what the parser needs (a view showing more of a part need not make it
    fit), so it is no bound: on seeds 0-29 it needed 2.47 views, the next best view 2.37.
    """
    from perception.sim.occlusion import VisibilityConfig
    from perception.sim.render import DepthRenderer
    from planning.active import ActivePerception

    vc = VisibilityConfig()
    renderer = DepthRenderer(truth.scene.meshes(), truth.intrinsics, vc.baseline_m, vc.min_range_m, vc.max_range_m)

    class OracleLoop(ActivePerception):
        def _scorer(self, detection, states, around_target=False):
            scorer, centres = super()._scorer(detection, states, around_target)  # the same candidates as nbv
            if around_target or (detection is not None and detection.completeness >= self.cfg.completeness_goal):
                return scorer, centres  # the loop's own checks of a complete detection
            return _TruthScorer(truth, renderer), centres

    return OracleLoop


def _cause(r: dict) -> str:
    """Why a run did not end complete at the true T (from the simulator's truth)."""
    if r["complete"] and r["found_at_target"]:
        return "ok"
    if r["complete"]:
        return "false detection"
    best = np.max(np.array(r["visible_per_view"]), axis=0)  # per part, its best view
    if best.min() < 0.3:
        return "part never in sight"
    return "seen, not detected"


def _completable(robot, seed: int, first, scene, target_index: int, min_part_visible: float) -> tuple[bool, list]:
    """Whether every part of the T is ``min_part_visible`` in sight from some reachable candidate view.

    Returns (verdict, each part's best visible share over those views).
    """
    from perception.sim.occlusion import VisibilityConfig, target_visibility
    from perception.sim.render import DepthRenderer
    from perception.templates import template_from_model
    from planning.active import ActiveConfig, ActivePerception
    from tools.rig import make_rig, workcell_of

    rig = make_rig(seed, q0=first.q, robot=robot)
    camera = rig.camera(scene.meshes())
    template = template_from_model(scene.objects[target_index].model, name="tee")
    loop = ActivePerception(
        rig.robot, rig.arm, camera, rig.X_true, template, workcell_of(scene), ActiveConfig(seed=seed)
    )
    vc, k = VisibilityConfig(), camera.intrinsics
    renderer = DepthRenderer(scene.meshes(), k, vc.baseline_m, vc.min_range_m, vc.max_range_m)
    views = loop.reachable_box_views()
    if not views:
        return False, []
    vis = np.array([target_visibility(scene, target_index, T, k, vc, renderer=renderer).per_part for T, _ in views])
    best = vis.max(axis=0)
    return bool(best.min() >= min_part_visible), [round(float(v), 3) for v in best]


def _run_one(robot, seed: int, strategy: str, budget: int, goal: float, first, hidden, template) -> dict:
    from perception.sim.noise import NoiseConfig
    from planning.active import ActiveConfig, ActivePerception
    from planning.nbv import NBVConfig
    from tools.rig import make_rig, workcell_of
    from tools.scan import perturbed_pose

    rig = make_rig(seed, q0=first.q, robot=robot)
    X = perturbed_pose(rig.X_true, 0.0006, math.radians(0.2), np.random.default_rng([seed, 5]))
    scene = hidden.scene
    camera = _Truth(
        rig.camera(scene.meshes(), noise=NoiseConfig(model="blensor", sigma_px=0.1)), scene, hidden.target_index
    )
    workcell = workcell_of(scene)
    oracle = strategy == "oracle"
    loop = _oracle_loop(camera) if oracle else ActivePerception
    cfg = ActiveConfig(
        strategy="nbv" if oracle else strategy,
        max_views=budget,
        completeness_goal=goal,
        seed=seed,
        # the oracle's gains are shares of the parts in sight, not samples: it always ranks by them
        nbv=NBVConfig(min_hypothesis_gain=0.0) if oracle else NBVConfig(),
    )
    result = loop(rig.robot, rig.arm, camera, X, template, workcell, cfg).run(pick=False)
    target = scene.objects[hidden.target_index].T_base_object
    found = (
        result.detection is not None and np.linalg.norm(np.asarray(result.detection.pose)[:3, 3] - target[:3, 3]) < 0.03
    )
    return {
        "seed": seed,
        "strategy": strategy,
        "views": len(result.views),
        "complete": result.stop_reason == "complete",
        "stop_reason": result.stop_reason,
        "completeness": result.completeness,
        "found_at_target": bool(found),
        "completeness_per_view": [v.completeness for v in result.views],
        # the arm's joint motion between the views taken (L2 of each move's joint change)
        "joint_travel_rad": float(np.linalg.norm(np.diff([v.q for v in result.views], axis=0), axis=1).sum()),
        "timings_s": result.timings_s,
        "visible_per_view": camera.visible_per_part,
    }


def fewest_views(runs: list[dict]) -> float:
    """The fewest views any strategy could need, on average over the scenes of ``runs`` (every
    strategy's): the first view is every strategy's, and a scene that no run ends with it takes
    at least one more."""
    one = {}
    for r in runs:
        one[r["seed"]] = one.get(r["seed"], False) or (r["complete"] and r["views"] == 1)
    return float(np.mean([1 if done else 2 for done in one.values()]))


def summarise(runs: list[dict], budget: int) -> dict:
    """One strategy's figures over its runs; also split by how well the scene lets its T be seen.

    The split is at half: the loop's parser needs half of a part's camera-facing side to fit it
    (:func:`perception.target.parse_config_for`), so where the best reachable view shows less of
    some part, only views that show different pieces of it, fused, can complete the T.
    """

    def figures(rs: list[dict]) -> dict:
        # a run that never completes counts as needing one view more than the budget
        needed = np.array([r["views"] if r["complete"] else budget + 1 for r in rs], float)
        # the same, counting only a complete detection at the true T (a wrong one ends a run early)
        needed_true = np.array([r["views"] if r["complete"] and r["found_at_target"] else budget + 1 for r in rs])
        return {
            "scenes": len(rs),
            "views_needed_mean": float(needed.mean()),
            "views_needed_median": float(np.median(needed)),
            "views_needed_at_target_mean": float(needed_true.mean()),
            "complete_within_budget": float(np.mean([r["complete"] for r in rs])),
            "complete_at_target_within_budget": float(np.mean([r["complete"] and r["found_at_target"] for r in rs])),
            "complete_within_4_views": float(np.mean([r["complete"] and r["views"] <= 4 for r in rs])),
            "found_within_4_views": float(np.mean([r["found_at_target"] and r["views"] <= 4 for r in rs])),
            "loop_s_median": float(np.median([sum(r["timings_s"].values()) for r in rs])),
            "joint_travel_rad_mean": float(np.mean([r["joint_travel_rad"] for r in rs])),
            "causes": {c: sum(r["cause"] == c for r in rs) for c in sorted({r["cause"] for r in rs})},
        }

    out = figures(runs)
    half = [r for r in runs if min(r["best_part_visible"]) >= 0.5]
    less = [r for r in runs if min(r["best_part_visible"]) < 0.5]
    out["by_scene"] = {
        name: figures(rs)
        for name, rs in (
            ("every part at least half in sight from some view", half),
            ("a part less than half in sight from every view", less),
        )
        if rs
    }
    return out


def run(args: argparse.Namespace) -> dict:
    from tqdm import tqdm

    from perception.sim.occlusion import HiddenTargetConfig, default_first_view, hidden_target_scene
    from perception.sim.scene import SceneConfig
    from perception.templates import template_from_model
    from robot import load_robot
    from tools.rig import TEE_RADIUS_M, free_reach
    from tools.scan import ik_reach

    robot = load_robot("cyton")
    first = default_first_view(free_reach(robot, ik_reach(robot), SceneConfig()), q_start=robot.neutral_q())
    runs, refused, best_of = [], {}, {}
    for k in tqdm(range(args.scenes), desc="bench active", unit="scene"):
        seed = args.seed + k

        def accept(scene, target, seed=seed):
            ok, best = _completable(robot, seed, first, scene, target, args.min_part_visible)
            if ok:
                best_of[seed] = best  # the scene accepted last is the one the bench runs
            else:
                refused.setdefault(seed, []).append({"scene_seed": scene.seed, "best_part_visible": best})
            return ok

        hidden = hidden_target_scene(
            seed, first.T_base_camera, HiddenTargetConfig(target_radius_m=TEE_RADIUS_M), accept=accept
        )
        template = template_from_model(hidden.scene.objects[hidden.target_index].model, name="tee")
        for strategy in args.strategies:
            run = _run_one(robot, seed, strategy, args.budget, args.goal, first, hidden, template)
            runs.append(
                {
                    **run,
                    "scene_seed": hidden.scene_seed,
                    "visible_from_first_view": hidden.visible_fraction,
                    "best_part_visible": best_of[seed],
                    "cause": _cause(run),
                }
            )

    summary = {
        strategy: summarise([r for r in runs if r["strategy"] == strategy], args.budget) for strategy in args.strategies
    }
    out = {
        "scenes": args.scenes,
        "first_seed": args.seed,
        "budget": args.budget,
        "goal": args.goal,
        "summary": summary,
        "scene_filter": {
            "criterion": f"every T part >= {args.min_part_visible} in sight (truth) from some reachable candidate "
            "view around the box; refused scenes are replaced by the next scene seed",
            "refused_scenes": sum(len(v) for v in refused.values()),
            "bench_seeds_with_refusals": len(refused),
            "refused": {str(k): v for k, v in refused.items()},
        },
        "runs": runs,
    }
    if "nbv" in summary and "circle" in summary:
        c, n = summary["circle"]["views_needed_mean"], summary["nbv"]["views_needed_mean"]
        out["nbv_fewer_views_than_circle"] = float(1 - n / c)
        c, n = summary["circle"]["views_needed_at_target_mean"], summary["nbv"]["views_needed_at_target_mean"]
        out["nbv_fewer_views_than_circle_at_target"] = float(1 - n / c)
        c, n = summary["circle"]["joint_travel_rad_mean"], summary["nbv"]["joint_travel_rad_mean"]
        out["nbv_less_joint_travel_than_circle"] = float(1 - n / c)
    least = out["views_needed_least_mean"] = fewest_views(runs)
    if "circle" in summary:  # the most any strategy could save against the circle on these scenes
        out["most_fewer_views_than_circle"] = float(1 - least / summary["circle"]["views_needed_mean"])
    if "oracle" in summary and "circle" in summary:  # what choosing views by the truth gives (no bound)
        out["oracle_fewer_views_than_circle"] = float(
            1 - summary["oracle"]["views_needed_mean"] / summary["circle"]["views_needed_mean"]
        )
    out["targets"] = {"nbv_fewer_views_than_circle": 0.30, "nbv_found_within_4_views": 0.95}
    return out
