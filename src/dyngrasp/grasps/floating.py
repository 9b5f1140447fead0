"""A floating gripper in PyBullet: the robot's hand without the arm, for grasp trials.

The hand is the robot URDF's subtree below the link that carries the finger joints (the
palm), written as its own URDF (cached), so its geometry, masses, finger joint limits,
finger friction (``FINGER_FRICTION``), squeeze force (``RobotSpec.gripper_force_n``) and
finger speed (``RobotSpec.finger_speed_mps``) are those of the world's robot. A fixed
constraint to the world carries the palm along a commanded path (an ideal arm); its force
limit ``HAND_MAX_FORCE_N`` is far above the weight and inertia of hand and object.

The scene is the world's (:mod:`dyngrasp.sim.world`) standing still: ``plane.urdf``
floor, the 0.10 x 0.10 x 0.02 m pad on it (static here; ``PAD_FRICTION``), the object
(its simulation model, real mass) resting on the pad's top face, 1/240 s steps, 150
solver iterations, cone friction, gravity 9.8 m/s^2.

One trial (:meth:`FloatingGripper.trial`), all in the world frame (z up, the pad centre
at the origin of the floor):

1. the object is put at its nominal rest pose (origin above the pad centre, no rotation)
   moved by the noise ``(dx, dy)`` (m) and turned by ``dyaw`` (rad) about the vertical;
2. the open hand starts at the grasp's pre-grasp *for the nominal pose* (the hand does
   not know the noise) and moves along its approach axis to the grasp at
   ``APPROACH_SPEED_MPS``;
3. the fingers close under the force limit at the finger speed, until both touch the
   object and stop (or the time for a full close has passed);
4. the hand lifts ``LIFT_M`` in ``LIFT_S`` (a cosine speed profile);
5. it shakes: one horizontal circle of radius ``SHAKE_AMPLITUDE_M`` at ``SHAKE_HZ`` in
   ``SHAKE_S`` (the radius eased in and out over ``SHAKE_EASE_S`` so the motion starts
   and ends at rest). The peak acceleration, r (2 pi f)^2 = 7.9 m/s^2, turns through
   every lateral direction; it equals that of a +-0.05 m shake at 2 Hz, in a quarter of
   the time (the physics at 150 solver iterations costs 0.1-0.5 ms a step here, and
   every kept grasp needs at least 50 trials plus 20 for validation);
6. after ``HOLD_S`` at rest the trial succeeds when the object's lowest point is at least
   ``dyngrasp.sim.judge.LIFT_MIN_M`` above the pad's top face and both fingers touch it.

A trial stops early once it has failed (a finger not touching after the close, the object
not lifted after the lift, the object dropped during the shake).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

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
from dyngrasp.geometry import (
    invert_transform,
    make_transform,
    matrix_to_quat,
    quat_to_matrix,
    rotation_z,
)
from dyngrasp.objects.models import ObjectModel, object_model
from dyngrasp.physical import GRAVITY_MPS2, PAD_FRICTION, PAD_SIZE_M, SOLVER_ITERATIONS
from dyngrasp.robots import RobotSpec
from dyngrasp.robots.urdf import cached_urdf
from dyngrasp.sim.judge import LIFT_MIN_M
from dyngrasp.sim.world import FINGER_FRICTION, TIME_STEP

APPROACH_SPEED_MPS = 0.25
#: Extra time (s) given to the close beyond a full close at finger speed.
CLOSE_EXTRA_S = 0.15
#: The close ends once both fingers touch the object and neither has moved more than
#: ``CLOSE_STILL_M`` (m) in the last ``CLOSE_STILL_S`` (s).
CLOSE_STILL_M = 2e-4
CLOSE_STILL_S = 0.05
LIFT_M = 0.10
LIFT_S = 0.25
SHAKE_AMPLITUDE_M = 0.0125
SHAKE_HZ = 4.0
SHAKE_S = 0.25
SHAKE_EASE_S = 0.0625
HOLD_S = 0.05
HAND_MAX_FORCE_N = 500.0
#: The object counts as dropped during the shake when its lowest point is this close (m)
#: to the pad's top face.
DROPPED_M = 0.01
#: Height (m) of the object above its rest height when it is placed (it settles on the pad).
DROP_GAP_M = 1e-3


def _hand_urdf_text(robot: RobotSpec) -> tuple[str, str]:
    """The URDF text of ``robot``'s hand alone and the name of its root link (the palm)."""
    root = ET.parse(robot.urdf_path).getroot()
    joints = root.findall("joint")
    by_name = {j.get("name"): j for j in joints}
    parents = {by_name[n].find("parent").get("link") for n in robot.gripper_joints}
    if len(parents) != 1:
        raise ValueError(f"{robot.name}: the finger joints hang from several links {parents}")
    palm = parents.pop()
    children: dict[str, list[ET.Element]] = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
    keep_links, keep_joints, todo = [palm], [], [palm]
    while todo:
        for j in children.get(todo.pop(), []):
            child = j.find("child").get("link")
            keep_joints.append(j)
            keep_links.append(child)
            todo.append(child)
    if robot.tcp_link not in keep_links:
        raise ValueError(f"{robot.name}: TCP link {robot.tcp_link!r} is not part of the hand")
    links = {lk.get("name"): lk for lk in root.findall("link")}
    base_dir = Path(robot.urdf_path).parent
    out = ET.Element("robot", name=f"{robot.name}_hand")
    for name in keep_links:
        link = links[name]
        for mesh in link.iter("mesh"):
            filename = mesh.get("filename", "")
            if "://" not in filename and not os.path.isabs(filename):
                mesh.set("filename", str(base_dir / filename))
        out.append(link)
    for j in keep_joints:
        out.append(j)
    return ET.tostring(out, encoding="unicode"), palm


def hand_urdf(robot: RobotSpec) -> Path:
    """Path of the cached URDF of ``robot``'s hand alone (palm, fingers, TCP frame)."""
    text, _ = _hand_urdf_text(robot)
    return cached_urdf(f"{robot.name}_hand", text)


@dataclass(frozen=True)
class FloatingTrialResult:
    """One trial: ``success``; ``slip_m`` the displacement (m) of the object's centre of
    mass in the TCP frame from the end of the close to the end of the trial (NaN unless
    successful); ``steps`` the physics steps simulated."""

    success: bool
    slip_m: float
    steps: int


def _pose(t: np.ndarray) -> tuple[list[float], list[float]]:
    return t[:3, 3].tolist(), matrix_to_quat(t[:3, :3]).tolist()


def _matrix(pos, quat) -> np.ndarray:
    return make_transform(quat_to_matrix(np.asarray(quat, float)), np.asarray(pos, float))


class FloatingGripper:
    """One PyBullet client holding the floor, the pad, an object and ``robot``'s hand.

    Reused across trials: every trial resets the bodies. ``model`` defaults to the
    object's ``mesh`` simulation model (the primitive when it has no mesh).
    """

    def __init__(self, robot: RobotSpec, object_name: str, model: ObjectModel | None = None):
        self.robot = robot
        self.model = model if model is not None else object_model(object_name, "mesh")
        self.client = c = connect_direct()
        p.setTimeStep(TIME_STEP, physicsClientId=c)
        p.setGravity(0, 0, -GRAVITY_MPS2, physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=SOLVER_ITERATIONS, enableConeFriction=1, physicsClientId=c
        )
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        with quiet_stdout():
            self.floor = p.loadURDF("plane.urdf", physicsClientId=c)
        half = [s / 2 for s in PAD_SIZE_M]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        self.pad = p.createMultiBody(0.0, col, -1, [0, 0, half[2]], physicsClientId=c)
        p.changeDynamics(self.pad, -1, lateralFriction=PAD_FRICTION, physicsClientId=c)
        self.pad_top_z = PAD_SIZE_M[2]
        with quiet_stdout():
            self.object = p.loadURDF(str(self.model.urdf_path), [0, 0, 1], physicsClientId=c)
        self.rest_z = self.pad_top_z - self.model.bottom_z + DROP_GAP_M
        with quiet_stdout():
            self.hand = p.loadURDF(str(hand_urdf(robot)), [0, 0, 1], physicsClientId=c)
        self.finger_idx = joint_indices(self.hand, robot.gripper_joints, c)
        self.tcp_idx = link_index(self.hand, robot.tcp_link, c)
        for j in self.finger_idx:
            p.changeDynamics(self.hand, j, lateralFriction=FINGER_FRICTION, physicsClientId=c)
        self.hand_links = list(range(-1, p.getNumJoints(self.hand, physicsClientId=c)))
        # TCP pose in the hand's base (inertial) frame, which the constraint moves.
        p.resetBasePositionAndOrientation(self.hand, [0, 0, 0], [0, 0, 0, 1], physicsClientId=c)
        s = p.getLinkState(
            self.hand, self.tcp_idx, computeForwardKinematics=True, physicsClientId=c
        )
        self.tcp_in_base = _matrix(s[4], s[5])
        self.base_in_tcp = invert_transform(self.tcp_in_base)
        self._set_fingers(robot.gripper_open, robot.gripper_open)
        corners = []
        for k in self.hand_links:
            lo, hi = (np.array(v) for v in p.getAABB(self.hand, k, physicsClientId=c))
            box = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
            corners.append(lo + box * (hi - lo))
        #: Corners (K, 3) of the open hand's per-link bounding boxes in the TCP frame.
        self.hand_corners_tcp = (
            np.concatenate(corners) - self.tcp_in_base[:3, 3]
        ) @ self.tcp_in_base[:3, :3]
        self.constraint = p.createConstraint(
            self.hand, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 1],
            physicsClientId=c,
        )  # fmt: skip
        self.steps = 0

    # ------------------------------------------------------------------ hand
    def _set_fingers(self, q: np.ndarray, target: np.ndarray) -> None:
        c = self.client
        for j, qi in zip(self.finger_idx, q, strict=True):
            p.resetJointState(self.hand, j, float(qi), 0.0, physicsClientId=c)
        drive_fingers(self.hand, self.finger_idx, target, self.robot, c)

    def _command_fingers(self, target: np.ndarray) -> None:
        drive_fingers(self.hand, self.finger_idx, target, self.robot, self.client)

    def place_hand(self, tcp_world: np.ndarray) -> None:
        """Teleport the open hand so its TCP is at ``tcp_world`` (4x4, world frame), at rest,
        and hold it there."""
        pos, quat = _pose(np.asarray(tcp_world) @ self.base_in_tcp)
        c = self.client
        p.resetBasePositionAndOrientation(self.hand, pos, quat, physicsClientId=c)
        p.resetBaseVelocity(self.hand, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        self._set_fingers(self.robot.gripper_open, self.robot.gripper_open)
        self._hold(pos, quat)

    def _hold(self, pos, quat) -> None:
        p.changeConstraint(
            self.constraint,
            jointChildPivot=pos,
            jointChildFrameOrientation=quat,
            maxForce=HAND_MAX_FORCE_N,
            physicsClientId=self.client,
        )

    def tcp_pose(self) -> np.ndarray:
        """The TCP's pose (4x4, world frame) now."""
        s = p.getLinkState(
            self.hand, self.tcp_idx, computeForwardKinematics=True, physicsClientId=self.client
        )
        return _matrix(s[4], s[5])

    # ------------------------------------------------------------------ geometry checks
    def hand_clear(
        self, tcp_in_object: np.ndarray, clearance_m: float, stop_at_first: bool = False
    ) -> np.ndarray:
        """For TCP poses (N, 4, 4) in the object frame: is the open hand farther than
        ``clearance_m`` (m) from the object's collision geometry? (N,) bool. With
        ``stop_at_first`` the poses after the first colliding one are reported False
        unchecked."""
        c = self.client
        p.resetBasePositionAndOrientation(self.object, [0, 0, 0], [0, 0, 0, 1], physicsClientId=c)
        poses = np.asarray(tcp_in_object, float).reshape(-1, 4, 4)
        out = np.empty(len(poses), bool)
        self._set_fingers(self.robot.gripper_open, self.robot.gripper_open)
        for i, t in enumerate(poses):
            pos, quat = _pose(t @ self.base_in_tcp)
            p.resetBasePositionAndOrientation(self.hand, pos, quat, physicsClientId=c)
            near = p.getClosestPoints(self.hand, self.object, clearance_m, physicsClientId=c)
            out[i] = len(near) == 0
            if stop_at_first and not out[i]:
                out[i + 1 :] = False
                break
        return out

    def hand_lowest_z(self, tcp_in_object: np.ndarray) -> np.ndarray:
        """A lower bound (m) of the open hand's lowest point for TCP poses (N, 4, 4) in the
        object frame (z up): the lowest corner of its links' bounding boxes. (N,)."""
        poses = np.asarray(tcp_in_object, float).reshape(-1, 4, 4)
        z = poses[:, 2:3, :3] @ self.hand_corners_tcp.T + poses[:, 2:3, 3:4]
        return z.min(axis=(1, 2))

    # ------------------------------------------------------------------ trials
    def nominal_object_pose(self) -> np.ndarray:
        """The object's noise-free rest pose (4x4, world frame)."""
        return make_transform(np.eye(3), np.array([0.0, 0.0, self.rest_z]))

    def _step(self, n: int = 1) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)
        self.steps += n

    def _object_pose(self) -> np.ndarray:
        return _matrix(*p.getBasePositionAndOrientation(self.object, physicsClientId=self.client))

    def _object_lowest_z(self) -> float:
        return float(p.getAABB(self.object, -1, physicsClientId=self.client)[0][2])

    def _fingers_touching(self) -> bool:
        c = self.client
        return all(
            len(p.getContactPoints(self.hand, self.object, j, -1, physicsClientId=c)) > 0
            for j in self.finger_idx
        )

    def _finger_positions(self) -> np.ndarray:
        states = p.getJointStates(self.hand, self.finger_idx, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def trial(self, grasp: np.ndarray, dx: float = 0.0, dy: float = 0.0, dyaw: float = 0.0):
        """Run one trial of ``grasp`` (4x4 TCP pose in the object frame) with the object
        moved by ``dx``, ``dy`` (m) and turned by ``dyaw`` (rad); returns a
        :class:`FloatingTrialResult`."""
        c, robot = self.client, self.robot
        start = self.steps
        nominal = self.nominal_object_pose()
        actual = make_transform(rotation_z(dyaw), np.array([dx, dy, self.rest_z]))
        pos, quat = _pose(actual)
        p.resetBasePositionAndOrientation(self.object, pos, quat, physicsClientId=c)
        p.resetBaseVelocity(self.object, [0, 0, 0], [0, 0, 0], physicsClientId=c)

        def failed() -> FloatingTrialResult:
            return FloatingTrialResult(False, float("nan"), self.steps - start)

        grasp_w = nominal @ np.asarray(grasp, float)
        approach = grasp_w[:3, 2]
        # The hand keeps its orientation through the trial: only the base position moves.
        base_quat = matrix_to_quat(grasp_w[:3, :3] @ self.base_in_tcp[:3, :3]).tolist()
        base_offset = grasp_w[:3, :3] @ self.base_in_tcp[:3, 3]

        def follow(tcp_path: np.ndarray, check=None) -> bool:
            """Drive the TCP through positions (K, 3), one step each; False as soon as
            ``check(k)`` (called every 12 steps) says the trial failed."""
            for k, pos in enumerate((tcp_path + base_offset).tolist(), start=1):
                p.changeConstraint(
                    self.constraint,
                    jointChildPivot=pos,
                    jointChildFrameOrientation=base_quat,
                    maxForce=HAND_MAX_FORCE_N,
                    physicsClientId=c,
                )
                self._step()
                if check is not None and k % 12 == 0 and not check():
                    return False
            return True

        pre = grasp_w.copy()
        pre[:3, 3] = grasp_w[:3, 3] - robot.backoff_m * approach
        self.place_hand(pre)
        n = max(1, int(round(robot.backoff_m / APPROACH_SPEED_MPS / TIME_STEP)))
        s = np.arange(1, n + 1)[:, None] / n
        follow(grasp_w[:3, 3] - robot.backoff_m * (1.0 - s) * approach)

        self._command_fingers(robot.gripper_closed)
        travel = float(np.max(np.abs(robot.gripper_open - robot.gripper_closed)))
        n_close = int(np.ceil((travel / robot.finger_speed_mps + CLOSE_EXTRA_S) / TIME_STEP))
        n_still = int(np.ceil(CLOSE_STILL_S / TIME_STEP))
        history = [self._finger_positions()]
        for k in range(n_close):
            self._step()
            history.append(self._finger_positions())
            if k >= n_still and k % 4 == 0:
                moved = float(np.max(np.abs(history[-1] - history[-1 - n_still])))
                if moved < CLOSE_STILL_M and self._fingers_touching():
                    break
        if not self._fingers_touching():
            return failed()
        held_at = invert_transform(self.tcp_pose()) @ self._object_pose()

        n_lift = int(round(LIFT_S / TIME_STEP))
        s = 0.5 * (1.0 - np.cos(np.pi * np.arange(1, n_lift + 1) / n_lift))
        top = grasp_w[:3, 3] + np.array([0.0, 0.0, LIFT_M])
        follow(grasp_w[:3, 3] + np.outer(s, [0.0, 0.0, LIFT_M]))
        if self._object_lowest_z() < self.pad_top_z + LIFT_MIN_M:
            return failed()

        n_shake = int(round(SHAKE_S / TIME_STEP))
        k = np.arange(1, n_shake + 1)
        ease = np.minimum(1.0, np.minimum(k, n_shake - k) * TIME_STEP / SHAKE_EASE_S)
        r = SHAKE_AMPLITUDE_M * np.sin(0.5 * np.pi * ease) ** 2
        phase = 2.0 * np.pi * SHAKE_HZ * TIME_STEP * k
        circle = np.stack([r * np.sin(phase), -r * np.cos(phase), np.zeros(n_shake)], axis=1)

        def holding() -> bool:
            return self._object_lowest_z() >= self.pad_top_z + DROPPED_M

        if not follow(top + circle, holding):
            return failed()
        follow(np.repeat(top[None], int(round(HOLD_S / TIME_STEP)), axis=0))
        if not (
            self._object_lowest_z() >= self.pad_top_z + LIFT_MIN_M and self._fingers_touching()
        ):
            return failed()
        held_now = invert_transform(self.tcp_pose()) @ self._object_pose()
        slip = float(np.linalg.norm(held_now[:3, 3] - held_at[:3, 3]))
        return FloatingTrialResult(True, slip, self.steps - start)

    def close(self) -> None:
        if self.client is not None:
            p.disconnect(self.client)
            self.client = None

    def __enter__(self) -> FloatingGripper:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
