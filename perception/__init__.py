"""Perception: camera model, depth <-> cloud, recordings, views; the simulated world in :mod:`perception.sim`."""

from perception.camera import Intrinsics
from perception.depth import cloud_to_depth, depth_to_cloud, pixel_rays, project_points
from perception.errors import PerceptionError
from perception.frame import DepthCamera, DepthFrame
from perception.recording import FrameRecord, Recording, RecordingMeta, RecordingWriter, read_recording, read_truth
from perception.views import View, look_at, sample_view_poses, select_views

__all__ = [
    "DepthCamera",
    "DepthFrame",
    "FrameRecord",
    "Intrinsics",
    "PerceptionError",
    "Recording",
    "RecordingMeta",
    "RecordingWriter",
    "View",
    "cloud_to_depth",
    "depth_to_cloud",
    "look_at",
    "pixel_rays",
    "project_points",
    "read_recording",
    "read_truth",
    "sample_view_poses",
    "select_views",
]
