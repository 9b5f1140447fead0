"""The description of one arm with its two-finger gripper, as the rest of dyngrasp sees it.

Frames
------
* The **base frame** is the URDF frame of ``base_link``; the world frame of every
  simulation equals it (robot base at the origin, z up).
* The **TCP frame** (link ``tcp_link``) has its origin at the centre between the two finger
  pads, halfway along the pad length; its **+z** axis points out of the palm towards the
  object (the approach axis) and its **y** axis is the finger closing direction (the
  fingers move along +-y). x completes a right-handed frame.
* A pre-grasp is the grasp pose moved back by ``backoff_m`` along -z of the TCP frame.

Joint values are radians for revolute joints and metres for prismatic ones (the gripper
joints: each finger's inner pad face distance from the TCP's x-z plane).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError

#: Time (s) a grasp's close is given beyond the fingers' travel at their speed, for the
#: grip to settle (the controller and the motion-aware data collection both use it).
CLOSE_EXTRA_S = 0.1


@dataclass(frozen=True, eq=False)
class OriginalExecution:
    """How the original system (ROS + MoveIt, ``REFERENCE.md``) executed this arm's
    motions: the joint velocity (rad/s) and acceleration (rad/s^2) its trajectories were
    timed with, the joint tolerance (rad) of its CANGRASP's joint-space test (every arm
    joint this close to the planned pre-grasp IK), the spacing (rad of L1 joint
    distance) of the waypoints OMPL interpolated its paths to, 0.01 of the joint space's
    extent, and the planner whose waypoints its Table I played, ``"ompl"`` or
    ``"chomp"`` (:mod:`dyngrasp.planning.waypoint_execution`)."""

    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    cangrasp_joint_tol_rad: float
    plan_segment_rad: float
    planner: str


@dataclass(eq=False)
class RobotSpec:
    """An arm and its gripper. Arrays over arm joints are in chain order (base to tip).

    ``lower``/``upper`` (rad) are position limits; a continuous joint (``continuous[i]``)
    has no physical limit and carries ``[-2 pi, 2 pi]`` as a planning range.
    ``max_velocity`` rad/s, ``max_acceleration`` rad/s^2, ``max_effort`` N m.
    ``backoff_m`` is the pre-grasp distance along the approach axis (m), ``stroke_m`` the
    largest opening between the pads (m), ``finger_depth_m`` the pad length along the
    approach axis (m), ``gripper_open``/``gripper_closed`` the gripper joint positions fully
    open / fully closed, ``gripper_force_n`` the default squeeze force of each finger (N).
    ``finger_speed_mps`` is each finger's speed limit (m/s; the opening changes twice as
    fast). ``ur_dh`` holds ``(d, a, alpha)`` (m, m, rad) when the arm is a Universal Robots
    standard-DH chain that the analytic IK can solve; None for any other arm.
    """

    name: str
    urdf_path: Path
    base_link: str
    arm_joints: tuple[str, ...]
    gripper_joints: tuple[str, ...]
    tcp_link: str
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    max_effort: np.ndarray
    home: np.ndarray
    backoff_m: float
    stroke_m: float
    finger_depth_m: float
    gripper_open: np.ndarray
    gripper_closed: np.ndarray
    gripper_force_n: float
    continuous: np.ndarray
    finger_speed_mps: float = 0.1
    ur_dh: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    approach_axis: tuple[float, float, float] = field(default=(0.0, 0.0, 1.0))
    closing_axis: tuple[float, float, float] = field(default=(0.0, 1.0, 0.0))
    #: How the original system executed this arm (None: it never ran this arm).
    original: OriginalExecution | None = None

    def __post_init__(self) -> None:
        self.urdf_path = Path(self.urdf_path)
        n = len(self.arm_joints)
        for attr in ("lower", "upper", "max_velocity", "max_acceleration", "max_effort", "home"):
            value = np.asarray(getattr(self, attr), dtype=float).reshape(-1)
            if value.shape != (n,):
                raise ValueError(f"RobotSpec.{attr} needs {n} values, got {value.shape[0]}")
            setattr(self, attr, value)
        self.continuous = np.asarray(self.continuous, dtype=bool).reshape(n)
        self.gripper_open = np.asarray(self.gripper_open, dtype=float).reshape(-1)
        self.gripper_closed = np.asarray(self.gripper_closed, dtype=float).reshape(-1)

    def moving_at(self, limits: str) -> RobotSpec:
        """This arm with the joint limits it moves at: ``"rated"`` (its own) or
        ``"original"`` (as the original system executed it, :attr:`original`)."""
        if limits == "rated":
            return self
        if limits != "original":
            raise DyngraspError(f"unknown arm limits {limits!r}: choose rated or original")
        if self.original is None:
            raise DyngraspError(
                f"{self.name} has no original execution limits (the original ran the UR5 "
                "and the Mico only): use --arm-limits rated"
            )
        return replace(
            self,
            max_velocity=np.asarray(self.original.max_velocity, float),
            max_acceleration=np.asarray(self.original.max_acceleration, float),
        )

    @property
    def dof(self) -> int:
        """Number of arm joints."""
        return len(self.arm_joints)

    def closing_time_s(self, width_m: float, extra_s: float = CLOSE_EXTRA_S) -> float:
        """Time (s) the fingers need to close from open onto an object ``width_m`` (m)
        wide: each finger travels half the difference at ``finger_speed_mps``, plus
        ``extra_s`` for the grip to settle."""
        travel = max(0.0, (self.stroke_m - float(width_m)) / 2)
        return travel / self.finger_speed_mps + extra_s
