"""``activepick align REC --json OUT --cloud FUSED.ply``: every view in the base frame, one fused cloud.

FK seeds, scan-to-scan edges (KISS-ICP then Open3D) and the hand-eye as an unknown, in one graph.
``--hand-eye CAL.json`` (from ``activepick calibrate``) starts from a calibrated hand-eye and its
covariance, and takes the calibrated joint offsets off the readings; otherwise the recording's
nominal hand-eye is the start. The ``--cloud`` PLY holds each point's camera position too (PCL's
``vp_x vp_y vp_z``), so that ``activepick parse`` fits it along the true viewing rays.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from tools.argtypes import non_negative_number, positive_number
from tools.errors import ToolError, check_output, check_recording


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="recording folder (activepick scan --out)")
    parser.add_argument("--json", type=Path, required=True, help="where to write the poses and residuals")
    parser.add_argument("--cloud", type=Path, help="where to write the fused cloud (.ply)")
    parser.add_argument("--hand-eye", type=Path, help="a calibrate --json result to start from")
    parser.add_argument("--encoder-sigma-deg", type=positive_number, default=0.1, help="joint-encoder noise, deg")
    parser.add_argument(
        "--voxel-mm", type=non_negative_number, default=2.0, help="voxel of the fused cloud, mm (0: none)"
    )
    parser.add_argument("--fixed-hand-eye", action="store_true", help="hold the hand-eye at its prior")
    parser.add_argument(
        "--no-joint-offsets", action="store_true", help="do not estimate the arm's per-joint zero offsets"
    )


def run(args: argparse.Namespace) -> int:
    check_recording(args.recording)
    if args.cloud is not None and args.cloud.suffix.lower() != ".ply":
        raise ToolError(f"--cloud must end in .ply, got {args.cloud}")
    check_output("--json", args.json, inputs=[args.recording])
    if args.cloud is not None:
        check_output("--cloud", args.cloud, inputs=[args.recording])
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
        fused_sensors=args.cloud is not None,  # the cloud file holds each point's camera, for parse's rays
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
    out = {"recording": str(args.recording), **res.to_dict(), "config": config.model_dump()}
    args.json.write_text(json.dumps(out, indent=2) + "\n")
    if args.cloud is not None:
        from perception.cloud_io import write_ply

        write_ply(args.cloud, res.fused, viewpoints=res.fused_sensors)
        print(f"fused cloud: {len(res.fused)} points -> {args.cloud}")
    return _scan_edges_verdict(len(rec), res.edge_weight)


def _scan_edges_verdict(n_views: int, weights) -> int:
    """Exit code 1, with the reason on stderr, when no scan edge agrees with the kinematics: then the
    poses are the arm's alone (forward kinematics with the start hand-eye), not an alignment."""
    from estimation.align import AGREEING_WEIGHT

    if n_views < 2:
        return 0
    agree = sum(w >= AGREEING_WEIGHT for w in weights)
    if agree == 0:
        why = "no pair of views overlapped enough to register" if not weights else "every scan edge was rejected"
        print(
            f"activepick align: not aligned: {why}, so the poses are the arm's kinematics alone; "
            "check the hand-eye (--hand-eye) and that the views overlap",
            file=sys.stderr,
        )
        return 1
    if agree < len(weights):
        print(
            f"activepick align: {len(weights) - agree} of {len(weights)} scan edges disagree with the rest "
            f"(weight < {AGREEING_WEIGHT}) and hardly count",
            file=sys.stderr,
        )
    return 0
