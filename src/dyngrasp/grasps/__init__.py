"""Grasps of an object for a gripper: the set type, pre-grasps, a geometric set, and the
grasp databases (sampling, floating-gripper evaluation, storage, build, show)."""

from dyngrasp.grasps.grasp_set import GraspSet, backoff, frame_from_axes
from dyngrasp.lazy import lazy_attributes

__all__ = [
    "FloatingGripper",
    "GraspDatabase",
    "GraspSet",
    "backoff",
    "build_grasps",
    "frame_from_axes",
    "grasps_show",
    "load_grasp_database",
    "read_grasp_database",
    "sample_candidates",
    "validate",
]

_LAZY = {
    "FloatingGripper": "dyngrasp.grasps.floating",
    "GraspDatabase": "dyngrasp.grasps.database",
    "load_grasp_database": "dyngrasp.grasps.database",
    "read_grasp_database": "dyngrasp.grasps.database",
    "build_grasps": "dyngrasp.grasps.build",
    "grasps_show": "dyngrasp.grasps.show",
    "sample_candidates": "dyngrasp.grasps.sampling",
    "validate": "dyngrasp.grasps.evaluate",
}


#: The database API, imported on first use (it pulls in PyBullet and the world).
__getattr__ = lazy_attributes(__name__, _LAZY)
