"""The robots dyngrasp knows by name: its own ``ur5``, ``mico`` and ``panda``, then those
the user registered (:mod:`dyngrasp.robots.user`).

Panda is pybullet_data's ``franka_panda/panda.urdf`` read by :func:`robot_from_urdf`: arm
joints ``panda_joint1..7``, gripper ``panda_finger_joint1/2`` (0 .. 0.04 m each, stroke
0.08 m), TCP ``panda_grasptarget`` (0.105 m past ``panda_hand`` along its z, between the
fingertips; z approach, y closing, as our TCP convention wants; a URDF without that link
gets it added at the same offset in a cached copy). Its collision meshes are nothing the
planner can use (it covers boxes and cylinders), so the Panda dyngrasp simulates has each
replaced by fitted cylinders and boxes, each finger's by one box in its own frame
(:mod:`dyngrasp.robots.collision_model`; a cached copy). Franka's published
acceleration limits 15, 7.5, 10, 12.5, 15, 20, 20 rad/s^2; gripper force 70 N (the Franka
Hand's continuous force); pads about 20 mm long; back-off 0.05 m; home the usual "ready"
pose ``[0, -pi/4, 0, -3 pi/4, 0, pi/2, pi/4]``.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write_text
from dyngrasp.robots.collision_model import fitted_urdf
from dyngrasp.robots.from_urdf import robot_from_urdf
from dyngrasp.robots.kinematics import parse_joints
from dyngrasp.robots.mico import mico_spec
from dyngrasp.robots.spec import RobotSpec
from dyngrasp.robots.ur5 import ur5_spec
from dyngrasp.robots.urdf import cached_urdf, joint_xml, link_xml

PANDA_HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
PANDA_ACCELERATION = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


def panda_urdf_path() -> Path:
    """pybullet_data's Franka Panda URDF."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


PANDA_TCP_OFFSET_M = 0.105
"""Distance (m) from ``panda_hand`` to the fingertip centre along the hand's z."""


def _panda_with_grasptarget(path: Path) -> Path:
    """A cached copy of the Panda URDF with ``panda_grasptarget`` added (older pybullet)."""
    text = path.read_text().replace("package://meshes/", f"{path.parent / 'meshes'}/")
    extra = "\n".join(
        [
            link_xml("panda_grasptarget", 0.0),
            joint_xml(
                "panda_grasptarget_hand",
                "fixed",
                "panda_hand",
                "panda_grasptarget",
                (0.0, 0.0, PANDA_TCP_OFFSET_M),
            ),
        ]
    )
    return cached_urdf("panda", text.replace("</robot>", extra + "\n</robot>"))


PANDA_GRIPPER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")


def panda_spec() -> RobotSpec:
    """The Franka Panda with its hand, from pybullet_data, its collision meshes replaced
    by fitted primitives (:mod:`dyngrasp.robots.collision_model`). Its pre-grasp backs off
    0.075 m, as the UR5's Robotiq: its tasks are the UR5's (:data:`TASKS_AS`), and at their
    5 cm/s the Mico's 0.05 m left the arm outside CANGRASP's 1.1 b (quick artifacts, linear
    ``rm``: cube 2 of 3 grasped at 0.05 m, 4 of 5 at 0.075 m)."""
    path = panda_urdf_path()
    joints = parse_joints(path)
    if "panda_grasptarget" not in {j.child for j in joints.values()}:
        path = _panda_with_grasptarget(path)
    fingers = tuple(joints[j].child for j in PANDA_GRIPPER_JOINTS)
    return robot_from_urdf(
        fitted_urdf(path, "panda", fingers),
        arm_joints=[f"panda_joint{i}" for i in range(1, 8)],
        gripper_joints=PANDA_GRIPPER_JOINTS,
        tcp_link="panda_grasptarget",
        backoff_m=0.075,
        home=PANDA_HOME,
        finger_depth_m=0.02,
        gripper_force_n=70.0,
        max_acceleration=PANDA_ACCELERATION,
        name="panda",
    )


_ROBOTS = {"ur5": ur5_spec, "mico": mico_spec, "panda": panda_spec}
#: dyngrasp's robots without conveyor parameters of their own in the paper, and the paper
#: robot whose parameters their tasks use: the Panda's reach (0.855 m) is close to the
#: UR5's (0.85 m), so it takes the UR5's (harder) setting.
TASKS_AS = {"panda": "ur5"}


def builtin_robot_names() -> list[str]:
    """dyngrasp's own robots."""
    return list(_ROBOTS)


def robot_names() -> list[str]:
    """Names accepted by :func:`get_robot`: dyngrasp's own robots, then the user's."""
    from dyngrasp.robots.user import user_robot_names

    return [*_ROBOTS, *user_robot_names()]


@functools.cache
def _builtin_robot(name: str, cache: str | None) -> RobotSpec:
    """dyngrasp's own robot ``name``, built once per process and ``$DYNGRASP_CACHE``
    (``cache``) value: its URDF text is generated deterministically and the spec is frozen."""
    return _ROBOTS[name]()


def get_robot(name: str) -> RobotSpec:
    """The spec of robot ``name``: dyngrasp's own built once per process, a user's robot
    read afresh from its registration (its URDF generated or reused from the cache)."""
    if name in _ROBOTS:
        cache = os.environ.get("DYNGRASP_CACHE")
        spec = _builtin_robot(name, cache)
        if not spec.urdf_path.exists():  # the cache was emptied under this process
            _builtin_robot.cache_clear()
            spec = _builtin_robot(name, cache)
        return spec
    from dyngrasp.robots.user import user_robot, user_robot_names

    if name in user_robot_names():
        return user_robot(name)
    raise DyngraspError(f"unknown robot '{name}': choose one of {', '.join(robot_names())}")


def tasks_robot(name: str) -> str:
    """The robot whose conveyor parameters (speeds, distances) the tasks of robot ``name``
    use: itself for the paper's robots, else :data:`TASKS_AS` or the user's choice."""
    if name in _ROBOTS:
        return TASKS_AS.get(name, name)
    from dyngrasp.robots.user import robot_record, user_robot_names

    if name in user_robot_names():
        return robot_record(name)["tasks_as"]
    raise DyngraspError(f"unknown robot '{name}': choose one of {', '.join(robot_names())}")


def write_urdf(name: str, out_path) -> Path:
    """Write robot ``name``'s URDF (the one dyngrasp simulates: mesh names absolute, so it
    loads anywhere) to ``out_path``; returns the path."""
    out_path = Path(out_path)
    text = get_robot(name).urdf_path.read_text()
    if out_path.parent and not out_path.parent.exists():
        raise DyngraspError(f"directory {out_path.parent} does not exist")
    atomic_write_text(out_path, text)
    return out_path


def robot_info(spec: RobotSpec) -> dict:
    """A JSON-ready summary of ``spec`` (SI units, radians)."""

    def listed(a: np.ndarray) -> list:
        return [v.item() for v in np.asarray(a)]

    return {
        "name": spec.name,
        "urdf_path": str(spec.urdf_path),
        "base_link": spec.base_link,
        "joint_names": list(spec.arm_joints),
        "gripper_joints": list(spec.gripper_joints),
        "lower": listed(spec.lower),
        "upper": listed(spec.upper),
        "max_velocity": listed(spec.max_velocity),
        "max_acceleration": listed(spec.max_acceleration),
        "max_effort": listed(spec.max_effort),
        "continuous": listed(spec.continuous),
        "home": listed(spec.home),
        "tcp_link": spec.tcp_link,
        "backoff_m": spec.backoff_m,
        "stroke_m": spec.stroke_m,
        "finger_depth_m": spec.finger_depth_m,
        "gripper_open": listed(spec.gripper_open),
        "gripper_closed": listed(spec.gripper_closed),
        "gripper_force_n": spec.gripper_force_n,
        "finger_speed_mps": spec.finger_speed_mps,
    }
