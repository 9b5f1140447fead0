"""Timed joint trajectories, sampled on a fixed clock for execution.

A :class:`JointTrajectory` holds samples every ``dt`` seconds starting at absolute
simulated time ``t0`` (s): positions (rad) and velocities (rad/s) of the arm joints.
Before ``t0`` it gives its first sample, after its end its last one (at rest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

EXECUTION_DT = 1.0 / 240.0


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    t0: float
    dt: float
    positions: np.ndarray
    velocities: np.ndarray

    @property
    def duration(self) -> float:
        return (len(self.positions) - 1) * self.dt

    @property
    def end_time(self) -> float:
        return self.t0 + self.duration

    @property
    def goal(self) -> np.ndarray:
        return self.positions[-1]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at absolute time ``t`` (linear between samples)."""
        s = (t - self.t0) / self.dt
        n = len(self.positions)
        if s <= 0:
            return self.positions[0].copy(), self.velocities[0].copy()
        if s >= n - 1:
            return self.positions[-1].copy(), np.zeros_like(self.velocities[-1])
        i = int(s)
        f = s - i
        q = (1 - f) * self.positions[i] + f * self.positions[i + 1]
        v = (1 - f) * self.velocities[i] + f * self.velocities[i + 1]
        return q, v

    def positions_at(self, times: np.ndarray) -> np.ndarray:
        """Positions (N, dof) at absolute times ``times`` (N,) s, each the one
        :meth:`sample` gives."""
        return self._at(times, self.positions, self.positions[-1])

    def velocities_at(self, times: np.ndarray) -> np.ndarray:
        """Velocities (N, dof) at absolute times ``times`` (N,) s, each the one
        :meth:`sample` gives (zero from the end on)."""
        return self._at(times, self.velocities, np.zeros_like(self.velocities[-1]))

    def _at(self, times: np.ndarray, rows: np.ndarray, after: np.ndarray) -> np.ndarray:
        """``rows`` (samples, dof) interpolated at ``times`` as :meth:`sample` does: the
        first row before ``t0``, ``after`` from the end on."""
        s = (np.asarray(times, float) - self.t0) / self.dt
        last = len(rows) - 1
        inside = (s > 0) & (s < last)
        i = np.where(inside, s, 0.0).astype(np.int64)
        f = (s - i)[:, None]
        q = (1 - f) * rows[i] + f * rows[np.minimum(i + 1, last)]
        q[s >= last] = after
        q[s <= 0] = rows[0]
        return q

    def joined(self, later: JointTrajectory, t: float) -> JointTrajectory:
        """This trajectory from ``t`` (s) until ``later.t0``, then ``later``: ``later``
        begun early with this one's samples (every ``later.dt``), so that a command of it
        is continuous however soon after ``t`` it takes effect. ``later`` itself where
        ``t`` is not before its start."""
        k = int(np.ceil((later.t0 - t) / later.dt - 1e-9))
        if k <= 0:
            return later
        times = later.t0 - later.dt * np.arange(k, 0, -1)
        return JointTrajectory(
            later.t0 - k * later.dt,
            later.dt,
            np.vstack([self.positions_at(times), later.positions]),
            np.vstack([self.velocities_at(times), later.velocities]),
        )

    def resting_end(self, t: float) -> int:
        """Which constant end :meth:`sample` gives at ``t``: -1 its first sample (``t`` at
        or before ``t0``), 1 its last at rest (at or after the end), 0 neither."""
        s = (t - self.t0) / self.dt
        if s <= 0:
            return -1
        return 1 if s >= len(self.positions) - 1 else 0

    @staticmethod
    def hold(q: np.ndarray, t0: float = 0.0) -> JointTrajectory:
        """Stay at ``q``."""
        q = np.asarray(q, float)
        return JointTrajectory(t0, EXECUTION_DT, q[None].copy(), np.zeros((1, len(q))))

    @staticmethod
    def from_waypoints(t0: float, times: np.ndarray, q: np.ndarray, dt: float = EXECUTION_DT):
        """Piecewise-cubic (C1) interpolation through waypoints ``q`` (K, dof) at ``times``
        (K,) relative to ``t0``, with velocities from the waypoint differences and zero at
        the end."""
        times = np.asarray(times, float)
        q = np.asarray(q, float)
        v = np.gradient(q, times, axis=0) if len(times) > 1 else np.zeros_like(q)
        v[-1] = 0.0
        spline = CubicHermiteSpline(times, q, v, axis=0)
        ts = np.arange(0.0, times[-1] + 1e-9, dt)
        return JointTrajectory(t0, dt, spline(ts), spline(ts, 1))
