"""``activepick bench sim``: the simulator's speed — scene generation and 640x480 depth frames.

Wall times depend on what else runs on the machine: the load average and the CPU time of
a frame (all threads) are reported beside them.

A frame is what ``SimulatedCamera.capture`` does: ray casting from the camera, the projector's
occlusion test (shadow), the labels, and the noise model. Times are medians over the repeats.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from tools.argtypes import non_negative, positive


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--objects", type=non_negative, default=6, help="pipes per scene")
    parser.add_argument("--scenes", type=positive, default=5, help="scenes generated (seeds seed..seed+N-1)")
    parser.add_argument("--frames", type=positive, default=15, help="frames rendered per noise model")
    parser.add_argument("--camera", default="xtion", help="intrinsics preset")


def _views(target: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    from perception.views import sample_view_poses

    return sample_view_poses(target, n, rng, distance_m=(0.4, 0.6), elevation_rad=(math.radians(45), math.radians(88)))


def run(args: argparse.Namespace) -> dict:
    from perception.board import Checkerboard
    from perception.camera import Intrinsics
    from perception.sim.board import render_board_image
    from perception.sim.camera_sim import SimulatedCamera
    from perception.sim.noise import NoiseConfig
    from perception.sim.scene import SceneConfig, generate_scene

    cfg = SceneConfig(n_objects=args.objects)
    generate_scene(cfg, seed=args.seed)  # warm-up (imports, Open3D and FCL initialisation)
    gen = []
    for s in range(args.seed, args.seed + args.scenes):
        t0 = time.perf_counter()
        scene = generate_scene(cfg, seed=s)
        gen.append(time.perf_counter() - t0)

    intr = Intrinsics.preset(args.camera)
    rng = np.random.default_rng(args.seed)
    poses = _views(scene.box_center_base, args.frames, rng)
    pose = {"T": poses[0]}
    t0 = time.perf_counter()
    cam = SimulatedCamera(scene, np.eye(4), lambda: pose["T"], intrinsics=intr, seed=args.seed)
    build_s = time.perf_counter() - t0
    figures: dict = {
        "objects": args.objects,
        "triangles": int(sum(len(m.triangles) for m in scene.meshes())),
        "scene_generation_median_s": float(np.median(gen)),
        "scene_generation_max_s": float(np.max(gen)),
        "renderer_build_s": build_s,
        "image": f"{intr.width}x{intr.height}",
        "load_average_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }
    cam.capture()  # warm-up
    for model in ("none", "blensor", "nguyen"):
        cam.noise = NoiseConfig(model=model, sigma_px=0.19)
        times, cpu, valid = [], [], []
        for T in poses:
            pose["T"] = T
            t0, c0 = time.perf_counter(), time.process_time()
            f = cam.capture()
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            valid.append(float((f.depth > 0).mean()))
        figures[f"frame_{model}_median_ms"] = float(np.median(times) * 1e3)
        figures[f"frame_{model}_p90_ms"] = float(np.percentile(times, 90) * 1e3)
        # CPU time of all threads: what a frame costs on one otherwise idle core
        figures[f"frame_{model}_cpu_median_ms"] = float(np.median(cpu) * 1e3)
    figures["valid_pixel_fraction"] = float(np.mean(valid))
    figures["frame_target_ms"] = 100.0
    figures["frame_blensor_within_target"] = figures["frame_blensor_median_ms"] <= 100.0

    board = Checkerboard()
    times = []
    for _ in range(5):
        T = np.eye(4)
        T[:3, 3] = [-0.11, -0.075, 0.5]
        t0 = time.perf_counter()
        render_board_image(board, intr, T)
        times.append(time.perf_counter() - t0)
    figures["board_image_median_ms"] = float(np.median(times) * 1e3)
    return figures
