"""The grid of TCP poses a reachability map is sampled on.

Frame: the robot base frame (origin at the base, z up), metres and radians. A TCP pose
``T`` (4, 4) is written in cylindrical coordinates of its position and Z-Y-Z angles of its
orientation relative to the vertical plane through the base axis and the TCP::

    p = (r cos phi, r sin phi, z),   R = Rz(phi) Rz(azimuth) Ry(elevation) Rz(roll)

* ``r`` >= 0 (m): horizontal distance from the base axis; ``z`` (m): height;
  ``phi``: the base angle of the position, ``atan2(y, x)``.
* ``azimuth`` in [-pi, pi) (periodic): the horizontal direction of the approach axis
  (TCP +z) measured from the outward radial direction, counter-clockwise: 0 approaches
  pointing away from the base, +-pi towards it.
* ``elevation`` in [0, pi]: the angle of the approach axis from +z: pi is a top-down
  approach, pi/2 horizontal, 0 pointing up.
* ``roll`` in [-pi, pi) (periodic): the rotation of the gripper about its approach axis.

Why this parameterisation:

* ``phi`` is left out of the grid. The floor, self collision and joint limits are all
  unchanged when the whole arm turns about the base axis, and the first joint of both the
  UR5 (+-2 pi) and the Mico (continuous) turns fully, so collision-free IK success of
  ``Rz(a) T`` equals that of ``T`` for every ``a``: the 6-D map is exactly a function of
  the other five coordinates. The resolution the original spent on base yaw (3 values)
  goes to the coordinates reachability depends on.
* The approach direction (azimuth, elevation) and the roll about it separate what
  matters most from what matters least: the last joint of both arms turns about the
  approach axis through its whole range, so a roll only changes collisions of the hand.
* Periodic axes wrap. The polar singularities (elevation 0 and pi, where only
  ``azimuth +- roll`` is defined) over-sample the top-down and straight-up orientations
  rather than under-sampling anything; top-down is the most common grasp, so its extra
  samples are not wasted. Across a pole the grid continues at ``azimuth + pi,
  roll + pi`` (see :func:`pole_neighbour`); the signed distance field uses it.

Grid points: ``r_i = i * r_step`` (i < n_r), ``z_j = z_min + j * z_step`` (j < n_z),
``azimuth_k = -pi + 2 pi k / n_azimuth``, ``elevation_l = pi l / (n_elevation - 1)``
(both poles included), ``roll_m = -pi + 2 pi m / n_roll``. Array axes are in the order
``(r, z, azimuth, elevation, roll)``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

import numpy as np

from dyngrasp.geometry import quat_to_matrix

POLE_EPS = 1e-9


@dataclass(frozen=True)
class ReachGrid:
    """Grid extents (m) and sizes; see the module docstring for the coordinates."""

    r_step: float
    n_r: int
    z_min: float
    z_step: float
    n_z: int
    n_azimuth: int
    n_elevation: int
    n_roll: int

    def __post_init__(self) -> None:
        for name in ("n_r", "n_z", "n_elevation"):
            if getattr(self, name) < 2:
                raise ValueError(f"ReachGrid.{name} must be >= 2")
        for name in ("n_azimuth", "n_roll"):
            n = getattr(self, name)
            if n < 2 or n % 2:
                raise ValueError(f"ReachGrid.{name} must be even and >= 2 (pole symmetry)")
        if self.r_step <= 0 or self.z_step <= 0:
            raise ValueError("ReachGrid steps must be > 0")

    @property
    def shape(self) -> tuple[int, int, int, int, int]:
        return (self.n_r, self.n_z, self.n_azimuth, self.n_elevation, self.n_roll)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def r_max(self) -> float:
        return (self.n_r - 1) * self.r_step

    @property
    def z_max(self) -> float:
        return self.z_min + (self.n_z - 1) * self.z_step

    @property
    def angle_steps(self) -> tuple[float, float, float]:
        """Steps (rad) of azimuth, elevation and roll."""
        return (
            2 * np.pi / self.n_azimuth,
            np.pi / (self.n_elevation - 1),
            2 * np.pi / self.n_roll,
        )

    def axis(self, name: str) -> np.ndarray:
        """Grid values of axis ``name`` (m or rad)."""
        if name == "r":
            return self.r_step * np.arange(self.n_r)
        if name == "z":
            return self.z_min + self.z_step * np.arange(self.n_z)
        if name == "azimuth":
            return -np.pi + 2 * np.pi * np.arange(self.n_azimuth) / self.n_azimuth
        if name == "elevation":
            return np.linspace(0.0, np.pi, self.n_elevation)
        if name == "roll":
            return -np.pi + 2 * np.pi * np.arange(self.n_roll) / self.n_roll
        raise KeyError(name)

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> ReachGrid:
        return ReachGrid(**{k: d[k] for k in ReachGrid.__dataclass_fields__})

    def key(self) -> str:
        """A short hash of the grid (names checkpoint directories)."""
        return hashlib.sha1(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:10]


#: Shipped grids. Extents: the TCP reaches 1.07 m from the base axis and 1.15 m up on
#: the UR5 (0.23 m past the wrist), 0.71 m and 0.98 m on the Mico (from 2e5 random
#: configurations); the grids cover r in [0, 1.05] x z in [0, 1.15] m and
#: [0, 0.72] x [0, 0.96] m, anything further getting the edge value minus the distance.
#: Steps: 5 cm (UR5) and 4 cm (Mico, a smaller arm) in r and z, 10 degrees in azimuth
#: and elevation, 15 degrees in roll, which matters least: away from the floor 0.1 % of
#: roll-neighbour cells differ (the hand only turns about its approach axis), near it
#: about 4 % (a finger swings into the floor), against 2-5 % of azimuth and 6 % of
#: elevation neighbours. Each step was checked by the benchmark: going from a coarse
#: grid (8k cells) to a medium one (0.9M: 7.5 cm, 15 degrees) to these (8.7M / 7.8M
#: cells) the held-out AUC goes 0.978 -> 0.9988 -> 0.9993 (UR5) and 0.967 -> 0.9974 ->
#: 0.9990 (Mico), the finer grids mostly sharpening the floor boundary where grasps are.
GRIDS = {
    "ur5": ReachGrid(0.05, 22, 0.0, 0.05, 24, 36, 19, 24),
    "mico": ReachGrid(0.04, 19, 0.0, 0.04, 25, 36, 19, 24),
}
#: Coarse grids for tests and smoke runs (seconds to label).
QUICK_GRIDS = {
    "ur5": ReachGrid(0.15, 8, 0.0, 0.2, 6, 8, 5, 4),
    "mico": ReachGrid(0.12, 7, 0.0, 0.2, 5, 8, 5, 4),
}
GENERIC_GRID = ReachGrid(0.05, 22, 0.0, 0.05, 24, 36, 19, 24)
GENERIC_QUICK_GRID = ReachGrid(0.15, 8, 0.0, 0.2, 6, 8, 5, 4)


def default_grid(robot: str, quick: bool = False) -> ReachGrid:
    """The grid used for ``robot`` (its name); other robots get the UR5-sized grid."""
    if quick:
        return QUICK_GRIDS.get(robot, GENERIC_QUICK_GRID)
    return GRIDS.get(robot, GENERIC_GRID)


def rz(angle: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) about z by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    out[..., 2, 2] = 1.0
    return out


def ry(angle: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) about y by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0], out[..., 0, 2], out[..., 2, 0], out[..., 2, 2] = c, s, -s, c
    out[..., 1, 1] = 1.0
    return out


def poses_from_coordinates(r, z, phi, azimuth, elevation, roll) -> np.ndarray:
    """TCP poses (N, 4, 4) in the base frame from broadcastable coordinate arrays."""
    r, z, phi, azimuth, elevation, roll = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (r, z, phi, azimuth, elevation, roll))
    )
    shape = r.shape
    t = np.zeros(shape + (4, 4))
    t[..., :3, :3] = rz(phi + azimuth) @ ry(elevation) @ rz(roll)
    t[..., 0, 3] = r * np.cos(phi)
    t[..., 1, 3] = r * np.sin(phi)
    t[..., 2, 3] = z
    t[..., 3, 3] = 1.0
    return t.reshape(-1, 4, 4)


def pose_coordinates(poses) -> tuple[np.ndarray, ...]:
    """``(r, z, phi, azimuth, elevation, roll)`` (N,) each of TCP poses (N, 4, 4).

    Angles wrapped to [-pi, pi) (elevation in [0, pi]). At a pole (approach exactly
    vertical) roll is set to 0 and azimuth carries the whole rotation about z.
    """
    t = np.asarray(poses, float).reshape(-1, 4, 4)
    x, y, z = t[:, 0, 3], t[:, 1, 3], t[:, 2, 3]
    r = np.hypot(x, y)
    phi = np.arctan2(y, x)
    cos_e = np.clip(t[:, 2, 2], -1.0, 1.0)
    elevation = np.arccos(cos_e)
    pole = np.hypot(t[:, 0, 2], t[:, 1, 2]) < POLE_EPS
    # Off the poles: heading of the approach, roll from the bottom row of R.
    heading = np.arctan2(t[:, 1, 2], t[:, 0, 2])
    roll = np.arctan2(t[:, 2, 1], -t[:, 2, 0])
    # On a pole R = Rz(heading) Ry(0 or pi): heading from the x column, roll 0.
    sign = np.where(cos_e >= 0, 1.0, -1.0)
    pole_heading = np.arctan2(sign * t[:, 1, 0], sign * t[:, 0, 0])
    heading = np.where(pole, pole_heading, heading)
    roll = np.where(pole, 0.0, roll)
    azimuth = _wrap(heading - phi)
    return r, z, phi, azimuth, elevation, _wrap(roll)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def pole_neighbour(azimuth, elevation, roll) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same orientation written with the elevation reflected through a pole:
    ``Rz(a) Ry(-e) Rz(g) = Rz(a + pi) Ry(e) Rz(g - pi)`` (and likewise about pi)."""
    return (
        _wrap(np.asarray(azimuth) + np.pi),
        -np.asarray(elevation),
        _wrap(np.asarray(roll) - np.pi),
    )


def ray_poses(grid: ReachGrid, r_index: np.ndarray, z_index: np.ndarray) -> np.ndarray:
    """Roll-0 TCP poses (P, n_azimuth, n_elevation, 4, 4) at positions ``(r_i, 0, z_j)``
    for index arrays ``r_index``, ``z_index`` (P,): every approach direction of the grid."""
    r = grid.axis("r")[np.asarray(r_index)][:, None, None]
    z = grid.axis("z")[np.asarray(z_index)][:, None, None]
    a = grid.axis("azimuth")[None, :, None]
    e = grid.axis("elevation")[None, None, :]
    poses = poses_from_coordinates(r, z, 0.0, a, e, 0.0)
    return poses.reshape(len(np.atleast_1d(r_index)), grid.n_azimuth, grid.n_elevation, 4, 4)


def sample_workspace_poses(grid: ReachGrid, n: int, rng) -> np.ndarray:
    """``n`` TCP poses (n, 4, 4) uniform in the grid's workspace: positions uniform in the
    cylinder ``r <= r_max``, ``z_min <= z <= z_max`` (any base angle), orientations
    uniform on SO(3) (continuous, not on grid points)."""
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    r = grid.r_max * np.sqrt(rng.uniform(size=n))
    phi = rng.uniform(-np.pi, np.pi, size=n)
    z = rng.uniform(grid.z_min, grid.z_max, size=n)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    t = np.zeros((n, 4, 4))
    t[:, :3, :3] = quat_to_matrix(q)
    t[:, 0, 3], t[:, 1, 3], t[:, 2, 3] = r * np.cos(phi), r * np.sin(phi), z
    t[:, 3, 3] = 1.0
    return t
