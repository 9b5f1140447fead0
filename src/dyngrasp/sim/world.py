"""The PyBullet conveyor world of one trial: robot, floor, pad, target, obstacles, slab.

Frames: world = robot base frame, z up, the floor at z = 0. Time in seconds of simulated
time, advanced in steps of 1/240 s. The setup follows the original (REFERENCE.md): 150
solver iterations, cone friction, a 0.10 x 0.10 x 0.02 m pad of 0.1 kg moved along the
conveyor path by a fixed constraint every step, the target riding on it by friction.

Departures, each for fidelity: the pad does not touch the floor (its collision with the
floor is filtered out, so floor friction cannot drag it), objects carry their real masses,
and the arm is driven by its joint motors within the published effort limits. For speed,
``target_ride`` "kinematic" carries the target rigidly on the pad while nothing else is
near it (:mod:`dyngrasp.sim.ride`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from dyngrasp.bullet import (
    connect_direct,
    drive_fingers,
    joint_indices,
    link_index,
    pybullet_data,
    quiet_stdout,
)
from dyngrasp.bullet import pybullet as p
from dyngrasp.geometry import Pose, yaw_quat
from dyngrasp.motions import ConveyorMotion, Task, slab_pose
from dyngrasp.objects.models import object_model
from dyngrasp.options import TARGET_RIDES
from dyngrasp.physical import (
    GRAVITY_MPS2,
    PAD_FRICTION,
    PAD_MASS_KG,
    PAD_MAX_FORCE_N,
    PAD_SIZE_M,
    SLAB_SIZE_M,
    SOLVER_ITERATIONS,
)
from dyngrasp.robots import RobotSpec
from dyngrasp.sim.ride import KinematicRide

TIME_STEP = 1.0 / 240.0
#: Physics steps of the pad's path evaluated at once (10 s).
PAD_PATH_BLOCK = 2400
#: The trial's solver stops iterating once its residual is below this, else after its
#: iterations (``solver_iterations``; PyBullet's default, 1e-7, is rarely reached with the pad's
#: constraint and the arm's motors: the step measured 205 against 318 us at 1e-5 on 18
#: trials). The floating-gripper worlds of the grasp database and the motion-aware data
#: keep PyBullet's default.
SOLVER_RESIDUAL_THRESHOLD = 1e-5
#: Samples of the conveyor's path in :meth:`World.pad_top_max_z`.
PAD_TOP_SAMPLES = 40
FINGER_FRICTION = 1.2
#: Position / velocity gains of PyBullet's joint motor PD (dimensionless, see
#: ``setJointMotorControlArray``), with the trajectory's velocity fed forward.
ARM_POSITION_GAIN = 0.2
ARM_VELOCITY_GAIN = 1.0
#: The scene is "exploded" when anything leaves this box (m) or a state is not finite.
SCENE_LIMIT_XY = 3.0
SCENE_LIMIT_Z = (-0.5, 3.0)


@dataclass(frozen=True)
class BodyState:
    """Pose and velocity of a rigid body in the world frame (m, m/s, rad/s)."""

    pose: Pose
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray


class World:
    """One trial's physics. The world never decides anything: it is stepped and commanded."""

    def __init__(
        self,
        task: Task,
        robot: RobotSpec,
        object_kind: str,
        gui: bool = False,
        slab_width_m: float = SLAB_SIZE_M[1],
        target_ride: str = TARGET_RIDES[0],
        solver_iterations: int = SOLVER_ITERATIONS,
        visuals: bool = True,
    ) -> None:
        """``gui``: in PyBullet's window (:func:`dyngrasp.sim.gui.connect_gui`, which
        says clearly where no display exists) instead of headless. ``slab_width_m``: the
        top slab's width across the path (m). ``target_ride``: "contact", the target
        on the pad by friction throughout, or "kinematic", carried rigidly on the pad
        while nothing else is near (:mod:`dyngrasp.sim.ride`; a trial takes its
        ``target_ride`` option, by default "kinematic"). ``solver_iterations``: of
        the constraint solver per step, at most. ``visuals``: load the bodies' visual
        shapes (a window, a video or a recording shows them); without them loading is
        faster and the physics is the same, since PyBullet simulates the collision
        shapes and the inertias the URDFs give."""
        if target_ride not in TARGET_RIDES:
            raise ValueError(f"target_ride {target_ride!r}: choose one of {TARGET_RIDES}")
        self.task = task
        self.slab_width_m = float(slab_width_m)
        self.robot = robot
        self._load_flags = 0 if visuals or gui else p.URDF_IGNORE_VISUAL_SHAPES
        self.motion = ConveyorMotion(task)
        self.t = 0.0
        self.step_count = 0
        #: Wall time (s) spent in PyBullet's step and in moving the pad, summed over steps.
        self.physics_s = 0.0
        self.conveyor_s = 0.0
        self._pad_blocks: dict[int, list[list[float]]] = {}
        if gui:
            from dyngrasp.sim.gui import connect_gui

            self.client = connect_gui()
        else:
            self.client = connect_direct()
        c = self.client
        p.setTimeStep(TIME_STEP, physicsClientId=c)
        p.setGravity(0, 0, -GRAVITY_MPS2, physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=int(solver_iterations),
            solverResidualThreshold=SOLVER_RESIDUAL_THRESHOLD,
            enableConeFriction=1,
            physicsClientId=c,
        )
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        self.floor = p.loadURDF("plane.urdf", flags=self._load_flags, physicsClientId=c)
        self._load_robot()
        self._load_pad()
        self.target_model = object_model(task.object, object_kind)
        self.target = self._load_target()
        self.target_start = self.body_state(self.target).pose
        self.obstacles = [
            self._load_obstacle(o.object, o.pose, object_kind) for o in task.obstacles
        ]
        self.obstacle_start = [self.body_state(b).pose for b in self.obstacles]
        self.slab = self._load_slab() if task.slab else None
        self.ride = (
            KinematicRide(c, self.target, self.pad, ignored=(self.floor,))
            if target_ride == "kinematic"
            else None
        )

    # ------------------------------------------------------------------ building
    def _load_robot(self) -> None:
        c, spec = self.client, self.robot
        with quiet_stdout():
            self.arm = p.loadURDF(
                str(spec.urdf_path),
                [0, 0, 0],
                [0, 0, 0, 1],
                useFixedBase=True,
                flags=self._load_flags,
                physicsClientId=c,
            )
        self.arm_idx = joint_indices(self.arm, spec.arm_joints, c)
        self.finger_idx = joint_indices(self.arm, spec.gripper_joints, c)
        self.tcp_idx = link_index(self.arm, spec.tcp_link, c)
        for j, q in zip(self.arm_idx, spec.home, strict=True):
            p.resetJointState(self.arm, j, float(q), 0.0, physicsClientId=c)
        for j, q in zip(self.finger_idx, spec.gripper_open, strict=True):
            p.resetJointState(self.arm, j, float(q), 0.0, physicsClientId=c)
            p.changeDynamics(self.arm, j, lateralFriction=FINGER_FRICTION, physicsClientId=c)
        self.finger_links = list(self.finger_idx)
        #: The arm motors' effort limits (N m) and PD gains, as PyBullet takes them.
        self._motor_limits = (
            spec.max_effort.tolist(),
            [ARM_POSITION_GAIN] * spec.dof,
            [ARM_VELOCITY_GAIN] * spec.dof,
        )
        self.command_arm(spec.home, np.zeros(spec.dof))
        self.gripper_closed = False
        self.command_gripper(close=False)

    def _load_pad(self) -> None:
        c = self.client
        half = [s / 2 for s in PAD_SIZE_M]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=half, rgbaColor=[0.2, 0.2, 0.2, 1], physicsClientId=c
        )
        start = self.motion.position(0.0)
        self.pad = p.createMultiBody(PAD_MASS_KG, col, vis, start.tolist(), physicsClientId=c)
        p.changeDynamics(self.pad, -1, lateralFriction=PAD_FRICTION, physicsClientId=c)
        p.setCollisionFilterPair(self.pad, self.floor, -1, -1, 0, physicsClientId=c)
        self.pad_constraint = p.createConstraint(
            self.pad,
            -1,
            -1,
            -1,
            p.JOINT_FIXED,
            [0, 0, 0],
            [0, 0, 0],
            start.tolist(),
            physicsClientId=c,
        )
        p.changeConstraint(
            self.pad_constraint, start.tolist(), maxForce=PAD_MAX_FORCE_N, physicsClientId=c
        )

    def _load_target(self) -> int:
        m = self.target_model
        pad_top = self.motion.position(0.0)[2] + PAD_SIZE_M[2] / 2
        pos = self.motion.position(0.0).copy()
        pos[2] = pad_top - m.bottom_z + 1e-3
        q = yaw_quat(self.task.object_yaw_rad)
        with quiet_stdout():
            body = p.loadURDF(
                str(m.urdf_path),
                pos.tolist(),
                q.tolist(),
                flags=self._load_flags,
                physicsClientId=self.client,
            )
        return body

    def _load_obstacle(self, name: str, pose: tuple[float, ...], kind: str) -> int:
        m = object_model(name, kind)
        pose = list(pose)
        # Stand it on the floor whatever z the task gives: the model's bottom decides.
        pose[2] = -m.bottom_z + 1e-3
        c = self.client
        with quiet_stdout():
            body = p.loadURDF(
                str(m.urdf_path), pose[:3], pose[3:], flags=self._load_flags, physicsClientId=c
            )
        # An obstacle rests until something touches it: once at rest it sleeps (the solver
        # skips it) and a contact wakes it.
        p.changeDynamics(
            body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING, physicsClientId=c
        )
        return body

    def _load_slab(self) -> int:
        centre, quat, size = slab_pose(self.task, self.slab_width_m)
        c = self.client
        half = [s / 2 for s in size]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.6, 0.7, 0.8], physicsClientId=c
        )
        return p.createMultiBody(0.0, col, vis, list(centre), list(quat), physicsClientId=c)

    # ------------------------------------------------------------------ commands
    def command_arm(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Joint position targets (rad) with velocity feed-forward (rad/s) for the arm."""
        forces, kp, kd = self._motor_limits
        p.setJointMotorControlArray(
            self.arm,
            self.arm_idx,
            p.POSITION_CONTROL,
            targetPositions=np.asarray(q, float).tolist(),
            targetVelocities=np.asarray(qd, float).tolist(),
            forces=forces,
            positionGains=kp,
            velocityGains=kd,
            physicsClientId=self.client,
        )

    def command_gripper(self, close: bool) -> None:
        """Close (True) or open (False) the fingers under the gripper's force limit."""
        spec = self.robot
        target = spec.gripper_closed if close else spec.gripper_open
        self.gripper_closed = close
        drive_fingers(self.arm, self.finger_idx, target, spec, self.client)

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, moving the pad along the conveyor path."""
        c = self.client
        for _ in range(n):
            t0 = time.perf_counter()
            self.step_count += 1
            self.t = self.step_count * TIME_STEP
            p.changeConstraint(
                self.pad_constraint,
                self._pad_target(self.step_count),
                maxForce=PAD_MAX_FORCE_N,
                physicsClientId=c,
            )
            t1 = time.perf_counter()
            if self.ride is not None:
                self.ride.before_step(self.step_count)
            p.stepSimulation(physicsClientId=c)
            if self.ride is not None:
                self.ride.after_step()
            self.conveyor_s += t1 - t0
            self.physics_s += time.perf_counter() - t1

    def _pad_target(self, step: int) -> list[float]:
        """The pad's position (m) after physics step ``step``: the path evaluated for all
        steps at once, in blocks of ``PAD_PATH_BLOCK`` steps (the same values as one
        evaluation per step)."""
        block, k = divmod(step - 1, PAD_PATH_BLOCK)
        if block not in self._pad_blocks:
            first = block * PAD_PATH_BLOCK + 1
            steps = np.arange(first, first + PAD_PATH_BLOCK)
            self._pad_blocks[block] = self.motion.position(steps * TIME_STEP).tolist()
        return self._pad_blocks[block][k]

    # ------------------------------------------------------------------ state
    def body_state(self, body: int) -> BodyState:
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        lin, ang = p.getBaseVelocity(body, physicsClientId=self.client)
        return BodyState(Pose(tuple(pos), tuple(quat)), np.array(lin), np.array(ang))

    def target_pose(self) -> Pose:
        return self.body_state(self.target).pose

    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Arm joint positions (rad) and velocities (rad/s)."""
        states = p.getJointStates(self.arm, self.arm_idx, physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def gripper_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Finger joint positions (m) and velocities (m/s)."""
        states = p.getJointStates(self.arm, self.finger_idx, physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def tcp_pose(self) -> Pose:
        s = p.getLinkState(
            self.arm, self.tcp_idx, computeForwardKinematics=True, physicsClientId=self.client
        )
        return Pose(tuple(s[4]), tuple(s[5]))

    def tcp_velocity(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The TCP's linear (m/s) and angular (rad/s) velocity, world frame."""
        s = p.getLinkState(
            self.arm,
            self.tcp_idx,
            computeLinkVelocity=True,
            computeForwardKinematics=True,
            physicsClientId=self.client,
        )
        return s[6], s[7]

    def bodies_touching(self, body: int) -> set[int]:
        """The bodies in contact with ``body`` (distance <= 0)."""
        pts = p.getContactPoints(body, physicsClientId=self.client)
        return {q[2] for q in pts if q[8] <= 0.0}

    def pad_top_max_z(self, t0: float, t1: float) -> float:
        """The highest (m) the pad's top face reaches between times ``t0`` and ``t1`` (s)
        on the conveyor's path."""
        times = np.linspace(t0, max(t0, t1), PAD_TOP_SAMPLES)
        return float(np.max(self.motion.position(times)[:, 2]) + PAD_SIZE_M[2] / 2)

    def pad_top_z(self) -> float:
        pos, _ = p.getBasePositionAndOrientation(self.pad, physicsClientId=self.client)
        return float(pos[2] + PAD_SIZE_M[2] / 2)

    def lowest_point_z(self, body: int) -> float:
        return float(p.getAABB(body, -1, physicsClientId=self.client)[0][2])

    def fingers_touching(self, body: int) -> tuple[bool, ...]:
        """For each finger link: is it in contact with ``body``?"""
        return tuple(
            len(p.getContactPoints(self.arm, body, j, -1, physicsClientId=self.client)) > 0
            for j in self.finger_links
        )

    def robot_touching(self, body: int) -> bool:
        """Does any robot link touch ``body``? Contact points count when the bodies meet
        or interpenetrate (distance <= 0); PyBullet also reports points a few mm apart,
        which are near misses, not contacts."""
        pts = p.getContactPoints(self.arm, body, physicsClientId=self.client)
        return any(q[8] <= 0.0 for q in pts)

    def links_touching(self, body: int) -> list[str]:
        """The names of the robot links touching ``body`` (distance <= 0), sorted."""
        pts = p.getContactPoints(self.arm, body, physicsClientId=self.client)
        links = {q[3] for q in pts if q[8] <= 0.0}
        return sorted(self.link_name(j) for j in links)

    def link_name(self, link: int) -> str:
        """The URDF name of the robot's link index ``link`` (-1: the base)."""
        if link < 0:
            return p.getBodyInfo(self.arm, physicsClientId=self.client)[0].decode()
        return p.getJointInfo(self.arm, link, physicsClientId=self.client)[12].decode()

    def position(self, body: int) -> tuple[float, float, float]:
        """The body's base position (m, world)."""
        return p.getBasePositionAndOrientation(body, physicsClientId=self.client)[0]

    def tilt(self, body: int, reference: Pose) -> float:
        """Angle (rad) between the body's current z axis and its z axis in ``reference``."""
        quat = p.getBasePositionAndOrientation(body, physicsClientId=self.client)[1]
        now, ref = _z_axis(quat), _z_axis(reference.quat)
        dot = now[0] * ref[0] + now[1] * ref[1] + now[2] * ref[2]
        return math.acos(min(1.0, max(-1.0, dot)))

    def exploded(self) -> bool:
        """True when a state is not finite or a body left the scene (a physics blow-up)."""
        c = self.client
        for b in [self.target, self.pad, *self.obstacles]:
            pos, quat = p.getBasePositionAndOrientation(b, physicsClientId=c)
            if not all(math.isfinite(v) for v in (*pos, *quat)):
                return True
            if max(abs(pos[0]), abs(pos[1])) > SCENE_LIMIT_XY or not (
                SCENE_LIMIT_Z[0] < pos[2] < SCENE_LIMIT_Z[1]
            ):
                return True
        states = p.getJointStates(self.arm, self.arm_idx, physicsClientId=c)
        return not all(math.isfinite(s[0]) and math.isfinite(s[1]) for s in states)

    def close(self) -> None:
        if self.client is not None:
            p.disconnect(self.client)
            self.client = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _z_axis(quat) -> tuple[float, float, float]:
    """The z axis (world) of the rotation of the xyzw quaternion ``quat`` (normalised)."""
    x, y, z, w = quat
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return (2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y))
