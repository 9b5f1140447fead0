"""The controller on its own: observations in, commands out, no physics simulator.

Most tests drive :class:`DynamicGraspController` with the geometric collision checker of
``controller_fakes`` (no PyBullet), the UR5 (closed-form IK) and hand-made grasps; the
horizon tests at the end plan in the PyBullet planning scene of a sampled task.
"""

import numpy as np
import pytest

from controller_fakes import (
    FakeChecker,
    FixedRanker,
    grasp_set,
    side_grasp,
    top_grasp,
)
from dyngrasp.geometry import Pose, angle_between_rotations
from dyngrasp.grasps.database import load_grasp_database
from dyngrasp.motions import sample_tasks
from dyngrasp.physical import PAD_HALF_HEIGHT_M
from dyngrasp.pipeline.clock import ComputeClock
from dyngrasp.pipeline.controller import (
    ArmState,
    ControllerConfig,
    DynamicGraspController,
    Status,
)
from dyngrasp.pipeline.methods import get_method
from dyngrasp.pipeline.rankers import FILTER_SIZE
from dyngrasp.planning.scene import scene_for_task
from dyngrasp.prediction import make_predictor
from dyngrasp.robots import fk, get_robot

UR5 = get_robot("ur5")
CLOCK = ComputeClock()
#: A 5 cm cube's centre on the pad, 10 cm above the floor, in front of the UR5.
CUBE_AT = (0.5, -0.25, 0.1)
CUBE_BOTTOM_Z = -0.025
FAR = (3.0, 0.0, 0.0)
"""A grasp this far (m, object frame) from the object's centre: out of the UR5's reach."""


def _fake_controller(grasps, scene=None, predictor="none", **kw) -> DynamicGraspController:
    """A controller of the UR5 over ``scene`` (default: everything free)."""
    return DynamicGraspController(
        UR5,
        grasps,
        make_predictor(predictor),
        scene if scene is not None else FakeChecker(UR5),
        "cube",
        CUBE_BOTTOM_Z,
        seed=0,
        **kw,
    )


def _at_home(t: float) -> ArmState:
    return ArmState(t, UR5.home.copy(), np.zeros(UR5.dof))


def _moving(x0, velocity):
    """The object pose at time t moving at ``velocity`` (m/s) from ``x0`` at t = 0."""
    x0, v = np.asarray(x0, float), np.asarray(velocity, float)
    return lambda t: Pose(tuple(x0 + v * t))


def _close(a: np.ndarray, b: np.ndarray, pos_m: float, ang_deg: float) -> bool:
    """Are poses ``a`` and ``b`` within ``pos_m`` and ``ang_deg`` of each other?"""
    d = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    return d <= pos_m and float(np.degrees(angle_between_rotations(a, b))) <= ang_deg


def _tcp_at(traj, t: float) -> np.ndarray:
    return fk(UR5, traj.sample(t)[0])


# ---------------------------------------------------------------------- statuses
def test_waiting_until_the_predictor_is_ready():
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), predictor="cv")
    obj = _moving(CUBE_AT, (0.0, 0.03, 0.0))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is Status.WAITING
    assert (cmd.trajectory, cmd.close_at, cmd.compute_s) == (None, None, 0.0)
    ctrl.observe(0.0, None)  # a frame without a detection
    ctrl.observe(0.2, obj(0.2))  # the finite difference needs two observations
    assert ctrl.cycle(_at_home(0.2)).status is Status.WAITING
    ctrl.observe(0.4, obj(0.4))
    assert ctrl.cycle(_at_home(0.4)).status is Status.TRACKING
    # WAITING cycles computed nothing: neither num_cycles nor statuses counts them
    assert ctrl.stats.num_cycles == 1
    assert ctrl.stats.statuses == {"tracking": 1}


def test_tracking_moves_to_the_pregrasp_at_the_predicted_pose():
    grasps = grasp_set(UR5, [top_grasp()])
    ranker = FixedRanker([0])
    scene = FakeChecker(UR5)
    ctrl = _fake_controller(grasps, scene, predictor="cv", ranker=ranker)
    obj = _moving(CUBE_AT, (0.0, 0.03, 0.0))
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    cmd = ctrl.cycle(_at_home(0.0))

    assert cmd.status is Status.TRACKING and cmd.trajectory is not None
    assert cmd.close_at is None and cmd.done_at is None
    # far from any pre-grasp: the paper's 2 s horizon past the latest observation
    (pose, velocity, size), *_ = ranker.calls
    assert size == FILTER_SIZE
    np.testing.assert_allclose(pose.position, obj(2.0).position, atol=1e-9)
    np.testing.assert_allclose(velocity, [0.0, 0.03, 0.0], atol=1e-9)
    want = obj(2.0).matrix() @ grasps.pregrasps[0]
    np.testing.assert_allclose(ctrl.planned_pregrasp, want, atol=1e-9)
    # from the arm at home to that pre-grasp, starting when the command takes effect
    traj = cmd.trajectory
    np.testing.assert_allclose(traj.positions[0], UR5.home, atol=1e-9)
    assert _close(fk(UR5, traj.goal), want, 1e-4, 0.01)
    # charged: 2 IK targets (pre-grasp, grasp) and one plan
    assert cmd.compute_s == pytest.approx(CLOCK.budget("ik", 2) + CLOCK.budget("plan"))
    assert traj.t0 == pytest.approx(cmd.compute_s)
    assert ctrl.trajectory is traj and ctrl.current == 0
    assert ctrl.stats.num_replans == 1 and ctrl.stats.statuses == {"tracking": 1}
    # the grasp was checked with the target and its pad at the predicted pose, the
    # trajectory against the target moving on, at the trajectory's end time last
    assert {name for name, _ in scene.targets} == {"cube"}
    below = np.array([0.0, 0.0, CUBE_BOTTOM_Z - PAD_HALF_HEIGHT_M])
    for k, t in [(0, 2.0), (-1, traj.end_time)]:
        np.testing.assert_allclose(scene.targets[k][1].position, obj(t).position, atol=1e-9)
        np.testing.assert_allclose(scene.pads[k], np.add(obj(t).position, below), atol=1e-9)


def test_no_reachable_grasp_when_the_offered_grasps_are_out_of_reach():
    # grasp 1 is reachable but the ranker offers only grasp 0, 3 m from the object
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp(FAR), top_grasp()]), ranker=FixedRanker([0]))
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is Status.NO_REACHABLE_GRASP and not cmd.status.found_grasp
    assert cmd.trajectory is None
    assert cmd.compute_s == pytest.approx(CLOCK.budget("ik", 2))  # IK only, no plan
    assert ctrl.current is None and ctrl.planned_pregrasp is None
    assert ctrl.stats.statuses == {"no_reachable_grasp": 1}
    assert ctrl.stats.num_replans == 0 and ctrl.stats.plan_ms == []


@pytest.mark.parametrize(
    ("floor_above_grasp_m", "status"),
    [(0.002, Status.TRACKING), (0.005, Status.NO_REACHABLE_GRASP)],
)
def test_the_grasp_configuration_must_be_free_within_the_grasp_margin(floor_above_grasp_m, status):
    """The grasp's TCP 2 mm under a floor is tolerated (``grasp_margin_m`` = 3 mm), 5 mm
    is not; the pre-grasp, backed off above, is free either way."""
    floor = CUBE_AT[2] + floor_above_grasp_m
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), FakeChecker(UR5, floor_z=floor))
    assert ctrl.cfg.grasp_margin_m == pytest.approx(0.003)
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is status
    assert (cmd.trajectory is not None) == (status is Status.TRACKING)


def test_plan_failed_when_the_arm_starts_in_collision():
    """The grasp is reachable, but the planner cannot start: the arm's configuration (at
    home) is inside a blocked joint-space ball, so the plan fails at once."""
    scene = FakeChecker(UR5, balls=[(UR5.home, 0.05)])
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), scene)
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is Status.PLAN_FAILED and cmd.status.found_grasp
    assert cmd.trajectory is None
    assert ctrl.current == 0 and ctrl.planned_pregrasp is not None
    assert ctrl.previous_path is None and ctrl.stats.num_replans == 0
    np.testing.assert_allclose(ctrl.trajectory.goal, UR5.home)  # still holding
    assert ctrl.stats.statuses == {"plan_failed": 1}


@pytest.mark.parametrize(("hold_check_s", "status"), [(0.0, Status.TRACKING), (2.0, None)])
def test_path_blocked_when_the_target_runs_into_the_resting_arm(hold_check_s, status):
    """A side grasp with the object moving toward the hand at 10 cm/s: the motion to the
    pre-grasp is free, but resting there the palm would be hit within 2 s."""
    obj = _moving((0.5, 0.1, 0.1), (0.0, -0.1, 0.0))
    scene = FakeChecker(UR5, target_radius=0.04, palm_m=0.05)
    ctrl = _fake_controller(
        grasp_set(UR5, [side_grasp()]),
        scene,
        predictor="cv",
        config=ControllerConfig(hold_check_s=hold_check_s),
    )
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    cmd = ctrl.cycle(_at_home(0.0))
    expected = status or Status.PATH_BLOCKED
    assert cmd.status is expected
    assert (cmd.trajectory is None) == (expected is Status.PATH_BLOCKED)
    assert ctrl.stats.statuses == {expected.value: 1}


@pytest.mark.parametrize(("speed", "status"), [(0.03, Status.TRACKING), (0.15, None)])
def test_path_blocked_when_the_arm_arrives_before_the_target_has_moved_on(speed, status):
    """A side grasp with the object moving away from the hand: the pre-grasp where the
    object will be in 2 s is free, but at 15 cm/s the arm gets there (in about 1.2 s)
    while the object is still in the way of its palm."""
    obj = _moving((0.5, -0.4, 0.1), (0.0, speed, 0.0))
    scene = FakeChecker(UR5, target_radius=0.04, palm_m=0.05)
    ctrl = _fake_controller(grasp_set(UR5, [side_grasp()]), scene, predictor="cv")
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    cmd = ctrl.cycle(_at_home(0.0))
    expected = status or Status.PATH_BLOCKED
    assert cmd.status is expected
    assert (cmd.trajectory is None) == (expected is Status.PATH_BLOCKED)
    assert ctrl.cfg.hold_check_s == 0.0  # the motion itself, not the rest after it


# ---------------------------------------------------------------------- in the planning scene
def _controller(config: ControllerConfig):
    task = sample_tasks("ur5", "linear", ["sugar_box"], 1, 0)[0]
    robot = get_robot("ur5")
    scene = scene_for_task(task, robot)
    ctrl = DynamicGraspController(
        robot,
        load_grasp_database("ur5", "sugar_box"),
        make_predictor("kf", sigma=0.0005),
        scene,
        "sugar_box",
        0.0,
        config=config,
        ranker=get_method("rm").make_ranker(robot, "sugar_box"),
    )
    return ctrl, scene, robot


def _object(t: float) -> Pose:
    """A box sliding at 5 cm/s along +y, 0.5 m in front of the robot."""
    return Pose((0.5, -0.25 + 0.05 * t, 0.04))


def _drive_in_scene(ctrl, robot, cycles: int):
    """A kinematic arm that follows the commanded trajectory exactly; one cycle per 0.2 s."""
    goals = []
    t = 0.0
    for _ in range(cycles):
        ctrl.observe(t, _object(t))
        q, qd = ctrl.trajectory.sample(t)
        cmd = ctrl.cycle(ArmState(t, q, qd))
        if cmd.trajectory is not None:
            goals.append((t, ctrl.current, ctrl.planned_pregrasp.copy(), cmd.trajectory.end_time))
        if ctrl.phase != "track":
            break
        t = round(t + 0.2, 6)
    return goals


@pytest.mark.parametrize("horizon", ["steps", "intercept"])
def test_tracking_aims_where_the_horizon_rule_says(horizon):
    ctrl, scene, robot = _controller(
        ControllerConfig(horizon=horizon, estimate_now=horizon == "intercept")
    )
    try:
        ctrl.observe(-0.2, _object(-0.2))
        goals = _drive_in_scene(ctrl, robot, 6)
    finally:
        scene.close()
    assert len(goals) >= 2

    def aimed_y(goal) -> float:
        _, g, pre, _ = goal
        return (pre @ np.linalg.inv(ctrl.grasps.pregrasps[g]))[1, 3]

    if horizon == "intercept":
        # from the second plan on, the goal is the pre-grasp at the previous plan's
        # arrival plus the lead, not a fixed 2 s ahead
        assert ctrl.arrival_s is not None
        arrival = goals[0][3]
        expected = _object(arrival + ctrl.cfg.intercept_lead_s).position[1]
        assert aimed_y(goals[1]) == pytest.approx(expected, abs=0.005)
    else:
        # far from the pre-grasp: 2 s past the latest observation
        assert ctrl.arrival_s is None
        assert aimed_y(goals[0]) == pytest.approx(_object(goals[0][0] + 2.0).position[1], abs=0.005)
