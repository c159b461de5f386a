"""``activepick calibrate REC --json OUT``: the hand-eye from a recording (board, tracker or scans).

What the recording holds decides the mode: board images -> checkerboard corners (with tracker
samples when present); neither -> targetless, from the depth scans alone. Prints the hand-eye with
its standard deviations and the per-view residuals; writes them, and the effective configuration,
as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from tools.argtypes import positive_number
from tools.errors import check_output, check_recording


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="recording folder (activepick scan --out)")
    parser.add_argument("--json", type=Path, required=True, help="where to write the result")
    parser.add_argument("--encoder-sigma-deg", type=positive_number, default=0.1, help="joint-encoder noise, deg")
    parser.add_argument(
        "--corner-sigma-px",
        type=positive_number,
        default=None,
        help="corner detection noise, px (default: NoiseConfig's, 0.5)",
    )
    parser.add_argument(
        "--no-joint-offsets", action="store_true", help="do not estimate the arm's per-joint zero offsets"
    )
    parser.add_argument(
        "--allow-unobservable", action="store_true", help="report a not-observable hand-eye instead of failing"
    )


def build_config(args: argparse.Namespace):
    from estimation.config import CalibrationConfig, GraphConfig, NoiseConfig

    noise = NoiseConfig(encoder_sigma_rad=math.radians(args.encoder_sigma_deg))
    if args.corner_sigma_px is not None:
        noise = noise.model_copy(update={"corner_sigma_px": args.corner_sigma_px})
    return CalibrationConfig(
        graph=GraphConfig(noise=noise),
        raise_if_not_observable=not args.allow_unobservable,
        estimate_joint_offsets=not args.no_joint_offsets,
    )


def run(args: argparse.Namespace) -> int:
    check_recording(args.recording)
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
    print(
        "std: translation [mm] "
        + " ".join(f"{1e3 * s:.3f}" for s in res.std_trans_m)
        + "   rotation [deg] "
        + " ".join(f"{math.degrees(s):.4f}" for s in res.std_rot_rad)
    )
    print(res.observability.message)
    for i, (rms, (ft, fr)) in enumerate(zip(res.corner_rms_px, res.fk_residual, strict=True)):
        c = "   no board" if math.isnan(rms) else f"corners {rms:6.3f} px"
        print(f"  view {i:3d}: {c}   flange moved {1e3 * ft:6.3f} mm {math.degrees(fr):6.4f} deg from FK")
    for (t, r), w in zip(res.edge_residual, res.edge_weight, strict=True):
        print(f"  edge: residual {1e3 * t:.3f} mm {math.degrees(r):.4f} deg, robust weight {w:.2f}")
    out = {"recording": str(args.recording), **res.to_dict(), "config": config.model_dump()}
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0
