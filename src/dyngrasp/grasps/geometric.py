"""A small geometric set of antipodal parallel-jaw grasps from an object's bounding shape.

Top-down grasps close across each horizontal axis the gripper can span; side grasps
approach horizontally and close across the other horizontal axis. Cylinders get radial
grasps all around. Every grasp is also given rotated by 180 degrees about its approach
(the wrist flipped): the two are the same grasp for a symmetric gripper but need
different arm configurations. Used as a test fixture and before a database exists.
"""

from __future__ import annotations

import numpy as np

from dyngrasp.grasps.grasp_set import GraspSet, backoff, frame_from_axes
from dyngrasp.objects.models import ObjectModel
from dyngrasp.robots import RobotSpec

#: Clearance (m) kept between the object's width and the gripper's stroke.
WIDTH_MARGIN_M = 0.01
#: How deep (m) the pad centre sits inside the object's face along the approach.
GRASP_DEPTH_M = 0.03
#: Lowest TCP height (m) above the object's bottom for a side grasp (fingers clear the pad).
SIDE_MIN_HEIGHT_M = 0.03
CYLINDER_DIRECTIONS = 8


def _flip_pairs(approach: list, closing: list, position: list) -> tuple[np.ndarray, ...]:
    a = np.array(approach * 2, float)
    c = np.array(closing + [-np.asarray(v) for v in closing], float)
    p = np.array(position * 2, float)
    return a, c, p


def geometric_grasps(model: ObjectModel, robot: RobotSpec) -> GraspSet:
    """Antipodal grasps of ``model`` within ``robot``'s stroke, in the object frame."""
    lo, hi = np.array(model.lower), np.array(model.upper)
    centre = (lo + hi) / 2
    size = hi - lo
    max_width = robot.stroke_m - WIDTH_MARGIN_M
    side_z = float(np.clip(centre[2], lo[2] + SIDE_MIN_HEIGHT_M, hi[2] - GRASP_DEPTH_M))
    top_z = hi[2] - min(GRASP_DEPTH_M, size[2] / 2)
    approach, closing, position, width = [], [], [], []
    is_cylinder = model.spec.parts[0].kind == "cylinder" and len(model.spec.parts) == 1
    if is_cylinder:
        if size[0] <= max_width:
            for k in range(CYLINDER_DIRECTIONS):
                phi = np.pi * k / CYLINDER_DIRECTIONS
                c = np.array([np.cos(phi), np.sin(phi), 0.0])
                approach.append([0, 0, -1])
                closing.append(c)
                position.append([centre[0], centre[1], top_z])
                width.append(size[0])
            for k in range(CYLINDER_DIRECTIONS):
                phi = 2 * np.pi * k / CYLINDER_DIRECTIONS
                a = np.array([np.cos(phi), np.sin(phi), 0.0])
                approach.append(a)
                closing.append([-a[1], a[0], 0.0])
                position.append([centre[0], centre[1], side_z])
                width.append(size[0])
    else:
        for close_axis, other in ((0, 1), (1, 0)):
            if size[close_axis] > max_width:
                continue
            c = np.eye(3)[close_axis]
            approach.append([0, 0, -1])
            closing.append(c)
            position.append([centre[0], centre[1], top_z])
            width.append(size[close_axis])
            for sign in (1.0, -1.0):
                a = sign * np.eye(3)[other]
                pos = centre.copy()
                depth = min(GRASP_DEPTH_M, size[other] / 2)
                pos[other] = (lo[other] + depth) if sign > 0 else (hi[other] - depth)
                pos[2] = side_z
                approach.append(a)
                closing.append(c)
                position.append(pos)
                width.append(size[close_axis])
    if not approach:
        empty = np.zeros((0, 4, 4))
        return GraspSet(model.spec.name, robot.name, empty, empty, np.zeros(0), np.zeros(0))
    a, c, p = _flip_pairs(approach, closing, position)
    grasps = frame_from_axes(a, c, p)
    w = np.array(width * 2, float)
    return GraspSet(
        model.spec.name,
        robot.name,
        grasps,
        backoff(grasps, robot.backoff_m),
        np.full(len(grasps), np.nan),
        w,
    )
