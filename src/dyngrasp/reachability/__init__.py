"""Reachability maps: where collision-free IK exists, as a signed distance field over TCP poses.

``ReachabilityMap.load(robot).value(poses)`` interpolates a robot's shipped map at TCP
poses (N, 4, 4) in the base frame; :func:`grasp_reachability` ranks a grasp set at an
object pose with it (FilterGrasps' rank function). :func:`build_reachability` labels the
grid and writes a map, :func:`bench_reachability` measures it, :func:`plot_reachability`
draws a slice. The grid, its coordinates and why: :mod:`dyngrasp.reachability.grid`; the
field's metric and file format: :mod:`dyngrasp.reachability.sdf`.
"""

from dyngrasp.lazy import lazy_attributes
from dyngrasp.reachability.grid import ReachGrid, default_grid, pose_coordinates
from dyngrasp.reachability.label import IKSettings, Labeller, label_poses
from dyngrasp.reachability.lookup import MAP_DIR, ReachabilityMap
from dyngrasp.reachability.rank import grasp_reachability, rank_grasps

__all__ = [
    "MAP_DIR",
    "IKSettings",
    "Labeller",
    "ReachGrid",
    "ReachabilityMap",
    "bench_reachability",
    "build_reachability",
    "default_grid",
    "grasp_reachability",
    "label_poses",
    "plot_reachability",
    "pose_coordinates",
    "rank_grasps",
]

_LAZY = {
    "bench_reachability": "dyngrasp.reachability.bench",
    "build_reachability": "dyngrasp.reachability.build",
    "plot_reachability": "dyngrasp.reachability.plot",
}


#: The bench, build and plot entry points, imported on first use.
__getattr__ = lazy_attributes(__name__, _LAZY)
