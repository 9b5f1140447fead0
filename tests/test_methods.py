import numpy as np

from dyngrasp.pipeline.methods import METHODS, TABLE1_METHODS, _merge_top, get_method


def test_table1_methods_are_flag_sets_of_rm():
    assert set(TABLE1_METHODS) <= set(METHODS)
    rm = get_method("rm")
    assert rm.ranking == "rm" and rm.seeding and rm.predictor is None
    assert get_method("noseed").ranking == "rm" and not get_method("noseed").seeding
    assert get_method("nopred").ranking == "rm" and get_method("nopred").predictor == "none"
    assert get_method("baseline").ranking == "random" and not get_method("baseline").rank_charged
    assert all(get_method(m).rank_charged for m in ("rm", "reach", "motion"))


def test_rm_takes_top_five_of_each_and_fills_overlaps():
    reach = np.array([0, 1, 2, 3, 4, 5, 6, 7])
    motion = np.array([10, 11, 12, 13, 14, 15])
    assert sorted(_merge_top([reach, motion], 10)) == [0, 1, 2, 3, 4, 10, 11, 12, 13, 14]
    overlap = _merge_top([reach, np.array([0, 1, 9, 8, 7, 20])], 10)
    assert len(overlap) == len(set(overlap)) == 10


def test_rm_plus_is_rm_with_the_controller_improvements():
    from dataclasses import replace

    from dyngrasp.pipeline.controller import ControllerConfig

    plus, rm = get_method("rm+"), get_method("rm")
    assert (plus.ranking, plus.seeding, plus.predictor) == (rm.ranking, rm.seeding, rm.predictor)
    assert rm.controller == ()
    cfg = replace(ControllerConfig(), **dict(plus.controller))
    assert cfg.horizon == "intercept" and cfg.estimate_now and cfg.hold_check_s > 0
    assert cfg.more_grasps > 0


def test_filter_returns_longer_rankings_on_request():
    from dyngrasp.grasps.database import load_grasp_database
    from dyngrasp.pipeline.methods import GraspFilter
    from dyngrasp.robots import get_robot

    grasps = load_grasp_database("ur5", "sugar_box")
    f = GraspFilter(get_method("rm"), get_robot("ur5"), "sugar_box")
    from dyngrasp.geometry import Pose

    pose, vel = Pose((0.5, 0.1, 0.05)), np.array([0.03, 0.0, 0.0])
    ten = f(grasps, pose, vel, np.random.default_rng(0))
    forty = f(grasps, pose, vel, np.random.default_rng(0), size=40)
    assert len(ten) == 10 and len(forty) == 40 == len(set(forty.tolist()))
    np.testing.assert_array_equal(forty[:10], ten)
