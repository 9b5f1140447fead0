"""The planning scene: collision checking of arm configurations in its own PyBullet client.

This is the planner's model of the world, not the physics simulation: it holds the robot,
the floor, the pad and the target at their *estimated or predicted* poses, the obstacles
and the slab, all static. A configuration is in collision when any robot link penetrates
another body deeper than ``margin_m``, comes within ``STATIC_CLEARANCE_M`` (less
``margin_m``) of an obstacle or the slab, or two non-adjacent robot links touch (pairs that
touch at the home configuration, such as a link and its mounting, are allowed, as MoveIt's
default allowed-collision matrix does).

Checking one configuration exactly costs one ``resetJointStatesMultiDof`` plus one
``performCollisionDetection``, about 30 us here. Obstacles and the slab enter the scene
grown by the clearance (each primitive part of a registry object, or the slab box, is
enlarged by ``STATIC_CLEARANCE_M`` on every side), so keeping the clearance is one
contact query rather than a distance query per obstacle (which doubled the cost of a
check with three obstacles).

Before the exact check, a compiled sphere filter (:mod:`dyngrasp.planning.spheres`,
about 2 us per configuration) tests spheres covering the robot and spheres inside it
against the same primitives: covering spheres that clear everything prove a
configuration free, an inner sphere that penetrates something proves it in collision,
and only the configurations it cannot decide get the exact check. The answers are the
exact check's (tests compare them on thousands of configurations); measured in cluttered
scenes, the filter decides 94-97 % of the free configurations and 79-95 % of the
colliding ones. Edges are checked at ``EDGE_STEP_RAD``.

In a task's scene (:func:`scene_for_task`) the target is planned against as its stand-in
(boxes and cylinders containing it). Its own shape, the model its grasps were sampled
against, is loaded beside the scene for one question only: how deep the open hand at a
grasp reaches into it (:meth:`PlanningScene.clear_of_target_shape`).
"""

from __future__ import annotations

import gc
import weakref
from collections.abc import Sequence
from dataclasses import fields

import numpy as np

from dyngrasp.bullet import connect_direct, joint_indices, quiet_stdout
from dyngrasp.bullet import pybullet as p
from dyngrasp.geometry import Pose, pose_rows, quat_to_matrix
from dyngrasp.objects.models import object_model
from dyngrasp.objects.registry import get_object
from dyngrasp.physical import PAD_SIZE_M
from dyngrasp.planning import compiled
from dyngrasp.planning.collision import EDGE_STEP_RAD, CollisionChecker
from dyngrasp.planning.spheres import (
    SphereFilter,
    WorldPrimitives,
    coaxial_joints,
    height_invariant,
    kernel_args_without_spheres,
    rigid_body_index,
    robot_shapes,
)
from dyngrasp.robots import RobotSpec
from dyngrasp.robots.kinematics import chain, link_frames

#: Clearance (m) the robot keeps from obstacles and the slab: the arm tracks its
#: trajectory within a few millimetres, and a graze of a fixed obstacle fails a trial.
STATIC_CLEARANCE_M = 0.005
#: Where a body out of the scene waits (m, world).
_AWAY = (0.0, 0.0, -10.0)
#: World groups of the sphere filter.
_PAD, _TARGET, _STATIC, _ROBOT_BASE = 0, 1, 2, 10


_HEAP_SETTLED = False


def _settle_heap() -> None:
    """Once per process, after the first scene compiled its kernels: collect, then move
    every object alive into the collector's permanent generation (``gc.freeze``). numba,
    LLVM and PyBullet leave hundreds of thousands of long-lived objects, and a full
    collection walking them took 13-140 ms (measured), landing inside random plans;
    objects created later are collected as usual."""
    global _HEAP_SETTLED
    if not _HEAP_SETTLED:
        gc.collect()
        gc.freeze()
        _HEAP_SETTLED = True


class PlanningScene(CollisionChecker):
    """Collision checker for one robot. ``object_kind`` is the model the target and the
    obstacles are planned against; ``target_shape`` the model kind of the target's own
    shape (:meth:`clear_of_target_shape`: the world's model, which its grasps were sampled
    against). ``margin_m`` (m) is the penetration tolerated; ``spheres=False`` checks every
    configuration exactly (no sphere filter)."""

    def __init__(
        self,
        robot: RobotSpec,
        object_kind: str = "primitive",
        margin_m: float = 0.0,
        spheres: bool = True,
        target_shape: str = "mesh",
    ):
        self.robot = robot
        self.object_kind = object_kind
        self.target_shape = target_shape
        self._shape: int | None = None
        self._shape_of: tuple[str, str] | None = None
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
        half = [s / 2 for s in PAD_SIZE_M]
        pad = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        self.pad = p.createMultiBody(0, pad, basePosition=list(_AWAY), physicsClientId=c)
        self.target: int | None = None
        self._target_name: str | None = None
        self.checks = 0
        self.statics: list[int] = []
        self._grown: set[int] = set()
        self.static_clearance_m = STATIC_CLEARANCE_M
        self._allowed: set[tuple[int, int, int]] = set()
        self._learn_allowed_pairs()
        self._world = WorldPrimitives()
        self._world.add_box(np.full(3, -10.0), np.eye(3), 0.5 * np.array(PAD_SIZE_M), 0.0, _PAD)
        self.spheres: SphereFilter | None = self._sphere_filter() if spheres else None
        self._exact_key = compiled.register_exact(self)
        self._work = compiled.work_arrays(self.kernel_args(False)[1], robot.dof)
        self._warm_kernels()

    def _warm_kernels(self) -> None:
        """Compile (or load from numba's cache) the edge check and the search, and run
        their calls back into the exact check once, now rather than inside the first
        timed plan (each costs tens of ms the first time in a process)."""
        home = np.ascontiguousarray(self.robot.home, dtype=float)
        near = home + 1e-6
        exact = (False, *self.kernel_args(False)[1:])
        self.edge_all_free(home, near)
        compiled.edge_free(home, near, 1.0, 1, *exact, self._work)
        compiled.rrt_connect(
            home[None], near[None], home[None][:0], home, near, 1.0, 1.0, 1, 1, np.inf,
            np.random.default_rng(0), *exact,
        )  # fmt: skip
        _settle_heap()

    def _sphere_filter(self) -> SphereFilter:
        """The sphere filter of this robot and scene (:mod:`dyngrasp.planning.spheres`).

        It tests exactly the pairs the exact check tests, minus pairs that cannot change:
        links of one rigid body; a link whose height never changes against the floor; a
        cylinder coaxial with the one joint between two bodies (turning the joint turns
        it into itself). Such pairs stay as they are at home, where the exact check found
        them apart or allowed them. The base's own shapes (the rigid body before the first
        moving joint) join the world as exact primitives, tested against the spheres of
        the links the exact check pairs them with."""
        c = self.client
        index = {p.getBodyInfo(self.arm, physicsClientId=c)[0].decode(): -1}
        parent = {}
        for j in range(p.getNumJoints(self.arm, physicsClientId=c)):
            info = p.getJointInfo(self.arm, j, physicsClientId=c)
            index[info[12].decode()] = j
            parent[j] = info[16]

        def checked(x: int, y: int) -> bool:
            return (
                x != y
                and parent.get(x) != y
                and parent.get(y) != x
                and (self.arm, x, y) not in self._allowed
            )

        shapes = robot_shapes(self.robot)
        body_of = rigid_body_index(self.robot)
        moving = [sh for sh in shapes if body_of[sh.chain_index] > 0]
        shape_link = np.array([index[sh.link] for sh in moving])
        frames = link_frames(self.robot, self.robot.home)
        group_shapes = {}
        for k, sh in enumerate(x for x in shapes if body_of[x.chain_index] == 0):
            group = _ROBOT_BASE + k
            t = frames[sh.chain_index] @ sh.transform
            if sh.kind == "box":
                self._world.add_box(t[:3, 3], t[:3, :3], 0.5 * sh.size, 0.0, group)
            else:
                self._world.add_cylinder(
                    t[:3, 3], t[:3, 2], sh.size[0], 0.5 * sh.size[1], 0.0, group
                )
            group_shapes[group] = np.array([checked(index[sh.link], i) for i in shape_link])
        anchor = np.array([sh.chain_index for sh in moving])
        floor = ~height_invariant(self.robot)[anchor] & np.array(
            [(self.floor, i, -1) not in self._allowed for i in shape_link], bool
        )
        coaxial = coaxial_joints(self.robot, moving)
        body = body_of[anchor]
        # The chain joint that starts each rigid body.
        starts = np.flatnonzero(chain(self.robot).index >= 0)
        pairs = []
        for a, b in zip(*np.triu_indices(len(moving), 1), strict=True):
            ba, bb = body[a], body[b]
            if ba == bb or not checked(shape_link[a], shape_link[b]):
                continue
            if abs(ba - bb) == 1:
                joint = starts[max(ba, bb) - 1]
                if joint in coaxial[a] or joint in coaxial[b]:
                    continue
            pairs.append((a, b))
        return SphereFilter(self.robot, moving, floor, pairs, self._world, group_shapes, _TARGET)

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
            self.target = self._load(name, pose or Pose(_AWAY))
            self._target_name = name
        if pose is None:
            pose = Pose(_AWAY)
        self._place_target_body(pose)
        boxes, cyls = self._primitive_rows(
            name, np.array([pose.position], float), np.array([pose.quat], float), 0.0
        )
        self._world.replace_group(_TARGET, boxes[0], cyls[0])

    def _place_target_body(self, pose: Pose) -> None:
        p.resetBasePositionAndOrientation(
            self.target, list(pose.position), list(pose.quat), physicsClientId=self.client
        )

    def clear_of_target_shape(self, q: np.ndarray, margin_m: float) -> bool:
        """Does configuration ``q`` (dof,) penetrate the target's own shape (its model of
        kind :attr:`target_shape`, at the target's present pose) by at most ``margin_m``
        (m)? Only the target counts: one closest-points query between the arm and that
        model, which waits away from the scene between queries. True with no target."""
        if self.target is None:
            return True
        c = self.client
        self.load_target_shape(self._target_name)
        pos, quat = p.getBasePositionAndOrientation(self.target, physicsClientId=c)
        p.resetBasePositionAndOrientation(self._shape, pos, quat, physicsClientId=c)
        try:
            self._set_q(np.asarray(q, float))
            near = p.getClosestPoints(self.arm, self._shape, -float(margin_m), physicsClientId=c)
        finally:
            p.resetBasePositionAndOrientation(
                self._shape, list(_AWAY), [0, 0, 0, 1], physicsClientId=c
            )
        self.checks += 1
        return len(near) == 0

    def load_target_shape(self, name: str) -> None:
        """Load the own shape of target ``name`` (model kind :attr:`target_shape`) away
        from the scene, unless it is loaded: done before a trial's first cycle, since a
        mesh of convex hulls takes tens of ms to load. It stays across :meth:`clear`."""
        key = (name, self.target_shape)
        if self._shape_of == key:
            return
        if self._shape is not None:
            p.removeBody(self._shape, physicsClientId=self.client)
        m = object_model(name, self.target_shape)
        with quiet_stdout():
            self._shape = p.loadURDF(
                str(m.urdf_path), list(_AWAY), useFixedBase=True, physicsClientId=self.client
            )
        self._shape_of = key

    def _primitive_rows(self, name: str, position: np.ndarray, quat: np.ndarray, grow: float):
        """The object's primitive parts (a mesh object: its bounding box) at each of N
        poses (``position`` (N, 3) m, ``quat`` (N, 4) xyzw), grown by ``grow`` (m) on every
        side as the exact check's bodies are: packed rows (boxes (N, k, 16), cylinders
        (N, m, 9)) of the sphere filter's world."""
        rot = quat_to_matrix(quat)
        n = len(position)

        def placed(offset) -> np.ndarray:
            return position + (rot * np.asarray(offset, float)[None, None, :]).sum(axis=-1)

        def box(centre, half) -> np.ndarray:
            half = np.broadcast_to(half, (n, 3))
            return np.concatenate([centre, rot.reshape(n, 9), half, np.zeros((n, 1))], axis=1)

        boxes, cyls = [], []
        if self.object_kind != "primitive":
            m = object_model(name, self.object_kind)
            lo, hi = np.array(m.lower), np.array(m.upper)
            boxes.append(box(placed(0.5 * (lo + hi)), 0.5 * (hi - lo) + grow))
        else:
            for part in get_object(name).parts:
                centre = placed(part.offset)
                if part.kind == "box":
                    boxes.append(box(centre, 0.5 * np.asarray(part.size) + grow))
                else:
                    radius, height = part.size
                    sizes = np.tile([radius + grow, 0.5 * height + grow, 0.0], (n, 1))
                    cyls.append(np.concatenate([centre, rot[:, :, 2], sizes], axis=1))
        boxes = np.stack(boxes, axis=1) if boxes else np.zeros((n, 0, 16))
        cyls = np.stack(cyls, axis=1) if cyls else np.zeros((n, 0, 9))
        return boxes, cyls

    def free_moving(
        self,
        q: np.ndarray,
        name: str,
        poses: Sequence[Pose] | np.ndarray,
        pads: np.ndarray,
        ignore_target: bool = False,
        clearance_m: float = 0.0,
    ) -> np.ndarray:
        """Collision-free flags (N,) of configurations ``q`` (N, dof), configuration k
        with the target ``name`` at ``poses[k]`` and the pad centre at ``pads[k]`` (m):
        the sphere filter's verdicts per configuration (in one compiled loop), the exact
        check where it cannot decide. ``clearance_m`` (m): closer than this to the target
        counts as colliding (the filter proves a configuration free only with its spheres
        that far from the target's primitives). The target and pad are left at the last
        pose."""
        q = np.atleast_2d(np.asarray(q, float))
        pads = np.asarray(pads, float).reshape(-1, 3)
        if self.target is None or self._target_name != name or self.spheres is None:
            return super().free_moving(q, name, poses, pads, ignore_target, clearance_m)
        clearance_m = 0.0 if ignore_target else clearance_m
        rows = pose_rows(poses)
        boxes, cyls = self._primitive_rows(name, rows[:, :3], rows[:, 3:], 0.0)
        boxes[..., 15] = clearance_m
        cyls[..., 8] = clearance_m
        saved, self.target_clearance = self.target_clearance, clearance_m
        try:
            if len(q):
                self._world.replace_group(_TARGET, boxes[0], cyls[0])
            st = self.spheres.status_moving(
                q, ignore_target, self.margin, _TARGET, boxes, cyls, _PAD, pads
            )
            out = st > 0
            for k in np.flatnonzero(st == 0):
                self._place_target_body(Pose.from_list(rows[k]))
                self._place_pad_body(pads[k])
                out[k] = self._exact_free(q[k], ignore_target)
        finally:
            self.target_clearance = saved
        self.checks += len(q)
        if len(q):
            self._place_target_body(Pose.from_list(rows[-1]))
            self._place_pad_body(pads[-1])
            boxes[-1][..., 15] = 0.0
            cyls[-1][..., 8] = 0.0
            self._world.replace_group(_TARGET, boxes[-1], cyls[-1])
        return out

    def set_pad(self, position: np.ndarray | None) -> None:
        """Place the pad centre at ``position`` (m); None removes it."""
        pos = list(_AWAY) if position is None else list(map(float, position))
        self._place_pad_body(pos)
        self._world.move_box(_PAD, np.array(pos))

    def _place_pad_body(self, position) -> None:
        pos = list(map(float, position))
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
        boxes, cyls = self._primitive_rows(
            name,
            np.array([pose.position], float),
            np.array([pose.quat], float),
            self.static_clearance_m,
        )
        self._world.add_rows(_STATIC, boxes[0], cyls[0])

    def add_box(self, centre, quat, size) -> None:
        """A fixed box (the slab): centre (m), quaternion xyzw, full size (m)."""
        pose = Pose(tuple(map(float, centre)), tuple(map(float, quat)))
        self.statics.append(self._grown_body(pose, [("box", tuple(size), (0.0, 0.0, 0.0))]))
        rot = quat_to_matrix(np.asarray(quat, float))
        half = 0.5 * np.asarray(size, float) + self.static_clearance_m
        self._world.add_box(np.asarray(centre, float), rot, half, 0.0, _STATIC)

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
        if self.target_clearance > 0 and not ignore_target and self.target is not None:
            near = p.getClosestPoints(
                self.arm, self.target, self.target_clearance, physicsClientId=self.client
            )
            if any(x[3] >= 0 for x in near):  # the moving links; the base is fixed
                return True
        return any(
            p.getClosestPoints(self.arm, body, self.static_clearance_m, physicsClientId=self.client)
            for body in self.statics
            if body not in self._grown
        )

    def links_not_moved_by(self, joint: int) -> set[int]:
        """PyBullet link indices of the arm that arm joint ``joint`` (0-based, in
        ``robot.arm_joints`` order) does not move; -1 is the base."""
        c = self.client
        n = p.getNumJoints(self.arm, physicsClientId=c)
        parent = {j: p.getJointInfo(self.arm, j, physicsClientId=c)[16] for j in range(n)}
        moving = self.arm_idx[joint]

        def moved(j: int) -> bool:
            while j != -1:
                if j == moving:
                    return True
                j = parent[j]
            return False

        return {-1} | {j for j in range(n) if not moved(j)}

    def last_collision_among(self, links: set[int]) -> bool:
        """After an exact check found a collision: does one of its disallowed contacts
        involve only the arm's ``links`` (an arm link of ``links`` against another body,
        or two arm links both in ``links``)?"""
        for cp in p.getContactPoints(bodyA=self.arm, physicsClientId=self.client):
            if cp[8] >= -self.margin or (cp[2], cp[3], cp[4]) in self._allowed:
                continue
            if cp[3] in links and (cp[2] != self.arm or cp[4] in links):
                return True
        return False

    def _exact_free(self, q: np.ndarray, ignore_target: bool) -> bool:
        self._set_q(q)
        return not self._colliding(ignore_target)

    def status(self, q: np.ndarray, ignore_target: bool = False) -> np.ndarray:
        """Per configuration of ``q`` (N, dof): 1 the sphere filter proves it free, -1 in
        collision, 0 neither (all 0 without the filter)."""
        if self.spheres is None:
            return super().status(q, ignore_target)
        return self.spheres.status(q, ignore_target, self.margin)

    def kernel_args(self, ignore_target: bool) -> tuple:
        """The collision arguments of the compiled edge check and search
        (:mod:`dyngrasp.planning.compiled`): (spheres on, robot arrays, world arrays, slack,
        exact-check key, ignore_target)."""
        if self.spheres is None:
            return (False, *kernel_args_without_spheres(), self._exact_key, ignore_target)
        args = self.spheres.kernel_args(ignore_target, self.margin)
        return (True, *args, self._exact_key, ignore_target)

    def edge_all_free(
        self,
        a: np.ndarray,
        b: np.ndarray,
        step_rad: float = EDGE_STEP_RAD,
        refine: int = 1,
        ignore_target: bool = False,
    ) -> tuple[bool, int]:
        """(are all configurations of :func:`~dyngrasp.planning.collision.edge_fractions`
        free, how many were checked), ``a`` itself not checked: in bisection order,
        stopping at the first in collision; the sphere filter's verdicts stand, the rest
        get the exact check (compiled: :func:`dyngrasp.planning.compiled.edge_free`)."""
        a = np.ascontiguousarray(a, dtype=float)
        b = np.ascontiguousarray(b, dtype=float)
        args = self.kernel_args(ignore_target)
        ok, checked = compiled.edge_free(a, b, float(step_rad), int(refine), *args, self._work)
        self.checks += checked
        return bool(ok), int(checked)

    def clear(self) -> None:
        """Back to the scene as built: no obstacle, slab or target, the pad away, no
        check counted (the target's shape stays loaded, away from the scene)."""
        for body in self.statics:
            p.removeBody(body, physicsClientId=self.client)
            self._grown.discard(body)
        self.statics = []
        self._world.remove(_STATIC)
        if self.target is not None:
            p.removeBody(self.target, physicsClientId=self.client)
        self.target, self._target_name = None, None
        self._world.remove(_TARGET)
        self.set_pad(None)
        self.checks = 0

    def close(self) -> None:
        compiled.unregister_exact(self._exact_key)
        p.disconnect(self.client)


#: Cleared scenes (:meth:`PlanningScene.clear`), one per robot model
#: (:func:`_scene_key`), for this process's next trial (:func:`scene_for_task`,
#: :func:`release_scene`): building one connects a PyBullet client, loads the arm and
#: learns its allowed contacts and sphere filter, about 30 ms, against 1 ms to reuse.
_CLEARED: dict[tuple, PlanningScene] = {}
#: Robot models whose cleared scene is kept at once; the least recently released goes.
MAX_CLEARED_SCENES = 4


#: :func:`_scene_key`'s spec part, per spec object (a frozen spec's fields do not change).
_SPEC_KEYS: weakref.WeakKeyDictionary[RobotSpec, tuple] = weakref.WeakKeyDictionary()


def _scene_key(robot: RobotSpec) -> tuple:
    """The robot model a scene was built from: every field of its spec (arrays by their
    bytes) and its URDF file as it is now (size, modification time), so an edited or
    another model is built afresh."""
    parts = _SPEC_KEYS.get(robot)
    if parts is None:
        values: list[object] = []
        for f in fields(robot):
            v = getattr(robot, f.name)
            if isinstance(v, np.ndarray):
                v = v.tobytes()
            elif isinstance(v, tuple) and any(isinstance(x, np.ndarray) for x in v):
                v = b"".join(np.asarray(x, float).tobytes() for x in v)
            values.append(v if isinstance(v, bytes) else repr(v))
        parts = _SPEC_KEYS[robot] = tuple(values)
    stat = robot.urdf_path.stat()
    return (*parts, stat.st_size, stat.st_mtime_ns)


def scene_for_task(
    task, robot: RobotSpec, slab_width_m: float | None = None, target_shape: str = "mesh"
) -> PlanningScene:
    """The planning scene of a task (a :class:`dyngrasp.motions.Task`): its obstacles
    standing on the floor and its slab (``slab_width_m`` across, m; None: the default of
    :func:`~dyngrasp.motions.slab_pose`), planned against as their stand-ins; the target
    and pad are placed per query, the target's own shape of model kind ``target_shape``
    (the world's). A scene given back with :func:`release_scene` is reused (cleared)
    rather than built."""
    from dyngrasp.motions import slab_pose

    scene = _CLEARED.pop(_scene_key(robot), None) or PlanningScene(robot, object_kind="primitive")
    scene.target_shape = target_shape
    scene.load_target_shape(task.object)
    for o in task.obstacles:
        m = object_model(o.object, "primitive")
        pose = list(o.pose)
        pose[2] = -m.bottom_z
        scene.add_static(o.object, Pose.from_list(pose))
    if task.slab:
        scene.add_box(*(slab_pose(task) if slab_width_m is None else slab_pose(task, slab_width_m)))
    return scene


def release_scene(scene: PlanningScene) -> None:
    """Give back a scene of :func:`scene_for_task` that nothing uses any more: cleared,
    it serves this process's next task of the same robot."""
    key = _scene_key(scene.robot)
    kept = _CLEARED.pop(key, None)
    if kept is not None:
        kept.close()
    scene.clear()
    _CLEARED[key] = scene
    while len(_CLEARED) > MAX_CLEARED_SCENES:
        _CLEARED.pop(next(iter(_CLEARED))).close()
