"""The planning scene: collision checking of arm configurations in its own PyBullet client.

This is the planner's model of the world, not the physics simulation: it holds the robot,
the floor, the pad and the target at their *estimated or predicted* poses, the obstacles
and the slab, all static. A configuration is in collision when any robot link penetrates
another body deeper than ``margin_m``, comes within ``STATIC_CLEARANCE_M`` of an obstacle
or the slab, or two non-adjacent robot links touch (pairs that
touch at the home configuration, such as a link and its mounting, are allowed, as MoveIt's
default allowed-collision matrix does).

Checking one configuration costs one ``resetJointStatesMultiDof`` plus one
``performCollisionDetection`` (about 30 us here); edges are checked at ``EDGE_STEP_RAD``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dyngrasp.bullet import connect_direct, joint_indices, quiet_stdout
from dyngrasp.bullet import pybullet as p
from dyngrasp.geometry import Pose
from dyngrasp.objects.models import object_model
from dyngrasp.robots import RobotSpec

#: Largest joint-space step (rad, max over joints) between checked configurations on an edge.
EDGE_STEP_RAD = 0.05
#: Clearance (m) the robot keeps from obstacles and the slab: the arm tracks its
#: trajectory within a few millimetres, and a graze of a fixed obstacle fails a trial.
STATIC_CLEARANCE_M = 0.005
PAD_SIZE = (0.10, 0.10, 0.02)


@dataclass(frozen=True)
class SceneObject:
    """A static body of the scene: an object name from the registry and its pose."""

    object: str
    pose: Pose


class PlanningScene:
    """Collision checker for one robot. ``margin_m`` (m) is the penetration tolerated."""

    def __init__(self, robot: RobotSpec, object_kind: str = "primitive", margin_m: float = 0.0):
        self.robot = robot
        self.object_kind = object_kind
        self.margin = margin_m
        self.client = connect_direct()
        c = self.client
        with quiet_stdout():
            self.arm = p.loadURDF(
                str(robot.urdf_path),
                useFixedBase=True,
                flags=p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT,
                physicsClientId=c,
            )
        self.arm_idx = joint_indices(self.arm, robot.arm_joints, c)
        self.finger_idx = joint_indices(self.arm, robot.gripper_joints, c)
        for j, q in zip(self.finger_idx, robot.gripper_open, strict=True):
            p.resetJointState(self.arm, j, float(q), physicsClientId=c)
        floor = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        self.floor = p.createMultiBody(0, floor, physicsClientId=c)
        half = [s / 2 for s in PAD_SIZE]
        pad = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        self.pad = p.createMultiBody(0, pad, basePosition=[0, 0, -10], physicsClientId=c)
        self.target: int | None = None
        self._target_name: str | None = None
        self.checks = 0
        self.statics: list[int] = []
        self.static_clearance_m = STATIC_CLEARANCE_M
        self._allowed: set[tuple[int, int, int]] = set()
        self._learn_allowed_pairs()

    # ------------------------------------------------------------------ scene content
    def _learn_allowed_pairs(self) -> None:
        """Allow the robot contacts present at home (links resting on their mounts)."""
        self._set_q(self.robot.home)
        p.performCollisionDetection(physicsClientId=self.client)
        for cp in p.getContactPoints(bodyA=self.arm, physicsClientId=self.client):
            if cp[8] < -self.margin:
                self._allowed.add((cp[2], cp[3], cp[4]))
                if cp[2] == self.arm:
                    self._allowed.add((cp[2], cp[4], cp[3]))

    def _load(self, name: str, pose: Pose) -> int:
        m = object_model(name, self.object_kind)
        with quiet_stdout():
            body = p.loadURDF(
                str(m.urdf_path),
                list(pose.position),
                list(pose.quat),
                useFixedBase=True,
                physicsClientId=self.client,
            )
        return body

    def set_target(self, name: str, pose: Pose | None) -> None:
        """Place the target (registry name) at ``pose``; None removes it from checking."""
        if self.target is None or self._target_name != name:
            if self.target is not None:
                p.removeBody(self.target, physicsClientId=self.client)
            self.target = self._load(name, pose or Pose((0, 0, -10)))
            self._target_name = name
        if pose is None:
            pose = Pose((0.0, 0.0, -10.0))
        p.resetBasePositionAndOrientation(
            self.target, list(pose.position), list(pose.quat), physicsClientId=self.client
        )

    def set_pad(self, position: np.ndarray | None) -> None:
        """Place the pad centre at ``position`` (m); None removes it."""
        pos = [0.0, 0.0, -10.0] if position is None else list(map(float, position))
        p.resetBasePositionAndOrientation(self.pad, pos, [0, 0, 0, 1], physicsClientId=self.client)

    def add_static(self, name: str, pose: Pose) -> None:
        """An obstacle from the registry, fixed at ``pose``."""
        self.statics.append(self._load(name, pose))

    def add_box(self, centre, quat, size) -> None:
        """A fixed box (the slab): centre (m), quaternion xyzw, full size (m)."""
        c = self.client
        shape = p.createCollisionShape(
            p.GEOM_BOX, halfExtents=[s / 2 for s in size], physicsClientId=c
        )
        self.statics.append(
            p.createMultiBody(
                0, shape, basePosition=list(centre), baseOrientation=list(quat), physicsClientId=c
            )
        )

    # ------------------------------------------------------------------ checks
    def _set_q(self, q: np.ndarray) -> None:
        p.resetJointStatesMultiDof(
            self.arm, self.arm_idx, [[float(v)] for v in q], physicsClientId=self.client
        )

    def _colliding(self, ignore_target: bool) -> bool:
        p.performCollisionDetection(physicsClientId=self.client)
        for cp in p.getContactPoints(bodyA=self.arm, physicsClientId=self.client):
            if cp[8] >= -self.margin:
                continue
            if ignore_target and cp[2] == self.target:
                continue
            if (cp[2], cp[3], cp[4]) in self._allowed:
                continue
            return True
        return any(
            p.getClosestPoints(self.arm, body, self.static_clearance_m, physicsClientId=self.client)
            for body in self.statics
        )

    def free(self, q: np.ndarray, ignore_target: bool = False) -> np.ndarray:
        """Collision-free flags (N,) for configurations ``q`` (N, dof) or (dof,)."""
        q = np.atleast_2d(q)
        out = np.empty(len(q), bool)
        for i, qi in enumerate(q):
            self._set_q(qi)
            out[i] = not self._colliding(ignore_target)
        self.checks += len(q)
        return out

    def edge_free(self, a: np.ndarray, b: np.ndarray, ignore_target: bool = False) -> bool:
        """Is the straight joint-space segment a -> b collision-free at ``EDGE_STEP_RAD``?"""
        n = max(2, int(np.ceil(np.max(np.abs(b - a)) / EDGE_STEP_RAD)) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        # Check the middle first: a colliding edge is usually found sooner.
        order = np.argsort(np.abs(s[:, 0] - 0.5))
        path = (a + s * (b - a))[order]
        for qi in path:
            self._set_q(qi)
            if self._colliding(ignore_target):
                return False
        self.checks += n
        return True

    def path_free(self, path: np.ndarray, ignore_target: bool = False) -> bool:
        """Are all edges of the waypoint path (K, dof) collision-free?"""
        return all(
            self.edge_free(path[i], path[i + 1], ignore_target) for i in range(len(path) - 1)
        )

    def close(self) -> None:
        p.disconnect(self.client)


def scene_for_task(task, robot: RobotSpec) -> PlanningScene:
    """The planning scene of a task (a :class:`dyngrasp.motions.Task`): its obstacles
    standing on the floor and its slab; the target and pad are placed per query."""
    from dyngrasp.motions import slab_pose

    scene = PlanningScene(robot, object_kind="primitive")
    for o in task.obstacles:
        m = object_model(o.object, "primitive")
        pose = list(o.pose)
        pose[2] = -m.bottom_z
        scene.add_static(o.object, Pose.from_list(pose))
    if task.slab:
        scene.add_box(*slab_pose(task))
    return scene
