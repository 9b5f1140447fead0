"""A :class:`RobotSpec` for any URDF, with limits read from its XML."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.robots.kinematics import parse_joints
from dyngrasp.robots.spec import RobotSpec

DEFAULT_ACCELERATION_TIME_S = 0.5
"""Without given accelerations, each joint reaches its velocity limit in this time (s):
``max_acceleration = max_velocity / 0.5 s``."""

DEFAULT_VELOCITY = 1.0
"""Velocity limit (rad/s or m/s) of a joint whose URDF gives none."""

DEFAULT_FINGER_SPEED = 0.1
"""Finger speed (m/s) when neither the caller nor the gripper joints' limits give one."""

DEFAULT_EFFORT = 100.0
"""Effort limit (N m or N) of a joint whose URDF gives none."""

DEFAULT_GRIPPER_FORCE_N = 50.0
"""Squeeze force (N) of each finger when the caller gives none."""

DEFAULT_FINGER_DEPTH_M = 0.02
"""Pad length (m) along the approach axis when the caller gives none."""


def _root_link(urdf_path: Path) -> str:
    joints = parse_joints(urdf_path).values()
    children = {j.child for j in joints}
    roots = sorted({j.parent for j in joints} - children)
    if len(roots) != 1:
        raise DyngraspError(f"{urdf_path}: cannot tell the base link (roots {roots})")
    return roots[0]


def robot_from_urdf(
    path,
    arm_joints,
    gripper_joints,
    tcp_link: str,
    backoff_m: float,
    home=None,
    stroke_m: float | None = None,
    finger_depth_m: float = DEFAULT_FINGER_DEPTH_M,
    gripper_force_n: float = DEFAULT_GRIPPER_FORCE_N,
    finger_speed_mps: float | None = None,
    max_acceleration=None,
    gripper_open=None,
    gripper_closed=None,
    base_link: str | None = None,
    name: str | None = None,
) -> RobotSpec:
    """A spec for the URDF at ``path``.

        Limits (``lower``/``upper``, velocity, effort) come from each arm joint's ``<limit>``;
        ``continuous`` joints get [-2 pi, 2 pi]; missing velocity/effort use
        :data:`DEFAULT_VELOCITY`/:data:`DEFAULT_EFFORT`. ``max_acceleration`` (rad/s^2) defaults
        to ``max_velocity / 0.5 s``. ``home`` defaults to the middle of the limits (0 for
        continuous joints). The gripper opens to its joints' upper limits and closes to their
        lower limits unless given; ``stroke_m`` defaults to the sum of the gripper joints'
        ranges (two prismatic fingers closing to touching) and ``finger_speed_mps`` to the
    slowest gripper joint's velocity limit. ``base_link`` defaults to the URDF
        root and ``name`` to the file stem. The TCP link must follow the frame convention of
        :mod:`dyngrasp.robots.spec`.
    """
    path = Path(path)
    if not path.exists():
        raise DyngraspError(f"URDF not found: {path}")
    joints = parse_joints(path)
    arm_joints, gripper_joints = tuple(arm_joints), tuple(gripper_joints)
    for j in arm_joints + gripper_joints:
        if j not in joints:
            raise DyngraspError(f"{path}: no joint named '{j}'")
    arm = [joints[j] for j in arm_joints]
    continuous = np.array([j.kind == "continuous" for j in arm])
    for j, c in zip(arm, continuous, strict=True):
        if not c and (j.lower is None or j.upper is None):
            raise DyngraspError(f"{path}: joint '{j.name}' needs lower and upper limits")
    lower = np.array([-2 * np.pi if c else j.lower for j, c in zip(arm, continuous, strict=True)])
    upper = np.array([2 * np.pi if c else j.upper for j, c in zip(arm, continuous, strict=True)])
    velocity = np.array([j.velocity or DEFAULT_VELOCITY for j in arm])
    effort = np.array([j.effort or DEFAULT_EFFORT for j in arm])
    if max_acceleration is None:
        max_acceleration = velocity / DEFAULT_ACCELERATION_TIME_S
    if home is None:
        home = np.where(continuous, 0.0, 0.5 * (lower + upper))
    grip = [joints[j] for j in gripper_joints]
    g_lo = np.array([j.lower or 0.0 for j in grip])
    g_hi = np.array([j.upper or 0.0 for j in grip])
    if stroke_m is None:
        stroke_m = float(np.sum(g_hi - g_lo))
    if finger_speed_mps is None:
        speeds = [j.velocity for j in grip if j.velocity]
        finger_speed_mps = min(speeds) if speeds else DEFAULT_FINGER_SPEED
    return RobotSpec(
        name=name or path.stem,
        urdf_path=path,
        base_link=base_link or _root_link(path),
        arm_joints=arm_joints,
        gripper_joints=gripper_joints,
        tcp_link=tcp_link,
        lower=lower,
        upper=upper,
        max_velocity=velocity,
        max_acceleration=max_acceleration,
        max_effort=effort,
        home=home,
        backoff_m=float(backoff_m),
        stroke_m=float(stroke_m),
        finger_depth_m=float(finger_depth_m),
        gripper_open=g_hi if gripper_open is None else gripper_open,
        gripper_closed=g_lo if gripper_closed is None else gripper_closed,
        gripper_force_n=float(gripper_force_n),
        continuous=continuous,
        finger_speed_mps=float(finger_speed_mps),
    )
