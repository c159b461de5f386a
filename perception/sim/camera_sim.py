"""A simulated wrist depth camera: renders the scene from wherever the (simulated) arm holds it.

Perception may not import the robot layer, so the camera is given a callable that returns
the flange's TRUE pose in the base frame (the wiring in ``tools/`` passes
``lambda: robot.fk(arm.true_q, "flange")``) and the TRUE hand-eye transform, which may differ
from the nominal one the estimators start from. The truth stays in the simulator: a capture
returns only what a real camera would, and the truth of the last capture is kept apart in
:attr:`SimulatedCamera.last_truth`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception.board import Checkerboard
from perception.camera import Intrinsics
from perception.frame import DepthFrame
from perception.sim.board import render_board_image
from perception.sim.noise import NoiseConfig, apply_noise
from perception.sim.render import DepthRenderer, Render
from perception.sim.scene import NamedMesh, Scene


@dataclass(frozen=True, eq=False)
class CaptureTruth:
    """What the simulator knows about a capture: the true camera pose and the noise-free rendering."""

    T_base_camera: np.ndarray
    render: Render


class SimulatedCamera:
    """Renders depth frames of a scene from the true pose of the arm's flange.

    Args:
        scene: the scene (or its meshes) to render; the renderer is built once here.
        T_flange_camera: the TRUE hand-eye transform (flange to camera optical frame).
        flange_pose: returns the TRUE ``T_base_flange`` at call time.
        intrinsics: the camera's intrinsics (default: the Xtion preset).
        noise: the depth-noise model (default: Blensor's at 0.1 px).
        seed: seeds the noise; the same seed and poses give the same frames.
        clock: returns the current time in seconds (e.g. the simulated arm's clock);
            default: frames are numbered 0, 1, 2, ... seconds.
        baseline_m, min_range_m, max_range_m: see :class:`perception.sim.render.DepthRenderer`.
    """

    def __init__(
        self,
        scene: Scene | list[NamedMesh],
        T_flange_camera: np.ndarray,
        flange_pose: Callable[[], np.ndarray],
        intrinsics: Intrinsics | None = None,
        noise: NoiseConfig | None = None,
        seed: int = 0,
        clock: Callable[[], float] | None = None,
        baseline_m: float = 0.075,
        min_range_m: float = 0.2,
        max_range_m: float = 3.5,
    ):
        meshes = scene.meshes() if isinstance(scene, Scene) else list(scene)
        self._intrinsics = intrinsics or Intrinsics.preset("xtion")
        self._renderer = DepthRenderer(meshes, self._intrinsics, baseline_m, min_range_m, max_range_m)
        self._T_flange_camera = np.array(T_flange_camera, dtype=np.float64)
        self._flange_pose = flange_pose
        self.noise = noise or NoiseConfig()
        self._rng = np.random.default_rng(seed)
        self._clock = clock
        self._count = 0
        self.last_truth: CaptureTruth | None = None

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def true_camera_pose(self) -> np.ndarray:
        """``T_base_camera`` now (simulator truth)."""
        return np.asarray(self._flange_pose(), dtype=np.float64) @ self._T_flange_camera

    def render(self, T_base_camera: np.ndarray) -> Render:
        """A noise-free rendering from an arbitrary camera pose (for evaluation and views)."""
        return self._renderer.render(T_base_camera)

    def capture_board(
        self, board: Checkerboard, T_base_board: np.ndarray, noise_sigma: float = 1.0, supersample: int = 4
    ) -> np.ndarray:
        """The 8-bit intensity (IR) image of a checkerboard from the camera's current true pose.

        Image noise (``noise_sigma`` grey levels) comes from the camera's generator.
        """
        T_camera_board = np.linalg.inv(self.true_camera_pose()) @ np.asarray(T_base_board, dtype=np.float64)
        return render_board_image(
            board, self._intrinsics, T_camera_board, supersample=supersample, noise_sigma=noise_sigma, rng=self._rng
        )

    def capture(self) -> DepthFrame:
        """A noisy depth frame from the camera's current true pose."""
        T = self.true_camera_pose()
        r = self._renderer.render(T)
        depth = apply_noise(r.depth, self.noise, self._rng, r.incidence_rad() if self.noise.model == "nguyen" else None)
        t = float(self._clock()) if self._clock is not None else float(self._count)
        self._count += 1
        self.last_truth = CaptureTruth(T, r)
        return DepthFrame(depth, self._intrinsics, t)
