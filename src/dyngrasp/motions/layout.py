"""Static scene layout derived from a task: the conveyor pad, the top slab, and the
obstacle regions and placement rule of the obstacles scenario.

Frame: the robot base frame (origin at the base, z up), metres, radians. With
``theta``, ``r``, ``l``, ``n = (cos theta, sin theta)`` and ``u = (-sin theta, cos theta)``
as in :mod:`dyngrasp.motions.paths`, a point beside the linear path is given by its
along-path coordinate ``c`` (counter-clockwise, 0 at the midpoint) and its signed radial
offset ``o`` from the path (positive away from the base): ``p = (r + o) n + c u``.

Obstacle regions (paper: "the near region, distance between 0.15 m and 0.25 m, divided
into 5 sub-regions"): each region is 0.3 m long along the path with 0.05 m gaps between
regions, and 0.15 to 0.25 m away from the path. Three regions lie on the far side of the
path from the base and cover the 1 m path: ``c`` in [-0.5, -0.2], [-0.15, 0.15],
[0.2, 0.5]. Two lie on the near side at the two end slots, ``c`` in [-0.5, -0.2] and
[0.2, 0.5]; the middle near-side slot is left out because it faces the robot (for the
Mico at r = 0.15 m it lies inside the base keep-out circle). Regions are centred on the
path midpoint, so for other lengths l they keep their sizes.

Placement: each of the three obstacles (``OBSTACLE_NAMES``) takes a different randomly
chosen region, a uniform ``c`` in it, a uniform offset in [0.15, 0.25] m and a uniform
yaw; it stands on the floor (pose z = half its height, quaternion a pure yaw). A
placement is rejected and redrawn when an obstacle's footprint circle
(``ObjectSpec.footprint_radius``) overlaps another's, the swept pad, or the base
keep-out. The swept pad is the set of points within ``max(0.071, target footprint
radius)`` of the path segment: the pad (half-diagonal 0.071 m) and the target are both
centred on the pad centre, so the larger circle covers both (a sum would leave no room
for the power drill beside a power-drill target within the 0.25 m offset). The base
keep-out is the circle of radius 0.20 m about the origin: the footprint of the robot at
its home configuration (base and lower links).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import yaw_quat
from dyngrasp.motions.scenarios import PATH_CHORD, get_scenario
from dyngrasp.motions.task import Obstacle, Task
from dyngrasp.objects import OBSTACLE_NAMES, get_object
from dyngrasp.physical import PAD_SIZE_M, SLAB_SIZE_M

#: Half the pad's diagonal (m): the radius of the circle covering the pad from above.
PAD_HALF_DIAGONAL_M = 0.5 * math.hypot(PAD_SIZE_M[0], PAD_SIZE_M[1])
#: Radius (m) of the keep-out circle about the base: the robot at home's footprint.
BASE_KEEPOUT_RADIUS_M = 0.20
#: Obstacle region length along the path and gap between regions (m).
REGION_LENGTH_M = 0.3
REGION_GAP_M = 0.05
#: Range (m) of an obstacle centre's distance from the path.
OBSTACLE_OFFSET_RANGE_M = (0.15, 0.25)
#: Gap (m) between the pad's top face and the slab's bottom face.
SLAB_CLEARANCE_M = 0.40

_PLACEMENT_TRIES = 200
_POSITION_TRIES = 50


@dataclass(frozen=True)
class Region:
    """An obstacle region: ``side`` +1 far from the base, -1 near it; along-path range
    ``c_range`` (m, counter-clockwise, 0 at the path midpoint); offset range (m)."""

    index: int
    side: int
    c_range: tuple[float, float]
    offset_range: tuple[float, float] = OBSTACLE_OFFSET_RANGE_M

    def corners(self, theta_rad: float, distance_m: float) -> np.ndarray:
        """The region's four corners (4, 2) in the base frame (m)."""
        n, u = _frame(theta_rad)
        pts = []
        for c, o in (
            (self.c_range[0], self.offset_range[0]),
            (self.c_range[1], self.offset_range[0]),
            (self.c_range[1], self.offset_range[1]),
            (self.c_range[0], self.offset_range[1]),
        ):
            pts.append((distance_m + self.side * o) * n + c * u)
        return np.array(pts)


def _frame(theta_rad: float) -> tuple[np.ndarray, np.ndarray]:
    return (
        np.array([math.cos(theta_rad), math.sin(theta_rad)]),
        np.array([-math.sin(theta_rad), math.cos(theta_rad)]),
    )


def obstacle_regions() -> tuple[Region, ...]:
    """The five regions: indices 0-2 far side, 3-4 near side (see the module docstring)."""
    step = REGION_LENGTH_M + REGION_GAP_M
    half = 0.5 * REGION_LENGTH_M
    far = [Region(i, +1, (k * step - half, k * step + half)) for i, k in enumerate((-1, 0, 1))]
    near = [Region(3 + i, -1, (k * step - half, k * step + half)) for i, k in enumerate((-1, 1))]
    return (*far, *near)


def path_coordinates(
    theta_rad: float, distance_m: float, xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Along-path coordinate c and signed offset o (m) of base-frame points ``xy`` (..., 2)
    relative to the linear path at (theta, r)."""
    n, u = _frame(theta_rad)
    xy = np.asarray(xy, dtype=float)
    return xy @ u, xy @ n - distance_m


def region_of(task: Task, xy: np.ndarray) -> int | None:
    """Index of the region of ``task`` containing the point ``xy`` (2,), or None."""
    c, o = path_coordinates(task.theta_rad, task.distance_m, xy)
    for region in obstacle_regions():
        lo, hi = region.c_range
        olo, ohi = region.offset_range
        eps = 1e-9
        if lo - eps <= c <= hi + eps and olo - eps <= region.side * o <= ohi + eps:
            return region.index
    return None


def distance_to_path(theta_rad: float, distance_m: float, length_m: float, xy: np.ndarray):
    """Distance (m) of base-frame points ``xy`` (..., 2) to the linear path segment."""
    c, o = path_coordinates(theta_rad, distance_m, xy)
    excess = np.maximum(np.abs(c) - 0.5 * length_m, 0.0)
    return np.hypot(excess, o)


def swept_radius(target: str) -> float:
    """Radius (m) about the path swept by the pad and the target on it."""
    return max(PAD_HALF_DIAGONAL_M, get_object(target).footprint_radius)


def place_obstacles(
    theta_rad: float,
    distance_m: float,
    length_m: float,
    target: str,
    rng: np.random.Generator,
) -> tuple[Obstacle, ...]:
    """Place the paper's three obstacles beside the linear path by the module's rule.

    Deterministic given the state of ``rng``. Raises DyngraspError if no valid placement
    is found (the path too close to the base for the near-side regions and the far side
    too crowded).
    """
    regions = obstacle_regions()
    specs = [get_object(name) for name in OBSTACLE_NAMES]
    clearance = swept_radius(target)
    n, u = _frame(theta_rad)
    for _ in range(_PLACEMENT_TRIES):
        chosen = rng.choice(len(regions), size=len(specs), replace=False)
        placed: list[tuple[np.ndarray, float, float]] = []
        for spec, k in zip(specs, chosen, strict=True):
            region = regions[int(k)]
            for _ in range(_POSITION_TRIES):
                c = rng.uniform(*region.c_range)
                o = rng.uniform(*region.offset_range)
                yaw = rng.uniform(-math.pi, math.pi)
                xy = (distance_m + region.side * o) * n + c * u
                fp = spec.footprint_radius
                if np.hypot(*xy) < BASE_KEEPOUT_RADIUS_M + fp:
                    continue
                if distance_to_path(theta_rad, distance_m, length_m, xy) < clearance + fp:
                    continue
                if any(np.hypot(*(xy - q)) < fp + fq for q, fq, _ in placed):
                    continue
                placed.append((xy, fp, yaw))
                break
            else:
                break
        if len(placed) == len(specs):
            return tuple(
                Obstacle(
                    spec.name,
                    (
                        float(xy[0]),
                        float(xy[1]),
                        0.5 * spec.height,
                        *(float(q) for q in yaw_quat(yaw)),
                    ),
                )
                for spec, (xy, _, yaw) in zip(specs, placed, strict=True)
            )
    raise DyngraspError(
        f"could not place the obstacles beside the path at r = {distance_m:.3f} m for target "
        f"{target!r}: use a larger distance"
    )


def slab_pose(
    task: Task,
    width_m: float = SLAB_SIZE_M[1],
) -> tuple[
    tuple[float, float, float], tuple[float, float, float, float], tuple[float, float, float]
]:
    """The top slab of ``task``: (centre xyz (m), quaternion xyzw, full size xyz (m)).

    The slab is a box of ``SLAB_SIZE_M`` (1 m along the path, 0.10 m across, 0.02 m
    thick; its length follows ``task.length_m``) in its own frame, rotated by the yaw
    ``theta + pi/2`` so that its x axis runs along the path, centred over the path
    midpoint ``r n``, its bottom face ``SLAB_CLEARANCE_M`` = 0.40 m above the pad's top
    face (the higher end of the pad, 0.01 + 0.01 m for a pad on the floor: centre z 0.43).
    ``width_m`` (m) replaces the 0.10 m across (the original's code built 0.08 m).
    Defined for the linear family of paths only.
    """
    if get_scenario(task.scenario).path != PATH_CHORD:
        raise DyngraspError(
            f"scenario {task.scenario!r} has no straight path to put a slab over: use scenario slab"
        )
    n, _ = _frame(task.theta_rad)
    pad_top = max(task.z_start_m, task.z_end_m) + 0.5 * PAD_SIZE_M[2]
    size = (task.length_m, float(width_m), SLAB_SIZE_M[2])
    centre = (
        float(task.distance_m * n[0]),
        float(task.distance_m * n[1]),
        pad_top + SLAB_CLEARANCE_M + 0.5 * size[2],
    )
    quat = tuple(float(q) for q in yaw_quat(task.theta_rad + 0.5 * math.pi))
    return centre, quat, size


#: Clearance (m) required between the robot at home and the slab.
HOME_CLEARANCE_M = 0.02


@functools.cache
def _robot_at_home(robot: str) -> tuple[int, int]:
    """A PyBullet client holding ``robot`` at its home configuration (one per process)."""
    from dyngrasp.bullet import connect_direct, joint_indices, quiet_stdout
    from dyngrasp.bullet import pybullet as p
    from dyngrasp.robots import get_robot

    spec = get_robot(robot)
    client = connect_direct()
    with quiet_stdout():
        arm = p.loadURDF(str(spec.urdf_path), useFixedBase=True, physicsClientId=client)
    for j, q in zip(joint_indices(arm, spec.arm_joints, client), spec.home, strict=True):
        p.resetJointState(arm, j, float(q), physicsClientId=client)
    return client, arm


def slab_clear_of_home(task: Task) -> bool:
    """Is ``task``'s slab at least ``HOME_CLEARANCE_M`` away from every link of the robot
    at its home configuration? (A slab through the arm at home would start in collision.)"""
    from dyngrasp.bullet import pybullet as p

    client, arm = _robot_at_home(task.robot)
    centre, quat, size = slab_pose(task)
    shape = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=[0.5 * v for v in size], physicsClientId=client
    )
    slab = p.createMultiBody(
        0, shape, basePosition=centre, baseOrientation=quat, physicsClientId=client
    )
    try:
        near = p.getClosestPoints(arm, slab, HOME_CLEARANCE_M, physicsClientId=client)
    finally:
        p.removeBody(slab, physicsClientId=client)
    return len(near) == 0
