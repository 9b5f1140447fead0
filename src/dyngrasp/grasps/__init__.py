"""Grasps of an object for a gripper: the set type, pre-grasps, a geometric set."""

from dyngrasp.grasps.types import GraspSet, backoff, frame_from_axes

__all__ = ["GraspSet", "backoff", "frame_from_axes"]
