"""The perception layer's errors: one root, typed subclasses that name the bad input and what is valid."""

from __future__ import annotations


class PerceptionError(Exception):
    """Root of every error raised by :mod:`perception`."""


class IntrinsicsError(PerceptionError, ValueError):
    """Camera intrinsics that are not finite and positive, or an unknown preset name."""


class DepthImageError(PerceptionError, ValueError):
    """A depth image or cloud of the wrong shape, dtype or size for the intrinsics."""


class SceneError(PerceptionError, ValueError):
    """A scene or object description that cannot be built (bad sizes, no room for the objects, bad mesh)."""


class RecordingError(PerceptionError):
    """A recording folder that is missing files or whose files do not follow the format."""


class CloudFileError(PerceptionError, ValueError):
    """A point-cloud file (PLY/PCD) that cannot be read: missing, unsupported format or corrupt data."""


class CloudError(PerceptionError, ValueError):
    """A point cloud of the wrong shape or with too few finite points for the requested stage."""


class TemplateError(PerceptionError, ValueError):
    """A detection template that cannot be built or found (unknown name, mesh with no cylinders)."""


class OcclusionError(PerceptionError):
    """A visibility query or hidden-target request that cannot be met: a bad visible-fraction range,
    target index or camera pose, or no scene found with the target hidden as asked.

    Not a ``ValueError`` on purpose: raised from the pydantic validators of
    :mod:`perception.sim.occlusion`'s configs, it reaches the caller as is instead of being
    wrapped in a ``ValidationError``.
    """


class NoHiddenSceneError(OcclusionError):
    """No seed within the allowed tries gave a scene whose target is hidden as requested."""


class CameraUnavailableError(PerceptionError):
    """A real camera that is not connected or refuses the requested stream mode."""
