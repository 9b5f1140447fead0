"""Conveyor motions as pure functions of time, derived from a :class:`Task`.

Frame and units: the robot base frame (origin at the base, z up), metres, seconds. Time
``t = 0`` is the start of the trial. The functions return the position of the pad centre;
the pad only translates: its orientation stays the identity in the base frame, so the
target keeps the yaw ``object_yaw_rad`` it was placed with.

Write ``theta`` for ``task.theta_rad``, ``r`` for ``distance_m``, ``l`` for
``length_m``, ``d`` for ``direction``, ``n = (cos theta, sin theta)`` for the outward
radial unit vector and ``u = (-sin theta, cos theta)`` for the counter-clockwise tangent.

The progress ``s(t)`` in [0, l] is the distance covered along the path's parameter:

* constant speed (all scenarios but varyspeed): ``s = v t`` with ``v = speed_mps`` and
  duration ``T = l / v``;
* varyspeed: constant acceleration from ``v0`` (see
  :func:`~dyngrasp.motions.scenarios.varyspeed_start_speed`; ``speed_mps - 0.02`` at the
  paper's speeds) to ``v1 = speed_mps``: ``s = v0 t + a t^2 / 2``, ``T = 2 l / (v0 + v1)``,
  ``a = (v1 - v0) / T``.

Before ``t = 0`` the pad rests at the start, after ``T`` at the end (velocity zero).

Path shapes, from ``c = d (s - l/2)``, the chord coordinate measured counter-clockwise:

* chord (linear, obstacles, slab, zmotion, varyspeed): ``p = r n + c u``, the chord of
  length l perpendicular to the ray at angle theta, its midpoint at ``r n``; it runs
  between the angles ``theta -+ atan(l / 2r)``, counter-clockwise about the base for
  ``d = +1``.
* circle (circular): ``p = r (cos phi, sin phi)`` with ``phi = theta + d s / r``: an arc
  of length l about the base at radius r starting at angle theta.
* sine (sinusoid): the chord plus a radial offset ``A sin(2 pi (c + l/2) / P) n`` with
  amplitude ``A = l / 8`` and spatial period ``P = l / 3``. The offset is a function of
  the counter-clockwise chord coordinate, so the path's shape does not depend on d: the
  d = -1 motion is the time reversal of the d = +1 motion (the original code mirrored it
  through the base). The chord coordinate advances at ``speed_mps``, so the speed along
  the curve is ``speed_mps * sqrt(1 + (dA/dc)^2)``, up to 2.6 times higher.

Height: the pad-centre z goes linearly in the progress from ``z_start_m`` to ``z_end_m``
(both 0.01, the pad lying on the floor, except in zmotion). For zmotion the horizontal
motion is the chord at ``speed_mps``; the vertical rate adds to it.
"""

from __future__ import annotations

import math

import numpy as np

from dyngrasp.motions.scenarios import PATH_CIRCLE, PATH_SINE, get_scenario, varyspeed_start_speed
from dyngrasp.motions.task import Task


class ConveyorMotion:
    """The pad-centre trajectory of ``task``; every method is vectorised over ``t`` (s):
    a time array of shape ``S`` gives positions / velocities of shape ``S + (3,)``."""

    def __init__(self, task: Task) -> None:
        if not isinstance(task, Task):
            raise TypeError(f"ConveyorMotion needs a Task, got {type(task).__name__}")
        self.task = task
        scenario = get_scenario(task.scenario)
        self.path = scenario.path
        l = task.length_m
        v1 = task.speed_mps
        v0 = varyspeed_start_speed(v1) if scenario.varying_speed else v1
        self._v0 = v0
        self._v1 = v1
        self._duration = 2.0 * l / (v0 + v1)
        self._accel = (v1 - v0) / self._duration
        th = task.theta_rad
        self._n = np.array([math.cos(th), math.sin(th)])
        self._u = np.array([-math.sin(th), math.cos(th)])

    @property
    def duration(self) -> float:
        """Time (s) to traverse the path: the trial's time limit."""
        return self._duration

    @property
    def start_speed_mps(self) -> float:
        """Speed (m/s) of the progress at ``t = 0``."""
        return self._v0

    @property
    def end_speed_mps(self) -> float:
        """Speed (m/s) of the progress at ``t = duration``."""
        return self._v1

    @property
    def amplitude_m(self) -> float:
        """Sinusoid amplitude A = l / 8 (m) (0 for the other paths)."""
        return self.task.length_m / 8.0 if self.path == PATH_SINE else 0.0

    @property
    def period_m(self) -> float:
        """Sinusoid spatial period P = l / 3 (m) along the chord."""
        return self.task.length_m / 3.0

    def progress(self, t: np.ndarray | float) -> np.ndarray:
        """Progress s(t) (m) along the path parameter, in [0, l], clamped at both ends."""
        tau = np.clip(np.asarray(t, dtype=float), 0.0, self._duration)
        s = self._v0 * tau + 0.5 * self._accel * tau * tau
        return np.minimum(s, self.task.length_m)

    def progress_rate(self, t: np.ndarray | float) -> np.ndarray:
        """ds/dt (m/s): the progress speed on [0, duration], 0 outside."""
        t = np.asarray(t, dtype=float)
        moving = (t >= 0.0) & (t <= self._duration)
        return np.where(moving, self._v0 + self._accel * np.clip(t, 0.0, self._duration), 0.0)

    def _offset(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sinusoid radial offset (m) and its derivative by c at chord coordinate c."""
        if self.path != PATH_SINE:
            return np.zeros_like(c), np.zeros_like(c)
        k = 2.0 * math.pi / self.period_m
        phase = k * (c + 0.5 * self.task.length_m)
        return self.amplitude_m * np.sin(phase), self.amplitude_m * k * np.cos(phase)

    def position(self, t: np.ndarray | float) -> np.ndarray:
        """Pad-centre position (m, base frame) at time ``t`` (s), shape ``(..., 3)``."""
        task = self.task
        s = self.progress(t)
        out = np.empty(s.shape + (3,))
        if self.path == PATH_CIRCLE:
            phi = task.theta_rad + task.direction * s / task.distance_m
            out[..., 0] = task.distance_m * np.cos(phi)
            out[..., 1] = task.distance_m * np.sin(phi)
        else:
            c = task.direction * (s - 0.5 * task.length_m)
            radial = task.distance_m + self._offset(c)[0]
            out[..., :2] = radial[..., None] * self._n + c[..., None] * self._u
        out[..., 2] = task.z_start_m + (task.z_end_m - task.z_start_m) * s / task.length_m
        return out

    def velocity(self, t: np.ndarray | float) -> np.ndarray:
        """Pad-centre velocity (m/s, base frame) at time ``t`` (s), shape ``(..., 3)``;
        zero before the start and after the end."""
        task = self.task
        s = self.progress(t)
        rate = self.progress_rate(t)
        out = np.empty(s.shape + (3,))
        if self.path == PATH_CIRCLE:
            phi = task.theta_rad + task.direction * s / task.distance_m
            w = task.direction * rate
            out[..., 0] = -w * np.sin(phi)
            out[..., 1] = w * np.cos(phi)
        else:
            c = task.direction * (s - 0.5 * task.length_m)
            c_rate = task.direction * rate
            slope = self._offset(c)[1]
            out[..., :2] = (c_rate * slope)[..., None] * self._n + c_rate[..., None] * self._u
        out[..., 2] = (task.z_end_m - task.z_start_m) * rate / task.length_m
        return out

    def start(self) -> np.ndarray:
        """Pad-centre position (m) at ``t = 0``."""
        return self.position(0.0)

    def end(self) -> np.ndarray:
        """Pad-centre position (m) at ``t = duration``."""
        return self.position(self._duration)
