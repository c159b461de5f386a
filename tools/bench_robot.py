"""``activepick bench robot``: FK (single and batched) and IK on random reachable targets."""

from __future__ import annotations

import argparse
import time

import numpy as np

from tools.argtypes import positive


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default="cyton", help="robot name (load_robot)")
    parser.add_argument("--frame", default="tcp", help="frame for FK and IK")
    parser.add_argument("--targets", type=positive, default=1000, help="IK targets (FK of random q)")
    parser.add_argument("--batch", type=positive, default=1000, help="states per batched FK call")
    parser.add_argument("--repeats", type=positive, default=7, help="timing repeats; the median is reported")


def _median_time_s(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(args: argparse.Namespace) -> dict:
    from robot import load_robot

    robot = load_robot(args.robot)
    rng = np.random.default_rng(args.seed)
    Q = robot.random_q(rng, args.batch)
    robot.fk_batch(Q, args.frame)  # warm-up

    single_s = _median_time_s(lambda: [robot.fk(q, args.frame) for q in Q], args.repeats) / len(Q)
    batch_s = _median_time_s(lambda: robot.fk_batch(Q, args.frame), args.repeats) / len(Q)

    targets = robot.random_q(rng, args.targets)
    times, success, pos_err, rot_err, restarts = [], [], [], [], []
    for k, q in enumerate(targets):
        T = robot.fk(q, args.frame)
        t0 = time.perf_counter()
        res = robot.ik(T, args.frame, seed=args.seed + k)
        times.append(time.perf_counter() - t0)
        success.append(res.success)
        pos_err.append(res.position_error_m)
        rot_err.append(res.orientation_error_rad)
        restarts.append(res.restarts)
    times = np.array(times)
    return {
        "robot": args.robot,
        "frame": args.frame,
        "fk_single_us_per_state": single_s * 1e6,
        "fk_batched_us_per_state": batch_s * 1e6,
        "fk_batch_size": args.batch,
        "ik_targets": args.targets,
        "ik_success_rate": float(np.mean(success)),
        "ik_median_ms": float(np.median(times) * 1e3),
        "ik_p95_ms": float(np.percentile(times, 95) * 1e3),
        "ik_max_ms": float(times.max() * 1e3),
        "ik_median_restarts": float(np.median(restarts)),
        "ik_position_error_p99_m": float(np.percentile(pos_err, 99)),
        "ik_orientation_error_p99_deg": float(np.degrees(np.percentile(rot_err, 99))),
        "targets": {"fk_batched_us_per_state": 5.0, "ik_median_ms": 2.0, "ik_success_rate": 0.99},
    }
