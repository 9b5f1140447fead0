"""Batched lookup of a reachability map: multilinear interpolation of its signed distance.

``ReachabilityMap.load("ur5").value(poses)`` takes TCP poses (N, 4, 4) in the robot base
frame and returns (N,) values in metres of the field's metric (see
:mod:`dyngrasp.reachability.sdf`): positive where collision-free IK is expected to exist,
larger deeper inside the reachable set. Each pose is written in the grid's coordinates
(:mod:`dyngrasp.reachability.grid`) and the field is interpolated multilinearly over the
32 surrounding grid points. Azimuth and roll wrap (never clamped); elevation lies in
[0, pi], both poles being grid points. A position beyond the grid's r or z range takes the
value at the nearest grid face minus its distance (m) beyond the face.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import DATA_DIR, build_command, find_artifact
from dyngrasp.reachability.grid import POLE_EPS, ReachGrid
from dyngrasp.reachability.sdf import load_arrays, map_paths

MAP_DIR = DATA_DIR / "reachability"


def map_dir(robot: str) -> Path:
    """The folder of ``robot``'s map: the package's (:data:`MAP_DIR`) when it ships one,
    else the user's artifacts (:func:`dyngrasp.files.find_artifact`)."""
    return find_artifact("reachability", f"{robot}.npz").parent


#: Entries of a flattened 4x4 pose read by the lookup: R12, y, R21, R02, x, R20, R22, z.
_COLUMNS = np.array([6, 7, 9, 2, 3, 8, 10, 11], np.intp)
_CORNERS = (2,) * 5
_LOADED: dict[tuple, ReachabilityMap] = {}


def _robot_name(robot) -> str:
    return robot if isinstance(robot, str) else robot.name


class ReachabilityMap:
    """A loaded map: ``grid``, ``sdf`` (int8, ``grid.shape``), ``scale`` (m per unit),
    ``labels`` (bool, ``grid.shape``) and ``meta`` (the build parameters)."""

    def __init__(
        self,
        robot: str,
        grid: ReachGrid,
        sdf: np.ndarray,
        scale: float,
        labels: np.ndarray | None = None,
        meta: dict | None = None,
    ):
        self.robot = robot
        self.grid = grid
        self.sdf = np.asarray(sdf)
        if self.sdf.shape != grid.shape:
            raise ValueError(f"sdf {self.sdf.shape} does not match grid {grid.shape}")
        self.scale = float(scale)
        self.labels = labels
        self.meta = meta or {}
        self._prepare()

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, robot, directory: Path | str | None = None) -> ReachabilityMap:
        """The map of ``robot`` (a name or a RobotSpec) from ``directory`` (default
        :func:`map_dir`). Loaded maps are kept per process (keyed by the file and its
        modification time): treat them as read-only."""
        name = _robot_name(robot)
        npz, js = map_paths(Path(directory) if directory is not None else map_dir(name), name)
        if not npz.exists() or not js.exists():
            raise DyngraspError(
                f"no reachability map for robot {name!r} in {npz.parent}: build it with "
                f"{build_command(name)}"
            )
        key = (str(npz.resolve()), npz.stat().st_mtime_ns, js.stat().st_mtime_ns)
        cached = _LOADED.get(key)
        if cached is not None:
            return cached
        meta = json.loads(js.read_text())
        arrays = load_arrays(npz)
        grid = ReachGrid.from_dict(meta["grid"])
        m = cls(name, grid, arrays["sdf"], arrays["scale"], arrays["labels"], meta)
        for old in [k for k in _LOADED if k[0] == key[0]]:
            del _LOADED[old]
        _LOADED[key] = m
        return m

    def _prepare(self) -> None:
        g = self.grid
        # One extra wrapped slice on the periodic axes: index n is index 0.
        t = self.sdf.astype(np.float32) * np.float32(self.scale)
        t = np.concatenate([t, t[:, :, :1]], axis=2)
        t = np.concatenate([t, t[..., :1]], axis=4)
        self._table = np.ascontiguousarray(t).reshape(-1)
        shape = t.shape
        strides = np.array([np.prod(shape[k + 1 :]) for k in range(5)], float)
        self._strides = strides[None, :]
        corners = np.stack(np.meshgrid(*([[0, 1]] * 5), indexing="ij"), -1).reshape(-1, 5)
        self._offsets = (corners @ strides).astype(np.intp)[:, None]
        da, de, dg = g.angle_steps
        # Grid coordinates u = A a + b of the pose quantities a (see value()):
        # a = (sin elevation, r, heading, phi, atan2(R21, R20), elevation, z), where
        # roll = atan2(R21, -R20) = pi - atan2(R21, R20) (mod 2 pi).
        m = np.zeros((5, 7))
        m[0, 1] = 1 / g.r_step
        m[1, 6] = 1 / g.z_step
        m[2, 2], m[2, 3] = 1 / da, -1 / da
        m[3, 5] = 1 / de
        m[4, 4] = -1 / dg
        self._to_grid = m
        self._grid_origin = np.array([0.0, -g.z_min / g.z_step, np.pi / da, 0.0, 0.0])[:, None]
        self._periods = np.array([[g.n_azimuth], [g.n_roll]], float)
        self._hi = np.array([[g.n_r - 1], [g.n_z - 1]], float)
        self._max_lo = np.array(
            [g.n_r - 2, g.n_z - 2, g.n_azimuth - 1, g.n_elevation - 2, g.n_roll - 1], float
        )[:, None]
        self._steps = np.array([g.r_step, g.z_step])[:, None]

    # ------------------------------------------------------------------ lookup
    def value(self, poses) -> np.ndarray:
        """Interpolated signed distance (N,) (m) of TCP poses (N, 4, 4) (or one (4, 4))
        in the base frame; a pose with a non-finite entry is unreachable (-inf)."""
        t = np.asarray(poses, dtype=float).reshape(-1, 16)
        finite = np.isfinite(t).all(axis=1)
        if not finite.all():
            out = np.full(len(t), -np.inf)
            if finite.any():
                out[finite] = self.value(t[finite].reshape(-1, 4, 4))
            return out
        n = len(t)
        p = t[:, _COLUMNS].T
        # a: sin(elevation), r, heading of the approach, phi, atan2(R21, R20), elevation, z
        a = np.empty((7, n))
        np.hypot(p[0:2], p[3:5], out=a[0:2])
        np.arctan2(p[0:3], p[3:6], out=a[2:5])
        np.arctan2(a[0], p[6], out=a[5])
        a[6] = p[7]
        if a[0].min(initial=1.0) < POLE_EPS:
            pole = a[0] < POLE_EPS
            s = np.where(t[pole, 10] >= 0, 1.0, -1.0)
            a[2, pole] = np.arctan2(s * t[pole, 4], s * t[pole, 0])
            a[4, pole] = np.pi
        u = self._to_grid @ a + self._grid_origin
        u[2::2] %= self._periods  # azimuth and roll wrap
        inside = np.maximum(np.minimum(u[:2], self._hi), 0.0)
        beyond = u[:2] - inside
        u[:2] = inside
        lo = np.minimum(np.floor(u), self._max_lo)
        f = u - lo
        base = (self._strides @ lo).astype(np.intp)
        v = self._table.take(base + self._offsets).reshape(_CORNERS + (n,))
        for k in range(5):
            v = v[0] + f[k] * (v[1] - v[0])
        out = v.astype(float)
        if beyond.any():
            out -= np.hypot(*(beyond * self._steps))
        return out

    def cell_poses(self) -> np.ndarray:
        """TCP poses (grid.size, 4, 4) of every grid point, at base angle 0, in array order."""
        from dyngrasp.reachability.grid import poses_from_coordinates

        g = self.grid
        mesh = np.meshgrid(
            *(g.axis(a) for a in ("r", "z", "azimuth", "elevation", "roll")), indexing="ij"
        )
        r, z, a, e, rl = (m.reshape(-1) for m in mesh)
        return poses_from_coordinates(r, z, 0.0, a, e, rl)

    def summary(self) -> dict:
        """Grid, size and reachable fraction, JSON-ready."""
        return {
            "robot": self.robot,
            "grid": self.grid.to_dict(),
            "cells": self.grid.size,
            "reachable_fraction": None if self.labels is None else float(self.labels.mean()),
            "scale_m": self.scale,
        }
