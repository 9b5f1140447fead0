from dataclasses import replace

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose
from dyngrasp.grasps.database import load_grasp_database
from dyngrasp.pipeline.config import ControllerConfig
from dyngrasp.pipeline.methods import METHODS, TABLE1_METHODS, Method, get_method
from dyngrasp.pipeline.rankers import (
    FILTER_SIZE,
    AllGrasps,
    FixedRandomRanker,
    MergedRanker,
    MotionAwareRanker,
    RandomRanker,
    ReachabilityRanker,
    ScoredRanker,
    merge_top,
)
from dyngrasp.robots import get_robot


def _config(name: str) -> ControllerConfig:
    return replace(ControllerConfig(), **dict(get_method(name).controller))


def test_table1_methods_are_flag_sets_of_rm():
    assert set(TABLE1_METHODS) <= set(METHODS)
    rm = get_method("rm")
    assert rm.ranking == "rm" and rm.predictor is None and rm.controller == ()
    assert _config("rm").seeding and not _config("noseed").seeding
    assert get_method("noseed").ranking == "rm"
    assert get_method("nopred").ranking == "rm" and get_method("nopred").predictor == "none"
    assert get_method("baseline").ranking == "random"


def test_methods_are_checked_when_defined():
    with pytest.raises(DyngraspError, match="unknown ranking 'best'"):
        Method("x", "", ranking="best")
    with pytest.raises(DyngraspError, match="unknown grasp source 'cad'"):
        Method("x", "", grasps="cad")
    with pytest.raises(DyngraspError, match="unknown controller parameter 'seeded'"):
        Method("x", "", controller=(("seeded", False),))
    with pytest.raises(DyngraspError, match="more_grasps takes a int"):
        Method("x", "", controller=(("more_grasps", "9"),))
    with pytest.raises(DyngraspError, match="unknown predictor 'kalman'"):
        Method("x", "", predictor="kalman")


def test_rm_takes_top_five_of_each_and_fills_overlaps():
    reach = np.array([0, 1, 2, 3, 4, 5, 6, 7])
    motion = np.array([10, 11, 12, 13, 14, 15])
    assert sorted(merge_top([reach, motion], 10)) == [0, 1, 2, 3, 4, 10, 11, 12, 13, 14]
    overlap = merge_top([reach, np.array([0, 1, 9, 8, 7, 20])], 10)
    assert overlap.tolist() == [0, 1, 2, 9, 3, 8, 4, 7, 5, 20]


def test_merge_top_takes_the_next_unseen_index_of_each_list_in_turn():
    """Against the definition, step by step, on lists of different lengths that overlap:
    each turn takes the next index the result does not hold yet, a used-up list drops
    out, and the result stops at k."""

    def by_definition(orders, k):
        out, pos = [], [0] * len(orders)
        while len(out) < k and any(p < len(o) for p, o in zip(pos, orders, strict=True)):
            for i, o in enumerate(orders):
                while pos[i] < len(o) and o[pos[i]] in out:
                    pos[i] += 1
                if pos[i] < len(o) and len(out) < k:
                    out.append(int(o[pos[i]]))
                    pos[i] += 1
        return out

    rng = np.random.default_rng(3)
    for _ in range(200):
        orders = [rng.permutation(30)[: rng.integers(0, 30)] for _ in range(rng.integers(1, 4))]
        k = int(rng.integers(0, 40))
        assert merge_top(orders, k).tolist() == by_definition(orders, k)


def test_rm_plus_is_rm_with_the_controller_improvements():
    plus, rm = get_method("rm+"), get_method("rm")
    assert (plus.ranking, plus.predictor) == (rm.ranking, rm.predictor)
    cfg = _config("rm+")
    assert cfg.horizon == "intercept" and cfg.estimate_now and cfg.hold_check_s > 0
    assert cfg.more_grasps > 0 and cfg.seeding


def test_only_the_model_rankings_are_charged():
    robot = get_robot("ur5")
    charged = {
        name: get_method(name).make_ranker(robot, "sugar_box").charged
        for name in ("rm", "reach", "motion", "baseline", "simple")
    }
    assert charged == {
        "rm": True,
        "reach": True,
        "motion": True,
        "baseline": False,
        "simple": False,
    }


def test_rankings_are_what_they_say():
    robot = get_robot("ur5")
    grasps = load_grasp_database("ur5", "sugar_box")
    pose, vel = Pose((0.5, 0.1, 0.05)), np.array([0.03, 0.0, 0.0])
    rng = np.random.default_rng(0)
    reach, motion = ReachabilityRanker(robot), MotionAwareRanker(robot, "sugar_box")
    obj = pose.matrix()
    r_top = reach.rank(grasps, pose, vel, rng)
    assert len(r_top) == FILTER_SIZE
    scores = reach.scores(grasps, obj, vel)
    # the top ten by reachability score, and nothing outside them scores higher
    assert scores[r_top].min() >= np.delete(scores, r_top).max()
    m_top = motion.rank(grasps, pose, vel, rng)
    merged = MergedRanker([reach, motion]).rank(grasps, pose, vel, rng)
    assert set(r_top[:5]) | set(m_top[:5]) <= set(merged.tolist())
    assert len(set(merged.tolist())) == 10
    # a longer ranking starts with the short one
    forty = MergedRanker([reach, motion]).rank(grasps, pose, vel, rng, size=40)
    assert len(set(forty.tolist())) == 40
    np.testing.assert_array_equal(forty[:10], merged)
    drawn = RandomRanker().rank(grasps, pose, vel, np.random.default_rng(1))
    again = RandomRanker().rank(grasps, pose, vel, np.random.default_rng(1))
    assert len(set(drawn.tolist())) == 10 and drawn.tolist() == again.tolist()
    assert AllGrasps().rank(grasps, pose, vel, rng, size=3).tolist() == list(range(len(grasps)))
    # the swapped network scores each grasp as the plain one scores the swapped set
    swapped = MotionAwareRanker(robot, "sugar_box", swapped=True)
    turned = replace(grasps, grasps=grasps.pregrasps, pregrasps=grasps.grasps)
    np.testing.assert_allclose(
        swapped.scores(grasps, obj, vel), motion.scores(turned, obj, vel), rtol=1e-5, atol=1e-6
    )
    assert not np.allclose(swapped.scores(grasps, obj, vel), motion.scores(grasps, obj, vel))
    # the baseline redraws each cycle; the fixed filter keeps its first draw
    gen = np.random.default_rng(2)
    cycles = [RandomRanker().rank(grasps, pose, vel, gen).tolist() for _ in range(3)]
    assert len({tuple(c) for c in cycles}) > 1
    fixed, gen = FixedRandomRanker(), np.random.default_rng(2)
    first = fixed.rank(grasps, pose, vel, gen)
    assert len(set(first.tolist())) == 10
    for _ in range(3):
        assert fixed.rank(grasps, pose, vel, gen).tolist() == first.tolist()


def test_a_ranking_carries_the_scores_that_ordered_it():
    robot = get_robot("ur5")
    grasps = load_grasp_database("ur5", "sugar_box")
    pose, vel = Pose((0.5, 0.1, 0.05)), np.array([0.03, 0.0, 0.0])
    rng = np.random.default_rng(0)
    reach, motion = ReachabilityRanker(robot), MotionAwareRanker(robot, "sugar_box")
    merged = MergedRanker([reach, motion])
    ranking = merged.ranked(grasps, pose, vel, rng)
    np.testing.assert_array_equal(ranking.indices, merged.rank(grasps, pose, vel, rng))
    assert set(ranking.scores) == {"reachability", "motion_aware"}
    obj = pose.matrix()
    for ranker in (reach, motion):
        np.testing.assert_array_equal(
            ranking.scores[ranker.score_name], ranker.scores(grasps, obj, vel)[ranking.indices]
        )
        alone = ranker.ranked(grasps, pose, vel, rng)
        np.testing.assert_array_equal(alone.indices, ranker.rank(grasps, pose, vel, rng))
        assert np.all(np.diff(alone.scores[ranker.score_name]) <= 0)  # best first
    assert RandomRanker().ranked(grasps, pose, vel, rng).scores == {}


class _Scores(ScoredRanker):
    """A ranking by fixed scores."""

    def __init__(self, values, name: str) -> None:
        self.values, self.score_name = np.asarray(values, float), name

    def scores(self, grasps, obj, velocity) -> np.ndarray:
        return self.values


def test_merging_by_halves_is_the_originals_union_of_top_fives():
    """The top 5 by the first score, and of the top 5 by the second only those above
    0.5, each grasp once: fewer than 10 where they overlap or the second scores low."""
    n = 20
    first = _Scores(np.arange(n, 0, -1), "reachability")  # 0, 1, 2, ... best first
    quality = np.zeros(n)
    quality[[3, 12, 13, 14, 15]] = [0.9, 0.8, 0.7, 0.6, 0.4]  # 3 overlaps; 15 is below
    second = _Scores(quality, "motion_aware")
    grasps, pose, vel = None, Pose((0.5, 0.0, 0.0)), np.zeros(3)
    rng = np.random.default_rng(0)
    halves = MergedRanker([first, second], halves=True).rank(grasps, pose, vel, rng)
    assert sorted(halves.tolist()) == [0, 1, 2, 3, 4, 12, 13, 14]
    alternate = MergedRanker([first, second]).rank(grasps, pose, vel, rng)
    assert len(alternate) == 10 and 15 in alternate.tolist()
    rm = get_method("rm").make_ranker(get_robot("ur5"), "sugar_box", "halves")
    assert isinstance(rm, MergedRanker) and rm.halves
    assert get_method("reach").make_ranker(get_robot("ur5"), "sugar_box", "halves").charged
    with pytest.raises(DyngraspError, match="unknown merge"):
        get_method("rm").make_ranker(get_robot("ur5"), "sugar_box", "thirds")
