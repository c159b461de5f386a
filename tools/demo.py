"""``activepick demo``: the whole active pick on a simulated scene, on built-in defaults.

A Cyton with real-arm errors (encoder noise, joint zero offsets) and a wrist camera whose true
hand-eye is 5 mm and 2 degrees off the URDF's: calibrate on a checkerboard, look at a box whose
T pipe is partly hidden, align, parse, detect, take next best views until the T is complete,
plan the grasp and execute it. ``report.json`` holds every stage's result, its error against
the simulator's truth and its time, and the loop's and parser's settings; the pictures show
the fused cloud, the cylinder graph, the detection, the views taken and the planned path.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tools.argtypes import positive, rng_seed


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="folder for report.json and pictures")
    parser.add_argument("--seed", type=rng_seed, default=0, help="seed of every random choice")
    parser.add_argument("--strategy", choices=("nbv", "random", "circle"), default="nbv", help="how to choose views")
    parser.add_argument("--max-views", type=positive, default=4, help="view budget, the first view included")
    calibration = parser.add_mutually_exclusive_group()
    calibration.add_argument(
        "--calibration",
        type=Path,
        default=None,
        help="hand-eye JSON to use instead of calibrating (as `activepick calibrate --json` writes it)",
    )
    calibration.add_argument(
        "--recalibrate",
        action="store_true",
        help="calibrate on the board even when this rig's calibration is cached (it is saved again)",
    )


def _pose_error(T_est: np.ndarray, T_true: np.ndarray) -> dict:
    dR = T_est[:3, :3].T @ T_true[:3, :3]
    angle = float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
    return {"translation_mm": float(1e3 * np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])), "rotation_deg": angle}


class _Recorder:
    """A camera that remembers the simulator's true pose of every frame (for the report only)."""

    def __init__(self, camera):
        self.camera, self.true_poses = camera, []

    @property
    def intrinsics(self):
        return self.camera.intrinsics

    def capture(self):
        frame = self.camera.capture()
        self.true_poses.append(self.camera.last_truth.T_base_camera)
        return frame


def run(args: argparse.Namespace) -> int:
    from estimation.kinematics import hand_eye_at_encoder_zero
    from perception.sim.noise import NoiseConfig
    from perception.sim.occlusion import HiddenTargetConfig, first_views, hidden_target_scene
    from perception.sim.scene import SceneConfig
    from perception.templates import template_from_model
    from planning.active import ActiveConfig, ActivePerception
    from tools.bench import peak_rss_mb
    from tools.demo_report import detection_error, draw_demo, grasp_check
    from tools.errors import make_folder
    from tools.rig import (
        TEE_LENGTH_M,
        TEE_RADIUS_M,
        calibration_cache_dir,
        can_pick,
        free_reach,
        load_calibration,
        make_rig,
        rig_calibration,
        workcell_of,
    )
    from tools.scan import ik_reach

    if args.calibration is not None and not args.calibration.is_file():
        raise FileNotFoundError(f"calibration file not found: {args.calibration}")
    t_start = time.perf_counter()
    out: Path = args.out
    make_folder("--out", out)
    report: dict = {"seed": args.seed, "strategy": args.strategy, "stages": {}}
    stages = report["stages"]

    def stage(name: str, text: str) -> None:
        print(f"[{time.perf_counter() - t_start:5.1f} s] {name}: {text}", flush=True)

    # 1. the rig and its calibration
    rig = make_rig(args.seed)
    robot = rig.robot
    stage(
        "rig", f"Cyton, true hand-eye {_pose_error(rig.X_nominal, rig.X_true)['translation_mm']:.1f} mm off the URDF's"
    )
    t0 = time.perf_counter()
    if args.calibration is not None:
        cal = load_calibration(args.calibration)
    else:  # calibrate once per rig: a second run reuses the saved result
        cal = rig_calibration(
            rig,
            out / "calibration",
            calibration_cache_dir(),
            views=10,
            seed=args.seed,
            reuse=not args.recalibrate,
            progress=lambda s: None,
        )
    X = cal.T_flange_camera
    # what joint readings can determine: the hand-eye at the wrist roll's encoder zero (its zero
    # offset turns the camera exactly as the hand-eye would; see hand_eye_at_encoder_zero)
    X_observable = hand_eye_at_encoder_zero(robot, rig.X_true, rig.joint_offset_rad)
    corner_rms = [float("nan") if r is None else float(r) for r in cal.summary.get("corner_rms_px", [])]
    stages["calibrate"] = {
        "source": cal.source,
        "file": None if cal.path is None else str(cal.path),
        "views": len(corner_rms),
        "error_vs_truth": _pose_error(X, X_observable),
        "error_vs_true_flange": _pose_error(X, rig.X_true),
        "nominal_error_vs_truth": _pose_error(rig.X_nominal, X_observable),
        "std_trans_mm": cal.summary.get("std_trans_mm"),
        "std_rot_deg": cal.summary.get("std_rot_deg"),
        # the last joint's offset is not observable (it is in the hand-eye, see above): the others'
        "joint_offset_error_deg": None
        if cal.joint_offset_rad is None
        else np.degrees(cal.joint_offset_rad - rig.joint_offset_rad)[:-1].tolist(),
        "corner_rms_px": corner_rms,
        "time_s": time.perf_counter() - t0,
    }
    e = stages["calibrate"]["error_vs_truth"]
    how = {"board": f"from {len(corner_rms)} board views", "cache": f"cached, {cal.path}", "file": f"from {cal.path}"}
    stage(
        "calibrate",
        f"hand-eye {how[cal.source]}: {e['translation_mm']:.2f} mm, {e['rotation_deg']:.3f} deg from the truth",
    )

    # 2. the scene: a T partly hidden from the first view
    t0 = time.perf_counter()
    # the same rig with its encoder noise restarted: a calibration made now draws from it, a cached
    # one does not, and the rest of the run would differ between the two
    rig = make_rig(args.seed, robot=robot)
    # from here on in true joint angles: the calibrated encoder offsets come off readings and commands
    arm, robot = cal.corrected(rig.arm, robot)
    # the loop may start from any of a few views over the box: the first that partly hides the T
    starts = first_views(free_reach(robot, ik_reach(robot), SceneConfig()), q_start=robot.neutral_q())
    # the T that is pick's default template (tools.rig.TEE_SPEC), dropped last so that no pipe pins
    # it, and not against a wall (the truth is checked for a possible pick). Measured on 400 draws
    # from one first view: of the Ts hidden as asked, 3 of 4 dropped last could be picked, none of 36
    # dropped anywhere in the order. Seeds 0-11 take 3-175 draws (79 on average): 600 find none for
    # about one seed in two thousand
    stage("scene", "dropping pipes into the box until the T is partly hidden and the arm could pick it ...")
    hidden = hidden_target_scene(
        args.seed,
        np.array([v.T_base_camera for v in starts]),
        HiddenTargetConfig(
            target_radius_m=TEE_RADIUS_M,
            target_length_m=TEE_LENGTH_M,
            visible_range=(0.15, 0.75),
            target_dropped="last",
            max_tries=600,
        ),
        accept=can_pick(robot, starts[0].q),
    )
    first = starts[hidden.first_view]
    scene = hidden.scene
    target = scene.objects[hidden.target_index]
    template = template_from_model(target.model, name="tee")
    stages["scene"] = {
        "objects": [o.model.kind for o in scene.objects],
        "target_index": hidden.target_index,
        "target_visible_from_first_view": hidden.visible_fraction,
        "scene_seed": hidden.scene_seed,
        "first_view": {"of": len(starts), "index": hidden.first_view, "q": first.q.tolist()},
        "scenes_tried": hidden.tries,
        "time_s": time.perf_counter() - t0,
    }
    stage(
        "scene",
        f"{len(scene.objects)} pipes, the T {100 * hidden.visible_fraction:.0f}% visible from the first view "
        f"({hidden.tries} scenes drawn)",
    )
    arm.move_to(first.q)
    camera = _Recorder(rig.camera(scene.meshes(), noise=NoiseConfig(model="blensor", sigma_px=0.1)))
    # the bin and the table are part of the cell's set-up, known before looking
    workcell = workcell_of(scene)

    # 3. the active loop and the pick
    t0 = time.perf_counter()
    loop = ActivePerception(
        robot,
        arm,
        camera,
        X,
        template,
        workcell,
        ActiveConfig(strategy=args.strategy, max_views=args.max_views, seed=args.seed),
        progress=lambda line: stage("loop", line),
        hand_eye_cov=cal.cov,
    )
    result = loop.run(pick=True)
    stages["active"] = {
        "stop_reason": result.stop_reason,
        "views": len(result.views),
        "completeness": result.completeness,
        "camera_pose_errors": [
            _pose_error(T, T_true) for T, T_true in zip(result.T_base_camera, camera.true_poses, strict=True)
        ],
        "hand_eye_after_alignment_vs_truth": _pose_error(result.T_flange_camera, X_observable),
        "per_view": [
            {
                "q": v.q.tolist(),
                "completeness": v.completeness,
                "detected": v.detected,
                "times_s": v.times_s,
                "score": None if v.score is None else vars(v.score),
            }
            for v in result.views
        ],
        "timings_s": result.timings_s,
        "time_s": time.perf_counter() - t0,
    }
    stages["parse"] = {
        k: v for k, v in result.scene_model.to_json().items() if k in ("planes", "cylinders", "objects", "timings_s")
    }
    stages["detect"] = detection_error(result, target)
    stages["grasp"] = grasp_check(rig, result, scene, hidden.target_index)
    report["config"] = loop.effective_config()
    report["pictures"] = draw_demo(out, result, scene, rig, template)
    report["wall_s"] = time.perf_counter() - t_start
    report["peak_rss_mb"] = peak_rss_mb()
    (out / "report.json").write_text(json.dumps(report, indent=2, default=float) + "\n")
    d, g = stages["detect"], stages["grasp"]
    if d.get("found"):
        stage("detect", f"T pose {d['translation_mm']:.1f} mm, {d['rotation_deg']:.2f} deg from the truth")
    stage("grasp", g["summary"])
    stage("done", f"report {out / 'report.json'}, pictures {', '.join(report['pictures'])}")
    return 0 if g.get("picked") else 1
