"""Named methods, each one set of flags defined here and nowhere else.

Table I of the paper (grasps from the database; 10 grasps tried per cycle):

* ``rm``: top 5 by reachability together with top 5 by motion-aware quality ("Ours (R+M)");
* ``reach``: top 10 by reachability; ``motion``: top 10 by motion-aware quality;
* ``baseline``: 10 grasps drawn at random each cycle;
* ``noseed``: ``rm`` without trajectory seeding; ``nopred``: ``rm`` without prediction.

Beyond the paper: ``rm+`` = ``rm`` whose prediction horizon each cycle is the time the arm
needs to reach the pre-grasp (the intercept, t = T_arm(pose(t))) instead of the 2/1/0 s rule,
with the pose estimate extrapolated to the present (so sensor latency is compensated), and
each tracking motion also checked for the second after it arrives, while the arm waits at
the pre-grasp and the object keeps moving; and when none of the 10 filtered grasps has a
collision-free IK (the top slab hides the best-ranked ones), the next 10 of the ranking are
tried, and so on down the whole database; and the lift clears the conveyor's estimated
rise during the lift and the hold (z motion).

And ``simple``: the small geometric grasp set, every grasp tried each cycle (no ranking),
the first end-to-end method, kept for tests and comparison.

When the two top-5 lists of ``rm`` overlap, the set is filled to 10 by taking the next
best of each list in turn, so PickGrasp always chooses among 10 distinct grasps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose
from dyngrasp.grasps import GraspSet
from dyngrasp.robots import RobotSpec

FILTER_SIZE = 10


@dataclass(frozen=True)
class Method:
    """``grasps``: 'database' or 'geometric'; ``ranking``: 'rm', 'reach', 'motion',
    'random' or 'all'; ``seeding``: seed plans with the previous path; ``predictor``:
    overrides the trial's predictor (None keeps it); ``controller``: (field, value) pairs
    that override :class:`dyngrasp.pipeline.controller.ControllerConfig`."""

    name: str
    description: str
    grasps: str = "database"
    ranking: str = "rm"
    seeding: bool = True
    predictor: str | None = None
    controller: tuple[tuple[str, object], ...] = ()

    @property
    def rank_charged(self) -> bool:
        """Is filtering a ranking the budget clock charges (0.135 s)?"""
        return self.ranking in ("rm", "reach", "motion")


METHODS: dict[str, Method] = {
    m.name: m
    for m in [
        Method("rm", "top 5 by reachability + top 5 by motion-aware quality"),
        Method("reach", "top 10 by reachability", ranking="reach"),
        Method("motion", "top 10 by motion-aware quality", ranking="motion"),
        Method("baseline", "10 database grasps drawn at random each cycle", ranking="random"),
        Method("noseed", "rm without trajectory seeding", seeding=False),
        Method("nopred", "rm without motion prediction", predictor="none"),
        Method(
            "rm+",
            "rm aiming where the arm intercepts the object, estimates brought to the present",
            controller=(
                ("horizon", "intercept"),
                ("estimate_now", True),
                ("hold_check_s", 1.0),
                ("more_grasps", 9),
                ("lift_over_rise", True),
            ),
        ),
        Method(
            "simple", "geometric grasps, all tried each cycle", grasps="geometric", ranking="all"
        ),
    ]
}
TABLE1_METHODS = ("rm", "reach", "motion", "baseline", "noseed", "nopred")


def get_method(name: str) -> Method:
    try:
        return METHODS[name]
    except KeyError:
        raise DyngraspError(
            f"unknown method {name!r}: choose one of {', '.join(METHODS)}"
        ) from None


def make_grasps(method: Method, object_name: str, robot: RobotSpec, object_kind: str) -> GraspSet:
    """The grasp set a method uses for ``object_name`` and ``robot``."""
    if method.grasps == "database":
        from dyngrasp.grasps.database import load_grasp_database

        return load_grasp_database(robot.name, object_name)
    from dyngrasp.grasps.geometric import geometric_grasps
    from dyngrasp.objects.models import object_model

    grasps = geometric_grasps(object_model(object_name, object_kind), robot)
    if len(grasps) == 0:
        raise DyngraspError(
            f"{object_name} is wider than {robot.name}'s stroke ({robot.stroke_m} m) in every "
            "direction: no grasp"
        )
    return grasps


def _merge_top(orders: list[np.ndarray], k: int) -> np.ndarray:
    """The first k distinct indices taking from each ranked list in turn."""
    out: list[int] = []
    seen: set[int] = set()
    pos = [0] * len(orders)
    while len(out) < k and any(p < len(o) for p, o in zip(pos, orders, strict=True)):
        for i, o in enumerate(orders):
            while pos[i] < len(o) and int(o[pos[i]]) in seen:
                pos[i] += 1
            if pos[i] < len(o) and len(out) < k:
                seen.add(int(o[pos[i]]))
                out.append(int(o[pos[i]]))
                pos[i] += 1
    return np.array(out, dtype=int)


class GraspFilter:
    """FilterGrasps of Algorithm 1 for one method, robot and object.

    Called each cycle with the grasps, the predicted object pose, the object's estimated
    velocity (m/s, world frame, from the predictor: never the true conveyor) and the
    trial's random generator; returns the indices of the grasps to try.
    """

    def __init__(self, method: Method, robot: RobotSpec, object_name: str) -> None:
        self.method = method
        self.reach = self.quality = None
        if method.ranking in ("rm", "reach"):
            from dyngrasp.reachability import ReachabilityMap

            self.reach = ReachabilityMap.load(robot.name)
        if method.ranking in ("rm", "motion"):
            from dyngrasp.quality.model import MotionAwareModel

            self.quality = MotionAwareModel.load(robot.name, object_name)

    def _by_reach(self, grasps: GraspSet, obj: np.ndarray) -> np.ndarray:
        from dyngrasp.reachability import grasp_reachability

        return np.argsort(-grasp_reachability(self.reach, grasps, obj), kind="stable")

    def _by_motion(self, grasps: GraspSet, obj: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        from dyngrasp.quality.features import direction_in_object_frame

        speed = float(np.linalg.norm(velocity[:2]))
        direction = direction_in_object_frame(velocity, obj)
        return np.argsort(-self.quality.predict(grasps, speed, direction), kind="stable")

    def __call__(
        self,
        grasps: GraspSet,
        pose: Pose,
        velocity: np.ndarray,
        rng: np.random.Generator,
        size: int = FILTER_SIZE,
    ) -> np.ndarray:
        """The ``size`` grasps to try, best first (the paper: 10)."""
        ranking = self.method.ranking
        n = len(grasps)
        if ranking == "all":
            return np.arange(n)
        if ranking == "random":
            return rng.choice(n, size=min(size, n), replace=False)
        obj = pose.matrix()
        if ranking == "reach":
            return self._by_reach(grasps, obj)[:size]
        if ranking == "motion":
            return self._by_motion(grasps, obj, velocity)[:size]
        return _merge_top(
            [self._by_reach(grasps, obj), self._by_motion(grasps, obj, velocity)], size
        )
