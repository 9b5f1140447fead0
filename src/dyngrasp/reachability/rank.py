"""Ranking grasps by reachability at a predicted object pose (FilterGrasps' rank function).

A grasp is only usable when the arm can reach both its pre-grasp (where the approach
starts) and the grasp itself, so its value is the smaller of the two map values:
``min(value(T_obj @ pregrasp), value(T_obj @ grasp))`` in metres of the map's metric,
positive when both are expected reachable. One batched lookup of 2N poses.
"""

from __future__ import annotations

import numpy as np

from dyngrasp.grasps.grasp_set import GraspSet
from dyngrasp.reachability.lookup import ReachabilityMap


def grasp_reachability(
    reach_map: ReachabilityMap, grasps: GraspSet, object_pose: np.ndarray
) -> np.ndarray:
    """Reachability values (N,) of the N grasps of ``grasps`` (TCP poses in the object
    frame) with the object at ``object_pose`` (4, 4) in the robot base frame."""
    n = len(grasps)
    if n == 0:
        return np.zeros(0)
    t = np.asarray(object_pose, float).reshape(4, 4)
    poses = t @ np.concatenate([grasps.grasps, grasps.pregrasps], axis=0)
    v = reach_map.value(poses)
    return np.minimum(v[:n], v[n:])


def rank_grasps(
    reach_map: ReachabilityMap, grasps: GraspSet, object_pose: np.ndarray, k: int | None = None
) -> np.ndarray:
    """Indices of the grasps, most reachable first (the first ``k`` when given)."""
    v = grasp_reachability(reach_map, grasps, object_pose)
    order = np.argsort(-v, kind="stable")
    return order if k is None else order[:k]
