"""The planning scene: collision checking of arm configurations in its own PyBullet client.

This is the planner's model of the world, not the physics simulation: it holds the robot,
the floor, the pad and the target at their *estimated or predicted* poses, the obstacles
and the slab, all static. A configuration is in collision when any robot link penetrates
another body deeper than ``margin_m``, comes within ``STATIC_CLEARANCE_M`` (less
``margin_m``) of an obstacle or the slab, or two non-adjacent robot links touch (pairs that
touch at the home configuration, such as a link and its mounting, are allowed, as MoveIt's
default allowed-collision matrix does).

Checking one configuration costs one ``resetJointStatesMultiDof`` plus one
``performCollisionDetection``, about 30 us here. Obstacles and the slab enter the scene
grown by the clearance (each primitive part of a registry object, or the slab box, is
enlarged by ``STATIC_CLEARANCE_M`` on every side), so keeping the clearance is one
contact query rather than a distance query per obstacle (which doubled the cost of a
check with three obstacles). Edges are checked at ``EDGE_STEP_RAD``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dyngrasp.bullet import connect_direct, joint_indices, quiet_stdout
from dyngrasp.bullet import pybullet as p
from dyngrasp.geometry import Pose
from dyngrasp.objects.models import object_model
from dyngrasp.objects.registry import get_object
from dyngrasp.robots import RobotSpec

#: Largest joint-space step (rad, max over joints) between checked configurations on an edge.
EDGE_STEP_RAD = 0.05
#: Clearance (m) the robot keeps from obstacles and the slab: the arm tracks its
#: trajectory within a few millimetres, and a graze of a fixed obstacle fails a trial.
STATIC_CLEARANCE_M = 0.005
PAD_SIZE = (0.10, 0.10, 0.02)


def edge_configurations(
    a: np.ndarray, b: np.ndarray, step_rad: float = EDGE_STEP_RAD, refine: int = 1
) -> np.ndarray:
    """The configurations (n, dof) checked on the edge a -> b at most ``step_rad`` (rad,
    max over joints) apart, endpoint ``a`` excluded and ``b`` included, in bisection
    order (``b``, the midpoint, the quarter points, ...) so a collision is found early.

    With ``refine`` > 1 the grid is ``refine`` times finer and only the configurations
    that the ``refine = 1`` grid lacks are returned (those it holds were checked)."""
    n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step_rad)))
    m = n * refine
    order = _bisection_order(m)
    if refine > 1:
        order = order[np.mod(order, refine) != 0]
    s = order / m
    return a + s[:, None] * (b - a)


_ORDER_CACHE: dict[int, np.ndarray] = {}


def _bisection_order(n: int) -> np.ndarray:
    """The indices 1..n in coarse-to-fine order: n first (the far endpoint), then the
    midpoints of ever finer halvings of [0, n]."""
    got = _ORDER_CACHE.get(n)
    if got is not None:
        return got
    order = [n]
    seen = {0, n}
    queue = [(0, n)]
    while queue:
        nxt = []
        for lo, hi in queue:
            if hi - lo < 2:
                continue
            mid = (lo + hi) // 2
            if mid not in seen:
                seen.add(mid)
                order.append(mid)
            nxt.append((lo, mid))
            nxt.append((mid, hi))
        queue = nxt
    out = np.array(order, float)
    if len(_ORDER_CACHE) < 4096:
        _ORDER_CACHE[n] = out
    return out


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
        self._grown: set[int] = set()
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

    def _grown_body(self, pose: Pose, parts: list[tuple[str, tuple, tuple]]) -> int:
        """A fixed body of primitive ``parts`` (kind, size, offset in the body frame; box
        full extents or cylinder (radius, height), m) each grown by the static clearance,
        a superset of every point within the clearance of the part: touching it is
        coming closer than the clearance, so one contact query replaces a distance query."""
        c, g = self.client, self.static_clearance_m
        kinds, half, radius, length = [], [], [], []
        for kind, size, _ in parts:
            if kind == "box":
                kinds.append(p.GEOM_BOX)
                half.append([0.5 * v + g for v in size])
                radius.append(0.0)
                length.append(0.0)
            else:
                kinds.append(p.GEOM_CYLINDER)
                half.append([0.0, 0.0, 0.0])
                radius.append(size[0] + g)
                length.append(size[1] + 2.0 * g)
        shape = p.createCollisionShapeArray(
            kinds,
            radii=radius,
            halfExtents=half,
            lengths=length,
            collisionFramePositions=[list(map(float, o)) for _, _, o in parts],
            physicsClientId=c,
        )
        body = p.createMultiBody(
            0,
            shape,
            basePosition=list(map(float, pose.position)),
            baseOrientation=list(map(float, pose.quat)),
            physicsClientId=c,
        )
        self._grown.add(body)
        return body

    def add_static(self, name: str, pose: Pose) -> None:
        """An obstacle from the registry, fixed at ``pose``."""
        if self.object_kind == "primitive":
            parts = [(q.kind, q.size, q.offset) for q in get_object(name).parts]
            self.statics.append(self._grown_body(pose, parts))
        else:
            self.statics.append(self._load(name, pose))

    def add_box(self, centre, quat, size) -> None:
        """A fixed box (the slab): centre (m), quaternion xyzw, full size (m)."""
        pose = Pose(tuple(map(float, centre)), tuple(map(float, quat)))
        self.statics.append(self._grown_body(pose, [("box", tuple(size), (0.0, 0.0, 0.0))]))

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
            if body not in self._grown
        )

    def _exact_free(self, q: np.ndarray, ignore_target: bool) -> bool:
        self._set_q(q)
        return not self._colliding(ignore_target)

    def free(self, q: np.ndarray, ignore_target: bool = False) -> np.ndarray:
        """Collision-free flags (N,) for configurations ``q`` (N, dof) or (dof,)."""
        q = np.atleast_2d(q)
        out = np.array([self._exact_free(qi, ignore_target) for qi in q], bool)
        self.checks += len(q)
        return out

    def all_free(self, q: np.ndarray, ignore_target: bool = False) -> tuple[bool, int]:
        """(are all configurations ``q`` (N, dof) free, how many were checked): checked in
        the given order, stopping at the first in collision."""
        q = np.atleast_2d(q)
        for i, qi in enumerate(q):
            if not self._exact_free(qi, ignore_target):
                self.checks += i + 1
                return False, i + 1
        self.checks += len(q)
        return True, len(q)

    def edge_free(self, a: np.ndarray, b: np.ndarray, ignore_target: bool = False) -> bool:
        """Is the straight joint-space segment a -> b collision-free at ``EDGE_STEP_RAD``?"""
        return self.all_free(np.vstack([a, edge_configurations(a, b)]), ignore_target)[0]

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
