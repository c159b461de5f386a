"""``activepick align REC --json OUT --cloud FUSED.ply``: every view in the base frame, one fused cloud.

FK seeds, scan-to-scan edges (KISS-ICP then Open3D) and the hand-eye as an unknown, in one graph.
``--hand-eye CAL.json`` (from ``activepick calibrate``) starts from a calibrated hand-eye and its
covariance, and takes the calibrated joint offsets off the readings; otherwise the recording's
nominal hand-eye is the start.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from tools.errors import ToolError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="recording folder (activepick scan --out)")
    parser.add_argument("--json", type=Path, required=True, help="where to write the poses and residuals")
    parser.add_argument("--cloud", type=Path, help="where to write the fused cloud (.ply)")
    parser.add_argument("--hand-eye", type=Path, help="a calibrate --json result to start from")
    parser.add_argument("--encoder-sigma-deg", type=float, default=0.1, help="joint-encoder noise, deg")
    parser.add_argument("--voxel-mm", type=float, default=2.0, help="voxel of the fused cloud, mm (0: none)")
    parser.add_argument("--fixed-hand-eye", action="store_true", help="hold the hand-eye at its prior")
    parser.add_argument(
        "--no-joint-offsets", action="store_true", help="do not estimate the arm's per-joint zero offsets"
    )


def run(args: argparse.Namespace) -> int:
    if not args.recording.is_dir():
        raise FileNotFoundError(f"recording folder not found: {args.recording}")
    if args.cloud is not None and args.cloud.suffix.lower() != ".ply":
        raise ToolError(f"--cloud must end in .ply, got {args.cloud}")
    if args.encoder_sigma_deg <= 0 or args.voxel_mm < 0:
        raise ToolError("--encoder-sigma-deg must be > 0 and --voxel-mm >= 0")
    import numpy as np

    from estimation.align import align_views
    from estimation.config import AlignmentConfig, GraphConfig, NoiseConfig
    from perception.recording import read_recording
    from robot import load_robot
    from tools.rig import load_calibration

    # a calibration: its hand-eye and covariance are the prior, its joint offsets come off the readings
    cal = None if args.hand_eye is None else load_calibration(args.hand_eye)
    config = AlignmentConfig(
        graph=GraphConfig(noise=NoiseConfig(encoder_sigma_rad=math.radians(args.encoder_sigma_deg))),
        fused_voxel_m=args.voxel_mm * 1e-3,
        estimate_hand_eye=not args.fixed_hand_eye,
        estimate_joint_offsets=not args.no_joint_offsets,
    )
    rec = read_recording(args.recording)
    robot = load_robot(rec.meta.robot)
    res = align_views(rec, robot, cal, config, joint_offset_rad=None if cal is None else cal.joint_offset_rad)
    np.set_printoptions(precision=5, suppress=True)
    print(f"aligned {len(rec)} views in {res.total_s:.2f} s (ICP {res.icp_s:.2f} s, graph {res.solve_s:.3f} s)")
    for i, (c, (ft, fr)) in enumerate(zip(res.cov_camera, res.fk_residual, strict=True)):
        sd = np.sqrt(np.diag(c))
        print(
            f"  view {i}: std {1e3 * sd[3:].max():.3f} mm {math.degrees(sd[:3].max()):.4f} deg, "
            f"moved {1e3 * ft:.3f} mm {math.degrees(fr):.4f} deg from FK"
        )
    for (i, j), (t, r), w in zip(res.edges, res.edge_residual, res.edge_weight, strict=True):
        print(f"  edge {i}-{j}: residual {1e3 * t:.3f} mm {math.degrees(r):.4f} deg, weight {w:.2f}")
    if res.dropped_pairs:
        print(f"  pairs without enough overlap: {list(res.dropped_pairs)}")
    print("hand-eye after alignment:\n", res.T_flange_camera)
    print(res.observability.message)
    if args.cloud is not None:
        from perception.cloud_io import write_ply

        args.cloud.parent.mkdir(parents=True, exist_ok=True)
        write_ply(args.cloud, res.fused)
        print(f"fused cloud: {len(res.fused)} points -> {args.cloud}")
    out = {"recording": str(args.recording), **res.to_dict(), "config": config.model_dump()}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0
