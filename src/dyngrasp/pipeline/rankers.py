"""Grasp rankers: FilterGrasps of Algorithm 1, the grasps a cycle tries, best first.

Each ranker answers :meth:`GraspRanker.rank` with the indices of at most ``size`` grasps
of a grasp set, given the predicted object pose, the object's *estimated* velocity (m/s,
world frame, from the predictor: never the true conveyor) and the trial's random
generator. ``charged`` says whether the budget clock charges the ranking (the paper's
0.135 s; a random draw or trying every grasp costs nothing). :meth:`GraspRanker.ranked`
answers the same indices with the scores that ordered them (:class:`Ranking`), for a
cycle's record.

* :class:`ReachabilityRanker`: by the reachability map's value at each grasp's TCP pose;
* :class:`MotionAwareRanker`: by the motion-aware quality network at the estimated motion;
* :class:`MergedRanker`: the first ``size`` distinct grasps taking from several rankings
  in turn (``rm``: the top 5 of each, filled to 10 when they overlap), or, as the
  original merged them, the top half of each, the second's only where it scores above
  :data:`HALVES_MIN_SCORE` (fewer than 10 when they overlap);
* :class:`RandomRanker`: ``size`` grasps drawn at random each cycle (the baseline);
* :class:`FixedRandomRanker`: ``size`` grasps drawn at random once per trial;
* :class:`AllGrasps`: every grasp, in database order.

:data:`RANKERS` names each, how to build it for a robot and object, and what it loads.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from dyngrasp.geometry import Pose
from dyngrasp.grasps import GraspSet
from dyngrasp.robots import RobotSpec

#: Grasps a cycle tries (the paper: 10), and the batch ``more_grasps`` takes down a ranking.
FILTER_SIZE = 10
#: The original's merge of two rankings (:class:`MergedRanker` ``halves``) kept the second
#: ranking's (the motion-aware quality's) top half only where it scored above this.
HALVES_MIN_SCORE = 0.5
#: How ``rm`` merges its rankings (the ``rm_merge`` option): "alternate", in turn until
#: ``size`` distinct; "halves", the original's.
MERGES = ("alternate", "halves")


@dataclass(frozen=True)
class Ranking:
    """A ranker's answer: grasp ``indices`` (K,) best first, and per score that ordered
    them (:attr:`ScoredRanker.score_name`) the score (K,) of each of those grasps."""

    indices: np.ndarray
    scores: dict[str, np.ndarray] = field(default_factory=dict)


class GraspRanker(ABC):
    """The grasps to try this cycle, best first."""

    #: Does the budget clock charge this ranking (0.135 s)?
    charged: bool = False

    def ranked(
        self,
        grasps: GraspSet,
        pose: Pose,
        velocity: np.ndarray,
        rng: np.random.Generator,
        size: int = FILTER_SIZE,
    ) -> Ranking:
        """:meth:`rank`'s indices with their scores (none for an unscored ranking)."""
        return Ranking(np.asarray(self.rank(grasps, pose, velocity, rng, size)))

    @abstractmethod
    def rank(
        self,
        grasps: GraspSet,
        pose: Pose,
        velocity: np.ndarray,
        rng: np.random.Generator,
        size: int = FILTER_SIZE,
    ) -> np.ndarray:
        """Indices (int, at most ``size``) into ``grasps`` at object pose ``pose``."""


class ScoredRanker(GraspRanker):
    """A ranking by a score per grasp, highest first (ties in database order)."""

    charged = True
    #: The score's name in a :class:`Ranking` (and in a trial recording).
    score_name: str = "score"

    @abstractmethod
    def scores(self, grasps: GraspSet, obj: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """A score (N,) per grasp at the object pose ``obj`` (4, 4), higher is better."""

    def order(self, grasps: GraspSet, obj: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Every grasp index, best first."""
        return _order(self.scores(grasps, obj, velocity))

    def rank(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> np.ndarray:
        return self.ranked(grasps, pose, velocity, rng, size).indices

    def ranked(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> Ranking:
        s = self.scores(grasps, pose.matrix(), velocity)
        idx = _order(s)[:size]
        return Ranking(idx, {self.score_name: np.asarray(s)[idx]})


def _order(scores: np.ndarray) -> np.ndarray:
    """Indices of ``scores`` from highest to lowest (ties in index order)."""
    return np.argsort(-np.asarray(scores), kind="stable")


class ReachabilityRanker(ScoredRanker):
    """By the robot's reachability map at each grasp's TCP pose."""

    score_name = "reachability"

    def __init__(self, robot: RobotSpec) -> None:
        from dyngrasp.reachability.lookup import ReachabilityMap

        self.map = ReachabilityMap.load(robot.name)

    def scores(self, grasps, obj, velocity) -> np.ndarray:
        from dyngrasp.reachability.rank import grasp_reachability

        return grasp_reachability(self.map, grasps, obj)


class MotionAwareRanker(ScoredRanker):
    """By the motion-aware quality network of the robot's gripper and the object, at the
    estimated planar speed and direction of motion (object frame).

    ``swapped``: the network is given each grasp as its pre-grasp and the pre-grasp as
    its grasp, as the original code did at run time (its mistake, reproduced only to
    measure what it did to the paper's motion-aware columns). ``protocol``: whose
    attempts the model was trained on (:data:`~dyngrasp.quality.model.MODEL_PROTOCOLS`)."""

    score_name = "motion_aware"

    def __init__(
        self, robot: RobotSpec, object_name: str, swapped: bool = False, protocol: str = "paper"
    ) -> None:
        from dyngrasp.quality.model import MotionAwareModel

        self.model = MotionAwareModel.load(robot.name, object_name, protocol=protocol)
        self.swapped = swapped
        self._swaps: dict[int, tuple[GraspSet, GraspSet]] = {}

    def _inputs(self, grasps: GraspSet) -> GraspSet:
        if not self.swapped:
            return grasps
        found = self._swaps.get(id(grasps))
        if found is None or found[0] is not grasps:
            swap = replace(grasps, grasps=grasps.pregrasps, pregrasps=grasps.grasps)
            found = self._swaps[id(grasps)] = (grasps, swap)
        return found[1]

    def scores(self, grasps, obj, velocity) -> np.ndarray:
        from dyngrasp.quality.features import direction_in_object_frame

        speed = float(np.linalg.norm(velocity[:2]))
        direction = direction_in_object_frame(velocity, obj)
        return self.model.predict(self._inputs(grasps), speed, direction)


class MergedRanker(GraspRanker):
    """The first ``size`` distinct grasps, taking from each ranking in turn; with
    ``halves``, the top ``size // 2`` of the first ranking and those of the second's top
    ``size // 2`` scoring above :data:`HALVES_MIN_SCORE`, without repeats."""

    charged = True

    def __init__(self, rankers: list[ScoredRanker], halves: bool = False) -> None:
        if halves and len(rankers) != 2:
            raise ValueError("merging by halves takes two rankings")
        self.rankers = rankers
        self.halves = halves

    def rank(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> np.ndarray:
        return self.ranked(grasps, pose, velocity, rng, size).indices

    def ranked(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> Ranking:
        """The merged indices with every ranker's score of each of them."""
        obj = pose.matrix()
        scores = [np.asarray(r.scores(grasps, obj, velocity)) for r in self.rankers]
        if self.halves:
            first, second = (_order(s)[: size // 2] for s in scores)
            second = second[scores[1][second] > HALVES_MIN_SCORE]
            idx = merge_top([first, second], size)
        else:
            idx = merge_top([_order(s) for s in scores], size)
        return Ranking(
            idx, {r.score_name: s[idx] for r, s in zip(self.rankers, scores, strict=True)}
        )


class RandomRanker(GraspRanker):
    """``size`` distinct grasps drawn at random (the trial's generator) each cycle."""

    def rank(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> np.ndarray:
        n = len(grasps)
        return rng.choice(n, size=min(size, n), replace=False)


class FixedRandomRanker(GraspRanker):
    """``size`` distinct grasps drawn at random (the trial's generator) at the first
    cycle and kept for the whole trial: an arbitrary filter that never changes, to tell
    what a stable choice is worth from what ranking by quality is."""

    def __init__(self) -> None:
        self._chosen: np.ndarray | None = None

    def rank(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> np.ndarray:
        n = len(grasps)
        if self._chosen is None or len(self._chosen) != min(size, n):
            self._chosen = rng.choice(n, size=min(size, n), replace=False)
        return self._chosen.copy()


class AllGrasps(GraspRanker):
    """Every grasp, in the set's order, whatever ``size``."""

    def rank(self, grasps, pose, velocity, rng, size: int = FILTER_SIZE) -> np.ndarray:
        return np.arange(len(grasps))


def merge_top(orders: list[np.ndarray], k: int) -> np.ndarray:
    """The first k distinct indices taking from each ranked list in turn."""
    rests = [iter(np.asarray(o).tolist()) for o in orders]
    out: list[int] = []
    seen: set[int] = set()
    while len(out) < k and rests:
        for rest in list(rests):
            if len(out) >= k:
                break
            for g in rest:
                if g not in seen:
                    seen.add(g)
                    out.append(g)
                    break
            else:  # this list is used up
                rests.remove(rest)
    return np.array(out, dtype=int)


@dataclass(frozen=True)
class RankerKind:
    """A named ranking: how to build it for (robot, object name, the motion-aware
    model's protocol), and the shipped artifacts it loads (``reachability``: the robot's
    map; ``motion-aware``: the object's model for the robot's gripper)."""

    make: Callable[[RobotSpec, str, str], GraspRanker]
    loads: tuple[str, ...] = ()


RANKERS: dict[str, RankerKind] = {
    "rm": RankerKind(
        lambda robot, obj, model: MergedRanker(
            [ReachabilityRanker(robot), MotionAwareRanker(robot, obj, protocol=model)]
        ),
        ("reachability", "motion-aware"),
    ),
    "reach": RankerKind(lambda robot, obj, model: ReachabilityRanker(robot), ("reachability",)),
    "motion": RankerKind(
        lambda robot, obj, model: MotionAwareRanker(robot, obj, protocol=model),
        ("motion-aware",),
    ),
    "motion-swapped": RankerKind(
        lambda robot, obj, model: MotionAwareRanker(robot, obj, swapped=True, protocol=model),
        ("motion-aware",),
    ),
    "rm-swapped": RankerKind(
        lambda robot, obj, model: MergedRanker(
            [
                ReachabilityRanker(robot),
                MotionAwareRanker(robot, obj, swapped=True, protocol=model),
            ]
        ),
        ("reachability", "motion-aware"),
    ),
    "random": RankerKind(lambda robot, obj, model: RandomRanker()),
    "fixed-random": RankerKind(lambda robot, obj, model: FixedRandomRanker()),
    "all": RankerKind(lambda robot, obj, model: AllGrasps()),
}
"""The rankings by name (a method's ``ranking``)."""
