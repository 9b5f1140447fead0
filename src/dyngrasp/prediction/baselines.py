"""Reference predictors: no prediction, finite difference, the conveyor's path (the
original's sinusoid runs), and an oracle for diagnosis.

All take observations and answer in the robot base frame (m, s, quaternions xyzw), as
:class:`~dyngrasp.prediction.base.Predictor` documents.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Sequence

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose, quat_to_matrix
from dyngrasp.prediction.base import Predictor, pose_to_arrays, yaw_about_world_z
from dyngrasp.prediction.kalman import KalmanPredictor

__all__ = ["ConstantVelocityPredictor", "LastPosePredictor", "OraclePredictor", "PathPredictor"]


class LastPosePredictor(Predictor):
    """No prediction (the paper's "No Prediction" ablation).

    Every prediction, at any horizon, is the last observed pose. Ready after one
    observation. :meth:`velocity` still estimates the object's motion (by default with a
    :class:`KalmanPredictor` fed the same observations), because the ablation removes
    only the prediction: consumers of the speed and direction of motion (motion-aware
    grasp ranking) keep working as in the full method.
    """

    source_name = "none"

    min_observations = 1

    def __init__(self, velocity_from: Predictor | None = None) -> None:
        self._velocity_source = KalmanPredictor() if velocity_from is None else velocity_from
        super().__init__(yaw_window=2)

    def update(self, t: float, pose: Pose | Sequence[float] | np.ndarray) -> bool:
        accepted = super().update(t, pose)
        if accepted:
            self._velocity_source.update(t, pose)
        return accepted

    def _reset_position(self) -> None:
        self._velocity_source.reset()

    def _update_position(self, t: float, p: np.ndarray) -> None:
        pass

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        return np.tile(self._p_last, (horizons.size, 1))

    def predict_many(self, horizons: np.ndarray | Sequence[float]) -> np.ndarray:
        h = np.asarray(horizons, dtype=float).reshape(-1)
        if not np.all(np.isfinite(h)):
            raise DyngraspError(f"prediction horizons must be finite, got {h.tolist()}")
        if self._t_last is None:
            raise DyngraspError("predictor has no observation yet: call update(t, pose) first")
        return np.tile(np.concatenate([self._p_last, self._q_last]), (h.size, 1))

    def _velocity(self) -> np.ndarray:
        return self._velocity_source.velocity()

    def yaw_rate(self) -> float:
        """Always 0: this predictor does not model rotation."""
        return 0.0


class ConstantVelocityPredictor(Predictor):
    """Finite difference of the last two observations, extrapolated linearly.

    Velocity (m/s) = difference of the last two positions over their time difference;
    yaw rate likewise from the last two orientations. No filtering: a comparison baseline
    that shows what the Kalman filter gains against noise. Ready after two observations.
    """

    source_name = "cv"

    min_observations = 2

    def __init__(self) -> None:
        super().__init__(yaw_window=2)

    def _reset_position(self) -> None:
        self._v = np.zeros(3)

    def _update_position(self, t: float, p: np.ndarray) -> None:
        if self._t_last is not None:
            self._v = (p - self._p_last) / (t - self._t_last)

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        return self._p_last[None, :] + self._v[None, :] * horizons[:, None]

    def _velocity(self) -> np.ndarray:
        return self._v


class _KnownMotion(Predictor):
    """A predictor told the motion as a function of time (privileged knowledge): ready
    after one observation, which only sets its clock and last pose; :meth:`velocity` is
    the central difference of :meth:`_position_at` over ``±dt_s`` around ``t_last``."""

    min_observations = 1

    def __init__(self, fn: Callable[[float], object], what: str, dt_s: float = 1e-3) -> None:
        if not callable(fn):
            raise DyngraspError(f"{type(self).__name__} needs {what}")
        self.dt_s = float(dt_s)
        super().__init__(yaw_window=2)

    @abstractmethod
    def _position_at(self, t: float) -> np.ndarray:
        """The known position (3,) m at time ``t`` (s)."""

    def _reset_position(self) -> None:
        pass

    def _update_position(self, t: float, p: np.ndarray) -> None:
        pass

    def _velocity(self) -> np.ndarray:
        a = self._position_at(self._t_last - self.dt_s)
        b = self._position_at(self._t_last + self.dt_s)
        return (b - a) / (2.0 * self.dt_s)


class OraclePredictor(_KnownMotion):
    """Returns the true future pose ``fn(t_last + h)``; for diagnosis only.

    ``fn`` maps a time (s, the observation clock) to the true object pose (a
    :class:`Pose` or a 7-vector ``[x, y, z, qx, qy, qz, qw]``, robot base frame). It uses
    privileged knowledge and must never be used for reported results except as an upper
    bound. Ready after one observation; :meth:`velocity` is a central difference of
    ``fn`` over ``±dt_s`` around ``t_last``.
    """

    source_name = "oracle"

    def __init__(
        self, fn: Callable[[float], Pose | Sequence[float] | np.ndarray], dt_s: float = 1e-3
    ) -> None:
        super().__init__(fn, "fn: a function of time returning a Pose", dt_s)
        self.fn = fn

    def _position_at(self, t: float) -> np.ndarray:
        return pose_to_arrays(self.fn(t))[0]

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        return self.predict_many(horizons)[:, :3]

    def predict_many(self, horizons: np.ndarray | Sequence[float]) -> np.ndarray:
        h = np.asarray(horizons, dtype=float).reshape(-1)
        if not np.all(np.isfinite(h)):
            raise DyngraspError(f"prediction horizons must be finite, got {h.tolist()}")
        if self._t_last is None:
            raise DyngraspError("predictor has no observation yet: call update(t, pose) first")
        out = np.empty((h.size, 7))
        for i, hi in enumerate(h):
            p, q = pose_to_arrays(self.fn(self._t_last + float(hi)))
            out[i, :3], out[i, 3:] = p, q
        return out

    def yaw_rate(self) -> float:
        """True yaw rate about world z (rad/s) by central difference of ``fn``."""
        if self._t_last is None:
            return 0.0
        _, qa = pose_to_arrays(self.fn(self._t_last - self.dt_s))
        _, qb = pose_to_arrays(self.fn(self._t_last + self.dt_s))
        r = quat_to_matrix(qb) @ quat_to_matrix(qa).T
        return yaw_about_world_z(r) / (2.0 * self.dt_s)


class PathPredictor(_KnownMotion):
    """The last observed pose carried along the conveyor's known path: as the original
    code predicted in its sinusoid runs (``use_gt``), with privileged knowledge of the
    path.

    ``path`` maps a time (s, the observation clock) to the pad's position (m, robot base
    frame). The prediction ``h`` s ahead is the last observed position plus the pad's
    displacement from the last observation's time to ``h`` later, with the last observed
    orientation (the pad does not turn on a sinusoid or a line). Ready after one
    observation; :meth:`velocity` is the pad's, by central difference over ``±dt_s``.
    """

    source_name = "path"

    def __init__(self, path: Callable[[float], np.ndarray], dt_s: float = 1e-3) -> None:
        super().__init__(path, "path: a function of time returning a position", dt_s)
        self.path = path

    def _position_at(self, t: float) -> np.ndarray:
        return np.asarray(self.path(t), dtype=float)

    def _predict_positions(self, horizons: np.ndarray) -> np.ndarray:
        ahead = np.array([self._position_at(self._t_last + float(h)) for h in horizons])
        return self._p_last[None, :] + ahead - self._position_at(self._t_last)[None, :]

    def yaw_rate(self) -> float:
        """Always 0: the pad does not turn on the paths this predictor serves."""
        return 0.0
