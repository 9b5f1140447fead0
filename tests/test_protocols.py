"""The two protocols: presets in the one options source, and each place the ``paper``
preset executes as the original system did (arm limits, task layout, Kalman filter)."""

import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose
from dyngrasp.motions import get_scenario, sample_tasks
from dyngrasp.motions.scenarios import DISTANCE_RANGE_M, ORIGINAL_THETA_DEG
from dyngrasp.options import (
    OPTIONS,
    PROTOCOLS,
    TrialOptions,
    defaults,
    departures,
    id_options,
    preset,
    protocol_of,
    trial_values,
    with_protocol,
)
from dyngrasp.pipeline.config import ControllerConfig, check_overrides
from dyngrasp.prediction.factory import predictor_for_sensor
from dyngrasp.prediction.kalman import OriginalCircularKalmanPredictor, OriginalKalmanPredictor
from dyngrasp.robots import get_robot

OBJECTS = ["cube", "mustard_bottle", "sugar_box"]


# ---------------------------------------------------------------------- presets
def test_the_dyngrasp_protocol_is_the_defaults():
    assert preset("dyngrasp") == {**defaults(), "protocol": "dyngrasp"}
    assert protocol_of({}) == "dyngrasp"
    assert protocol_of(id_options(with_protocol({}))) == "dyngrasp"


def test_the_paper_preset_sets_every_listed_option_off_its_default():
    paper = preset("paper")
    assert paper["protocol"] == "paper"
    for name, value in PROTOCOLS["paper"].items():
        assert value != defaults()[name], name
        assert paper[name] == value
    recorded = id_options(paper)
    assert protocol_of(recorded) == "paper" and departures(recorded) == set()


def test_options_given_with_a_protocol_override_it_and_leave_it():
    values = with_protocol({"protocol": "paper", "cangrasp": "grasp"})
    assert values["cangrasp"] == "grasp" and values["arm_limits"] == "original"
    recorded = id_options(values)
    assert departures(recorded) == {"cangrasp"}
    assert protocol_of(recorded) is None  # a factor study, not the paper's table
    # the same value as the dyngrasp default is no departure there
    assert protocol_of(id_options(with_protocol({"cangrasp": "grasp"}))) == "dyngrasp"


def test_unknown_protocols_and_values_are_refused():
    with pytest.raises(DyngraspError, match="protocol"):
        with_protocol({"protocol": "nope"})
    assert departures({"protocol": "nope"}) == {"protocol"}
    with pytest.raises(DyngraspError, match="cangrasp"):
        check_overrides({"cangrasp": "ball"})


def test_controller_options_are_the_config_fields_with_their_defaults():
    cfg = ControllerConfig()
    controller = [o for o in OPTIONS if o.controller]
    assert {o.name for o in controller} == {
        "cangrasp",
        "rank_charge",
        "pick_cost",
        "final_approach",
        "execution",
        "waypoint_planner",
        "grasp_check",
        "scene_pad",
        "plan_checks",
        "lazy_plan_m",
    }
    for o in controller:
        assert o.default == getattr(cfg, o.name)
    opts = TrialOptions(**trial_values(preset("paper")))
    assert opts.controller() == {
        k: PROTOCOLS["paper"].get(k, getattr(cfg, k)) for k in opts.controller()
    }


# ---------------------------------------------------------------------- arm limits
@pytest.mark.parametrize(
    ("robot", "velocity", "tol", "planner"),
    [("ur5", [0.315] * 3 + [0.32] * 3, 0.1, "ompl"), ("mico", [0.35] * 6, 0.03, "chomp")],
)
def test_original_arm_limits(robot, velocity, tol, planner):
    spec = get_robot(robot)
    moving = spec.moving_at("original")
    np.testing.assert_allclose(moving.max_velocity, velocity)
    np.testing.assert_allclose(moving.max_acceleration, 1.0)
    assert moving.original.cangrasp_joint_tol_rad == tol
    assert moving.original.planner == planner
    assert spec.moving_at("rated") is spec
    assert np.all(spec.max_velocity > moving.max_velocity)  # the spec itself unchanged


def test_a_robot_the_original_never_ran_has_no_original_limits():
    with pytest.raises(DyngraspError, match="arm-limits rated"):
        get_robot("panda").moving_at("original")


# ---------------------------------------------------------------------- task layout
@pytest.mark.parametrize(
    ("robot", "scenario"),
    [
        ("ur5", "linear"),
        ("ur5", "slab"),
        ("ur5", "zmotion"),
        ("ur5", "sinusoid"),
        ("mico", "linear"),
        ("mico", "obstacles"),
        ("mico", "zmotion"),
    ],
)
def test_original_layout_keeps_theta_in_the_task_files_range(robot, scenario):
    by = ORIGINAL_THETA_DEG[robot]
    lo, hi = by.get(scenario, by["*"])
    tasks = sample_tasks(robot, scenario, OBJECTS, 10, 0, layout="original")
    theta = np.array([t.theta_deg for t in tasks])
    offset = (theta - lo) % 360.0  # within [lo, hi] measured from lo, across 0 degrees
    assert np.all(offset <= hi - lo + 1e-9), theta
    assert np.ptp(offset) > 0.5 * (hi - lo)  # spread over the range, not one value


def test_original_layout_has_the_mico_circles_of_the_task_files():
    tasks = sample_tasks("mico", "circular", OBJECTS, 10, 0, layout="original")
    r = np.array([t.distance_m for t in tasks])
    assert np.all((r >= 0.30) & (r <= 0.50)) and r.min() > DISTANCE_RANGE_M["mico"][1] - 0.1
    assert get_scenario("circular").distance_range_m("mico") == DISTANCE_RANGE_M["mico"]


def test_the_layout_changes_only_where_paths_are_placed():
    """One draw either way: the same speeds, directions, yaws and seeds; the heights of z
    motion are the same draws in the task files' range, [0.01, 0.30] m."""
    a = sample_tasks("ur5", "zmotion", OBJECTS, 5, 3)
    b = sample_tasks("ur5", "zmotion", OBJECTS, 5, 3, layout="original")
    for x, y in zip(a, b, strict=True):
        assert (x.direction, x.object_yaw_rad, x.seed, x.speed_mps) == (
            y.direction,
            y.object_yaw_rad,
            y.seed,
            y.speed_mps,
        )
        for za, zb in ((x.z_start_m, y.z_start_m), (x.z_end_m, y.z_end_m)):
            assert 0.01 <= zb <= 0.30
            assert (za - 0.01) / 0.39 == pytest.approx((zb - 0.01) / 0.29)
    assert any(x.theta_deg != y.theta_deg for x, y in zip(a, b, strict=True))


# ---------------------------------------------------------------------- Kalman filter
def _track(predictor, n: int, v=(0.05, 0.0, 0.0)):
    for k in range(n):
        t = 0.2 * k
        predictor.update(t, Pose(tuple(np.array([0.5, 0.1, 0.01]) + np.array(v) * t)))
    return predictor


def test_kf_tuning_original_builds_the_original_filter():
    assert isinstance(
        predictor_for_sensor("kf", 0.0, kf_tuning="original"), OriginalKalmanPredictor
    )
    assert not isinstance(predictor_for_sensor("kf", 0.0), OriginalKalmanPredictor)
    with pytest.raises(DyngraspError, match="tuning"):
        predictor_for_sensor("kf", 0.0, kf_tuning="best")


def test_the_original_filter_predicts_at_once_and_its_velocity_lags():
    """It answers from the first observation (a static object), and on a 5 cm/s line its
    velocity estimate is far behind after two observations, within 10 % after 6 s, where
    the tuned filter is exact at once."""
    first = _track(OriginalKalmanPredictor(), 1)
    assert first.ready
    np.testing.assert_allclose(first.predict(1.0).position, (0.5, 0.1, 0.01))
    assert _track(OriginalKalmanPredictor(), 2).velocity()[0] < 0.01
    late = _track(OriginalKalmanPredictor(), 31)
    assert late.velocity()[0] == pytest.approx(0.05, rel=0.1)
    tuned = _track(predictor_for_sensor("kf", 0.0), 3)
    assert tuned.velocity()[0] == pytest.approx(0.05, rel=1e-3)


def _circle(predictor, n: int, radius=0.5, rate=0.06, z=0.02):
    """``n`` observations at 5 Hz of an object on a circle about the base (rad/s)."""
    for k in range(n):
        a = 2.5 + rate * 0.2 * k  # across the -x axis, where atan2 wraps
        predictor.update(0.2 * k, Pose((radius * np.cos(a), radius * np.sin(a), z)))
    return predictor


def test_the_original_circular_filter_predicts_on_the_circle():
    """The original's circular runs filtered the angle about the base: its predictions
    stay on the first observation's circle, across atan2's wrap at pi, and its angular
    rate lags as the position filter's velocity does; the velocity is tangential."""
    first = _circle(OriginalCircularKalmanPredictor(), 1)
    assert first.ready
    np.testing.assert_allclose(first.predict(1.0).position, _circle_at(2.5), atol=1e-12)
    late = _circle(OriginalCircularKalmanPredictor(), 61)
    ahead = np.array([late.predict(h).position for h in (0.5, 1.0, 2.0)])
    np.testing.assert_allclose(np.hypot(ahead[:, 0], ahead[:, 1]), 0.5, atol=1e-12)
    np.testing.assert_allclose(ahead[:, 2], 0.02)
    a_now = 2.5 + 0.06 * 12.0
    assert a_now > np.pi  # the track crossed the wrap
    v = late.velocity()
    tangent = 0.5 * 0.06 * np.array([-np.sin(a_now), np.cos(a_now), 0.0])
    assert v @ tangent / (tangent @ tangent) == pytest.approx(1.0, rel=0.1)
    np.testing.assert_allclose(late.predict(1.0).position, _circle_at(a_now + 0.06), atol=3e-3)
    assert _circle(OriginalCircularKalmanPredictor(), 2).velocity() @ tangent < 0.1 * (
        tangent @ tangent
    )


def _circle_at(angle, radius=0.5, z=0.02):
    return (radius * np.cos(angle), radius * np.sin(angle), z)


@pytest.mark.parametrize(
    "scenario, method, angle, predictor, expected",
    [
        ("circular", "rm", True, "kf", "kf-angle"),
        ("circular", "baseline", True, "kf", "kf-angle"),
        ("circular", "nopred", True, "kf", "none"),
        ("circular", "rm", True, "lstm", "lstm"),
        ("linear", "rm", True, "kf", "kf"),
        ("circular", "rm", False, "kf", "kf"),
    ],
)
def test_circular_prediction_angle_filters_circles_by_their_angle(
    scenario, method, angle, predictor, expected
):
    """The original's circular runs filtered the angle about the base, which knows the
    motion's centre: both protocols keep kf, and the option puts the original's angle
    filter in its place (another predictor asked for is kept) for a factor study."""
    from dyngrasp.pipeline.methods import get_method
    from dyngrasp.pipeline.trial import predictor_name

    assert preset("paper")["circular_prediction"] == "predictor"
    task = sample_tasks("ur5", scenario, ["cube"], 1, 3)[0]
    values = {
        **preset("paper"),
        "predictor": predictor,
        "circular_prediction": "angle" if angle else "predictor",
    }
    opts = TrialOptions(method=method, **trial_values(values))
    assert predictor_name(task, get_method(method), opts) == expected
    assert isinstance(predictor_for_sensor("kf-angle", 0.0), OriginalCircularKalmanPredictor)


# ------------------------------------------------- the original's run scripts
def test_the_ablations_rank_as_their_base_and_other_methods_as_themselves():
    from dyngrasp.pipeline.methods import METHODS, get_method

    for name in ("noseed", "nopred"):
        m = get_method(name)
        assert m.on_base("rm").ranking == "rm"
        assert m.on_base("reach").ranking == get_method("reach").ranking != "rm"
        assert m.on_base("reach").controller == m.controller
        assert m.on_base("reach").predictor == m.predictor
    for name, m in METHODS.items():
        if name not in ("noseed", "nopred"):
            assert m.on_base("reach") is m


@pytest.mark.parametrize(
    "scenario, method, truth, expected",
    [
        ("sinusoid", "rm", True, "path"),
        ("sinusoid", "baseline", True, "path"),
        ("sinusoid", "nopred", True, "none"),
        ("linear", "rm", True, "kf"),
        ("sinusoid", "rm", False, "kf"),
        ("sinusoid", "nopred", False, "none"),
    ],
)
def test_sinusoid_prediction_truth_predicts_sinusoids_from_the_path(
    scenario, method, truth, expected
):
    """The original's sinusoid runs predicted from the true path; both protocols keep the
    trial's predictor, and the option reproduces the original's for a factor study."""
    from dyngrasp.pipeline.methods import get_method
    from dyngrasp.pipeline.trial import predictor_name

    assert preset("paper")["sinusoid_prediction"] == "predictor"
    task = sample_tasks("ur5", scenario, ["cube"], 1, 3)[0]
    values = {**preset("paper"), "sinusoid_prediction": "truth" if truth else "predictor"}
    opts = TrialOptions(method=method, **trial_values(values))
    assert predictor_name(task, get_method(method), opts) == expected


def test_the_slab_width_reaches_the_world_and_the_planning_scene():
    """--slab-width-m (a study of the original's 8 cm slab) sizes the simulated slab and
    the planner's alike; the default is the paper's 10 cm and in both presets."""
    from dyngrasp.bullet import pybullet as p
    from dyngrasp.motions import slab_pose
    from dyngrasp.planning.scene import scene_for_task
    from dyngrasp.sim.world import World

    assert preset("paper")["slab_width_m"] == preset("dyngrasp")["slab_width_m"] == 0.10
    assert departures(id_options(with_protocol({"protocol": "paper", "slab_width_m": 0.08})))
    task = sample_tasks("ur5", "slab", ["cube"], 1, 0)[0]
    assert slab_pose(task)[2][1] == 0.10 and slab_pose(task, 0.08)[2][1] == 0.08
    robot = get_robot("ur5")
    world = World(task, robot, object_kind="primitive", slab_width_m=0.08)
    try:
        dims = p.getCollisionShapeData(world.slab, -1, physicsClientId=world.client)[0][3]
        assert dims[1] == pytest.approx(0.08)
    finally:
        world.close()
    narrow = scene_for_task(task, robot, 0.08)
    wide = scene_for_task(task, robot)
    try:
        across = [
            p.getCollisionShapeData(s.statics[-1], -1, physicsClientId=s.client)[0][3][1]
            for s in (narrow, wide)
        ]
        assert across[1] - across[0] == pytest.approx(0.02)  # both grown by the clearance
    finally:
        narrow.close()
        wide.close()
