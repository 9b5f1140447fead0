"""Named methods, each one set of flags defined here and nowhere else.

Table I of the paper (grasps from the database; 10 grasps tried per cycle):

* ``rm``: top 5 by reachability together with top 5 by motion-aware quality ("Ours (R+M)");
* ``reach``: top 10 by reachability; ``motion``: top 10 by motion-aware quality;
* ``baseline``: 10 grasps drawn at random each cycle;
* ``noseed``: the ablation base without trajectory seeding; ``nopred``: without
  prediction. The base is the trial's ``ablation_base`` option: ``rm`` (the paper's
  text: "the model with best performance"), or ``reach``, as the original's run scripts.

Beyond the paper: ``rm+`` = ``rm`` whose prediction horizon each cycle is the time the arm
needs to reach the pre-grasp (the intercept, t = T_arm(pose(t))) instead of the 2/1/0 s rule,
with the pose estimate extrapolated to the present (so sensor latency is compensated), and
each tracking motion also checked for the second after it arrives, while the arm waits at
the pre-grasp and the object keeps moving; and when none of the 10 filtered grasps has a
collision-free IK (the top slab hides the best-ranked ones), the next 10 of the ranking are
tried, and so on down the whole database; and the lift clears the conveyor's estimated
rise during the lift and the hold (z motion).

For diagnosis, ``fixed``: 10 database grasps drawn at random once per trial and kept, a
filter as arbitrary as the baseline's but stable; ``motion-swapped`` and ``rm-swapped``:
``motion`` and ``rm`` with the motion-aware network given each grasp and its pre-grasp
in each other's place, the original code's run-time mistake, to measure what it did;
``rm-ahead``: ``rm`` whose horizon stays 1 s once the hand is within 0.1 m of the
pre-grasp (the paper's rule says 0 s there), to measure what tracking the object's
present position costs an arm that arrives about a second after it plans.

And ``simple``: the small geometric grasp set, every grasp tried each cycle (no ranking),
the first end-to-end method, kept for tests and comparison.

When the two top-5 lists of ``rm`` overlap, the set is filled to 10 by taking the next
best of each list in turn, so PickGrasp always chooses among 10 distinct grasps.

A :class:`Method` is a grasp source, a ranker (:mod:`dyngrasp.pipeline.rankers`), an
optional predictor and controller overrides, each checked when the method is defined.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from dyngrasp.errors import DyngraspError
from dyngrasp.grasps import GraspSet
from dyngrasp.pipeline.config import check_overrides
from dyngrasp.pipeline.rankers import MERGES, RANKERS, GraspRanker, MergedRanker
from dyngrasp.robots import RobotSpec


def _database_grasps(object_name: str, robot: RobotSpec, object_kind: str) -> GraspSet:
    from dyngrasp.grasps.database import load_grasp_database

    return load_grasp_database(robot.name, object_name)


def _geometric_grasps(object_name: str, robot: RobotSpec, object_kind: str) -> GraspSet:
    from dyngrasp.grasps.geometric import geometric_grasps
    from dyngrasp.objects.models import object_model

    grasps = geometric_grasps(object_model(object_name, object_kind), robot)
    if len(grasps) == 0:
        raise DyngraspError(
            f"{object_name} is wider than {robot.name}'s stroke ({robot.stroke_m} m) in every "
            "direction: no grasp"
        )
    return grasps


GRASP_SOURCES: dict[str, Callable[[str, RobotSpec, str], GraspSet]] = {
    "database": _database_grasps,
    "geometric": _geometric_grasps,
}
"""Grasp sets by name, each taking (object name, robot, object kind)."""


@dataclass(frozen=True)
class Method:
    """A named method: where its grasps come from (``grasps``, a :data:`GRASP_SOURCES`
    name), how each cycle ranks them (``ranking``, a ranker name), the predictor it
    forces (None: the trial's) and its :class:`~dyngrasp.pipeline.config.ControllerConfig`
    overrides, (field, value) pairs. An ``ablation`` takes its ranking from the trial's
    ``ablation_base`` option (:meth:`on_base`) instead of ``ranking``."""

    name: str
    description: str
    grasps: str = "database"
    ranking: str = "rm"
    predictor: str | None = None
    controller: tuple[tuple[str, object], ...] = ()
    ablation: bool = False

    def on_base(self, base: str) -> Method:
        """This method as a trial runs it on the ablation base ``base`` (a method name):
        an ablation ranks as ``base`` does; any other method is itself."""
        if not self.ablation:
            return self
        return replace(self, ranking=get_method(base).ranking)

    def __post_init__(self) -> None:
        if self.grasps not in GRASP_SOURCES:
            raise DyngraspError(
                f"method {self.name}: unknown grasp source {self.grasps!r}: choose one of "
                f"{', '.join(GRASP_SOURCES)}"
            )
        if self.ranking not in RANKERS:
            raise DyngraspError(
                f"method {self.name}: unknown ranking {self.ranking!r}: choose one of "
                f"{', '.join(RANKERS)}"
            )
        if self.predictor is not None:
            from dyngrasp.prediction.factory import PREDICTOR_NAMES

            if self.predictor not in PREDICTOR_NAMES:
                raise DyngraspError(
                    f"method {self.name}: unknown predictor {self.predictor!r}: choose one "
                    f"of {', '.join(PREDICTOR_NAMES)}"
                )
        check_overrides(dict(self.controller))

    def make_grasps(self, object_name: str, robot: RobotSpec, object_kind: str) -> GraspSet:
        """The grasp set this method uses for ``object_name`` and ``robot``."""
        return GRASP_SOURCES[self.grasps](object_name, robot, object_kind)

    def make_ranker(
        self,
        robot: RobotSpec,
        object_name: str,
        merge: str = MERGES[0],
        motion_model: str = "paper",
    ) -> GraspRanker:
        """This method's ranker (loading the robot's reachability map and the object's
        motion-aware model of ``motion_model``'s protocol as it needs); a merged ranking
        merges as ``merge`` says (:data:`~dyngrasp.pipeline.rankers.MERGES`)."""
        if merge not in MERGES:
            raise DyngraspError(f"unknown merge {merge!r}: choose one of {', '.join(MERGES)}")
        ranker = RANKERS[self.ranking].make(robot, object_name, motion_model)
        if merge == "halves" and isinstance(ranker, MergedRanker):
            ranker = MergedRanker(ranker.rankers, halves=True)
        return ranker

    @property
    def loads(self) -> set[str]:
        """The shipped artifacts a trial of this method loads: ``grasps`` (grasp
        databases, when its grasps come from the database), ``reachability``,
        ``motion-aware``."""
        out = set(RANKERS[self.ranking].loads)
        if self.grasps == "database":
            out.add("grasps")
        return out


METHODS: dict[str, Method] = {
    m.name: m
    for m in [
        Method("rm", "top 5 by reachability + top 5 by motion-aware quality"),
        Method("reach", "top 10 by reachability", ranking="reach"),
        Method("motion", "top 10 by motion-aware quality", ranking="motion"),
        Method("baseline", "10 database grasps drawn at random each cycle", ranking="random"),
        Method(
            "motion-swapped",
            "motion with grasp and pre-grasp swapped in the network's input, as the "
            "original's run time did (diagnosis)",
            ranking="motion-swapped",
        ),
        Method(
            "rm-swapped",
            "rm with grasp and pre-grasp swapped in the motion-aware network's input, as "
            "the original's run time did (diagnosis)",
            ranking="rm-swapped",
        ),
        Method(
            "rm-ahead",
            "rm aiming 1 s ahead also once the hand is within 0.1 m of the pre-grasp "
            "(the 2/1/0 s rule made 2/1/1; diagnosis)",
            controller=(("horizon_near_s", 1.0),),
        ),
        Method(
            "fixed",
            "10 database grasps drawn at random once per trial (what stability alone is worth)",
            ranking="fixed-random",
        ),
        Method(
            "noseed",
            "the ablation base (rm; reach in the paper protocol) without trajectory seeding",
            controller=(("seeding", False),),
            ablation=True,
        ),
        Method(
            "nopred",
            "the ablation base (rm; reach in the paper protocol) without motion prediction",
            predictor="none",
            ablation=True,
        ),
        Method(
            "rm+",
            "rm aiming where the arm intercepts the object, estimates brought to the present, "
            "the hand retreating from the object's way",
            controller=(
                ("horizon", "intercept"),
                ("estimate_now", True),
                ("hold_check_s", 1.0),
                ("guard_s", 1.0),
                ("target_clearance_m", 0.003),
                ("more_grasps", 9),
                ("more_grasps_per_cycle", 2),
                ("lift_over_rise", True),
            ),
        ),
        Method(
            "simple", "geometric grasps, all tried each cycle", grasps="geometric", ranking="all"
        ),
    ]
}


#: The methods of Table I of the paper, in its row order.
TABLE1_METHODS = ("rm", "reach", "motion", "baseline", "noseed", "nopred")


def get_method(name: str) -> Method:
    try:
        return METHODS[name]
    except KeyError:
        raise DyngraspError(
            f"unknown method {name!r}: choose one of {', '.join(METHODS)}"
        ) from None
