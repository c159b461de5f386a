"""Depth and label images of triangle meshes by ray casting, with the projector's shadow.

A structured-light camera (Kinect v1, Xtion) measures depth only where its projector's
pattern lands: a surface point the camera sees but the projector (``baseline_m`` along the
camera's x axis) does not gets no return. The renderer casts one ray per pixel from the
camera, then one ray from the projector to each hit point, and drops the points that
something else hides from the projector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.camera import Intrinsics
from perception.sim.scene import LABEL_NONE, NamedMesh


@dataclass(frozen=True, eq=False)
class Render:
    """A noise-free rendering.

    Attributes:
        depth: ``(H, W)`` float32 metres along the optical axis, 0 = no return.
        labels: ``(H, W)`` int32 scene label of each pixel's surface, 0 = no return
            (shadowed and out-of-range pixels are 0 too).
        normals: ``(H, W, 3)`` float32 unit surface normals in the base frame (any sign).
        rays: ``(H, W, 3)`` float32 pixel ray directions in the base frame (camera z = 1).
    """

    depth: np.ndarray
    labels: np.ndarray
    normals: np.ndarray
    rays: np.ndarray

    def incidence_rad(self) -> np.ndarray:
        """``(H, W)`` float32 angle between each pixel's ray and its surface normal (0 = facing
        the camera), radians; NaN where there is no return."""
        dot = np.abs(np.einsum("hwi,hwi->hw", self.rays, self.normals))
        cos = dot / np.linalg.norm(self.rays, axis=2)
        return np.where(self.depth > 0, np.arccos(np.clip(cos, 0.0, 1.0)), np.nan).astype(np.float32)


class DepthRenderer:
    """Renders a fixed set of meshes from any camera pose. Build it once per scene.

    Args:
        meshes: surfaces in the base frame, each with its label.
        intrinsics: the camera's intrinsics (pixel convention of :mod:`perception.camera`).
        baseline_m: projector offset along the camera's +x; 0 disables the shadow.
        min_range_m, max_range_m: depths outside are no return (the sensor's working range).
    """

    def __init__(
        self,
        meshes: Sequence[NamedMesh],
        intrinsics: Intrinsics,
        baseline_m: float = 0.075,
        min_range_m: float = 0.0,
        max_range_m: float = np.inf,
    ):
        import open3d as o3d

        self.intrinsics = intrinsics
        self.baseline_m = float(baseline_m)
        self.min_range_m = float(min_range_m)
        self.max_range_m = float(max_range_m)
        self._scene = o3d.t.geometry.RaycastingScene()
        ids = []
        for m in meshes:
            ids.append(
                self._scene.add_triangles(
                    o3d.core.Tensor(np.ascontiguousarray(m.vertices, dtype=np.float32)),
                    o3d.core.Tensor(np.ascontiguousarray(m.triangles, dtype=np.uint32)),
                )
            )
        self._label_of_id = np.zeros(max(ids, default=0) + 1, dtype=np.int32)
        for i, m in zip(ids, meshes, strict=True):
            self._label_of_id[i] = m.label
        K = intrinsics.as_matrix()
        K[0, 2] += 0.5
        K[1, 2] += 0.5
        self._K_o3d = o3d.core.Tensor(K)

    def render(self, T_base_camera: np.ndarray) -> Render:
        """Depth, labels and normals seen from ``T_base_camera`` (optical frame)."""
        T = np.asarray(T_base_camera, dtype=np.float64)
        rays = self._rays(T)
        depth, labels, normals = self._cast(T, rays)
        h, w = self.intrinsics.shape
        return Render(depth.reshape(h, w), labels.reshape(h, w), normals.reshape(h, w, 3), rays[:, 3:].reshape(h, w, 3))

    def render_pixels(self, T_base_camera: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Depth and labels at pixels (``u`` column, ``v`` row; integer arrays) only: what
        :meth:`render` gives there, without casting the rest of the image."""
        T = np.asarray(T_base_camera, dtype=np.float64)
        depth, labels, _ = self._cast(T, self._rays(T)[np.asarray(v) * self.intrinsics.width + np.asarray(u)])
        return depth, labels

    def _rays(self, T: np.ndarray) -> np.ndarray:
        """(H * W, 6) float32 pixel rays (origin, direction with camera z = 1) in the base frame."""
        import open3d as o3d

        # Open3D puts pixel centres at u + 0.5: shifting the principal point by 0.5 gives this
        # project's convention (ray of pixel u through (u - cx) / fx); directions keep camera
        # z = 1, so t_hit is the depth itself
        rays_t = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            self._K_o3d, o3d.core.Tensor(np.linalg.inv(T)), self.intrinsics.width, self.intrinsics.height
        )
        return rays_t.numpy().reshape(-1, 6)

    def _cast(self, T: np.ndarray, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Depth (float32, 0 = no return), label (int32) and surface normal of each ray's hit."""
        import open3d as o3d

        hit = self._scene.cast_rays(o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays)))
        z = hit["t_hit"].numpy().reshape(-1)
        ok = np.isfinite(z) & (z >= self.min_range_m) & (z <= self.max_range_m)
        gid = hit["geometry_ids"].numpy().reshape(-1)

        if self.baseline_m > 0:
            proj = T[:3, 3] + self.baseline_m * T[:3, 0]
            # rays from the projector to each camera hit: (camera - projector) + z * direction
            # (misses get z = 0, point at the camera and stay dropped)
            to_hit = rays[:, 3:] * np.where(ok, z, 0.0)[:, None]
            to_hit += (T[:3, 3] - proj).astype(np.float32)
            prays = np.concatenate((np.broadcast_to(proj.astype(np.float32), to_hit.shape), to_hit), axis=1)
            # the projector's ray reaches the point at t = 1; a hit before t = 1 - 0.2 % (~1 mm at
            # 0.5 m) hides it. An occlusion test stops at the first hit: 3x faster than a full cast.
            hidden = self._scene.test_occlusions(o3d.core.Tensor.from_numpy(prays), tnear=0.0, tfar=1.0 - 2e-3)
            ok &= ~hidden.numpy().reshape(-1)

        depth = np.where(ok, z, 0.0).astype(np.float32)
        labels = np.where(ok, self._label_of_id[np.minimum(gid, len(self._label_of_id) - 1)], LABEL_NONE)
        return depth, labels.astype(np.int32), hit["primitive_normals"].numpy().reshape(-1, 3)
