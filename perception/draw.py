"""A picture of a parsed scene (the paper's figures 4 and 5): the cloud coloured by object, the
cylinders as their axis segments and outlines, the cylinder graphs' nodes and edges, in two
orthographic views (top: x-y, side: x-z). Matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["draw_scene"]


def draw_scene(scene, path: str | Path, title: str | None = None, max_points: int = 40000, seed: int = 0) -> None:
    """Write a PNG of a :class:`perception.parse.SceneModel`.

    Args:
        scene: the parsed scene.
        path: the picture's file name.
        title: a line over the picture.
        max_points: at most this many points are drawn (a random subset).
        seed: the subset's seed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = scene.points
    rng = np.random.default_rng(seed)
    sel = np.arange(len(pts)) if len(pts) <= max_points else np.sort(rng.choice(len(pts), max_points, replace=False))
    cmap = plt.get_cmap("tab10")  # tab20's every other colour is too pale to see on white
    obj = scene.point_object[sel]
    plane = scene.point_plane[sel]
    colors = np.full((len(sel), 4), (0.85, 0.85, 0.85, 1.0))
    colors[plane >= 0] = (0.7, 0.7, 0.75, 1.0)
    has = obj >= 0
    colors[has] = cmap(obj[has] % 10)
    fig, axes = plt.subplots(1, 2, figsize=(14, 7))
    for ax, (i, j, name) in zip(axes, ((0, 1, "top (x-y)"), (0, 2, "side (x-z)")), strict=True):
        small = ~has
        ax.scatter(pts[sel][small, i], pts[sel][small, j], s=0.3, c=colors[small], linewidths=0)
        ax.scatter(pts[sel][has, i], pts[sel][has, j], s=1.0, c=colors[has], linewidths=0)
        for c in scene.cylinders:
            a, e = c.center - 0.5 * c.length_m * c.axis, c.center + 0.5 * c.length_m * c.axis
            # outline: the two lines at +-r across the axis, in the view plane
            d = np.array([c.axis[i], c.axis[j]])
            n = np.array([-d[1], d[0]])
            n = n / np.linalg.norm(n) if np.linalg.norm(n) > 1e-9 else np.array([1.0, 0.0])
            for s in (-1, 1):
                ax.plot(
                    [a[i] + s * c.radius_m * n[0], e[i] + s * c.radius_m * n[0]],
                    [a[j] + s * c.radius_m * n[1], e[j] + s * c.radius_m * n[1]],
                    color="k",
                    lw=0.6,
                    alpha=0.6,
                )
            ax.plot([a[i], e[i]], [a[j], e[j]], color="crimson", lw=2.0)
        for o in scene.objects:
            for u, v, _ in o.graph.edges:
                p, q = o.graph.nodes[u].center, o.graph.nodes[v].center
                ax.plot([p[i], q[i]], [p[j], q[j]], color="navy", lw=1.5, ls="--")
            for node in o.graph.nodes:
                ax.plot(node.center[i], node.center[j], "o", color="navy", ms=6, mec="white")
                if j == 2:  # the side view is a thin strip: labelled, the nodes' labels overlap
                    continue
                ax.annotate(
                    f"{node.cylinder_id}: r={node.radius_m * 1e3:.0f}mm",
                    (node.center[i], node.center[j]),
                    fontsize=7,
                    xytext=(4, 4),
                    textcoords="offset points",
                )
        for det in scene.detections:
            p = det.pose[:3, 3]
            ax.plot(p[i], p[j], "*", color="gold", ms=16, mec="k")
            ax.annotate(
                f"{det.template} {det.completeness:.0%}",
                (p[i], p[j]),
                fontsize=9,
                color="darkgoldenrod",
                xytext=(6, -12),
                textcoords="offset points",
            )
        if has.any():  # frame the objects, not the whole table
            lo = pts[sel][has].min(axis=0) - 0.05
            hi = pts[sel][has].max(axis=0) + 0.05
            ax.set_xlim(lo[i], hi[i])
            ax.set_ylim(lo[j], hi[j])
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
    fig.suptitle(
        title
        or f"{len(scene.planes)} planes, {len(scene.objects)} objects, "
        f"{len(scene.cylinders)} cylinders, {len(scene.detections)} detections"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
