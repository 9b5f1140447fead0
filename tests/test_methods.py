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
