"""Perception: camera model, depth <-> cloud, recordings, views, scene parsing and template matching;
the simulated world in :mod:`perception.sim`."""

from perception.board import Checkerboard, estimate_board_pose, find_corners
from perception.camera import Intrinsics
from perception.cloud_io import Cloud, read_cloud
from perception.depth import cloud_to_depth, depth_to_cloud, pixel_rays, project_points
from perception.errors import PerceptionError
from perception.frame import DepthCamera, DepthFrame
from perception.graph import CylinderGraph
from perception.matching import Detection, exclusive_detections
from perception.parse import SceneModel, parse_scene
from perception.parse_config import MatchConfig, ParseConfig, load_parse_config
from perception.realsense import RealSenseCamera
from perception.recording import FrameRecord, Recording, RecordingMeta, RecordingWriter, read_recording, read_truth
from perception.target import goes_on_through, parse_config_for
from perception.templates import Template, detect, template_from_mesh, template_from_model, template_from_name
from perception.views import View, look_at, sample_view_poses, select_views

__all__ = [
    "Checkerboard",
    "Cloud",
    "CylinderGraph",
    "DepthCamera",
    "DepthFrame",
    "Detection",
    "FrameRecord",
    "Intrinsics",
    "MatchConfig",
    "ParseConfig",
    "PerceptionError",
    "RealSenseCamera",
    "Recording",
    "RecordingMeta",
    "RecordingWriter",
    "SceneModel",
    "Template",
    "View",
    "cloud_to_depth",
    "depth_to_cloud",
    "detect",
    "estimate_board_pose",
    "exclusive_detections",
    "find_corners",
    "goes_on_through",
    "load_parse_config",
    "look_at",
    "parse_config_for",
    "parse_scene",
    "pixel_rays",
    "project_points",
    "read_cloud",
    "read_recording",
    "read_truth",
    "sample_view_poses",
    "select_views",
    "template_from_mesh",
    "template_from_model",
    "template_from_name",
]
