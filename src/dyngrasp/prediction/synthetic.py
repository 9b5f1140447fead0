"""Synthetic conveyor tracks in closed form, for tuning and evaluating predictors.

They follow the paper's motions (see ``REFERENCE.md``, path length ``l = 1`` m) but are
self-contained closed forms of time, independent of :mod:`dyngrasp.motions`:

* ``line``: a chord of length l perpendicular to the ray at angle theta from the base, at
  distance r in [0.3, 0.7] m, constant speed in [1, 5] cm/s;
* ``circle``: an arc of length l around the base at radius r in [0.3, 0.7] m, speed in
  [2, 3] cm/s; the object turns with the path (yaw rate ``d * speed / r``);
* ``sinusoid``: the line plus a radial sine of amplitude l/8 and spatial period l/3,
  advancing 1 cm/s along the chord;
* ``ramp``: the line with the speed rising linearly in time from 3 to 5 cm/s over the
  path (25 s);
* ``zdrift``: the line at 5 cm/s with the height going linearly from z_start to z_end,
  each uniform in [0.01, 0.4] m.

Positions are metres in the robot base frame, times seconds from the start of the path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose, yaw_quat

__all__ = [
    "TRACK_KINDS",
    "Observations",
    "Track",
    "make_track",
    "observe",
    "standard_tracks",
]

TRACK_KINDS = ("line", "circle", "sinusoid", "ramp", "zdrift")
PATH_LENGTH_M = 1.0
OBJECT_Z_M = 0.05


@dataclass(frozen=True)
class Track:
    """A closed-form object motion: ``positions(t)`` (N, 3) m and ``yaw(t)`` (N,) rad."""

    kind: str
    duration_s: float
    position_fn: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    yaw_fn: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    params: dict = field(default_factory=dict)

    def positions(self, t: np.ndarray) -> np.ndarray:
        return self.position_fn(np.asarray(t, dtype=float).reshape(-1))

    def yaw(self, t: np.ndarray) -> np.ndarray:
        return self.yaw_fn(np.asarray(t, dtype=float).reshape(-1))

    def poses(self, t: np.ndarray) -> np.ndarray:
        """True poses (N, 7) ``[x, y, z, qx, qy, qz, qw]`` at times ``t`` (s)."""
        return np.concatenate([self.positions(t), yaw_quat(self.yaw(t))], axis=1)

    def pose(self, t: float) -> Pose:
        """True pose at time ``t`` (s); usable as the oracle's ``fn``."""
        return Pose.from_list(self.poses(np.array([t]))[0])


def _chord_frame(theta: float, r: float, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    radial = np.array([np.cos(theta), np.sin(theta), 0.0])
    tangent = d * np.array([-np.sin(theta), np.cos(theta), 0.0])
    start = r * radial - 0.5 * PATH_LENGTH_M * tangent + np.array([0.0, 0.0, OBJECT_Z_M])
    return start, tangent, radial


def make_track(kind: str, rng: np.random.Generator) -> Track:
    """One random track of ``kind`` (one of :data:`TRACK_KINDS`)."""
    theta = float(rng.uniform(0.0, 2.0 * np.pi))
    r = float(rng.uniform(0.3, 0.7))
    d = int(rng.choice([-1, 1]))
    yaw0 = float(rng.uniform(-np.pi, np.pi))
    length = PATH_LENGTH_M
    start, tangent, radial = _chord_frame(theta, r, d)

    def const_yaw(t: np.ndarray) -> np.ndarray:
        return np.full(t.shape, yaw0)

    if kind == "line":
        v = float(rng.uniform(0.01, 0.05))

        def pos(t: np.ndarray) -> np.ndarray:
            return start + (v * t)[:, None] * tangent

        return Track(kind, length / v, pos, const_yaw, {"speed": v, "theta": theta, "r": r})
    if kind == "circle":
        v = float(rng.uniform(0.02, 0.03))

        def pos(t: np.ndarray) -> np.ndarray:
            a = theta + d * v * t / r
            return np.stack([r * np.cos(a), r * np.sin(a), np.full(t.shape, OBJECT_Z_M)], 1)

        def yaw(t: np.ndarray) -> np.ndarray:
            return yaw0 + d * v * t / r

        return Track(kind, length / v, pos, yaw, {"speed": v, "theta": theta, "r": r, "d": d})
    if kind == "sinusoid":
        v, amp, period = 0.01, length / 8.0, length / 3.0

        def pos(t: np.ndarray) -> np.ndarray:
            s = v * t
            lateral = amp * np.sin(2.0 * np.pi * s / period)
            return start + s[:, None] * tangent + lateral[:, None] * radial

        return Track(kind, length / v, pos, const_yaw, {"speed": v, "theta": theta, "r": r})
    if kind == "ramp":
        v0, v1 = 0.03, 0.05
        acc = (v1 * v1 - v0 * v0) / (2.0 * length)

        def pos(t: np.ndarray) -> np.ndarray:
            s = v0 * t + 0.5 * acc * t * t
            return start + s[:, None] * tangent

        return Track(kind, (v1 - v0) / acc, pos, const_yaw, {"v0": v0, "v1": v1, "acc": acc})
    if kind == "zdrift":
        v = 0.05
        z0, z1 = (float(x) for x in rng.uniform(0.01, 0.4, size=2))

        def pos(t: np.ndarray) -> np.ndarray:
            s = v * t
            p = start + s[:, None] * tangent
            p[:, 2] = z0 + (z1 - z0) * s / length
            return p

        return Track(kind, length / v, pos, const_yaw, {"speed": v, "z0": z0, "z1": z1})
    raise DyngraspError(f"unknown track kind {kind!r}; choose from {', '.join(TRACK_KINDS)}")


def standard_tracks(n_per_kind: int = 4, seed: int = 0) -> list[Track]:
    """``n_per_kind`` random tracks of every kind in :data:`TRACK_KINDS`, reproducibly."""
    rng = np.random.default_rng(seed)
    return [make_track(kind, rng) for kind in TRACK_KINDS for _ in range(n_per_kind)]


@dataclass(frozen=True)
class Observations:
    """Sampled observations of a track: times (N,) s and poses (N, 7)."""

    t: np.ndarray
    poses: np.ndarray


def observe(
    track: Track,
    rate_hz: float = 5.0,
    noise_m: float = 0.0,
    yaw_noise_rad: float = 0.0,
    jitter_s: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Observations:
    """Observe ``track`` at ``rate_hz`` with Gaussian position noise ``noise_m`` (m, per
    axis), yaw noise ``yaw_noise_rad`` and uniform time-stamp jitter ``±jitter_s`` (s)."""
    rng = np.random.default_rng(0) if rng is None else rng
    t = np.arange(0.0, track.duration_s + 1e-9, 1.0 / rate_hz)
    if jitter_s > 0:
        t = np.clip(t + rng.uniform(-jitter_s, jitter_s, t.shape), 0.0, track.duration_s)
        t = np.sort(t)
    p = track.positions(t) + rng.normal(0.0, noise_m, (t.size, 3)) * (noise_m > 0)
    yaw = track.yaw(t) + rng.normal(0.0, yaw_noise_rad, t.shape) * (yaw_noise_rad > 0)
    return Observations(t, np.concatenate([p, yaw_quat(yaw)], axis=1))
