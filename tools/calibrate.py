"""``activepick calibrate REC --json OUT``: the hand-eye from a recording (board, tracker or scans).

What the recording holds decides the mode: board images -> checkerboard corners (with tracker
samples when present); neither -> targetless, from the depth scans alone. Prints the hand-eye with
its standard deviations and the per-view residuals; writes them, and the effective configuration,
as JSON.

REC may also be a folder as ViSP's eye-in-hand acquisition writes it (flange poses and board
images, no joint readings: :func:`tools.handeye_datasets.read_visp`); then the poses' accuracy is
``--pose-sigma-mm`` / ``--pose-sigma-deg``, and every OpenCV method is run beside the graph.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from tools.argtypes import positive_number
from tools.errors import ToolError, check_output, check_recording


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "recording", type=Path, help="recording folder (activepick scan --out), or a ViSP eye-in-hand folder"
    )
    parser.add_argument("--json", type=Path, required=True, help="where to write the result")
    parser.add_argument(
        "--encoder-sigma-deg", type=positive_number, default=None, help="recording: joint-encoder noise, deg (0.1)"
    )
    parser.add_argument(
        "--corner-sigma-px",
        type=positive_number,
        default=None,
        help="corner detection noise, px (default: NoiseConfig's, 0.5)",
    )
    parser.add_argument(
        "--no-joint-offsets", action="store_true", help="recording: do not estimate the arm's per-joint zero offsets"
    )
    parser.add_argument(
        "--allow-unobservable", action="store_true", help="report a not-observable hand-eye instead of failing"
    )
    parser.add_argument(
        "--pose-sigma-mm",
        type=positive_number,
        default=None,
        help="ViSP folder: the given flange poses' accuracy, mm per axis (the arm's absolute accuracy; 1.0)",
    )
    parser.add_argument(
        "--pose-sigma-deg",
        type=positive_number,
        default=None,
        help="ViSP folder: the flange poses' accuracy, deg (0.1)",
    )


def build_config(args: argparse.Namespace):
    from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig

    noise = NoiseConfig(encoder_sigma_rad=math.radians(args.encoder_sigma_deg or 0.1))
    if args.corner_sigma_px is not None:
        noise = noise.model_copy(update={"corner_sigma_px": args.corner_sigma_px})
    return CalibrationConfig(
        graph=GraphConfig(noise=noise),
        raise_if_not_observable=not args.allow_unobservable,
        estimate_joint_offsets=not args.no_joint_offsets,
    )


def calibrate_posed_images(data, pose_sigma_m: float, pose_sigma_rad: float, config):
    """The hand-eye from given flange poses and board images (a :class:`~tools.handeye_datasets.VispSet`).

    Corners are detected by the project. The graph starts from OpenCV's Park (or the next method
    that ran); every OpenCV method runs on the same views (NaN where it failed). Returns (the
    result, {method: T_flange_camera}, indices of the views whose board was found).
    """
    import numpy as np

    from estimation.baselines import opencv_all
    from estimation.errors import NotEnoughViewsError
    from estimation.graph import pnp
    from estimation.handeye import BoardObservations, solve_hand_eye
    from perception.board import Checkerboard, find_corners

    cols, rows = data.inner_corners
    board = Checkerboard(rows=rows + 1, cols=cols + 1, square_m=data.square_m)
    pts = board.object_points()
    corners = [find_corners(im, board) for im in data.images]
    seen = [i for i, c in enumerate(corners) if c is not None]
    if len(seen) < 3:
        raise NotEnoughViewsError(
            f"hand-eye calibration (images where the {cols} x {rows}-corner board was found)", len(seen), 3
        )
    T_bf = data.T_base_flange[seen]
    uv = tuple(corners[i] for i in seen)
    cv = opencv_all(T_bf, np.array([pnp(pts, c, data.intrinsics) for c in uv]))
    cov = np.array([np.diag(np.r_[[pose_sigma_rad**2] * 3, [pose_sigma_m**2] * 3])] * len(seen))
    start = next((X for m in ("park", "tsai", "horaud", "daniilidis") if np.isfinite(X := cv[m]).all()), None)
    if start is None:
        raise ToolError(f"OpenCV's hand-eye methods all failed on these {len(seen)} views: no hand-eye to start from")
    res = solve_hand_eye(T_bf, cov, start, board=BoardObservations(pts, data.intrinsics, uv), config=config)
    return res, cv, seen


def _run_visp(args: argparse.Namespace) -> int:
    import numpy as np

    from estimation.poses import pose_error
    from tools.handeye_datasets import read_visp

    config = build_config(args)
    check_output("--json", args.json, inputs=[args.recording])
    data = read_visp(args.recording)
    sigma_mm, sigma_deg = args.pose_sigma_mm or 1.0, args.pose_sigma_deg or 0.1
    res, cv, seen = calibrate_posed_images(data, 1e-3 * sigma_mm, math.radians(sigma_deg), config)
    np.set_printoptions(precision=5, suppress=True)
    print(f"hand-eye T_flange_camera (board, {len(seen)} of {len(data.images)} views with the board found):")
    print(res.T_flange_camera)
    _print_std(res)
    for i, rms, (ft, fr) in zip(seen, res.corner_rms_px, res.fk_residual, strict=True):
        print(f"  view {i + 1:3d}: corners {rms:6.3f} px   flange moved {1e3 * ft:6.3f} mm {math.degrees(fr):6.4f} deg")
    vs = {m: pose_error(X, res.T_flange_camera) if np.isfinite(X).all() else None for m, X in cv.items()}
    print(
        "OpenCV on the same views, from this result: "
        + ", ".join(
            f"{m} failed" if e is None else f"{m} {1e3 * e[0]:.2f} mm {math.degrees(e[1]):.3f} deg"
            for m, e in vs.items()
        )
    )
    out = {
        "recording": str(args.recording),
        "format": "visp",
        "views": [i + 1 for i in seen],
        **res.to_dict(),
        "opencv": {m: X.tolist() if vs[m] else None for m, X in cv.items()},  # None: the method failed
        "opencv_from_result_mm_deg": {m: e and [1e3 * e[0], math.degrees(e[1])] for m, e in vs.items()},
        "config": {
            **config.model_dump(),
            "pose_sigma_mm": sigma_mm,
            "pose_sigma_deg": sigma_deg,
        },
    }
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


def _print_std(res) -> None:
    print(
        "std: translation [mm] "
        + " ".join(f"{1e3 * s:.3f}" for s in res.std_trans_m)
        + "   rotation [deg] "
        + " ".join(f"{math.degrees(s):.4f}" for s in res.std_rot_rad)
    )
    print(res.observability.message)


def run(args: argparse.Namespace) -> int:
    from tools.handeye_datasets import visp_prefix

    check_recording(args.recording)
    visp = not (args.recording / "meta.json").is_file()
    if visp and not visp_prefix(args.recording):
        raise ToolError(
            f"{args.recording}: neither a recording (no meta.json; activepick scan --out makes one) nor a ViSP "
            "eye-in-hand folder (no <robot>_pose_rPe_1.yaml)"
        )
    # the options of the other kind of input are refused, not ignored
    if visp:
        other = {"--encoder-sigma-deg": args.encoder_sigma_deg, "--no-joint-offsets": args.no_joint_offsets or None}
    else:
        other = {"--pose-sigma-mm": args.pose_sigma_mm, "--pose-sigma-deg": args.pose_sigma_deg}
    given = [name for name, value in other.items() if value is not None]
    if given:
        what = "a ViSP folder (flange poses, no joint readings)" if visp else "a recording (joint readings)"
        raise ToolError(f"{args.recording} is {what}: {', '.join(given)} do not apply to it")
    if visp:
        return _run_visp(args)
    config = build_config(args)
    check_output("--json", args.json, inputs=[args.recording])
    import numpy as np

    from estimation.handeye import calibrate_hand_eye
    from perception.recording import read_recording
    from robot import load_robot

    rec = read_recording(args.recording)
    robot = load_robot(rec.meta.robot)
    res = calibrate_hand_eye(rec, robot, config)
    if res.mode == "targetless" and any(f.tracker is not None for f in rec.frames):
        print(
            f"{args.recording}: its tracker samples are not used: without board images nothing ties the "
            "tracked markers to the camera, so the hand-eye comes from the scans alone",
            file=sys.stderr,
        )
    np.set_printoptions(precision=5, suppress=True)
    print(f"hand-eye T_flange_camera ({res.mode}, {len(rec)} frames):")
    print(res.T_flange_camera)
    _print_std(res)
    for i, (rms, (ft, fr)) in enumerate(zip(res.corner_rms_px, res.fk_residual, strict=True)):
        c = "   no board" if math.isnan(rms) else f"corners {rms:6.3f} px"
        print(f"  view {i:3d}: {c}   flange moved {1e3 * ft:6.3f} mm {math.degrees(fr):6.4f} deg from FK")
    for (t, r), w in zip(res.edge_residual, res.edge_weight, strict=True):
        print(f"  edge: residual {1e3 * t:.3f} mm {math.degrees(r):.4f} deg, robust weight {w:.2f}")
    out = {"recording": str(args.recording), **res.to_dict(), "config": config.model_dump()}
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0
