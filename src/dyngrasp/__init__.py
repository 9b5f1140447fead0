"""dyngrasp: grasping moving objects with reachability and motion awareness."""

#: The package version (the one place it is written: pyproject.toml reads it from here).
__version__ = "0.21.0"
