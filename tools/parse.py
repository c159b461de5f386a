"""``activepick parse INPUT --json OUT``: planes, cylinders, cylinder graphs and detections of a scene.

INPUT is a PLY/PCD file (coordinates kept in its frame; the sensor is each point's ``vp_x vp_y
vp_z`` when the file holds them, as ``activepick align --cloud`` writes them, else a PCD's VIEWPOINT
or a PLY's origin) or a recording folder, whose depth
frames are fused in the world frame (the base frame for a fixed base) with the poses it holds:
``T_world_camera = T_world_base @ fk(q, flange) @ T_flange_camera``, the hand-eye transform taken
from the recording's ``calibration.json`` (key ``T_flange_camera``) when present, else its
nominal one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from tools.argtypes import rng_seed
from tools.errors import ToolError, check_output, validation_summary


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", type=Path, help="a .pcd / .ply file or a recording folder")
    parser.add_argument("--json", type=Path, required=True, help="where to write the scene model")
    parser.add_argument("--config", type=Path, default=None, help="YAML parse configuration (ParseConfig)")
    parser.add_argument(
        "--template",
        action="append",
        default=[],
        metavar="NAME|MESH",
        help="detect this template: a pipe kind (straight, elbow, tee, cross), sized e.g. tee:radius_m=0.012 "
        "(metres; else 20 mm radius), or a mesh file; repeatable",
    )
    parser.add_argument("--png", type=Path, default=None, help="draw the result into this picture")
    parser.add_argument("--seed", type=rng_seed, default=None, help="overrides the configuration's seed")


def _calibration(rec, robot) -> tuple[np.ndarray, np.ndarray | None]:
    """The recording's hand-eye and joint offsets: its ``calibration.json`` when it has one, else nominal."""
    from tools.rig import load_calibration

    calib = rec.root / "calibration.json"
    if calib.is_file():
        cal = load_calibration(calib).check_joints(robot)
        return cal.T_flange_camera, cal.joint_offset_rad
    print(
        f"{rec.root}: no calibration.json: the views are fused with the nominal hand-eye, which can be "
        "centimetres off (write `activepick calibrate --json` there, or align the views and parse the fused cloud)",
        file=sys.stderr,
    )
    if rec.meta.T_flange_camera_nominal is not None:
        return np.asarray(rec.meta.T_flange_camera_nominal, dtype=np.float64), None
    return np.asarray(robot.T_flange_camera_nominal, dtype=np.float64), None


def load_recording_cloud(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """Fused (N, 3) points of a recording and the (N, 3) sensor position of each, world frame."""
    from tqdm import tqdm

    from perception.depth import depth_to_cloud
    from perception.recording import read_recording
    from robot import load_robot

    rec = read_recording(folder)
    if len(rec) == 0:
        raise ToolError(f"{folder}: the recording has no frames")
    robot = load_robot(rec.meta.robot)
    X, offsets = _calibration(rec, robot)
    flange = rec.meta.frame_names.get("flange", "flange")
    points, origins = [], []
    for fr in tqdm(rec.frames, desc="views", unit="view", leave=False):
        q = fr.q if offsets is None else fr.q - offsets  # the hand-eye holds for corrected readings
        T = fr.T_world_base @ robot.fk(q, flange) @ X
        p = depth_to_cloud(fr.load_depth(), rec.meta.intrinsics, T_frame_camera=T)
        points.append(p)
        origins.append(np.broadcast_to(T[:3, 3], p.shape))
    return np.vstack(points), np.vstack(origins)


PICTURE_SUFFIXES = (".png", ".pdf", ".svg")


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse, before any work, outputs that would replace an input or cannot be written."""
    if args.png is not None and args.png.suffix.lower() not in PICTURE_SUFFIXES:
        raise ToolError(f"--png {args.png}: the picture's name must end in one of {', '.join(PICTURE_SUFFIXES)}")
    inputs = [args.input] if args.config is None else [args.input, args.config]
    check_output("--json", args.json, inputs)
    check_output("the settings written beside --json,", args.json.with_suffix(".config.yaml"), inputs)
    if args.png is not None:
        check_output("--png", args.png, inputs)


def _check_points(args, points: np.ndarray, viewpoint: np.ndarray | None, max_range_m: float | None) -> None:
    """Say how many points the parse will leave out by range, and refuse a cloud with none left."""
    from perception.filters import finite_rows

    finite = finite_rows(points)
    n_finite = int(finite.sum())
    in_range = n_finite
    if viewpoint is not None and max_range_m is not None and n_finite:
        origin = viewpoint[finite] if np.ndim(viewpoint) == 2 else viewpoint
        in_range = int(np.count_nonzero(np.linalg.norm(points[finite] - origin, axis=1) <= max_range_m))
    if in_range == 0:
        where = "" if n_finite == 0 else f", none within voxel.max_range_m = {max_range_m} m of the sensor"
        raise ToolError(f"{args.input}: no points to parse ({len(points)} points, {n_finite} finite{where})")
    if in_range < n_finite:
        print(
            f"{args.input}: {n_finite - in_range} of {n_finite} points lie beyond voxel.max_range_m = {max_range_m} m "
            "of the sensor and are left out (set it in --config to keep them)",
            file=sys.stderr,
        )


def run(args: argparse.Namespace) -> int:
    if not args.input.exists():
        raise FileNotFoundError(f"no such input: {args.input}")
    if args.input.is_file() and args.input.suffix.lower() not in (".pcd", ".ply"):
        raise ToolError(f"{args.input}: INPUT must be a .pcd or .ply file or a recording folder")
    _check_outputs(args)

    from pydantic import ValidationError

    from perception.cloud_io import read_cloud
    from perception.matching import exclusive_detections
    from perception.parse import parse_scene
    from perception.parse_config import load_parse_config
    from perception.templates import detect, template_from_name

    try:
        cfg = load_parse_config(args.config)
    except ValidationError as e:
        raise ToolError(f"{args.config}: bad configuration: {validation_summary(e)}") from None
    except ValueError as e:  # not YAML, or not a mapping
        raise ToolError(str(e)) from None
    if args.seed is not None:
        cfg = cfg.model_copy(update={"seed": args.seed})
    templates = [template_from_name(name) for name in args.template]

    if args.input.is_dir():
        points, viewpoint = load_recording_cloud(args.input)
    else:
        cloud = read_cloud(args.input).without_depth_edges()  # organised clouds: silhouette pixels are mixed
        points, viewpoint = cloud.points, cloud.sensors
    _check_points(args, points, viewpoint, cfg.voxel.max_range_m)
    scene = parse_scene(points, cfg, viewpoint=viewpoint)
    t0 = time.perf_counter()
    detections = []
    for tpl in templates:
        detections += detect(tpl, scene, cfg.matching, seed=cfg.seed, viewpoint=viewpoint)
    # several templates may each explain the same cylinders (a T's run is a straight pipe too)
    scene = scene.with_detections(exclusive_detections(detections), time.perf_counter() - t0 if templates else None)

    args.json.write_text(json.dumps(scene.to_json(), indent=2) + "\n")
    import yaml

    args.json.with_suffix(".config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    if args.png is not None:
        from perception.draw import draw_scene

        draw_scene(scene, args.png, title=args.input.name)
    print(
        f"{args.input}: {len(scene.planes)} planes, {len(scene.objects)} objects, {len(scene.cylinders)} cylinders, "
        f"{len(scene.detections)} detections in {scene.timings_s['total']:.3f} s -> {args.json}"
    )
    return 0
