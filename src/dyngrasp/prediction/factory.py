"""Predictor construction by name, as the pipeline presets and the CLI spell them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from dyngrasp.errors import DyngraspError
from dyngrasp.prediction.base import Predictor
from dyngrasp.prediction.baselines import (
    ConstantVelocityPredictor,
    LastPosePredictor,
    OraclePredictor,
    PathPredictor,
)
from dyngrasp.prediction.kalman import (
    KalmanPredictor,
    OriginalCircularKalmanPredictor,
    OriginalKalmanPredictor,
)
from dyngrasp.prediction.lstm import LSTMPredictor

__all__ = [
    "PREDICTORS",
    "PREDICTOR_NAMES",
    "UnknownPredictorError",
    "make_predictor",
    "predictor_for_sensor",
]

KF_DEFAULT_MODEL = "ca"
"""Model behind ``'kf'``: constant acceleration, as the original code used.

It measured better on the synthetic conveyor tracks (:mod:`dyngrasp.prediction.tuning`):
tuning objective (mean 1 s error over kinds, 0 and 5 mm noise) 3.8 mm against 4.5 mm for
cv. Without noise it is 4x better on circles (0.6 vs 2.7 mm at 1 s) and 20x on the speed
ramp (0.1 vs 1.8 mm), where cv lags; with 5 mm noise its mean 1 s error is lower on
four of the five kinds (sinusoid 7.8 vs 8.8 mm) and higher on the vertical-drift line
(6.6 vs 6.2 mm). Its cost: a larger 2 s p95 on the short 5 cm/s tracks (ramp 21.5 vs
17.1 mm, vertical drift 22.2 vs 14.8 mm), from the seconds after start-up while the
acceleration estimate settles."""


class UnknownPredictorError(DyngraspError, ValueError):
    """An unknown predictor name (a :class:`DyngraspError` and a :class:`ValueError`)."""


def _path(**kw: Any) -> Predictor:
    if "path" not in kw:
        raise DyngraspError("predictor 'path' needs path=<function of time returning a position>")
    return PathPredictor(**kw)


def _oracle(**kw: Any) -> Predictor:
    if "fn" not in kw:
        raise DyngraspError("predictor 'oracle' needs fn=<function of time returning a Pose>")
    return OraclePredictor(**kw)


PREDICTORS: dict[str, Callable[..., Predictor]] = {
    "kf": lambda **kw: KalmanPredictor(model=kw.pop("model", KF_DEFAULT_MODEL), **kw),
    "kf-cv": lambda **kw: KalmanPredictor(model="cv", **kw),
    "kf-ca": lambda **kw: KalmanPredictor(model="ca", **kw),
    "kf-angle": OriginalCircularKalmanPredictor,
    "cv": ConstantVelocityPredictor,
    "lstm": LSTMPredictor,
    "none": LastPosePredictor,
    "path": _path,
    "oracle": _oracle,
}
"""Predictor constructors by name (keyword arguments go to the constructor):

* ``'kf'``: the default Kalman filter, model :data:`KF_DEFAULT_MODEL`;
* ``'kf-cv'`` / ``'kf-ca'``: :class:`KalmanPredictor` with model cv / ca;
* ``'kf-angle'``: :class:`OriginalCircularKalmanPredictor`, the original code's filter
  of circular motion (the angle about the base);
* ``'cv'``: :class:`ConstantVelocityPredictor` (finite difference, no filtering);
* ``'lstm'``: :class:`LSTMPredictor` (the paper's network, shipped weights);
* ``'none'``: :class:`LastPosePredictor` (the no-prediction ablation);
* ``'path'``: :class:`PathPredictor`, requires ``path=`` (time -> the pad's position):
  the last observation carried along the known path (the original's sinusoid runs);
* ``'oracle'``: :class:`OraclePredictor`, requires ``fn=`` (time -> true Pose).
"""

PREDICTOR_NAMES = tuple(PREDICTORS)
"""Names accepted by :func:`make_predictor`."""


def make_predictor(name: str, **kw: Any) -> Predictor:
    """A new predictor by ``name`` (a :data:`PREDICTORS` key, case-insensitive); keyword
    arguments go to its constructor. Raises :class:`UnknownPredictorError` for any other
    name."""
    key = str(name).strip().lower()
    if key not in PREDICTORS:
        raise UnknownPredictorError(
            f"unknown predictor {name!r}; choose one of: {', '.join(PREDICTOR_NAMES)}"
        )
    return PREDICTORS[key](**kw)


#: Observation noise (m) the filters assume for exact poses: a small floor keeps the Kalman
#: gain finite (the prediction benchmark measured it best at 0.5 mm).
EXACT_POSE_SIGMA_M = 0.0005


#: Settings of ``'kf'`` (:func:`predictor_for_sensor`'s ``kf_tuning``).
KF_TUNINGS = ("tuned", "original")


def predictor_for_sensor(
    name: str,
    noise_m: float,
    truth: Callable[[float], Any] | None = None,
    kf_tuning: str = KF_TUNINGS[0],
    path: Callable[[float], Any] | None = None,
) -> Predictor:
    """Predictor ``name`` for a pose sensor whose position noise is ``noise_m`` (m, std
    per axis): the filters are told the sensor's noise, never the true trajectory; only
    ``'oracle'`` (diagnosis) reads ``truth`` (time s -> true Pose), and only ``'path'``
    reads ``path`` (time s -> the pad's position, m). ``kf_tuning``:
    ``'kf'`` is the filter tuned on conveyor tracks ("tuned") or the original code's
    (:class:`~dyngrasp.prediction.kalman.OriginalKalmanPredictor`, "original")."""
    if kf_tuning not in KF_TUNINGS:
        raise DyngraspError(
            f"unknown Kalman filter tuning {kf_tuning!r}: choose one of {', '.join(KF_TUNINGS)}"
        )
    key = str(name).strip().lower()
    if key == "oracle":
        return make_predictor(key, fn=truth)
    if key == "path":
        return make_predictor(key, path=path)
    if key == "kf" and kf_tuning == "original":
        return OriginalKalmanPredictor()
    if key in ("kf", "kf-cv", "kf-ca"):
        return make_predictor(key, sigma=max(EXACT_POSE_SIGMA_M, noise_m))
    if key == "lstm":
        return make_predictor(key, noise_m=noise_m)
    return make_predictor(key)
