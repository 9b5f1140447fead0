"""The predictor interface shared by every object-motion predictor.

A predictor receives timestamped object pose observations (time in seconds on the
controller's clock, pose of the object in the robot base frame = world frame, z up) and
answers "where will the object be ``h`` seconds after the last observation?".

Position and orientation are handled separately:

* **Position** is the job of each concrete predictor (Kalman filter, finite difference,
  ...), implemented in :meth:`Predictor._update_position`,
  :meth:`Predictor._predict_positions` and :meth:`Predictor._velocity`.
* **Orientation** is shared: objects on a conveyor only rotate about world z (the pad turns
  with a circular path, or not at all), so only the yaw about world z is extrapolated.
  :class:`YawRateEstimator` measures each observation's rotation about world z relative to
  the first observation, unwraps it, and fits a yaw rate (rad/s) over a window of recent
  observations with the Theil-Sen estimator (median of pairwise slopes), which ignores
  occasional bad orientation readings. The predicted orientation is the last observed one
  rotated about world z by ``fitted_yaw(t_last) - yaw_last + rate * h``; tilt (roll/pitch
  relative to world z) is kept as last observed.

Observation handling common to all predictors (:meth:`Predictor.update`):

* time stamps may be irregular; an observation whose time is not later than the last
  accepted one by more than ``MIN_DT_S`` (a duplicate or out-of-order stamp) is skipped and
  ``update`` returns ``False``;
* a non-finite time or pose, or a zero quaternion, raises :class:`DyngraspError`;
* before :attr:`Predictor.ready`, every prediction is the last observed pose.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Sequence

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose, quat_to_matrix, wrap_angle

__all__ = [
    "MIN_DT_S",
    "Predictor",
    "YawRateEstimator",
    "pose_to_arrays",
    "yaw_about_world_z",
]

MIN_DT_S = 1e-6
"""Observations closer in time than this (s) to the last accepted one are skipped."""


def pose_to_arrays(pose: Pose | Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) in m and unit quaternion (4,) xyzw of a :class:`Pose` or 7-vector.

    Raises :class:`DyngraspError` on non-finite numbers or a zero quaternion.
    """
    if isinstance(pose, Pose):
        p = np.asarray(pose.position, dtype=float)
        q = np.asarray(pose.quat, dtype=float)
    else:
        v = np.asarray(pose, dtype=float).reshape(-1)
        if v.size != 7:
            raise DyngraspError(
                f"a pose observation has 7 numbers [x, y, z, qx, qy, qz, qw], got {v.size}"
            )
        p, q = v[:3], v[3:]
    if p.shape != (3,) or q.shape != (4,):
        raise DyngraspError("a pose needs a 3-vector position and a 4-vector quaternion")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
        raise DyngraspError(f"pose observation is not finite: {p.tolist()} {q.tolist()}")
    n = float(np.linalg.norm(q))
    if n < 1e-9:
        raise DyngraspError("pose observation has a zero quaternion")
    return p.copy(), q / n


def _median(x: np.ndarray) -> float:
    s = np.sort(x)
    m = s.size // 2
    return float(s[m]) if s.size % 2 else float(0.5 * (s[m - 1] + s[m]))


_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    if n not in _PAIRS:
        _PAIRS[n] = np.triu_indices(n, k=1)
    return _PAIRS[n]


def yaw_about_world_z(r_rel: np.ndarray) -> float:
    """Angle (rad) of the rotation about world z closest to ``r_rel`` (3, 3).

    It maximises ``trace(Rz(a).T @ r_rel)``: exact when ``r_rel`` is a pure rotation about
    z, whatever fixed tilt the object has (``r_rel`` is relative to a reference
    orientation of the same object).
    """
    return float(np.arctan2(r_rel[1, 0] - r_rel[0, 1], r_rel[0, 0] + r_rel[1, 1]))


def turned_about_z(yaw: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) xyzw: ``quat`` (4,) turned by each of ``yaw`` (N,) rad about world
    z, the product ``yaw_quat(yaw) * quat`` computed term for term as
    :func:`~dyngrasp.geometry.quat_multiply` does (the same floating-point results, its
    zero terms included), without its general broadcasting."""
    bx, by, bz, bw = (float(v) for v in np.asarray(quat, dtype=float).reshape(4))
    s, c = np.sin(yaw / 2), np.cos(yaw / 2)
    out = np.empty((len(yaw), 4))
    out[:, 0] = c * bx + 0.0 * bw + 0.0 * bz - s * by
    out[:, 1] = c * by - 0.0 * bz + 0.0 * bw + s * bx
    out[:, 2] = c * bz + 0.0 * by - 0.0 * bx + s * bw
    out[:, 3] = c * bw - 0.0 * bx - 0.0 * by - s * bz
    return out


class YawRateEstimator:
    """Robust yaw-rate (rad/s, about world z) estimate from successive orientations.

    Each orientation is reduced to its unwrapped yaw about world z relative to the first
    orientation seen (so the object may be tilted in any fixed way). The rate is the
    Theil-Sen slope over the last ``window`` observations, and the fitted yaw at the last
    time stamp is the median of the window's yaws moved to that time along the slope.
    ``window=2`` is a plain finite difference of the last two observations; the default
    10 spans 2 s at 5 Hz.
    """

    def __init__(self, window: int = 10) -> None:
        if int(window) < 2:
            raise DyngraspError(f"yaw window needs at least 2 observations, got {window}")
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self._r_ref: np.ndarray | None = None
        self._t: deque[float] = deque(maxlen=self.window)
        self._yaw: deque[float] = deque(maxlen=self.window)
        self._rate = 0.0
        self._offset = 0.0

    def update(self, t: float, quat: np.ndarray) -> None:
        """Add the orientation ``quat`` (xyzw, world frame) observed at time ``t`` (s)."""
        r = quat_to_matrix(quat)
        if self._r_ref is None:
            self._r_ref = r
            yaw = 0.0
        else:
            raw = yaw_about_world_z(r @ self._r_ref.T)
            prev = self._yaw[-1]
            yaw = prev + float(wrap_angle(raw - prev))
        self._t.append(float(t))
        self._yaw.append(yaw)
        self._fit()

    def _fit(self) -> None:
        n = len(self._t)
        if n < 2:
            self._rate, self._offset = 0.0, 0.0
            return
        t = np.asarray(self._t)
        y = np.asarray(self._yaw)
        i, j = _pairs(n)
        dt = t[j] - t[i]
        keep = dt > MIN_DT_S
        if not np.any(keep):
            return
        rate = _median((y[j] - y[i])[keep] / dt[keep])
        fitted_now = _median(y + rate * (t[-1] - t))
        self._rate = rate
        self._offset = fitted_now - y[-1]

    @property
    def rate(self) -> float:
        """Estimated yaw rate about world z, rad/s (0 before two observations)."""
        return self._rate

    def extrapolate(self, quat_last: np.ndarray, horizons: np.ndarray) -> np.ndarray:
        """Quaternions (H, 4) xyzw: ``quat_last`` turned about world z to each horizon (s)."""
        h = np.asarray(horizons, dtype=float).reshape(-1)
        dyaw = self._offset + self._rate * h
        return turned_about_z(dyaw, quat_last)


class Predictor(ABC):
    """Predicts the future pose of a tracked object from timestamped pose observations.

    Subclasses implement the position model; orientation extrapolation (yaw about world z
    only) and observation bookkeeping live here. Times are in seconds, positions in metres
    in the robot base frame, quaternions xyzw.
    """

    #: Accepted observations needed before :attr:`ready` (subclasses may override).
    min_observations: int = 2
    #: What :meth:`source` answers: the kind of predictor that makes the predictions.
    source_name: str = "unknown"

    def __init__(self, yaw_window: int = 10) -> None:
        self._yaw = YawRateEstimator(yaw_window)
        self._t_last: float | None = None
        self._p_last: np.ndarray | None = None
        self._q_last: np.ndarray | None = None
        self._n = 0
        self.reset()

    # ---- interface -----------------------------------------------------------------

    def reset(self) -> None:
        """Forget every observation."""
        self._yaw.reset()
        self._t_last = None
        self._p_last = None
        self._q_last = None
        self._n = 0
        self._reset_position()

    def update(self, t: float, pose: Pose | Sequence[float] | np.ndarray) -> bool:
        """Add the object pose observed at time ``t`` (s), in the robot base frame.

        Returns ``True`` if the observation was used, ``False`` if it was skipped because
        its time stamp is not later than the last accepted one (duplicate or out of order).
        """
        t = float(t)
        if not np.isfinite(t):
            raise DyngraspError(f"observation time must be finite, got {t}")
        p, q = pose_to_arrays(pose)
        if self._t_last is not None and t - self._t_last <= MIN_DT_S:
            return False
        self._update_position(t, p)
        self._yaw.update(t, q)
        self._t_last, self._p_last, self._q_last = t, p, q
        self._n += 1
        return True

    def source(self) -> str:
        """Which predictor answers a prediction now (a name such as ``'kf'``; a predictor
        that falls back on another while it cannot answer names the one answering)."""
        return self.source_name

    @property
    def ready(self) -> bool:
        """True once enough observations arrived to predict (before: last pose returned)."""
        return self._n >= self.min_observations

    def predict(self, horizon_s: float) -> Pose:
        """Predicted object pose at time ``t_last + horizon_s`` (s), robot base frame."""
        return Pose.from_list(self.predict_many(np.array([float(horizon_s)]))[0])

    def predict_many(self, horizons: np.ndarray | Sequence[float]) -> np.ndarray:
        """Predicted poses (H, 7) rows ``[x, y, z, qx, qy, qz, qw]`` at ``t_last + horizons``."""
        h = np.asarray(horizons, dtype=float).reshape(-1)
        if not np.all(np.isfinite(h)):
            raise DyngraspError(f"prediction horizons must be finite, got {h.tolist()}")
        if self._t_last is None:
            raise DyngraspError("predictor has no observation yet: call update(t, pose) first")
        if not self.ready:
            return np.tile(np.concatenate([self._p_last, self._q_last]), (h.size, 1))
        out = np.empty((h.size, 7))
        out[:, :3] = self._predict_positions(h)
        out[:, 3:] = self._yaw.extrapolate(self._q_last, h)
        return out

    def velocity(self) -> np.ndarray:
        """Estimated linear velocity (3,) of the object, m/s, robot base frame.

        Zero until the predictor has an estimate (usually two observations).
        """
        if self._t_last is None:
            return np.zeros(3)
        return np.asarray(self._velocity(), dtype=float).reshape(3).copy()

    def yaw_rate(self) -> float:
        """Estimated rotation rate of the object about world z, rad/s."""
        return self._yaw.rate

    @property
    def last_time(self) -> float | None:
        """Time stamp (s) of the last accepted observation, or None."""
        return self._t_last

    @property
    def last_pose(self) -> Pose | None:
        """Last accepted observed pose, or None."""
        if self._p_last is None:
            return None
        return Pose(tuple(map(float, self._p_last)), tuple(map(float, self._q_last)))

    @property
    def num_observations(self) -> int:
        """Number of accepted observations since the last reset."""
        return self._n

    # ---- position model (subclasses) -----------------------------------------------

    @abstractmethod
    def _reset_position(self) -> None:
        """Forget the position model's state."""

    @abstractmethod
    def _update_position(self, t: float, p: np.ndarray) -> None:
        """Add the position ``p`` (3,) m observed at ``t`` s (strictly after the last)."""

    @abstractmethod
    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        """Positions (H, 3) m at ``t_last + horizons``; only called when ready."""

    @abstractmethod
    def _velocity(self) -> np.ndarray:
        """Velocity (3,) m/s; only called after at least one observation."""
