"""The command line of activepick: thin wiring over the layers below."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("activepick")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
