"""Robots: specs from published facts, generated URDFs, batched FK/Jacobians and IK.

``get_robot("ur5" | "mico" | "panda" | a robot the user added)`` gives a
:class:`RobotSpec` (:mod:`~dyngrasp.robots.user`: ``dyngrasp robot add``, checked by
:mod:`~dyngrasp.robots.validate`; collision meshes become primitives in
:mod:`~dyngrasp.robots.collision_model`); :func:`fk`,
:func:`link_frames` and :func:`jacobian` evaluate its chain for many configurations at
once; :func:`solve_ik` returns every IK solution of many TCP targets.
"""

from dyngrasp.robots.from_urdf import robot_from_urdf
from dyngrasp.robots.ik import nearest_equivalent, nearest_solution, solve_ik, solve_ik_path
from dyngrasp.robots.kinematics import fk, jacobian, link_frames
from dyngrasp.robots.registry import (
    builtin_robot_names,
    get_robot,
    robot_info,
    robot_names,
    write_urdf,
)
from dyngrasp.robots.spec import RobotSpec

__all__ = [
    "RobotSpec",
    "builtin_robot_names",
    "fk",
    "get_robot",
    "jacobian",
    "link_frames",
    "nearest_equivalent",
    "nearest_solution",
    "robot_from_urdf",
    "robot_info",
    "robot_names",
    "solve_ik",
    "solve_ik_path",
    "write_urdf",
]
