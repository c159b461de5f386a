"""The simulated world: pipe models, scenes in a box, a structured-light depth camera, calibration targets."""

from perception.sim.board import render_board_image
from perception.sim.camera_sim import CaptureTruth, SimulatedCamera
from perception.sim.noise import NoiseConfig, apply_noise, depth_sigma_m
from perception.sim.occlusion import (
    HiddenTargetConfig,
    HiddenTargetScene,
    TargetVisibility,
    VisibilityConfig,
    default_first_view,
    first_view_candidates,
    hidden_target_scene,
    target_visibility,
)
from perception.sim.pipes import (
    PIPE_KINDS,
    Cylinder,
    ObjectModel,
    cross_pipe,
    elbow_pipe,
    load_mesh,
    pipe,
    straight_pipe,
    tee_pipe,
)
from perception.sim.render import DepthRenderer, Render
from perception.sim.scene import NamedMesh, PlacedObject, Scene, SceneConfig, generate_scene
from perception.sim.tracker import SimulatedTracker, TrackerConfig, TrackerSample

__all__ = [
    "PIPE_KINDS",
    "CaptureTruth",
    "Cylinder",
    "DepthRenderer",
    "HiddenTargetConfig",
    "HiddenTargetScene",
    "NamedMesh",
    "NoiseConfig",
    "ObjectModel",
    "PlacedObject",
    "Render",
    "Scene",
    "SceneConfig",
    "SimulatedCamera",
    "SimulatedTracker",
    "TargetVisibility",
    "TrackerConfig",
    "TrackerSample",
    "VisibilityConfig",
    "apply_noise",
    "cross_pipe",
    "default_first_view",
    "depth_sigma_m",
    "elbow_pipe",
    "first_view_candidates",
    "generate_scene",
    "hidden_target_scene",
    "load_mesh",
    "pipe",
    "render_board_image",
    "straight_pipe",
    "target_visibility",
    "tee_pipe",
]
