"""dyngrasp.prediction: object motion predictors behind one interface.

Every predictor takes timestamped object poses (s; robot base frame) with
:meth:`Predictor.update` and predicts the pose a horizon after the last observation with
:meth:`Predictor.predict` / :meth:`Predictor.predict_many`. Build one by name with
:func:`make_predictor`.
"""

from dyngrasp.prediction.base import Predictor, YawRateEstimator
from dyngrasp.prediction.baselines import (
    ConstantVelocityPredictor,
    LastPosePredictor,
    OraclePredictor,
)
from dyngrasp.prediction.factory import (
    PREDICTOR_NAMES,
    UnknownPredictorError,
    make_predictor,
)
from dyngrasp.prediction.kalman import DEFAULTS as KALMAN_DEFAULTS
from dyngrasp.prediction.kalman import KalmanPredictor
from dyngrasp.prediction.lstm import LSTMPredictor

__all__ = [
    "KALMAN_DEFAULTS",
    "PREDICTOR_NAMES",
    "ConstantVelocityPredictor",
    "KalmanPredictor",
    "LSTMPredictor",
    "LastPosePredictor",
    "OraclePredictor",
    "Predictor",
    "UnknownPredictorError",
    "YawRateEstimator",
    "make_predictor",
]
