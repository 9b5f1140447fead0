"""A simulated pose sensor: what the controller is told about the target, and when.

The paper fed the true pose at 5 Hz. :class:`PoseSensor` models a camera and pose
estimator instead: frames are captured every ``1 / rate_hz`` s; each carries the true pose
perturbed by Gaussian noise (``noise_m`` per axis of position; a rotation vector with
``noise_rad`` per axis, applied in the world frame), is lost with probability ``dropout``,
and reaches the controller ``latency_s`` after its capture, stamped with its capture time
(the time a real camera driver reports). With the defaults it is the paper's sensor: the
exact pose, delivered at once, 5 Hz.

All randomness comes from the generator given (the trial derives it from the task seed),
and nothing is drawn when noise and dropout are zero, so the exact sensor leaves every other
random stream of a trial unchanged.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose, axis_angle_matrix, make_transform
from dyngrasp.options import option


@dataclass(frozen=True)
class PerceptionSpec:
    """The sensor: rate (Hz), noise (m and rad, standard deviations per axis), latency (s)
    and the probability that a frame is lost; the defaults are the trial options' (the
    paper's sensor), in SI units."""

    rate_hz: float = option("pose_rate_hz").default
    noise_m: float = option("pose_noise_mm").default / 1e3
    noise_rad: float = math.radians(option("pose_noise_deg").default)
    latency_s: float = option("pose_latency_ms").default / 1e3
    dropout: float = option("pose_dropout").default

    def __post_init__(self) -> None:
        checks = [
            (self.rate_hz > 0, "rate_hz must be > 0"),
            (self.noise_m >= 0, "noise_m must be >= 0"),
            (self.noise_rad >= 0, "noise_rad must be >= 0"),
            (self.latency_s >= 0, "latency_s must be >= 0"),
            (0 <= self.dropout < 1, "dropout is a probability in [0, 1)"),
        ]
        for ok, message in checks:
            if not ok:
                raise DyngraspError(f"{message} (got {self})")

    @property
    def exact(self) -> bool:
        """Noise-free frames, none lost (the paper's sensor, whatever the rate and latency)."""
        return self.noise_m == 0 and self.noise_rad == 0 and self.dropout == 0


class PoseSensor:
    """Frames of the target's pose: :meth:`capture` at the sensor's rate, :meth:`deliver`
    what has arrived."""

    def __init__(self, spec: PerceptionSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.period_s = 1.0 / spec.rate_hz
        self.next_capture_s = 0.0
        self._in_flight: deque[tuple[float, float, Pose | None]] = deque()

    def due(self, t: float) -> bool:
        """Is a frame to be captured at time ``t`` (s)?"""
        return t >= self.next_capture_s - 1e-9

    def capture(self, t: float, true_pose: Pose) -> None:
        """Capture a frame of ``true_pose`` at time ``t``."""
        self.next_capture_s += self.period_s
        pose: Pose | None = true_pose
        if self.spec.dropout > 0 and self.rng.random() < self.spec.dropout:
            pose = None
        elif not self.spec.exact:
            pose = self._perturb(true_pose)
        self._in_flight.append((t + self.spec.latency_s, t, pose))

    def next_arrival_s(self) -> float:
        """When (s) the next frame reaches the controller."""
        if self._in_flight:
            return self._in_flight[0][0]
        return self.next_capture_s + self.spec.latency_s

    def deliver(self, t: float) -> list[tuple[float, Pose | None]]:
        """The frames that have arrived by time ``t``: (capture time s, pose or None)."""
        out = []
        while self._in_flight and self._in_flight[0][0] <= t + 1e-9:
            _, stamp, pose = self._in_flight.popleft()
            out.append((stamp, pose))
        return out

    def _perturb(self, pose: Pose) -> Pose:
        m = pose.matrix()
        dp = self.rng.normal(0.0, self.spec.noise_m, 3) if self.spec.noise_m > 0 else np.zeros(3)
        rot = m[:3, :3]
        if self.spec.noise_rad > 0:
            rv = self.rng.normal(0.0, self.spec.noise_rad, 3)
            angle = float(np.linalg.norm(rv))
            if angle > 0:
                rot = axis_angle_matrix(rv / angle, angle) @ rot
        return Pose.from_matrix(make_transform(rot, m[:3, 3] + dp))
