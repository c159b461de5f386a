"""``activepick bench perception``: scene parsing and T detection against the simulator's truth,
plus the real-data checks (PCL mug, mOSD).

Each generated scene is a box with a T pipe of fixed size (the template's, from the noise-free
model) and ``--objects`` random pipes (straight, elbow, cross; radius 1.5-4.5 cm), seen from two
views 0.7-1.1 m away, fused in the base frame and cropped to the box. The same two noise-free
renderings get each noise level's Blensor noise, so the levels differ only by noise.

A true cylinder counts as visible when at least ``--min-visible`` fused points of its object lie
on its surface (within 5 mm) inside its extent. It is found when a parsed cylinder has its axis
within 5 degrees, its centre within 1 cm of the true axis line and inside the true extent, and its
radius within 5 mm. A parsed cylinder that matches no true cylinder is false.

Each found cylinder is also refitted, as the parse refines, on the points the simulator puts on
its part alone (``axis_error_deg_true_segmentation``): what the fit gives on a perfect
segmentation, so that the axis error splits into the fit's and the segmentation's share.

Pipes of one size lying side by side (``side_by_side``), as they often lie in a bin, are a
scene of their own: the share of them found.

The T's detection rate is also given for the scenes where each of its parts is at least half in
sight (the simulator's visible share of its camera-facing side, from the better of the two views)
and for the rest, where one part is mostly hidden: there no single parse can be expected to see
the T, and it is the active loop's job to look again.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from tools.argtypes import non_negative, non_negative_number, positive
from tools.errors import ToolError

LEVELS_PX = (0.0, 0.1, 0.16, 0.19, 0.3)
TEE = {"radius_m": 0.025, "length_m": 0.22, "branch_length_m": 0.11}
# the T model (run along x, branch along +y) is unchanged by a half turn about its branch's axis
TEE_SYMMETRY = np.diag([-1.0, 1.0, -1.0, 1.0])
TEE_IN_SIGHT = 0.5  # share of each T part's camera-facing side that makes the T "in sight"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenes", type=positive, default=20, help="scenes per noise level")
    parser.add_argument(
        "--levels",
        type=non_negative_number,
        nargs="+",
        default=list(LEVELS_PX),
        help="Blensor disparity noise sigmas, pixels",
    )
    parser.add_argument("--objects", type=non_negative, default=3, help="random pipes besides the T")
    parser.add_argument("--min-visible", type=positive, default=300, help="points that make a true cylinder visible")
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        help="real data folder (default $ACTIVEPICK_DATA or ../shared/data beside the repo)",
    )
    parser.add_argument("--repeats", type=positive, default=3, help="timing repeats (median reported)")


def _data_dir(arg: Path | None) -> Path:
    if arg is not None:
        return arg
    env = os.environ.get("ACTIVEPICK_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(float(np.dot(a, b))), 0.0, 1.0))))


def _rot_angle_deg(R) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def _matches(found, true) -> bool:
    if _angle_deg(found.axis, true.axis) > 5.0 or abs(found.radius_m - true.radius_m) > 0.005:
        return False
    d = found.center - true.center
    along = float(d @ true.axis)
    across = float(np.linalg.norm(d - along * true.axis))
    return across <= 0.01 and abs(along) <= 0.5 * true.length_m + 0.01


def _random_pipe(cfg, rng):
    from perception.sim.pipes import pipe

    kind = str(rng.choice(cfg.kinds))
    r = float(rng.uniform(*cfg.radius_range_m))
    length = float(rng.uniform(*cfg.length_range_m))
    if kind == "elbow":
        return pipe(kind, radius_m=r, arm_length_m=length / 2)
    return pipe(kind, radius_m=r, length_m=length)


def _render_scene(seed: int, n_objects: int):
    from perception.camera import Intrinsics
    from perception.sim.pipes import tee_pipe
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import SceneConfig, generate_scene
    from perception.views import look_at

    rng = np.random.default_rng(seed)
    cfg = SceneConfig(
        box_inner_m=(0.5, 0.4, 0.14),
        radius_range_m=(0.015, 0.045),
        length_range_m=(0.14, 0.24),
        kinds=("straight", "elbow", "cross"),
    )
    models = [tee_pipe(**TEE)] + [_random_pipe(cfg, rng) for _ in range(n_objects)]
    rng.shuffle(models)
    scene = generate_scene(cfg, seed=seed, models=models)
    intr = Intrinsics.preset("kinect")
    renderer = DepthRenderer(scene.meshes(), intr)
    target = scene.box_center_base
    views = []
    az0 = rng.uniform(-np.pi, np.pi)
    for k in range(2):
        az = az0 + k * rng.uniform(0.6, 1.6)
        el = np.radians(rng.uniform(55, 80))
        dist = rng.uniform(0.7, 1.1)
        eye = target + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        T = look_at(eye, target)
        views.append((T, renderer.render(T)))
    return scene, intr, views


def _fuse(scene, intr, views, sigma_px: float, rng):
    """The views' noisy points fused and cropped to the box: points, their sensor's origin, their
    label and their noise-free position (the same pixel's)."""
    from perception.depth import depth_to_cloud, valid_mask
    from perception.sim.noise import NoiseConfig, apply_noise

    pts, origins, labels, clean = [], [], [], []
    for T, ren in views:
        depth = (
            ren.depth if sigma_px == 0 else apply_noise(ren.depth, NoiseConfig(model="blensor", sigma_px=sigma_px), rng)
        )
        ok = valid_mask(depth)
        p = depth_to_cloud(depth, intr, T_frame_camera=T)
        pts.append(p)
        origins.append(np.broadcast_to(T[:3, 3], p.shape))
        labels.append(ren.labels[ok])
        clean.append(depth_to_cloud(np.where(ok, ren.depth, 0.0), intr, T_frame_camera=T))
    P, O, L, P_true = np.vstack(pts), np.vstack(origins), np.concatenate(labels), np.vstack(clean)
    # keep the box and a margin: the table beyond it is not the scene
    Tb = np.linalg.inv(scene.T_base_box)
    local = P @ Tb[:3, :3].T + Tb[:3, 3]
    half = np.array(scene.config.box_inner_m[:2]) / 2 + scene.config.wall_thickness_m + 0.05
    keep = (np.abs(local[:, 0]) < half[0]) & (np.abs(local[:, 1]) < half[1]) & (local[:, 2] > -0.05)
    return P[keep], O[keep], L[keep], P_true[keep]


def _true_cylinders(scene, P, L, min_visible: int):
    """(object index, kind, cylinder, visible) of every true cylinder."""
    out = []
    for i, o in enumerate(scene.objects):
        mine = P[L == scene.label_of(i)]
        for c in o.model.cylinders_in(o.T_base_object):
            v = mine - c.center
            along = v @ c.axis
            radial = np.linalg.norm(v - along[:, None] * c.axis, axis=1)
            n = int(((np.abs(radial - c.radius_m) < 0.005) & (np.abs(along) <= c.length_m / 2)).sum())
            out.append((i, o.model.kind, c, n >= min_visible))
    return out


def _on_part_alone(P_true, of_object, parts, k: int, tol_m: float = 0.001) -> np.ndarray:
    """Which input points the simulator puts on part ``k`` of an object alone: their noise-free
    position (``P_true``) within ``tol_m`` of its surface inside its extent and off every other
    part's (where two parts' surfaces meet, a point is evidence for neither), ``of_object`` (N,)
    marking the object's points."""

    def on(c):
        v = P_true - c.center
        t = v @ c.axis
        radial = np.linalg.norm(v - t[:, None] * c.axis, axis=1)
        return (np.abs(radial - c.radius_m) < tol_m) & (np.abs(t) <= c.length_m / 2)

    alone = of_object & on(parts[k])
    for j, c in enumerate(parts):
        if j != k:
            alone &= ~on(c)
    return alone


def _voxel_rays(scene_model, P, O) -> np.ndarray:
    """(M, 3) unit mean viewing direction of each voxel's input points."""
    from perception.parse import _cell_means

    vo = scene_model.voxel_of_input
    ok = vo >= 0
    d = (P - O)[ok]
    return _cell_means(d / np.linalg.norm(d, axis=1)[:, None], vo[ok], len(scene_model.points))


def _refit_on(scene_model, rays, alone, start, loss_scale_m: float) -> np.ndarray | None:
    """Axis of the cylinder ``start`` refitted as the parse refines (ray residuals, each voxel
    weighted by its input points) on the voxels most of whose input points are ``alone`` (N,):
    the fit on a perfect segmentation. None when fewer than 20 voxels are."""
    from perception.cylinders import refine_cylinder

    vo = scene_model.voxel_of_input
    ok = vo >= 0
    n = np.bincount(vo[ok], minlength=len(scene_model.points))
    sel = np.flatnonzero(2 * np.bincount(vo[ok & alone], minlength=len(n)) > n)
    if len(sel) < 20:
        return None
    _, axis, _, _ = refine_cylinder(
        scene_model.points[sel],
        start.center,
        start.axis,
        start.radius_m,
        loss_scale_m,
        rays[sel],
        iterations=20,
        weights=n[sel].astype(float),
    )
    return axis


def _input_cylinder(scene_model) -> np.ndarray:
    """Each input point's parsed cylinder id (-1: on none)."""
    vo = scene_model.voxel_of_input
    return np.where(vo >= 0, scene_model.point_cylinder[np.maximum(vo, 0)], -1)


def _true_object(L, cyl_of_input, cylinder_ids) -> int:
    """The true object index most of the input points on these parsed cylinders are of (-1: none)."""
    lab = L[np.isin(cyl_of_input, list(cylinder_ids))]
    lab = lab[lab >= 3]
    return int(np.bincount(lab).argmax()) - 3 if len(lab) else -1


def _detection_truth(scene_model, L, detections):
    """Majority true object index of the points on each detection's matched cylinders (-1: none)."""
    cyl_of_input = _input_cylinder(scene_model)
    return [_true_object(L, cyl_of_input, [c for _, c in d.matches]) for d in detections]


def _object_grouping(scene_model, L) -> tuple[int, int, int, int]:
    """How the parsed objects group the true pipes: (objects with cylinders, those whose cylinders
    are all one pipe's, pipes with cylinders, those whose cylinders are all in one object). A
    cylinder is the pipe's most of whose points it holds."""
    cyl_of_input = _input_cylinder(scene_model)
    pipe_of = {c.id: _true_object(L, cyl_of_input, [c.id]) for c in scene_model.cylinders}
    objects = [{pipe_of[c] for c in o.cylinders} for o in scene_model.objects if o.cylinders]
    pipes: dict[int, set[int]] = {}
    for c in scene_model.cylinders:
        if pipe_of[c.id] >= 0:
            pipes.setdefault(pipe_of[c.id], set()).add(c.object)
    return len(objects), sum(len(o) == 1 for o in objects), len(pipes), sum(len(p) == 1 for p in pipes.values())


def _by_sight(hits_in_sight: int, hits: int, in_sight: list[bool]) -> dict:
    """The T's detection rate in the scenes where each part is at least half in sight, and in the rest."""
    n_in = sum(in_sight)
    n_out = len(in_sight) - n_in
    return {
        "criterion": f"every T part >= {TEE_IN_SIGHT} of its camera-facing side in sight from one view (truth)",
        "in_sight": {"scenes": n_in, "rate": hits_in_sight / n_in if n_in else None},
        "partly_hidden": {"scenes": n_out, "rate": (hits - hits_in_sight) / n_out if n_out else None},
    }


def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else None


def _synthetic(args, template) -> dict:
    from tqdm import tqdm

    from perception.parse import parse_scene
    from perception.parse_config import ParseConfig
    from perception.sim.occlusion import target_visibility
    from perception.templates import detect

    yc = ParseConfig().cylinders

    per_level = {
        s: {
            "visible": 0,
            "found": 0,
            "false": 0,
            "radius_err": [],
            "axis_err": [],
            "axis_err_true_segmentation": [],
            "t_scenes": 0,
            "t_hits": 0,
            "t_hits_in_sight": 0,
            "pose_t": [],
            "pose_r": [],
            "t_on_wrong": 0,
            "wrong_objects": 0,
            "t_on_cross": 0,
            "cross_objects": 0,
            "parse_s": [],
            "points": [],
            "by_kind": {},
            "grouping": np.zeros(4, int),
        }
        for s in args.levels
    }
    tee_in_sight = []  # per scene: every T part at least half in sight from one of the views
    for k in tqdm(range(args.scenes), desc="scenes", unit="scene"):
        seed = args.seed * 100003 + k
        scene, intr, views = _render_scene(seed, args.objects)
        tee_index = next(i for i, o in enumerate(scene.objects) if o.model.kind == "tee")
        part_seen = [target_visibility(scene, tee_index, T, intr, render=ren).per_part for T, ren in views]
        tee_in_sight.append(bool(np.max(part_seen, axis=0).min() >= TEE_IN_SIGHT))
        for level in args.levels:
            st = per_level[level]
            rng = np.random.default_rng(seed + int(level * 1000))
            P, O, L, P_true = _fuse(scene, intr, views, level, rng)
            sm = parse_scene(P, viewpoint=O)
            t0 = time.perf_counter()
            dets = detect(template, sm, seed=seed, viewpoint=O)
            sm = sm.with_detections(dets, time.perf_counter() - t0)
            st["parse_s"].append(sm.timings_s["total"])
            st["points"].append(len(P))
            truth = _true_cylinders(scene, P, L, args.min_visible)
            rays = _voxel_rays(sm, P, O)
            inlier_band = max(yc.distance_m, yc.noise_sigmas * sm.noise_sigma_m)
            used = set()
            for i, kind, c, visible in truth:
                hit = [f for f in sm.cylinders if _matches(f, c)]
                used |= {f.id for f in hit}
                if visible:
                    st["visible"] += 1
                    mine = st["by_kind"].setdefault(kind, {"visible": 0, "axis_err": []})
                    mine["visible"] += 1
                    if hit:
                        st["found"] += 1
                        best = min(hit, key=lambda f: abs(f.radius_m - c.radius_m))
                        st["radius_err"].append(abs(best.radius_m - c.radius_m))
                        st["axis_err"].append(_angle_deg(best.axis, c.axis))
                        mine["axis_err"].append(st["axis_err"][-1])
                        parts = [t[2] for t in truth if t[0] == i]
                        alone = _on_part_alone(P_true, L == scene.label_of(i), parts, parts.index(c))
                        axis = _refit_on(sm, rays, alone, best, inlier_band)
                        if axis is not None:
                            st["axis_err_true_segmentation"].append(_angle_deg(axis, c.axis))
            st["false"] += sum(1 for f in sm.cylinders if f.id not in used)
            st["grouping"] += _object_grouping(sm, L)
            det_truth = _detection_truth(sm, L, dets)
            st["t_scenes"] += 1
            T_true = scene.objects[tee_index].T_base_object
            on_tee = [d for d, t in zip(dets, det_truth, strict=True) if t == tee_index]
            if on_tee:
                d = on_tee[0]
                errs = []
                for T in [d.pose, *d.symmetric_poses]:
                    for Tt in (T_true, T_true @ TEE_SYMMETRY):  # the T is the same turned about its branch
                        errs.append(
                            (float(np.linalg.norm(T[:3, 3] - Tt[:3, 3])), _rot_angle_deg(T[:3, :3].T @ Tt[:3, :3]))
                        )
                et, er = min(errs, key=lambda e: e[0] / 0.005 + e[1] / 3.0)
                st["pose_t"].append(et)
                st["pose_r"].append(er)
                if et <= 0.005 and er <= 3.0:
                    st["t_hits"] += 1
                    st["t_hits_in_sight"] += tee_in_sight[-1]
            wrong = {i for i, o in enumerate(scene.objects) if o.model.kind in ("straight", "elbow")}
            st["wrong_objects"] += len(wrong)
            st["t_on_wrong"] += sum(1 for t in det_truth if t in wrong)
            # a cross holds a T's shape: a T on it is a look-alike the points should have told apart
            crosses = {i for i, o in enumerate(scene.objects) if o.model.kind == "cross"}
            st["cross_objects"] += len(crosses)
            st["t_on_cross"] += sum(1 for t in det_truth if t in crosses)
    out = {}
    for level, st in per_level.items():
        out[f"{level:g}px"] = {
            "scenes": st["t_scenes"],
            "points_median": float(np.median(st["points"])),
            "visible_cylinders": st["visible"],
            "cylinders_found_rate": st["found"] / max(st["visible"], 1),
            "false_cylinders_per_scene": st["false"] / max(st["t_scenes"], 1),
            "radius_error_mm": {
                "median": _pct(np.array(st["radius_err"]) * 1e3, 50),
                "p90": _pct(np.array(st["radius_err"]) * 1e3, 90),
            },
            "axis_error_deg": {"median": _pct(st["axis_err"], 50), "p90": _pct(st["axis_err"], 90)},
            # the same cylinders refitted on the simulator's segmentation: what the fit alone gives
            "axis_error_deg_true_segmentation": {
                "cylinders": len(st["axis_err_true_segmentation"]),
                "median": _pct(st["axis_err_true_segmentation"], 50),
                "p90": _pct(st["axis_err_true_segmentation"], 90),
            },
            # where the misses and the axis tail are: a pipe kind's cylinders (an elbow's two arms)
            "by_kind": {
                kind: {
                    "visible_cylinders": k["visible"],
                    "found_rate": len(k["axis_err"]) / k["visible"],
                    "axis_error_deg": {"median": _pct(k["axis_err"], 50), "p90": _pct(k["axis_err"], 90)},
                }
                for kind, k in sorted(st["by_kind"].items())
            },
            # objects hold one pipe each (touching pipes are not one), and a pipe's parts one object
            "objects": {
                "of_one_pipe_rate": st["grouping"][1] / max(st["grouping"][0], 1),
                "pipes_in_one_object_rate": st["grouping"][3] / max(st["grouping"][2], 1),
            },
            "tee_detection_rate": st["t_hits"] / max(st["t_scenes"], 1),
            "tee_detection_by_sight": _by_sight(st["t_hits_in_sight"], st["t_hits"], tee_in_sight),
            "tee_detected_any_pose_rate": len(st["pose_t"]) / max(st["t_scenes"], 1),
            "tee_pose_error": {
                "translation_mm_median": _pct(np.array(st["pose_t"]) * 1e3, 50),
                "rotation_deg_median": _pct(st["pose_r"], 50),
            },
            "tee_on_straight_or_elbow": st["t_on_wrong"],
            "straight_or_elbow_objects": st["wrong_objects"],
            "tee_on_cross": st["t_on_cross"],
            "cross_objects": st["cross_objects"],
            "parse_s_median": float(np.median(st["parse_s"])),
        }
    return out


def _side_by_side(seed: int) -> dict:
    """Straight pipes of one size side by side on the box floor (touching, or 3 mm apart), as pipes
    often lie in a bin: the share of them found, per radius and noise level (two views as above)."""
    from itertools import product

    from perception.camera import Intrinsics
    from perception.parse import parse_scene
    from perception.sim.pipes import straight_pipe
    from perception.sim.render import DepthRenderer
    from perception.sim.scene import PlacedObject, Scene, SceneConfig, generate_scene
    from perception.views import look_at

    cfg = SceneConfig(box_inner_m=(0.5, 0.4, 0.14))
    empty = generate_scene(cfg.model_copy(update={"n_objects": 0}))
    intr = Intrinsics.preset("kinect")
    found: dict[tuple, list[int]] = {}
    settings = list(product((0.015, 0.02, 0.03), (3, 5), (0.0, 0.003), (0.1, 0.19), range(2)))
    for r, n, gap, level, trial in settings:
        rng = np.random.default_rng([seed, round(r * 1e3), n, round(gap * 1e3), round(level * 100), trial])
        yaw = rng.uniform(-0.3, 0.3)
        R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        placed = []
        for k in range(n):
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = R @ [0.0, (k - (n - 1) / 2) * (2 * r + gap), 0.0] + [0, 0, r + 5e-4]
            placed.append(PlacedObject(straight_pipe(r, 0.2), empty.T_base_box @ T))
        scene = Scene(cfg, None, empty.T_base_table, empty.T_base_box, tuple(placed))
        renderer = DepthRenderer(scene.meshes(), intr)
        views = []
        for _ in range(2):
            az, el, dist = rng.uniform(-np.pi, np.pi), np.radians(rng.uniform(55, 80)), rng.uniform(0.7, 1.1)
            eye = scene.box_center_base + dist * np.array(
                [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]
            )
            T = look_at(eye, scene.box_center_base)
            views.append((T, renderer.render(T)))
        P, O, L, _ = _fuse(scene, intr, views, level, rng)
        sm = parse_scene(P, viewpoint=O)
        hits = [
            any(_matches(f, c) for f in sm.cylinders) for *_, c, visible in _true_cylinders(scene, P, L, 300) if visible
        ]
        found.setdefault((round(r * 1e3), level), []).extend(hits)
    every = [h for v in found.values() for h in v]
    return {
        "scenes": len(settings),
        "pipes": len(every),
        "found_rate": float(np.mean(every)),
        "found_rate_by_radius_mm_and_px": {
            f"{r} mm, {lv} px": float(np.mean(v)) for (r, lv), v in sorted(found.items())
        },
        "scene": "3 or 5 straight pipes of 15, 20 or 30 mm side by side, touching or 3 mm apart, 2 per setting",
    }


def _timing(args, template) -> dict:
    from perception.parse import parse_scene

    scene, intr, views = _render_scene(args.seed + 777, args.objects)
    P, O, *_ = _fuse(scene, intr, views, 0.16, np.random.default_rng(args.seed))
    parse_scene(P, viewpoint=O)  # warm-up (imports, Open3D)
    times, stages = [], []
    for _ in range(args.repeats):
        sm = parse_scene(P, viewpoint=O)
        times.append(sm.timings_s["total"])
        stages.append(sm.timings_s)
    med = {k: float(np.median([s[k] for s in stages])) for k in stages[0]}
    return {"points": len(P), "parse_s_median": float(np.median(times)), "stages_s_median": med}


def _mug(data: Path, repeats: int) -> dict:
    from perception.cloud_io import read_cloud
    from perception.parse import parse_scene

    path = data / "real" / "pcl" / "table_scene_mug_stereo_textured.pcd"
    if not path.is_file():
        return {"skipped": f"{path} not found"}
    raw = read_cloud(path)
    times = []
    for _ in range(repeats):  # as `activepick parse` reads it: the stereo silhouette's pixels dropped first
        t0 = time.perf_counter()
        cloud = raw.without_depth_edges()
        t_edges = time.perf_counter() - t0
        sm = parse_scene(cloud.points, viewpoint=cloud.viewpoint_position)
        times.append(t_edges + sm.timings_s["total"])
    table = mug = None
    if sm.planes:  # the table: the plane with the most input points
        vo = sm.voxel_of_input
        pl = sm.point_plane[vo[vo >= 0]]
        table = sm.planes[int(np.argmax(np.bincount(pl[pl >= 0], minlength=len(sm.planes))))]
        # the mug: a cylinder standing on the table (axis along its normal, bottom on it)
        standing = [
            c
            for c in sm.cylinders
            if _angle_deg(c.axis, table.normal) < 5.0
            and abs(abs(table.distance(c.center[None])[0]) - c.length_m / 2) < 0.03
        ]
        mug = max(standing, key=lambda c: c.inliers) if standing else None
    res = {
        "finite_points": int(raw.finite.sum()),
        "finite_points_without_depth_edges": int(cloud.finite.sum()),
        "parse_s_median": float(np.median(times)),
        "planes": len(sm.planes),
        "cylinders": len(sm.cylinders),
        "standing_cylinders": len(standing) if table is not None else 0,
    }
    if table is not None:
        res["table_plane"] = [*table.normal.tolist(), table.d]
        res["table_inliers"] = table.inliers
    if mug is not None and table is not None:
        res["mug_radius_mm"] = mug.radius_m * 1e3
        res["mug_axis_vs_table_normal_deg"] = _angle_deg(mug.axis, table.normal)
        res["mug_inliers"] = mug.inliers
        res["pass"] = bool(
            0.037 <= mug.radius_m <= 0.041
            and res["mug_axis_vs_table_normal_deg"] <= 2.0
            and res["parse_s_median"] <= 0.5
        )
    return res


# household objects on a table: cans and pots up to ~10 cm radius, larger than pipes
MOSD_CONFIG = {"cylinders": {"radius_max_m": 0.15, "pair_max_distance_m": 0.15}}


def _mosd(data: Path) -> dict:
    from perception.cloud_io import read_cloud
    from perception.parse import parse_scene
    from perception.parse_config import ParseConfig

    cfg = ParseConfig.model_validate(MOSD_CONFIG)

    folder = data / "real" / "mosd"
    files = sorted(folder.glob("*.pcd")) if folder.is_dir() else []
    if not files:
        return {"skipped": f"no .pcd in {folder}"}
    out, total, passed = {}, 0, 0
    for f in files:
        cloud = read_cloud(f).without_depth_edges()
        label = cloud.fields["label"].astype(np.int64).ravel()
        sm = parse_scene(cloud.points, cfg, viewpoint=cloud.viewpoint_position)
        vo = sm.voxel_of_input
        cyl_of_input = np.where(vo >= 0, sm.point_cylinder[np.maximum(vo, 0)], -1)
        objs = {}
        for obj in sorted({lab // 10 for lab in np.unique(label) if lab >= 20}):
            mine = (label // 10) == obj
            best = {"precision": 0.0, "recall": 0.0}
            for c in sm.cylinders:
                on = cyl_of_input == c.id
                inter = int((on & mine).sum())
                if inter == 0:
                    continue
                prec, rec = inter / int(on.sum()), inter / int(mine.sum())
                if prec > best["precision"]:
                    best = {"precision": prec, "recall": rec, "radius_mm": c.radius_m * 1e3, "cylinder": c.id}
            best["points"] = int(mine.sum())
            best["pass"] = best["precision"] >= 0.8
            total += 1
            passed += best["pass"]
            objs[str(obj)] = best
        out[f.stem] = {"objects": objs, "parse_s": sm.timings_s["total"]}
    out["objects_passed"] = passed
    out["objects_total"] = total
    out["config"] = MOSD_CONFIG
    return out


def run(args: argparse.Namespace) -> dict:
    from perception.sim.pipes import tee_pipe
    from perception.templates import template_from_model

    if args.data is not None and not args.data.is_dir():  # asked for by name: refused before the scenes' minutes
        raise ToolError(f"--data {args.data}: no such folder (the shared data: real/pcl, real/mosd, ...)")
    template = template_from_model(tee_pipe(**TEE), name="tee")
    data = _data_dir(args.data)
    return {
        "scenes_per_level": args.scenes,
        "tee_template_nodes": len(template.graph),
        "levels": _synthetic(args, template),
        "side_by_side": _side_by_side(args.seed),
        "timing_two_view": _timing(args, template),
        "real_pcl_mug": _mug(data, args.repeats),
        "real_mosd": _mosd(data),
    }
