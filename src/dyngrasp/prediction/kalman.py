"""Kalman-filter position predictor: constant velocity (cv) or constant acceleration (ca).

Model. Each axis x, y, z of the object position (m, robot base frame) is an independent
linear Gaussian system with state ``[p, v]`` (cv) or ``[p, v, a]`` (ca); the three axes
are stored as one ``(3, n)`` block, so the full state is 6-D or 9-D, ordered
``[px, py, pz, vx, vy, vz(, ax, ay, az)]`` by :attr:`KalmanPredictor.state`. Only the
position is measured, with white noise of standard deviation ``sigma`` (m) per axis.

Process noise is the continuous white-noise model: white acceleration of spectral density
``q`` (m^2/s^3) for cv, white jerk of spectral density ``q`` (m^2/s^5) for ca, discretised
exactly over each (possibly irregular) interval ``dt``::

    cv: Q = q [[dt^3/3, dt^2/2],
               [dt^2/2, dt    ]]
    ca: Q = q [[dt^5/20, dt^4/8, dt^3/6],
               [dt^4/8,  dt^3/3, dt^2/2],
               [dt^3/6,  dt^2/2, dt    ]]

Start-up. The first observation sets the position (variance ``sigma^2``), velocity 0; the
second sets the velocity to the finite difference of the first two (variance
``2 sigma^2 / dt^2``) and the acceleration to 0 with standard deviation ``accel_std0``
(m/s^2). From the third observation on, the filter runs the usual predict/update cycle.
The filter is :attr:`~dyngrasp.prediction.base.Predictor.ready` after two observations.

Prediction at a horizon ``h`` propagates the state mean only (no update):
``p + v h (+ a h^2 / 2)``.

Defaults (:data:`DEFAULTS`) were chosen with :func:`dyngrasp.prediction.tuning.tune` on
the synthetic conveyor tracks of :mod:`dyngrasp.prediction.synthetic` (lines 1-5 cm/s,
circles of radius 0.3-0.7 m at 2-3 cm/s, sinusoids of amplitude 0.125 m and period
0.333 m at 1 cm/s along the chord, a 3 -> 5 cm/s ramp over 25 s, lines with vertical
drift), observed at 5 Hz with 0 and 5 mm noise, minimising the mean 1 s prediction error
averaged over track kinds and both noise levels:

* ``sigma = 0.005`` m, a realistic pose-estimation noise. The steady-state filter depends
  only on ``q / sigma^2``, and the grid over ``sigma`` in {1, 5} mm found the same best
  ratio at both (cv: q 3.2e-7 at 1 mm, 1e-5 at 5 mm; ca: 1e-8 and 3.2e-7), within
  0.05 mm of objective; ``sigma`` is therefore set to the noise it stands for and ``q``
  tuned against it. The objective is dominated by the 5 mm noise case.
* cv ``q = 1e-5`` m^2/s^3 (velocity random walk of about 3 mm/s per sqrt(s)): best of a
  half-decade grid 1e-9..1e-2 (4.5 mm objective). Smaller q lags the turning velocity of
  circles and sinusoids, larger q passes the noise into the velocity.
* ca ``q = 3e-7`` m^2/s^5: best of the same grid (3.8 mm objective, against 4.5 mm for
  cv). Accelerations on these conveyors are at most about 4 mm/s^2 (sinusoid) and change
  over tens of seconds; a larger q lets noise into the acceleration, which ``h^2 / 2``
  amplifies at 2 s.
* ca ``accel_std0 = 0.003`` m/s^2: about the largest conveyor acceleration (sinusoid
  4.4 mm/s^2, circle of radius 0.3 m at 3 cm/s 3 mm/s^2). The objective falls slowly
  with a tighter prior (3.70 mm at 0.001, 3.81 at 0.003, 3.90 at 0.01); 0.003 keeps
  the prior honest for those accelerations at a cost of 0.1 mm.

Set ``sigma`` to the real observation noise when it is known: for noise-free
observations (the paper's simulation) ``sigma = 0.0005`` cuts the ca errors on sinusoids
from 5.2 to 1.1 mm (1 s) and on circles from 0.6 to 0.1 mm, but the same setting doubles
the errors under 5 mm noise (12.6 mm at 1 s), so the default assumes noisy observations.

The measured errors per track kind are listed in :mod:`dyngrasp.prediction.tuning`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.prediction.base import Predictor

__all__ = [
    "DEFAULTS",
    "KalmanPredictor",
    "OriginalCircularKalmanPredictor",
    "OriginalKalmanPredictor",
    "process_noise",
    "transition",
]

DEFAULTS: dict[str, dict[str, float]] = {
    "cv": {"q": 1e-5, "sigma": 0.005, "accel_std0": 0.003},
    "ca": {"q": 3e-7, "sigma": 0.005, "accel_std0": 0.003},
}
"""Per model: white-noise spectral density ``q``, measurement std ``sigma`` (m) and
initial acceleration std ``accel_std0`` (m/s^2; unused by cv)."""

_ORDER = {"cv": 2, "ca": 3}


def transition(n: int, dt: float) -> np.ndarray:
    """State transition (n, n) over ``dt`` s for a per-axis state of ``n`` derivatives."""
    f = np.eye(n)
    if n >= 2:
        f[0, 1] = dt
    if n >= 3:
        f[1, 2] = dt
        f[0, 2] = 0.5 * dt * dt
    return f


def process_noise(n: int, dt: float) -> np.ndarray:
    """Unit-density continuous white-noise process covariance (n, n) over ``dt`` s.

    ``n = 2``: white acceleration (cv); ``n = 3``: white jerk (ca). Multiply by ``q``.
    """
    if n == 2:
        return np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    if n == 3:
        return np.array(
            [
                [dt**5 / 20.0, dt**4 / 8.0, dt**3 / 6.0],
                [dt**4 / 8.0, dt**3 / 3.0, dt**2 / 2.0],
                [dt**3 / 6.0, dt**2 / 2.0, dt],
            ]
        )
    raise DyngraspError(f"process noise is defined for 2 (cv) or 3 (ca) states, got {n}")


def _per_axis(value: float | Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    v = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise DyngraspError(f"{name} must be finite and >= 0 (scalar or per axis), got {value}")
    return v


class KalmanPredictor(Predictor):
    """Kalman-filter predictor of object position, plus yaw-rate extrapolation.

    Parameters
    ----------
    model:
        ``'cv'`` (constant velocity, 6-D state) or ``'ca'`` (constant acceleration, 9-D).
    q:
        Spectral density of the white acceleration (cv, m^2/s^3) or jerk (ca, m^2/s^5);
        scalar or one per axis. Default from :data:`DEFAULTS`.
    sigma:
        Position measurement noise std (m), scalar or per axis, at least 1e-6.
    accel_std0:
        Prior std of the initial acceleration (m/s^2), ca only.
    yaw_window:
        Observations used by the yaw-rate fit (see :class:`~.base.YawRateEstimator`).
    """

    source_name = "kf"

    def __init__(
        self,
        model: str = "ca",
        q: float | Sequence[float] | None = None,
        sigma: float | Sequence[float] | None = None,
        accel_std0: float | None = None,
        yaw_window: int = 10,
    ) -> None:
        if model not in _ORDER:
            raise DyngraspError(f"Kalman model must be 'cv' or 'ca', got {model!r}")
        d = DEFAULTS[model]
        self.model = model
        self._k = _ORDER[model]
        self.q = _per_axis(d["q"] if q is None else q, "q")
        self.sigma = _per_axis(d["sigma"] if sigma is None else sigma, "sigma")
        if np.any(self.sigma < 1e-6):
            raise DyngraspError(f"sigma must be at least 1e-6 m, got {sigma}")
        self.accel_std0 = float(d["accel_std0"] if accel_std0 is None else accel_std0)
        if not np.isfinite(self.accel_std0) or self.accel_std0 < 0:
            raise DyngraspError(f"accel_std0 must be finite and >= 0, got {accel_std0}")
        super().__init__(yaw_window=yaw_window)

    def _reset_position(self) -> None:
        self._x = np.zeros((3, self._k))
        self._p = np.zeros((3, self._k, self._k))
        self._t_prev: float | None = None
        self._z_prev: np.ndarray | None = None
        self._steps = 0

    def _update_position(self, t: float, z: np.ndarray) -> None:
        r = self.sigma**2
        if self._steps == 0:
            self._x[:] = 0.0
            self._x[:, 0] = z
            self._p[:] = 0.0
            self._p[:, 0, 0] = r
        elif self._steps == 1:
            dt = t - self._t_prev
            self._x[:] = 0.0
            self._x[:, 0] = z
            self._x[:, 1] = (z - self._z_prev) / dt
            self._p[:] = self.q[:, None, None] * process_noise(self._k, dt)
            self._p[:, 0, 0] += r
            self._p[:, 0, 1] += r / dt
            self._p[:, 1, 0] += r / dt
            self._p[:, 1, 1] += 2.0 * r / dt**2
            if self._k == 3:
                self._p[:, 2, 2] += self.accel_std0**2
        else:
            dt = t - self._t_prev
            f = transition(self._k, dt)
            self._x = self._x @ f.T
            self._p = f @ self._p @ f.T + self.q[:, None, None] * process_noise(self._k, dt)
            s = self._p[:, 0, 0] + r
            gain = self._p[:, :, 0] / s[:, None]
            self._x += gain * (z - self._x[:, 0])[:, None]
            self._p -= gain[:, :, None] * self._p[:, 0, None, :]
            self._p = 0.5 * (self._p + np.swapaxes(self._p, 1, 2))
        self._t_prev = t
        self._z_prev = z
        self._steps += 1

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        h = horizons[:, None]
        out = self._x[None, :, 0] + self._x[None, :, 1] * h
        if self._k == 3:
            out = out + 0.5 * self._x[None, :, 2] * h * h
        return out

    def _velocity(self) -> np.ndarray:
        return self._x[:, 1]

    def acceleration(self) -> np.ndarray:
        """Estimated acceleration (3,) m/s^2 (zeros for the cv model)."""
        if self._k == 3:
            return self._x[:, 2].copy()
        return np.zeros(3)

    @property
    def state(self) -> np.ndarray:
        """Filter mean, 6-D (cv) or 9-D (ca): ``[p(3), v(3)(, a(3))]``."""
        return self._x.T.reshape(-1).copy()

    @property
    def covariance(self) -> np.ndarray:
        """Filter covariance (6, 6) or (9, 9), ordered as :attr:`state`."""
        n = self._k
        out = np.zeros((3 * n, 3 * n))
        for axis in range(3):
            idx = axis + 3 * np.arange(n)
            out[np.ix_(idx, idx)] = self._p[axis]
        return out

    def __repr__(self) -> str:
        return (
            f"KalmanPredictor(model={self.model!r}, q={self.q.tolist()}, "
            f"sigma={self.sigma.tolist()}, accel_std0={self.accel_std0})"
        )


#: The original code's filter (``REFERENCE.md``): measurement covariance R = 0.5 I (m^2),
#: a process covariance of 0.05 in every entry of its position-velocity block (cross-axis
#: terms included) and 0 for the accelerations, added once per update, and P0 = I.
ORIGINAL_R = 0.5
ORIGINAL_Q = 0.05


def original_filter_step(
    x: np.ndarray, p: np.ndarray, z: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One predict-and-update of the original code's filter over ``dt`` s: state ``x``
    (3 d,) ``[p(d), v(d), a(d)]`` with covariance ``p``, measured position ``z`` (d,); the
    constant-acceleration transition, the fixed Q (:data:`ORIGINAL_Q` on the whole
    position-velocity block) and R = :data:`ORIGINAL_R` I."""
    d = len(z)
    f = np.kron(transition(3, dt), np.eye(d))
    q = np.zeros((3 * d, 3 * d))
    q[: 2 * d, : 2 * d] = ORIGINAL_Q
    x = f @ x
    p = f @ p @ f.T + q
    s = p[:d, :d] + ORIGINAL_R * np.eye(d)
    gain = np.linalg.solve(s, p[:d, :]).T
    return x + gain @ (z - x[:d]), p - gain @ p[:d, :]


class OriginalKalmanPredictor(Predictor):
    """The original code's constant-acceleration Kalman filter, as it ran.

    One 9-D state ``[p(3), v(3), a(3)]`` (m, m/s, m/s^2, robot base frame) with full 9 x 9
    matrices: the first observation sets the position, velocity and acceleration zero,
    P = I; each later one predicts over its interval with the constant-acceleration
    transition, adds the fixed Q (:data:`ORIGINAL_Q` on the whole position-velocity block,
    whatever the interval), and updates with R = :data:`ORIGINAL_R` I. The large R against
    Q makes its velocity estimate lag. It predicts from the first observation on, as the
    original did (a static object at first). Orientation as every predictor here (yaw-rate
    extrapolation; the original returned the last observed orientation).
    """

    source_name = "kf"

    min_observations = 1

    def _reset_position(self) -> None:
        self._x = np.zeros(9)
        self._p = np.eye(9)
        self._t_prev: float | None = None

    def _update_position(self, t: float, z: np.ndarray) -> None:
        if self._t_prev is None:
            self._x = np.concatenate([z, np.zeros(6)])
            self._p = np.eye(9)
        else:
            self._x, self._p = original_filter_step(self._x, self._p, z, t - self._t_prev)
        self._t_prev = t

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        h = horizons[:, None]
        return self._x[None, :3] + self._x[None, 3:6] * h + 0.5 * self._x[None, 6:] * h * h

    def _velocity(self) -> np.ndarray:
        return self._x[3:6]


class OriginalCircularKalmanPredictor(Predictor):
    """The original code's filter of circular motion (its ``dynamic_circular`` runs): the
    filter of :class:`OriginalKalmanPredictor` on one coordinate, the angle (rad) of the
    object about the robot base's z axis.

    The first observation sets the radius (m, in the base's xy plane) and the angle, with
    angular velocity and acceleration zero, P = I; each later one feeds its angle,
    unwrapped to the nearest turn of the previous one. A prediction is on the circle of
    that radius at the predicted angle, at the latest observed height; the velocity is
    the tangential one, radius times angular rate.
    """

    source_name = "kf"

    min_observations = 1

    def _reset_position(self) -> None:
        self._x = np.zeros(3)
        self._p = np.eye(3)
        self._radius = 0.0
        self._z = 0.0
        self._last_angle = 0.0
        self._t_prev: float | None = None

    def _update_position(self, t: float, z: np.ndarray) -> None:
        angle = float(np.arctan2(z[1], z[0]))
        if self._t_prev is None:
            self._radius = float(np.hypot(z[0], z[1]))
            self._x = np.array([angle, 0.0, 0.0])
            self._p = np.eye(3)
        else:
            previous = self._last_angle
            angle = previous + float(np.angle(np.exp(1j * (angle - previous))))
            self._x, self._p = original_filter_step(
                self._x, self._p, np.array([angle]), t - self._t_prev
            )
        self._last_angle = angle
        self._z = float(z[2])
        self._t_prev = t

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        a, w, acc = self._x
        angle = a + w * horizons + 0.5 * acc * horizons * horizons
        return np.stack(
            [
                self._radius * np.cos(angle),
                self._radius * np.sin(angle),
                np.full_like(angle, self._z),
            ],
            axis=1,
        )

    def _velocity(self) -> np.ndarray:
        a, w = self._x[0], self._x[1]
        return self._radius * w * np.array([-np.sin(a), np.cos(a), 0.0])
