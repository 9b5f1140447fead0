"""Test doubles of the controller's collaborators, without a physics engine.

* :class:`FakeChecker`: a :class:`CollisionChecker` made of a few lines of geometry
  (joint-space balls, a floor under the TCP, a ball around the target against a point of
  the palm), which records where the controller put the target and the pad;
* :class:`FixedRanker`: a ranker offering a fixed list of grasps, which records what it
  was asked;
* :func:`grasp_set`, :func:`top_grasp`, :func:`side_grasp`: grasp sets built by hand;
* :func:`tcp_config`: the arm configuration that puts the TCP at a pose (closed-form IK).
"""

from __future__ import annotations

import numpy as np

from dyngrasp.geometry import Pose
from dyngrasp.grasps import GraspSet, backoff, frame_from_axes
from dyngrasp.pipeline.rankers import FILTER_SIZE, GraspRanker
from dyngrasp.planning.collision import CollisionChecker
from dyngrasp.robots import RobotSpec, fk, nearest_equivalent, solve_ik


class FakeChecker(CollisionChecker):
    """Configurations are blocked when

    * they lie within ``radius`` (rad, Euclidean) of a ``balls`` centre (joint space);
    * the TCP is below ``floor_z`` (m) by more than the tolerated margin;
    * the target is placed and the palm point, ``palm_m`` behind the TCP along its
      approach axis, is within ``target_radius`` (m, less the margin) of the target's
      position (not with ``ignore_target``: the fingers are meant to touch it).

    Everything else is free. The target's own shape (:meth:`clear_of_target_shape`) is
    the ball of ``shape_radius`` (m) about its position, tested with the palm point as
    above (None: the target as checked above). ``targets`` and ``pads`` record every
    placement.
    """

    def __init__(
        self,
        robot: RobotSpec,
        balls: tuple[tuple[np.ndarray, float], ...] = (),
        floor_z: float | None = None,
        target_radius: float | None = None,
        palm_m: float = 0.05,
        shape_radius: float | None = None,
    ) -> None:
        self.robot = robot
        self.shape_radius = shape_radius
        self.balls = [(np.asarray(c, float), float(r)) for c, r in balls]
        self.floor_z = floor_z
        self.target_radius = target_radius
        self.palm_m = palm_m
        self.target: Pose | None = None
        self.targets: list[tuple[str, Pose | None]] = []
        self.pads: list[np.ndarray | None] = []

    def set_target(self, name: str, pose: Pose | None) -> None:
        self.target = pose
        self.targets.append((name, pose))

    def set_pad(self, position: np.ndarray | None) -> None:
        self.pads.append(None if position is None else np.array(position, float))

    def _palm_gap(self, q: np.ndarray) -> float:
        """Distance (m) from the palm point at ``q`` to the target's position."""
        tcp = fk(self.robot, q)
        palm = tcp[:3, 3] - self.palm_m * tcp[:3, 2]
        return float(np.linalg.norm(palm - np.asarray(self.target.position)))

    def clear_of_target_shape(self, q: np.ndarray, margin_m: float) -> bool:
        if self.shape_radius is None:
            return super().clear_of_target_shape(q, margin_m)
        return self.target is None or self._palm_gap(q) >= self.shape_radius - margin_m

    def _exact_free(self, q: np.ndarray, ignore_target: bool) -> bool:
        q = np.asarray(q, float)
        if any(np.linalg.norm(q - c) < r for c, r in self.balls):
            return False
        if self.floor_z is None and self.target_radius is None:
            return True
        tcp = fk(self.robot, q)
        if self.floor_z is not None and tcp[2, 3] < self.floor_z - self.margin:
            return False
        if self.target_radius is not None and self.target is not None and not ignore_target:
            if self._palm_gap(q) < self.target_radius - self.margin:
                return False
        return True


class FixedRanker(GraspRanker):
    """Offers the first ``size`` grasps of ``order`` whatever the pose; ``calls`` records
    each request as (pose, velocity, size)."""

    def __init__(self, order) -> None:
        self.order = np.asarray(order, dtype=int)
        self.calls: list[tuple[Pose, np.ndarray, int]] = []

    def rank(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> np.ndarray:
        self.calls.append((pose, np.array(velocity, float), size))
        return self.order[:size]


def top_grasp(position=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A grasp from above (approach: world -z for an upright object) at ``position``
    (object frame), closing along the object's y."""
    return frame_from_axes(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]), position)


def side_grasp(position=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A grasp from the object's -y side (approach: +y), closing along the object's x."""
    return frame_from_axes(np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), position)


def grasp_set(robot: RobotSpec, grasps, width_m: float = 0.05) -> GraspSet:
    """A set of the ``grasps`` (N, 4, 4) (object frame), pre-grasps backed off by the
    robot's ``backoff_m``, every width ``width_m``."""
    g = np.asarray(grasps, float).reshape(-1, 4, 4)
    n = len(g)
    return GraspSet(
        "cube", robot.name, g, backoff(g, robot.backoff_m), np.ones(n), np.full(n, width_m)
    )


def tcp_config(robot: RobotSpec, pose: np.ndarray, near: np.ndarray) -> np.ndarray:
    """The IK solution putting the TCP at ``pose`` (4, 4) nearest ``near`` (joint space)."""
    (sols,) = solve_ik(robot, np.asarray(pose)[None], seeds=np.asarray(near)[None])
    if len(sols) == 0:
        raise AssertionError(f"no IK solution for the TCP at {np.round(pose[:3, 3], 3)}")
    sols = nearest_equivalent(robot, sols, near)
    return sols[np.argmin(np.linalg.norm(sols - near, axis=-1))]
