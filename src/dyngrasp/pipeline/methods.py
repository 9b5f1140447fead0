"""Named methods: each is one set of choices of grasp source, filter and prediction.

``simple``: the geometric grasp set, every grasp tried each cycle (no ranking), the
Kalman filter predicting. ``simple-nopred``: the same without prediction (the object's
current pose is the goal).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.grasps import GraspSet
from dyngrasp.grasps.geometric import geometric_grasps
from dyngrasp.objects.models import object_model
from dyngrasp.robots import RobotSpec


def _all(grasps: GraspSet, pose, rng) -> np.ndarray:
    return np.arange(len(grasps))


@dataclass(frozen=True)
class Method:
    name: str
    description: str
    grasp_source: str = "geometric"
    filter: Callable = _all
    rank_charged: bool = False
    predictor: str | None = None  # None: the trial's --predictor


METHODS: dict[str, Method] = {
    m.name: m
    for m in [
        Method("simple", "geometric grasps, all tried each cycle, Kalman prediction"),
        Method("simple-nopred", "as simple, without prediction", predictor="none"),
    ]
}


def get_method(name: str) -> Method:
    try:
        return METHODS[name]
    except KeyError:
        raise DyngraspError(
            f"unknown method {name!r}: choose one of {', '.join(METHODS)}"
        ) from None


def make_grasps(method: Method, object_name: str, robot: RobotSpec, object_kind: str) -> GraspSet:
    """The grasp set a method uses for ``object_name`` and ``robot``."""
    model = object_model(object_name, object_kind)
    grasps = geometric_grasps(model, robot)
    if len(grasps) == 0:
        raise DyngraspError(
            f"{object_name} is wider than {robot.name}'s stroke ({robot.stroke_m} m) in every "
            "direction: no grasp"
        )
    return grasps
