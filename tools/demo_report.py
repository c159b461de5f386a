"""The demo's checks against the simulator's truth, and its pictures."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def _symmetries(model) -> list[np.ndarray]:
    """Half turns about the model frame's axes that map its cylinders onto themselves (and identity)."""
    out = [np.eye(4)]
    for axis in np.eye(3):
        S = np.eye(4)
        S[:3, :3] = 2 * np.outer(axis, axis) - np.eye(3)  # rotation by pi about axis
        ok = all(
            any(
                np.allclose(S[:3, :3] @ a.center, b.center, atol=1e-6)
                and abs(abs(float(S[:3, :3] @ a.axis @ b.axis)) - 1) < 1e-6
                and np.isclose(a.radius_m, b.radius_m)
                and np.isclose(a.length_m, b.length_m)
                for b in model.cylinders
            )
            for a in model.cylinders
        )
        if ok and model.cylinders:
            out.append(S)
    return out


def detection_error(result, target) -> dict:
    """The detected pose against the target's true pose, up to the model's symmetries."""
    d = result.detection
    if d is None:
        return {"found": False}
    poses = [np.asarray(d.pose), *np.asarray(d.symmetric_poses).reshape(-1, 4, 4)]
    errors = [
        (1e3 * np.linalg.norm(T[:3, 3] - T_true[:3, 3]), _angle_deg(T[:3, :3].T @ T_true[:3, :3]))
        for T in poses
        for T_true in (target.T_base_object @ S for S in _symmetries(target.model))
    ]
    t_mm, r_deg = min(errors, key=lambda e: e[0] / 5 + e[1] / 3)
    return {
        "found": True,
        "object": d.object,
        "completeness": float(d.completeness),
        "score": float(d.score),
        "translation_mm": float(t_mm),
        "rotation_deg": float(r_deg),
        "pose": np.asarray(d.pose).tolist(),
    }


def grasp_check(rig, result, scene, target_index: int) -> dict:
    """Did the executed pick hold the true target, and did the true arm touch nothing else?

    The grasp holds the pipe when the true axis of one of the target's cylinders passes within
    ``(opening - diameter) / 2`` of the true grasp centre, between the fingers and away from the
    cylinder's ends. The arm's TRUE joint history is checked against the TRUE world, without the
    target (which the fingers are meant to touch).
    """
    from planning.collision import CollisionChecker
    from planning.world import world_from_truth

    if result.grasp is None:
        return {"picked": False, "summary": f"no grasp: {result.grasp_error}"}
    target = scene.objects[target_index]
    plan = result.grasp
    robot = rig.robot
    q_true = plan.q_grasp - rig.joint_offset_rad  # where the arm really was when its encoders read q_grasp
    T_tcp = robot.fk(q_true, "tcp")
    centre = T_tcp[:3, 3] + plan.grasp.depth_m * T_tcp[:3, 2]
    best = None
    for c in target.model.cylinders_in(target.T_base_object):
        axis = np.asarray(c.axis) / np.linalg.norm(c.axis)
        rel = centre - np.asarray(c.center)
        along = float(rel @ axis)
        off = float(np.linalg.norm(rel - along * axis))
        slack = (robot.max_gripper_opening_m - 2 * c.radius_m) / 2
        ok = off <= slack and abs(along) <= c.length_m / 2 - 0.01
        if best is None or off < best[0]:
            best = (off, along, ok, slack)
    off, along, holds, slack = best
    true_world = world_from_truth(scene.truth_dict())
    target_id = f"{target.model.name}_{target_index}"  # world_from_truth's naming
    world = true_world.without([o.name for o in true_world.obstacles if o.target == target_id])
    checker = CollisionChecker(robot, world)
    _, Q_hist = rig.arm.history()
    Q_true = Q_hist[len(Q_hist) - _executed_steps(plan, rig.arm.dt_s) :]
    free = bool(checker.all_collision_free(Q_true))
    picked = holds and free
    return {
        "picked": picked,
        "holds_target": holds,
        "axis_offset_mm": 1e3 * off,
        "allowed_offset_mm": 1e3 * slack,
        "true_path_collision_free": free,
        "states_checked": len(Q_true),
        "plan_timings_s": dict(plan.timings_s),
        "plan_stats": {k: v for k, v in plan.stats.items() if isinstance(v, int | float | str)},
        "summary": (
            f"{'picked' if picked else 'failed'}: the true pipe axis {1e3 * off:.1f} mm from the grasp centre "
            f"(allowed {1e3 * slack:.1f}), true arm path {'collision-free' if free else 'IN COLLISION'}"
        ),
    }


def _executed_steps(plan, dt_s: float) -> int:
    """Control steps of the pick's trajectories in the arm's history (approach + retreat)."""
    return sum(max(1, int(np.ceil(t.duration_s / dt_s))) for t in (plan.approach, plan.retreat))


def draw_demo(out: Path, result, scene, rig, template) -> list[str]:
    """The demo's pictures: the parsed scene (objects, cylinders, graph) and the views and path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from perception.draw import draw_scene

    names = []
    draw_scene(result.scene_model, out / "scene.png", title="fused cloud: objects, cylinders, cylinder graphs")
    names.append("scene.png")

    fig, axes = plt.subplots(1, 2, figsize=(13, 6))
    pts = result.fused_base
    if len(pts) > 30000:
        pts = pts[np.random.default_rng(0).choice(len(pts), 30000, replace=False)]
    cams = np.array([T[:3, 3] for T in result.T_base_camera])
    looks = np.array([T[:3, 2] for T in result.T_base_camera])
    tcp = None
    if result.grasp is not None:
        Q = np.concatenate([result.grasp.approach.q, result.grasp.retreat.q])
        tcp = rig.robot.fk_batch(Q, "tcp")[:, :3, 3]
    det = None
    if result.detection is not None:
        from planning.active import hypothesis_surface

        det, _ = hypothesis_surface(template, result.detection, spacing_m=0.008)
    for ax, (i, j), label in zip(axes, [(0, 1), (0, 2)], ["top view (x, y)", "side view (x, z)"], strict=True):
        ax.scatter(pts[:, i], pts[:, j], s=0.3, c=pts[:, 2], cmap="viridis", alpha=0.5, linewidths=0)
        if det is not None:
            ax.scatter(det[:, i], det[:, j], s=2, c="red", label=f"detected {template.name} (template at its pose)")
        ax.plot(cams[:, i], cams[:, j], "k--", lw=0.8)
        for k, (c, d) in enumerate(zip(cams, looks, strict=True)):
            ax.annotate(
                "",
                xy=(c[i] + 0.1 * d[i], c[j] + 0.1 * d[j]),
                xytext=(c[i], c[j]),
                arrowprops={"arrowstyle": "->", "color": "tab:blue"},
            )
            ax.text(c[i], c[j], f" {k + 1}", color="tab:blue", fontsize=11, weight="bold")
        if tcp is not None:
            ax.plot(tcp[:, i], tcp[:, j], color="tab:orange", lw=2, label="planned tcp path (approach, lift)")
        ax.scatter([0], [0], marker="s", c="k", s=40, label="arm base")
        ax.set_aspect("equal")
        ax.set_title(label)
        ax.set_xlabel("xyz"[i] + " (m)")
        ax.set_ylabel("xyz"[j] + " (m)")
    axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(
        f"views taken ({len(cams)}, numbered) and the pick; stop: {result.stop_reason}, "
        f"completeness {result.completeness:.2f}"
    )
    fig.tight_layout()
    fig.savefig(out / "views_and_path.png", dpi=110)
    plt.close(fig)
    names.append("views_and_path.png")
    return names
