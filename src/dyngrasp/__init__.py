"""dyngrasp: grasping moving objects with reachability and motion awareness."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("dyngrasp")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"
