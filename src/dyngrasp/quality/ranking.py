"""How well a motion-aware model ranks a database's grasps: what the grasp filter needs.

Accuracy at a threshold says little about a filter that takes the model's top 10. On
held-out attempts (each of one grasp, at its own speed and direction):

* **top 10 against random 10**, per speed bin (:data:`SPEED_BINS_MPS`, m/s): the success
  rate of the held-out attempts whose grasp is among the model's 10 best at that
  attempt's speed and direction, against the success rate of all held-out attempts in the
  bin. Attempts are spread uniformly over the grasps, so the second is the success of 10
  random grasps, and the first an unbiased estimate of the top 10's.
* **spread**: at :data:`SPREAD_SPEEDS_MPS` over :data:`SPREAD_DIRECTIONS` directions,
  the mean number of grasps predicted at or above :data:`TIE_PROBABILITY` (a wall of
  near-ties leaves the top 10 to the order of the database) and the mean range of the
  top 10's probabilities.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from dyngrasp.pipeline.rankers import FILTER_SIZE

if TYPE_CHECKING:
    from dyngrasp.grasps.grasp_set import GraspSet
    from dyngrasp.quality.model import MotionAwareModel

#: Speed bins (m/s) of the top-10 comparison: around 1, 3 and 5 cm/s.
SPEED_BINS_MPS = ((0.005, 0.015), (0.025, 0.035), (0.045, 0.05))
SPREAD_SPEEDS_MPS = (0.01, 0.03, 0.05)
SPREAD_DIRECTIONS = 72
TIE_PROBABILITY = 0.99

__all__ = ["model_ranking", "ranking_metrics"]

#: ``predict(speed_mps, direction_obj_rad) -> (N,)`` probabilities of every grasp.
Predict = Callable[[float, float], np.ndarray]


def _top(prob: np.ndarray, k: int) -> np.ndarray:
    """The indices of the ``k`` highest of ``prob``, ties in index order (as the ranker)."""
    return np.argsort(-prob, kind="stable")[:k]


def ranking_metrics(
    predict: Predict,
    grasp: np.ndarray,
    speed_mps: np.ndarray,
    direction_obj_rad: np.ndarray,
    success: np.ndarray,
    k: int = FILTER_SIZE,
) -> dict:
    """The module's metrics of held-out attempts (grasp index, speed m/s, direction rad in
    the object frame, success; (M,) each) for a model ``predict``."""
    grasp = np.asarray(grasp, int)
    speed = np.asarray(speed_mps, float)
    success = np.asarray(success, bool)
    in_top = np.zeros(len(grasp), bool)
    for i, (g, v, d) in enumerate(zip(grasp, speed, direction_obj_rad, strict=True)):
        in_top[i] = g in _top(predict(float(v), float(d)), k)
    bins = []
    for lo, hi in SPEED_BINS_MPS:
        m = (speed >= lo) & (speed <= hi)
        top = m & in_top
        bins.append(
            {
                "speed_mps": [lo, hi],
                "n": int(m.sum()),
                "n_top": int(top.sum()),
                "random_success": float(success[m].mean()) if m.any() else None,
                "top_success": float(success[top].mean()) if top.any() else None,
            }
        )
    spread = []
    directions = np.arange(SPREAD_DIRECTIONS) * (2 * np.pi / SPREAD_DIRECTIONS)
    for v in SPREAD_SPEEDS_MPS:
        probs = [np.sort(predict(v, float(d)))[::-1] for d in directions]
        spread.append(
            {
                "speed_mps": v,
                "mean_at_or_above_tie": float(
                    np.mean([np.sum(q >= TIE_PROBABILITY) for q in probs])
                ),
                "mean_top_range": float(np.mean([q[0] - q[min(k, len(q)) - 1] for q in probs])),
            }
        )
    return {"k": k, "by_speed": bins, "spread": spread, "tie_probability": TIE_PROBABILITY}


def model_ranking(
    model: MotionAwareModel,
    grasps: GraspSet,
    data: dict[str, np.ndarray],
    index: slice | np.ndarray = slice(None),
    exact: bool = False,
) -> dict:
    """:func:`ranking_metrics` of ``model`` on ``grasps`` and the attempts
    ``data`` (:func:`~dyngrasp.quality.collect.collect`'s arrays) at ``index``; ``exact``:
    the network rather than a table."""
    return ranking_metrics(
        lambda v, d: model.predict(grasps, v, d, exact=exact),
        data["grasp"][index],
        data["speed_mps"][index],
        data["direction_obj_rad"][index],
        data["success"][index],
    )
