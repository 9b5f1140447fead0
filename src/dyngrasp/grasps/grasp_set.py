"""A set of parallel-jaw grasps of one object for one gripper.

Grasp frame = the gripper's TCP frame (see :class:`dyngrasp.robots.RobotSpec`): z is the
approach direction (out of the palm, toward the object), y the closing direction. Poses
are 4x4 transforms of the TCP in the object frame (origin at the centre of mass, z up).
The pre-grasp is the grasp backed off by ``backoff_m`` along -z of the grasp frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dyngrasp.geometry import make_transform


def backoff(grasp: np.ndarray, distance_m: float) -> np.ndarray:
    """Pre-grasp poses: ``grasp`` (..., 4, 4) moved ``distance_m`` back along its approach."""
    offset = make_transform(np.eye(3), np.array([0.0, 0.0, -distance_m]))
    return np.asarray(grasp) @ offset


def frame_from_axes(approach: np.ndarray, closing: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Grasp transforms (..., 4, 4) from approach (z) and closing (y) directions and the TCP
    position (all in the object frame); closing is orthogonalised against approach."""
    z = np.asarray(approach, float)
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    y = np.asarray(closing, float)
    y = y - np.sum(y * z, axis=-1, keepdims=True) * z
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    x = np.cross(y, z)
    return make_transform(np.stack([x, y, z], axis=-1), np.asarray(position, float))


@dataclass(frozen=True, eq=False)
class GraspSet:
    """``grasps`` and ``pregrasps`` (N, 4, 4) in the object frame; ``success_rate`` (N,) the
    measured static robustness in [0, 1] (NaN when not evaluated); ``width_m`` (N,) the
    object's width between the fingers."""

    object: str
    robot: str
    grasps: np.ndarray
    pregrasps: np.ndarray
    success_rate: np.ndarray
    width_m: np.ndarray

    def __len__(self) -> int:
        return len(self.grasps)

    def subset(self, index: np.ndarray) -> GraspSet:
        index = np.asarray(index)
        return GraspSet(
            self.object,
            self.robot,
            self.grasps[index],
            self.pregrasps[index],
            self.success_rate[index],
            self.width_m[index],
        )
