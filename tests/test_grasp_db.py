import json

import numpy as np
import pytest

from benchmark_scripts import load
from dyngrasp.errors import DyngraspError
from dyngrasp.grasps import (
    FloatingGripper,
    build_grasps,
    frame_from_axes,
    grasps_show,
    load_grasp_database,
    read_grasp_database,
    sample_candidates,
)
from dyngrasp.grasps.build import QUICK_PLAN
from dyngrasp.grasps.database import database_path
from dyngrasp.grasps.sampling import FLOOR_CLEARANCE_M, WIDTH_MARGIN_M
from dyngrasp.objects.models import object_model
from dyngrasp.robots import get_robot


@pytest.fixture(scope="module")
def ur5():
    return get_robot("ur5")


@pytest.fixture(scope="module")
def cube_hand(ur5):
    with FloatingGripper(ur5, "cube") as hand:
        yield hand


@pytest.fixture(scope="module")
def cube_candidates(ur5, cube_hand):
    return sample_candidates(ur5, object_model("cube"), 120, seed=3, hand=cube_hand)


def test_candidates_are_antipodal_within_the_stroke(ur5, cube_candidates, cube_hand):
    c = cube_candidates
    assert len(c) == 120
    assert np.all(c.width_m <= ur5.stroke_m - WIDTH_MARGIN_M)
    np.testing.assert_allclose(c.width_m, 0.05, atol=1e-6)  # opposite faces of the cube
    closing = c.contacts[:, 1] - c.contacts[:, 0]
    closing /= np.linalg.norm(closing, axis=1, keepdims=True)
    # the closing line is a face normal and the grasp's y axis
    assert np.all(np.max(np.abs(closing), axis=1) > 0.999)
    np.testing.assert_allclose(np.abs(np.sum(closing * c.grasps[:, :3, 1], axis=1)), 1, atol=1e-9)
    # both contacts lie on the surface, the TCP on the contact line's perpendicular bisector
    assert np.all(np.isclose(np.max(np.abs(c.contacts), axis=2), 0.025, atol=1e-6))
    mid = c.contacts.mean(axis=1)
    off = c.grasps[:, :3, 3] - mid
    np.testing.assert_allclose(np.sum(off * c.grasps[:, :3, 1], axis=1), 0, atol=1e-9)
    # pre-grasps are backed off along -z
    back = c.grasps[:, :3, 3] - c.pregrasps[:, :3, 3]
    np.testing.assert_allclose(back, ur5.backoff_m * c.grasps[:, :3, 2], atol=1e-9)
    # the open hand is clear of the cube and above its bottom at the grasp
    assert np.all(cube_hand.hand_clear(c.grasps, 0.001))
    lowest = cube_hand.hand_lowest_z(c.grasps)
    assert np.all(lowest >= object_model("cube").bottom_z + FLOOR_CLEARANCE_M - 1e-9)


def test_approaches_come_from_all_around(cube_candidates):
    z = cube_candidates.grasps[:, :3, 2]
    assert np.any(z[:, 2] < -0.9) and np.any(z[:, 2] > -0.5)  # top-down and inclined
    tilted = z[z[:, 2] > -0.9]
    quadrant = (np.floor(np.arctan2(tilted[:, 1], tilted[:, 0]) / (np.pi / 2)) % 4).astype(int)
    assert len(set(quadrant.tolist())) == 4


def test_sampling_is_deterministic(ur5, cube_hand, cube_candidates):
    again = sample_candidates(ur5, object_model("cube"), 120, seed=3, hand=cube_hand)
    np.testing.assert_array_equal(again.grasps, cube_candidates.grasps)


def test_a_top_down_cube_grasp_holds_and_a_far_one_fails(cube_hand):
    top = cube_hand.model.upper[2]
    good = frame_from_axes(np.array([0, 0, -1.0]), np.array([0, 1.0, 0]), [0, 0, top - 0.015])
    assert cube_hand.trial(good, 0.004, -0.006, 0.15).success
    far = good.copy()
    far[:3, 3] += [0.3, 0.0, 0.0]
    result = cube_hand.trial(far)
    assert not result.success and np.isnan(result.slip_m)


@pytest.fixture(scope="module")
def quick_db(tmp_path_factory):
    root = tmp_path_factory.mktemp("grasps")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DYNGRASP_CACHE", str(tmp_path_factory.mktemp("cache")))
        stats = build_grasps("ur5", "cube", quick=True, progress=False, directory=root)
        again = build_grasps("ur5", "cube", quick=True, progress=False, directory=root)
    return root, stats, again


def test_quick_build_round_trips_through_load(quick_db):
    root, stats, again = quick_db
    assert stats["candidates"] == QUICK_PLAN.candidates
    assert stats["kept"] == QUICK_PLAN.keep
    assert again["trials_total"] == stats["trials_total"]  # the rerun resumed, ran nothing new
    gs = load_grasp_database("ur5", "cube", root)
    assert len(gs) == QUICK_PLAN.keep and gs.robot == "ur5" and gs.object == "cube"
    assert gs.grasps.shape == (len(gs), 4, 4) and gs.pregrasps.shape == (len(gs), 4, 4)
    assert np.all(np.diff(gs.success_rate) <= 0)  # most robust first
    db = read_grasp_database("ur5", "cube", root)
    assert np.all(db.trials >= QUICK_PLAN.stages[-1][1])
    # A rate is successes / trials of that grasp: a whole number of successes.
    successes = gs.success_rate * db.trials
    np.testing.assert_allclose(successes, np.round(successes), atol=1e-9)
    assert np.all((successes > -1e-9) & (successes < db.trials + 1e-9))
    assert stats["success_rate_min"] == gs.success_rate.min()
    assert stats["success_rate_mean"] == pytest.approx(gs.success_rate.mean())
    assert stats["kept_trials_min"] == db.trials.min()
    # Slip is the mean over successful trials: NaN exactly where none succeeded.
    np.testing.assert_array_equal(np.isnan(db.slip_m), gs.success_rate == 0)
    # Pre-grasps are the grasps backed off along their approach.
    back = gs.grasps[:, :3, 3] - gs.pregrasps[:, :3, 3]
    np.testing.assert_allclose(back, 0.075 * gs.grasps[:, :3, 2], atol=1e-9)
    path = database_path("ur5", "cube", root)
    with np.load(path, allow_pickle=False) as z:
        assert set(z.files) == {
            "grasps",
            "pregrasps",
            "success_rate",
            "trials",
            "width_m",
            "slip_m",
        }
    meta = json.loads(path.with_suffix(".json").read_text())
    assert (meta["robot"], meta["object"], meta["version"]) == ("ur5", "cube", 1)
    assert meta["plan"]["candidates"] == QUICK_PLAN.candidates
    assert meta["plan"]["stages"] == [list(s) for s in QUICK_PLAN.stages]
    assert meta["stats"]["trials_total"] == stats["trials_total"]
    # The paper's noise: +-1 cm in x and y, +-20 degrees of yaw; 240 Hz physics.
    assert meta["noise"] == pytest.approx({"xy_m": 0.01, "yaw_rad": np.deg2rad(20.0)})
    assert meta["physics"]["time_step_s"] == pytest.approx(1 / 240)
    assert meta["validation"]["trials_per_grasp"] == QUICK_PLAN.validation_trials
    assert meta["validation"]["success"] == stats["validation_success"]


def test_missing_database_names_the_build_command(tmp_path):
    with pytest.raises(DyngraspError, match="dyngrasp build all --robot ur5 --object cube"):
        load_grasp_database("ur5", "cube", tmp_path)


def test_show_reports_every_grasp_and_draws(quick_db, tmp_path):
    root, _, _ = quick_db
    png = tmp_path / "g.png"
    out = grasps_show("ur5", "cube", png=png, directory=root)
    json.dumps(out)
    assert out["count"] == QUICK_PLAN.keep == len(out["grasps"])
    db = read_grasp_database("ur5", "cube", root)
    gs = db.grasp_set
    assert [g["success_rate"] for g in out["grasps"]] == gs.success_rate.tolist()
    assert [g["trials"] for g in out["grasps"]] == db.trials.tolist()
    assert [g["width_m"] for g in out["grasps"]] == gs.width_m.tolist()
    np.testing.assert_array_equal([g["position"] for g in out["grasps"]], gs.grasps[:, :3, 3])
    np.testing.assert_array_equal([g["approach"] for g in out["grasps"]], gs.grasps[:, :3, 2])
    assert out["success_rate_min"] == gs.success_rate.min()
    assert png.stat().st_size > 1000


def test_a_database_is_read_once_and_again_when_its_file_changes(tmp_path):
    """The arrays are read once per process (read-only, shared by every trial), and a
    rewritten file is read afresh."""
    from dyngrasp.grasps.database import save_grasp_database

    def arrays(rate: float) -> dict[str, np.ndarray]:
        eye = np.repeat(np.eye(4)[None], 3, axis=0)
        return {
            "grasps": eye,
            "pregrasps": eye,
            "success_rate": np.full(3, rate),
            "trials": np.full(3, 10),
            "width_m": np.full(3, 0.05),
            "slip_m": np.zeros(3),
        }

    save_grasp_database("ur5", "cube", arrays(0.5), {}, tmp_path)
    first = load_grasp_database("ur5", "cube", tmp_path)
    again = load_grasp_database("ur5", "cube", tmp_path)
    assert again.success_rate is first.success_rate
    assert not first.success_rate.flags.writeable
    save_grasp_database("ur5", "cube", arrays(0.9), {}, tmp_path)
    np.testing.assert_array_equal(load_grasp_database("ur5", "cube", tmp_path).success_rate, 0.9)


@pytest.mark.parametrize("robot", ["ur5", "mico", "panda"])
def test_shipped_grasps_leave_the_open_hand_clear_of_the_mesh(robot):
    """The sampler's guarantee holds in every shipped database: at each grasp the open hand
    penetrates the object's mesh by no more than the controller's grasp margin
    (``benchmarks/grasp_standin.py`` measures the stand-in the planning scene checks)."""
    module = load("grasp_standin")
    from dyngrasp.objects.registry import object_names
    from dyngrasp.pipeline.config import ControllerConfig

    margin = ControllerConfig().grasp_margin_m
    for obj in object_names():
        got = module.over_margin(robot, obj, margin)
        assert got["grasps"] == 100 and got["mesh"] == 0.0, (obj, got)
