"""The controller on its own: observations in, commands out, no physics simulator.

Most tests drive :class:`DynamicGraspController` with the geometric collision checker of
``controller_fakes`` (no PyBullet), the UR5 (closed-form IK) and hand-made grasps; the
horizon tests at the end plan in the PyBullet planning scene of a sampled task.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dyngrasp.pipeline.controller as controller_module
from controller_fakes import (
    FakeChecker,
    FixedRanker,
    grasp_set,
    side_grasp,
    tcp_config,
    top_grasp,
)
from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import Pose, angle_between_rotations, axis_angle_matrix, make_transform
from dyngrasp.grasps import GraspSet
from dyngrasp.grasps.database import load_grasp_database
from dyngrasp.motions import sample_tasks
from dyngrasp.physical import PAD_HALF_HEIGHT_M
from dyngrasp.pipeline.clock import ComputeClock
from dyngrasp.pipeline.controller import (
    CYCLE_PARTS,
    IK_RETRY_S,
    TRACE_PATH_S,
    ArmState,
    ControllerConfig,
    DynamicGraspController,
    Status,
    joint_distance,
)
from dyngrasp.pipeline.methods import get_method
from dyngrasp.pipeline.rankers import FILTER_SIZE
from dyngrasp.planning.planner import PlanResult
from dyngrasp.planning.scene import scene_for_task
from dyngrasp.prediction import make_predictor
from dyngrasp.robots import fk, get_robot, nearest_equivalent, solve_ik

UR5 = get_robot("ur5")
CLOCK = ComputeClock()
#: A 5 cm cube's centre on the pad, 10 cm above the floor, in front of the UR5.
CUBE_AT = (0.5, -0.25, 0.1)
CUBE_BOTTOM_Z = -0.025
FAR = (3.0, 0.0, 0.0)
"""A grasp this far (m, object frame) from the object's centre: out of the UR5's reach."""


def _fake_controller(
    grasps, scene=None, predictor="none", robot=UR5, **kw
) -> DynamicGraspController:
    """A controller of ``robot`` (default the UR5) over ``scene`` (default: everything
    free)."""
    return DynamicGraspController(
        robot,
        grasps,
        make_predictor(predictor),
        scene if scene is not None else FakeChecker(robot),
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


def test_a_cycle_runs_with_automatic_garbage_collection_paused():
    """Collections happen in the caller's time between cycles; the caller's setting is
    restored (paused stays paused)."""
    import gc

    seen = []

    class Watching(FixedRanker):
        def ranked(self, *a, **kw):
            seen.append(gc.isenabled())
            return super().ranked(*a, **kw)

    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), predictor="cv", ranker=Watching([0]))
    obj = _moving(CUBE_AT, (0.0, 0.03, 0.0))
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    was = gc.isenabled()
    try:
        gc.enable()
        assert ctrl.cycle(_at_home(0.0)).status is Status.TRACKING
        assert gc.isenabled()
        gc.disable()
        ctrl.cycle(_at_home(0.2))
        assert not gc.isenabled()
    finally:
        (gc.enable if was else gc.disable)()
    assert seen == [False, False]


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


def test_on_the_measured_clock_a_new_trajectory_carries_the_previous_one_on():
    """The measured clock's command takes effect after the cycle's wall time, before the
    plan's start (``arm.t`` + the plan's budget): its trajectory follows the previous one
    from ``arm.t`` and then the plan, so the commanded positions never jump."""
    from dyngrasp.planning.path_retime import retime_path

    ctrl = _fake_controller(
        grasp_set(UR5, [top_grasp()]), predictor="cv", clock=ComputeClock("measured")
    )
    moving = retime_path(0.0, np.stack([UR5.home, UR5.home + 0.6]), np.zeros(UR5.dof), UR5)
    ctrl.trajectory = moving
    obj = _moving(CUBE_AT, (0.0, 0.03, 0.0))
    ctrl.observe(0.0, obj(0.0))
    ctrl.observe(0.2, obj(0.2))
    q, v = moving.sample(0.2)
    cmd = ctrl.cycle(ArmState(0.2, q, v))
    traj = cmd.trajectory
    assert cmd.status is Status.TRACKING and traj is ctrl.trajectory
    assert cmd.compute_s < 0.14 and traj.t0 <= 0.2
    early = traj.t0 + traj.dt * np.arange(int(0.14 / traj.dt))
    np.testing.assert_allclose(traj.positions[: len(early)], moving.positions_at(early), atol=1e-12)
    steps = np.abs(np.diff(traj.positions, axis=0)).max(axis=0)
    assert np.all(steps <= UR5.max_velocity * traj.dt * 1.01)


@pytest.mark.parametrize(
    ("scene_pad", "predictor", "at_rest"),
    [("object", "kf", False), ("original", "kf", True), ("original", "none", False)],
)
def test_the_scene_s_pad_is_under_the_object_or_at_rest_as_the_original_s(
    scene_pad, predictor, at_rest
):
    """``scene_pad`` "original" keeps the planning scene's pad on the floor, under the
    object laterally, while a Kalman filter predicts; otherwise the pad is under the
    object however high the object rides."""
    scene = FakeChecker(UR5)
    ctrl = _fake_controller(
        grasp_set(UR5, [top_grasp()]),
        scene,
        predictor=predictor,
        config=ControllerConfig(scene_pad=scene_pad),
    )
    raised = Pose((CUBE_AT[0], CUBE_AT[1], CUBE_AT[2] + 0.2))
    ctrl._place_scene(raised)
    want = np.add(raised.position, [0.0, 0.0, CUBE_BOTTOM_Z - PAD_HALF_HEIGHT_M])
    if at_rest:
        want[2] = PAD_HALF_HEIGHT_M
    np.testing.assert_allclose(scene.pads[-1], want, atol=1e-12)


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
    ("penetration_m", "status"),
    [(0.002, Status.TRACKING), (0.005, Status.NO_REACHABLE_GRASP)],
)
def test_the_grasp_may_touch_the_target_within_the_grasp_margin(penetration_m, status):
    """The open gripper at the grasp may press 2 mm into the target (``grasp_margin_m`` =
    3 mm), not 5 mm; the pre-grasp, backed off, is clear either way."""
    palm = 0.05  # the palm point at the grasp is this far from the target's centre
    scene = FakeChecker(UR5, target_radius=palm + penetration_m, palm_m=palm)
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), scene)
    assert ctrl.cfg.grasp_margin_m == pytest.approx(0.003)
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is status
    assert (cmd.trajectory is not None) == (status is Status.TRACKING)


@pytest.mark.parametrize(
    ("check", "shape_depth_m", "status"),
    [
        ("shape", 0.002, Status.TRACKING),
        ("shape", 0.005, Status.NO_REACHABLE_GRASP),
        ("stand-in", 0.002, Status.NO_REACHABLE_GRASP),
        ("none", 0.005, Status.TRACKING),
    ],
)
def test_the_grasp_is_checked_as_grasp_check_says(check, shape_depth_m, status):
    """The open gripper at the grasp presses 5 mm into the target's stand-in and
    ``shape_depth_m`` into its own shape (the margin is 3 mm): "shape" judges by the
    shape, "stand-in" by the stand-in, "none" not at all."""
    palm = 0.05
    scene = FakeChecker(
        UR5, target_radius=palm + 0.005, palm_m=palm, shape_radius=palm + shape_depth_m
    )
    config = ControllerConfig(grasp_check=check)
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), scene, config=config)
    ctrl.observe(0.0, Pose(CUBE_AT))
    assert ctrl.cycle(_at_home(0.0)).status is status


def test_the_scene_checks_a_grasp_against_the_targets_mesh():
    """The UR5's mustard grasps at a bottle standing in front of it: the scene's shape
    check passes every grasp whose open hand clears the mesh (as the grasp sampler
    checked it) and whose arm is free otherwise, where the stand-in check refuses most of
    them; every such hand 4 cm deeper into the bottle is refused. The shape's body leaves the
    scene's other checks unchanged."""
    from dyngrasp.grasps import FloatingGripper
    from dyngrasp.objects.models import object_model
    from dyngrasp.planning.scene import PlanningScene

    mesh = object_model("mustard_bottle", "mesh")
    grasps = load_grasp_database("ur5", "mustard_bottle").grasps
    hand = FloatingGripper(UR5, "mustard_bottle", mesh)
    try:
        hand_clear = hand.hand_clear(grasps, -0.003)
    finally:
        hand.close()
    scene = PlanningScene(UR5)
    try:
        pose = Pose((0.0, -0.5, 0.01 - mesh.bottom_z))
        scene.set_target("mustard_bottle", pose)
        deeper = make_transform(np.eye(3), np.array([0.0, 0.0, 0.04]))
        ik = solve_ik(
            UR5, pose.matrix() @ np.concatenate([grasps, grasps @ deeper]), UR5.home[None]
        )
        n = len(grasps)
        solved = [k for k in range(n) if len(ik[k]) and len(ik[n + k])]
        q = np.array([ik[k][0] for k in solved])
        q_deep = np.array([ik[n + k][0] for k in solved])
        before = scene.free(q)
        shape = np.array([scene.clear_of_target_shape(x, 0.003) for x in q])
        stand_in = scene.free(q, margin_m=0.003)
        others = scene.free(q, ignore_target=True)
        deep = np.array([scene.clear_of_target_shape(x, 0.003) for x in q_deep])
        np.testing.assert_array_equal(scene.free(q), before)
    finally:
        scene.close()
    assert len(solved) >= 50
    usable = hand_clear[solved] & others
    assert usable.sum() >= 30 and shape[usable].all()
    assert (usable & ~stand_in).sum() >= 20
    assert not deep[usable].any()


def test_a_tasks_scene_loads_the_targets_shape_before_the_first_cycle(monkeypatch):
    """The scene of a task has its target's mesh loaded when it is built, so the first
    PICKGRASP loads nothing; the shape's verdict is the same after the scene is cleared
    and given to the next trial."""
    import dyngrasp.planning.scene as scene_module
    from dyngrasp.objects.models import object_model

    task = sample_tasks("ur5", "linear", ["power_drill"], 1, 0)[0]
    scene = scene_for_task(task, UR5)
    q = UR5.home
    loads = []
    real = scene_module.p.loadURDF
    monkeypatch.setattr(
        scene_module.p, "loadURDF", lambda *a, **k: loads.append(a[0]) or real(*a, **k)
    )
    verdicts = []
    for _ in range(2):
        scene.set_target("power_drill", Pose((0.45, 0.0, 0.3)))
        verdicts.append(scene.clear_of_target_shape(q, 0.003))
        scene_module.release_scene(scene)
        scene = scene_for_task(task, UR5)
    scene_module.release_scene(scene)
    mesh = str(object_model("power_drill", "mesh").urdf_path)
    stand_in = str(object_model("power_drill", "primitive").urdf_path)
    assert loads == [stand_in, stand_in]  # the target's stand-in, placed in each trial
    assert mesh not in loads and verdicts[0] == verdicts[1]


@pytest.mark.parametrize(
    ("floor_above_grasp_m", "status"),
    [(-0.001, Status.TRACKING), (0.002, Status.NO_REACHABLE_GRASP)],
)
def test_the_grasp_must_clear_everything_but_the_target(floor_above_grasp_m, status):
    """Against anything but the target (here a floor) the grasp gets no margin: the final
    approach checks it at the scene's own (0), so PICKGRASP does too: 2 mm into the floor
    is refused, 1 mm above it is fine."""
    floor = CUBE_AT[2] + floor_above_grasp_m
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), FakeChecker(UR5, floor_z=floor))
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is status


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


@pytest.mark.parametrize("lazy_plan_m", [0.0, 0.05, 5.0])
def test_lazy_replanning_keeps_the_trajectory_while_far_from_the_same_grasp(lazy_plan_m):
    """The original's lazy replanning: a second cycle on the same grasp, the object
    unmoved and the first trajectory still running, plans again unless the hand is
    farther than ``lazy_plan_m`` from the pre-grasp (0: off)."""
    config = ControllerConfig(lazy_plan_m=lazy_plan_m)
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), config=config)
    ctrl.observe(0.0, Pose(CUBE_AT))
    first = ctrl.cycle(_at_home(0.0))
    assert first.status is Status.TRACKING and first.trajectory is not None
    gap = np.linalg.norm(fk(UR5, UR5.home)[:3, 3] - ctrl.planned_pregrasp[:3, 3])
    assert 0.05 < gap < 5.0
    t = 0.5
    assert t < first.trajectory.end_time
    ctrl.observe(t, Pose(CUBE_AT))
    second = ctrl.cycle(_at_home(t))
    if 0 < lazy_plan_m < gap:
        assert second.status is Status.KEEPING and second.status.found_grasp
        assert second.trajectory is None and ctrl.stats.num_replans == 1
    else:
        assert second.status is Status.TRACKING and ctrl.stats.num_replans == 2


def test_lazy_replanning_plans_once_the_object_has_moved():
    config = ControllerConfig(lazy_plan_m=0.05)
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), config=config)
    ctrl.observe(0.0, Pose(CUBE_AT))
    assert ctrl.cycle(_at_home(0.0)).status is Status.TRACKING
    moved = (CUBE_AT[0], CUBE_AT[1] + 1.5 * config.lazy_travel_m, CUBE_AT[2])
    ctrl.observe(0.5, Pose(moved))
    assert ctrl.cycle(_at_home(0.5)).status is Status.TRACKING


def test_the_measured_clock_caps_a_plan_at_its_wall_time():
    """Under the measured clock a plan gets ``measured_plan_s`` of wall time; under the
    budget clock only the safety net ``plan_time_s``."""
    cfg = ControllerConfig(measured_plan_s=0.004)
    grasps = grasp_set(UR5, [top_grasp()])
    measured = _fake_controller(grasps, config=cfg, clock=ComputeClock("measured"))
    budget = _fake_controller(grasps, config=cfg, clock=ComputeClock("budget"))
    assert measured.planner.max_time_s == 0.004
    assert budget.planner.max_time_s == cfg.plan_time_s > 1.0


def test_a_plan_out_of_budget_says_plan_unfinished_and_the_arm_goes_on():
    """The planner's budget runs out: the cycle commands nothing new (the previous
    trajectory goes on) and says why."""
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]))
    seen = {}

    def out_of_budget(start, goal, seed_path=None, deadline=None):
        seen["budget"] = ctrl.planner.max_checks
        return PlanResult(None, "none", 7, ctrl.planner.max_checks, 0.01, capped=True)

    ctrl.planner.plan = out_of_budget
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert seen["budget"] == ControllerConfig().plan_checks > 0
    assert cmd.status is Status.PLAN_UNFINISHED and cmd.status.found_grasp
    assert cmd.trajectory is None and ctrl.stats.num_replans == 0
    np.testing.assert_allclose(ctrl.trajectory.goal, UR5.home)  # still holding
    assert ctrl.stats.statuses == {"plan_unfinished": 1}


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


# ---------------------------------------------------------------------- CANGRASP
def _tracked_to_pregrasp(**kw):
    """A controller that planned once (t = 0) from home toward the top grasp's pre-grasp
    of the static cube, and that pre-grasp (4, 4)."""
    grasps = grasp_set(UR5, [top_grasp()])
    ctrl = _fake_controller(grasps, **kw)
    ctrl.observe(0.0, Pose(CUBE_AT))
    assert ctrl.cycle(_at_home(0.0)).status is Status.TRACKING
    return ctrl, Pose(CUBE_AT).matrix() @ grasps.pregrasps[0]


CANGRASP_DISTANCE_M = 1.1 * UR5.backoff_m
CANGRASP_ANGLE_DEG = 20.0


@pytest.mark.parametrize(
    ("offset_m", "angle_deg", "holds"),
    [
        (0.0, 0.0, True),
        (CANGRASP_DISTANCE_M - 0.002, 0.0, True),
        (CANGRASP_DISTANCE_M + 0.002, 0.0, False),
        (0.0, CANGRASP_ANGLE_DEG - 1.0, True),
        (0.0, CANGRASP_ANGLE_DEG + 1.0, False),
        (CANGRASP_DISTANCE_M - 0.002, CANGRASP_ANGLE_DEG - 1.0, True),
        (CANGRASP_DISTANCE_M + 0.002, CANGRASP_ANGLE_DEG - 1.0, False),
        (CANGRASP_DISTANCE_M - 0.002, CANGRASP_ANGLE_DEG + 1.0, False),
    ],
)
def test_cangrasp_bounds_distance_and_angle_to_the_pregrasp(offset_m, angle_deg, holds):
    """``cangrasp`` "pregrasp": a ball of 1.1 b and a cone of 20 degrees about the
    pre-grasp."""
    ctrl, pre = _tracked_to_pregrasp(config=ControllerConfig(cangrasp="pregrasp"))
    cfg = ctrl.cfg
    assert cfg.cangrasp_backoff_factor * UR5.backoff_m == pytest.approx(CANGRASP_DISTANCE_M)
    assert cfg.cangrasp_angle_deg == CANGRASP_ANGLE_DEG
    # the TCP moved off the pre-grasp along a skew direction and turned about a skew axis
    direction = np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)
    turn = axis_angle_matrix(np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0), np.radians(angle_deg))
    pose = make_transform(np.eye(3), offset_m * direction) @ pre @ make_transform(turn, np.zeros(3))
    q = tcp_config(UR5, pose, ctrl.trajectory.goal)
    assert _close(fk(UR5, q), pose, 1e-6, 1e-4)
    # after the tracking motion has arrived, the arm measured at q
    t = ctrl.trajectory.end_time + 0.5
    cmd = ctrl.cycle(ArmState(t, q, np.zeros(UR5.dof)))
    assert cmd.status is (Status.APPROACHING if holds else Status.TRACKING)
    assert (cmd.close_at is not None) == holds
    assert ctrl.phase == ("grasping" if holds else "track")


#: Lateral slack (m) of the paper's CANGRASP with the hand at the pre-grasp's distance.
LATERAL_SLACK_M = np.sqrt(CANGRASP_DISTANCE_M**2 - UR5.backoff_m**2)


def _cycle_at(ctrl, pose: np.ndarray):
    """One cycle with the arm measured at the TCP pose ``pose``, after the tracking
    motion arrived."""
    q = tcp_config(UR5, pose, ctrl.trajectory.goal)
    assert _close(fk(UR5, q), pose, 1e-6, 1e-4)
    return ctrl.cycle(ArmState(ctrl.trajectory.end_time + 0.5, q, np.zeros(UR5.dof)))


@pytest.mark.parametrize(
    ("lateral_m", "back_m", "holds"),
    [
        (0.0, 0.0, True),
        (LATERAL_SLACK_M - 0.002, 0.0, True),
        (LATERAL_SLACK_M + 0.002, 0.0, False),
        (0.0, 0.1 * UR5.backoff_m - 0.002, True),
        (0.0, 0.1 * UR5.backoff_m + 0.002, False),
        (0.0, -0.5 * UR5.backoff_m, True),
    ],
)
def test_cangrasp_measures_to_the_planned_grasp(lateral_m, back_m, holds):
    """The default (the paper's, Sec. IV-A): within 1.1 b of the planned *grasp*: at the
    pre-grasp's distance b that leaves about 0.46 b sideways and 0.1 b further back."""
    ctrl, pre = _tracked_to_pregrasp()
    assert ctrl.cfg.cangrasp == "grasp"
    approach = pre[:3, 2]  # the TCP's +z, toward the object
    side = np.cross(approach, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    shift = lateral_m * side - back_m * approach
    cmd = _cycle_at(ctrl, make_transform(np.eye(3), shift) @ pre)
    assert cmd.status is (Status.APPROACHING if holds else Status.TRACKING)


@pytest.mark.parametrize(
    ("turn_rad", "mode", "holds"),
    [
        (0.09, "grasp-or-joints", True),
        (0.11, "grasp-or-joints", False),
        (0.09, "grasp", False),
    ],
)
def test_cangrasp_joint_alternative_of_the_original_code(turn_rad, mode, holds):
    """ "grasp-or-joints": also when every arm joint is within the robot's original
    tolerance (UR5: 0.1 rad) of the planned pre-grasp IK. The base joint turned by 0.09 rad
    moves the hand some 5 cm sideways, beyond the Cartesian test, but within the joints'."""
    ctrl, pre = _tracked_to_pregrasp(config=ControllerConfig(cangrasp=mode))
    assert UR5.original.cangrasp_joint_tol_rad == pytest.approx(0.1)
    q = ctrl.planned_q_pre.copy()
    q[0] += turn_rad
    assert np.linalg.norm(fk(UR5, q)[:3, 3] - pre[:3, 3]) > LATERAL_SLACK_M
    cmd = ctrl.cycle(ArmState(ctrl.trajectory.end_time + 0.5, q, np.zeros(UR5.dof)))
    assert cmd.status is (Status.APPROACHING if holds else Status.TRACKING)


@pytest.mark.parametrize("estimate_now", [False, True])
def test_cangrasp_uses_the_estimated_pose(estimate_now):
    """The arm at the pre-grasp of the latest observation (t = 0) while the object, at
    10 cm/s, has moved on by 10 cm at t = 1: CANGRASP on the latest observation holds; on
    the estimate extrapolated to the present (``estimate_now``) it does not."""
    grasps = grasp_set(UR5, [top_grasp()])
    obj = _moving(CUBE_AT, (0.1, 0.0, 0.0))
    ctrl = _fake_controller(
        grasps, predictor="cv", config=ControllerConfig(estimate_now=estimate_now)
    )
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    assert ctrl.cycle(_at_home(0.0)).status is Status.TRACKING
    q = tcp_config(UR5, obj(0.0).matrix() @ grasps.pregrasps[0], ctrl.trajectory.goal)
    arm = ArmState(1.0, q, np.zeros(UR5.dof))
    assert ctrl._can_grasp(arm) is not estimate_now
    cmd = ctrl.cycle(arm)
    assert cmd.status is (Status.TRACKING if estimate_now else Status.APPROACHING)


# ---------------------------------------------------------------------- the final approach
def _drive(ctrl, obj, t_end: float, dt: float = 0.2):
    """A kinematic arm following the commanded trajectory exactly, observed and cycled
    every ``dt`` s from t = 0; returns [(t, command, the trajectory before the cycle)]."""
    log = []
    t = 0.0
    while t <= t_end:
        ctrl.observe(t, obj(t))
        before = ctrl.trajectory
        q, qd = before.sample(t)
        log.append((t, ctrl.cycle(ArmState(t, q, qd)), before))
        t = round(t + dt, 6)
    return log


APPROACH_CASES = {
    # hand-made top grasp, 5 cm wide: the hand's closing time (0.33 s) binds
    "closing-time": (lambda: grasp_set(UR5, [top_grasp()], width_m=0.05), 0.1),
    # the same, following the object for longer than the hand needs to close
    "close-follow": (lambda: grasp_set(UR5, [top_grasp()], width_m=0.05), 0.6),
    # the shipped cube database, every grasp offered
    "database": (lambda: load_grasp_database("ur5", "cube"), 0.1),
}
CUBE_VELOCITY = (0.0, 0.03, 0.0)


@pytest.fixture(scope="module", params=list(APPROACH_CASES))
def approach(request):
    """A drive toward the cube moving at 3 cm/s until 2 s after the final approach."""
    make_grasps, close_follow_s = APPROACH_CASES[request.param]
    ctrl = _fake_controller(
        make_grasps(), predictor="cv", config=ControllerConfig(close_follow_s=close_follow_s)
    )
    obj = _moving(CUBE_AT, CUBE_VELOCITY)
    log = _drive(ctrl, obj, t_end=8.0)
    approaching = [k for k, (_, cmd, _) in enumerate(log) if cmd.status is Status.APPROACHING]
    assert len(approaching) == 1, [cmd.status for _, cmd, _ in log]
    return ctrl, obj, log, approaching[0]


def test_a_computing_cycle_traces_what_it_saw_and_decided():
    grasps = grasp_set(UR5, [top_grasp(), side_grasp()])
    ctrl = _fake_controller(grasps, predictor="cv", ranker=FixedRanker([1, 0]))
    obj = _moving(CUBE_AT, (0.0, 0.03, 0.0))
    assert ctrl.cycle(_at_home(0.0)).trace is None  # WAITING computes nothing
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    cmd = ctrl.cycle(_at_home(0.1))
    tr = cmd.trace
    assert cmd.status is Status.TRACKING and tr.t == 0.1
    np.testing.assert_allclose(tr.estimate[:3], obj(0.0).position, atol=1e-9)
    # the path predicted from the cycle's time on, and the pose aimed at (2 s past the
    # latest observation)
    assert tr.predicted_path.shape == (len(TRACE_PATH_S), 7)
    for h, row in zip(TRACE_PATH_S, tr.predicted_path, strict=True):
        np.testing.assert_allclose(row[:3], obj(0.1 + h).position, atol=1e-9)
    assert tr.predicted_t == pytest.approx(2.0)
    np.testing.assert_allclose(tr.predicted[:3], obj(2.0).position, atol=1e-9)
    # the ranking as the ranker gave it (no scores), with its TCP poses there
    assert tr.ranked.tolist() == [1, 0] and tr.scores == {}
    want = obj(2.0).matrix() @ grasps.grasps[[1, 0]]
    np.testing.assert_allclose(tr.ranked_tcp[:, :3], want[:, :3, 3], atol=1e-9)
    assert tr.chosen == ctrl.current
    np.testing.assert_allclose(tr.pregrasp, ctrl.planned_pregrasp, atol=1e-12)
    np.testing.assert_allclose(tr.q_pre, ctrl.planned_q_pre, atol=1e-12)
    assert tr.can_grasp is False and tr.cangrasp_m is None  # no grasp chosen before
    assert tr.cycle_ms == ctrl.stats.cycle_ms[-1] and set(tr.parts_ms) == set(CYCLE_PARTS)
    later = ctrl.cycle(_at_home(0.2)).trace
    assert later.cangrasp_m > 0 and later.cangrasp_deg >= 0


def test_statuses_run_waiting_tracking_approaching_done(approach):
    ctrl, _, log, k = approach
    statuses = [cmd.status for _, cmd, _ in log]
    # the finite difference is ready at the second observation
    assert statuses[0] is Status.WAITING
    assert all(s is Status.TRACKING for s in statuses[1:k])
    assert statuses[k] is Status.APPROACHING
    assert len(statuses) > k + 1 and all(s is Status.DONE for s in statuses[k + 1 :])
    for _, cmd, _ in log[k + 1 :]:
        assert (cmd.trajectory, cmd.close_at, cmd.done_at, cmd.compute_s) == (None,) * 3 + (0.0,)
    assert ctrl.stats.statuses == {"tracking": k - 1, "approaching": 1}
    assert ctrl.stats.num_cycles == k
    assert ctrl.stats.grasp_time_s == log[k][0]
    assert ctrl.phase == "grasping"


def test_final_approach_reaches_the_grasp_when_the_hand_closes(approach):
    ctrl, obj, log, k = approach
    t, cmd, before = log[k]
    cfg, g, traj = ctrl.cfg, ctrl.current, cmd.trajectory
    assert cmd.close_at == pytest.approx(t + cfg.approach_horizon_s)
    # it starts when the plan is charged, where the previous trajectory is then
    assert cmd.compute_s == pytest.approx(CLOCK.budget("plan"))
    assert traj.t0 == pytest.approx(t + CLOCK.budget("plan"))
    np.testing.assert_allclose(traj.positions[0], before.sample(traj.t0)[0], atol=1e-9)
    # aligned with the pre-grasp half-way, at the grasp when the hand closes (the
    # constant-velocity prediction of a linear motion is exact)
    t_aligned = traj.t0 + cfg.align_fraction * (cmd.close_at - traj.t0)
    pre = obj(t_aligned).matrix() @ ctrl.grasps.pregrasps[g]
    assert _close(_tcp_at(traj, t_aligned), pre, 0.003, 1.0)
    grasp = obj(cmd.close_at).matrix() @ ctrl.grasps.grasps[g]
    assert _close(_tcp_at(traj, cmd.close_at), grasp, 0.003, 1.0)
    # and not before: 0.3 s earlier the hand is still backing off along the approach
    early = obj(cmd.close_at - 0.3).matrix() @ ctrl.grasps.grasps[g]
    assert np.linalg.norm(_tcp_at(traj, cmd.close_at - 0.3)[:3, 3] - early[:3, 3]) > 0.01


def test_final_approach_follows_the_object_while_the_hand_closes_then_lifts(approach):
    ctrl, obj, log, k = approach
    _, cmd, _ = log[k]
    cfg, g, traj = ctrl.cfg, ctrl.current, cmd.trajectory
    closing = UR5.closing_time_s(float(ctrl.grasps.width_m[g]))
    assert closing == pytest.approx(ctrl.closing_time_s(g))
    follow = max(cfg.close_follow_s, closing)
    for tk in np.linspace(cmd.close_at, cmd.close_at + follow, 9):
        grasp = obj(tk).matrix() @ ctrl.grasps.grasps[g]
        assert _close(_tcp_at(traj, tk), grasp, 0.003, 1.0), tk
    # then straight up by lift_m over lift_s, and the attempt is over hold_s later
    lifted_from = obj(cmd.close_at + follow).matrix() @ ctrl.grasps.grasps[g]
    end = _tcp_at(traj, traj.end_time)
    np.testing.assert_allclose(end[:3, 3], lifted_from[:3, 3] + [0, 0, cfg.lift_m], atol=0.002)
    assert traj.end_time == pytest.approx(cmd.close_at + follow + cfg.lift_s, abs=traj.dt)
    assert cmd.done_at == pytest.approx(traj.end_time + cfg.hold_s)


@pytest.fixture(scope="module")
def joint_linear():
    """The original's final approach, toward the cube moving at 3 cm/s."""
    ctrl = _fake_controller(
        grasp_set(UR5, [top_grasp()], width_m=0.05),
        predictor="cv",
        config=ControllerConfig(final_approach="joint-linear"),
    )
    obj = _moving(CUBE_AT, CUBE_VELOCITY)
    log = _drive(ctrl, obj, t_end=8.0)
    approaching = [k for k, (_, cmd, _) in enumerate(log) if cmd.status is Status.APPROACHING]
    assert len(approaching) == 1, [cmd.status for _, cmd, _ in log]
    return ctrl, obj, log[approaching[0]]


def test_joint_linear_approach_is_uncharged_and_reaches_the_grasp_one_second_on(joint_linear):
    ctrl, obj, (t, cmd, before) = joint_linear
    traj, g = cmd.trajectory, ctrl.current
    # uncharged, as the original ran it: it starts at once, where the arm is
    assert cmd.compute_s == 0.0 and traj.t0 == pytest.approx(t)
    np.testing.assert_allclose(traj.positions[0], before.sample(t)[0], atol=1e-9)
    assert cmd.close_at == pytest.approx(t + 1.0)
    # at the grasp of the pose predicted 1 s ahead (exact for a linear motion) then, and
    # at the grasp of the pose 0.2 s later (the hand's 0.33 s closing binds here)
    closing = max(controller_module.JOINT_LINEAR_CLOSE_S, ctrl.closing_time_s(g))
    for tk in (cmd.close_at, cmd.close_at + closing):
        assert _close(_tcp_at(traj, tk), obj(tk).matrix() @ ctrl.grasps.grasps[g], 1e-3, 0.5)
    assert cmd.done_at == pytest.approx(traj.end_time + ctrl.cfg.hold_s)


def test_joint_linear_approach_is_linear_in_joint_space(joint_linear):
    """Between the pre-grasp waypoint and the grasp the joints move on a straight line at
    constant speed (the original's 240 interpolated steps)."""
    ctrl, obj, (t, cmd, _) = joint_linear
    traj = cmd.trajectory
    t_grasp = cmd.close_at
    t_pre = t_grasp - 0.5  # the pre-grasp waypoint is reached within the first half
    q_a, q_b = traj.sample(t_pre)[0], traj.sample(t_grasp)[0]
    for f in (0.25, 0.5, 0.75):
        q = traj.sample(t_pre + f * (t_grasp - t_pre))[0]
        np.testing.assert_allclose(q, q_a + f * (q_b - q_a), atol=1e-6)
    speeds = np.array([traj.sample(tk)[1] for tk in np.linspace(t_pre, t_grasp, 7)[1:-1]])
    assert np.abs(speeds - speeds[0]).max() < 1e-9


@pytest.mark.parametrize(("rank_charge", "charged"), [("scored", False), ("every", True)])
def test_rank_charge_every_charges_the_random_draw_too(rank_charge, charged):
    """An uncharged ranker (the random baseline's kind) costs 0.135 s under "every"."""
    ctrl = _fake_controller(
        grasp_set(UR5, [top_grasp(FAR)]),
        ranker=FixedRanker([0]),
        config=ControllerConfig(rank_charge=rank_charge),
    )
    assert not ctrl.ranker.charged
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is Status.NO_REACHABLE_GRASP
    expected = CLOCK.budget("ik", 2) + (CLOCK.budget("rank") if charged else 0.0)
    assert cmd.compute_s == pytest.approx(expected)


def _pick_costs(grasps, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp: the joint distance from ``q`` to its nearest pre-grasp IK, and that plus
    the distance from ``q`` to the grasp IK nearest that pre-grasp IK (the cube at rest)."""
    pre_cost, both_cost = [], []
    for g in range(len(grasps)):
        obj = Pose(CUBE_AT).matrix()
        (pre,) = solve_ik(UR5, (obj @ grasps.pregrasps[g])[None], seeds=q[None])
        (grs,) = solve_ik(UR5, (obj @ grasps.grasps[g])[None], seeds=q[None])
        pre = nearest_equivalent(UR5, pre, q)
        q_pre = pre[np.argmin(joint_distance(pre, q))]
        grs = nearest_equivalent(UR5, grs, q_pre)
        q_g = grs[np.argmin(joint_distance(grs, q_pre))]
        pre_cost.append(joint_distance(q_pre, q))
        both_cost.append(joint_distance(q_pre, q) + joint_distance(q_g, q))
    return np.array(pre_cost), np.array(both_cost)


def test_pick_cost_both_adds_the_distance_to_the_grasp_ik():
    """Grasp 0: the top grasp's pre-grasp, its grasp 15 cm off along -y; grasp 1: the top
    grasp moved 4 cm along y. The arm at home is nearer grasp 1's pre-grasp, but nearer
    grasp 0 counting both configurations: each cost chooses its own argmin."""
    top = grasp_set(UR5, [top_grasp()])
    move = lambda dy: make_transform(np.eye(3), np.array([0.0, dy, 0.0]))  # noqa: E731
    grasps = GraspSet(
        "cube",
        "ur5",
        np.array([move(-0.15) @ top.grasps[0], move(0.04) @ top.grasps[0]]),
        np.array([top.pregrasps[0], move(0.04) @ top.pregrasps[0]]),
        np.ones(2),
        np.full(2, 0.05),
    )
    pre_cost, both_cost = _pick_costs(grasps, UR5.home)
    assert np.argmin(pre_cost) != np.argmin(both_cost)  # the case tells the costs apart
    for mode, cost in (("pregrasp", pre_cost), ("both", both_cost)):
        ctrl = _fake_controller(grasps, config=ControllerConfig(pick_cost=mode))
        ctrl.observe(0.0, Pose(CUBE_AT))
        assert ctrl.cycle(_at_home(0.0)).status is Status.TRACKING
        assert ctrl.current == int(np.argmin(cost)), mode


def test_a_grasp_near_the_floor_is_skipped_for_one_the_final_approach_accepts():
    """Two grasps: one whose TCP is 2 mm under a floor (which the final approach would
    refuse every cycle) and one 2 cm higher. PICKGRASP takes the higher one, and the
    controller goes on to grasp."""
    low, high = top_grasp(), top_grasp((0.0, 0.0, 0.02))
    floor = CUBE_AT[2] + 0.002
    ctrl = _fake_controller(grasp_set(UR5, [low, high]), FakeChecker(UR5, floor_z=floor))
    log = _drive(ctrl, lambda t: Pose(CUBE_AT), t_end=6.0)
    statuses = [cmd.status for _, cmd, _ in log]
    assert statuses[0] is Status.TRACKING and ctrl.current == 1
    assert Status.APPROACHING in statuses, statuses


# ---------------------------------------------------------------------- grasp choice
def _pregrasp_cost(grasps, g: int, obj: Pose, q: np.ndarray) -> float:
    """Joint distance from ``q`` to the nearest IK solution of grasp ``g``'s pre-grasp."""
    (sols,) = solve_ik(UR5, (obj.matrix() @ grasps.pregrasps[g])[None], seeds=q[None])
    return float(np.min(joint_distance(nearest_equivalent(UR5, sols, q), q)))


def test_grasp_switches_when_another_grasp_becomes_closest_in_joint_space():
    """Two top grasps 20 cm either side of the object's centre; the arm waits above
    (0.5, 0, 0.3). The object at y = -0.2 puts grasp 0 under the hand, at y = +0.2
    grasp 1."""
    grasps = grasp_set(UR5, [top_grasp((0.0, 0.2, 0.0)), top_grasp((0.0, -0.2, 0.0))])
    q = tcp_config(UR5, top_grasp((0.5, 0.0, 0.3)), UR5.home)
    arm = lambda t: ArmState(t, q, np.zeros(UR5.dof))  # noqa: E731
    ctrl = _fake_controller(grasps)
    picked = []
    for t, y in [(0.0, -0.2), (0.2, -0.2), (0.4, 0.2), (0.6, 0.2)]:
        obj = Pose((0.5, y, 0.1))
        ctrl.observe(t, obj)
        assert ctrl.cycle(arm(t)).status is Status.TRACKING
        costs = [_pregrasp_cost(grasps, g, obj, q) for g in range(2)]
        assert ctrl.current == int(np.argmin(costs)), costs
        picked.append((ctrl.current, ctrl.stats.num_grasp_switches))
    assert picked == [(0, 0), (0, 0), (1, 1), (1, 1)]


@pytest.mark.parametrize("mode", ["pregrasp", "both"])
def test_pick_takes_the_cheapest_grasp_whose_pre_grasp_is_free(mode):
    """Five top grasps 3 cm apart. Joint-space balls block every pre-grasp IK solution
    of the cheapest grasp; PICKGRASP takes the cheapest of the others (the last in the
    set's order), whichever cost it counts."""
    grasps = grasp_set(UR5, [top_grasp((0.0, dy, 0.0)) for dy in (0.0, 0.03, 0.06, -0.06, -0.03)])
    pre_cost, both_cost = _pick_costs(grasps, UR5.home)
    cost = pre_cost if mode == "pregrasp" else both_cost
    cheapest = int(np.argmin(cost))
    obj = Pose(CUBE_AT).matrix()
    (sols,) = solve_ik(UR5, (obj @ grasps.pregrasps[cheapest])[None], seeds=UR5.home[None])
    sols = nearest_equivalent(UR5, sols, UR5.home)
    scene = FakeChecker(UR5, balls=tuple((q, 1e-3) for q in sols))
    others = [g for g in range(len(grasps)) if g != cheapest]
    expected = others[int(np.argmin(cost[others]))]
    assert expected != others[0]  # the order of the set does not decide
    ctrl = _fake_controller(grasps, scene, config=ControllerConfig(pick_cost=mode))
    ctrl.observe(0.0, Pose(CUBE_AT))
    assert ctrl.cycle(_at_home(0.0)).status is Status.TRACKING
    assert ctrl.current == expected
    unblocked = _fake_controller(grasps, config=ControllerConfig(pick_cost=mode))
    unblocked.observe(0.0, Pose(CUBE_AT))
    unblocked.cycle(_at_home(0.0))
    assert unblocked.current == cheapest


@pytest.fixture
def ik_calls(monkeypatch):
    """Every ``solve_ik`` call of the controller, as its keyword arguments."""
    calls = []
    real = controller_module.solve_ik

    def recording(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(controller_module, "solve_ik", recording)
    return calls


def test_a_failed_ik_target_gets_random_seeds_again_after_the_retry_time(ik_calls):
    # grasp 0 reachable, grasp 1 3 m away: targets are [pre 0, pre 1, grasp 0, grasp 1]
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp(), top_grasp(FAR)]))
    ctrl.observe(0.0, Pose(CUBE_AT))
    assert IK_RETRY_S == 1.0
    allowed, failed_at = [], []
    times = [0.0, 0.5, 0.9, 1.0, 1.5, 1.9, 2.0]
    for t in times:
        ik_calls.clear()
        assert ctrl.cycle(_at_home(t)).status is Status.TRACKING
        (call,) = ik_calls
        assert call["random_if_unsolved"] is True
        allowed.append(call["random_allowed"].tolist())
        failed_at.append(dict(ctrl._ik_failed_at))
    retried = [True, False, False, True, False, False, True]
    assert allowed == [[True, r, True, r] for r in retried]
    last = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0]
    assert failed_at == [{(1, False): f, (1, True): f} for f in last]
    # once the object has moved so that grasp 1 is solved, its failure is forgotten
    # (closed-form IK solves without random seeds) and grasp 0's is recorded
    ctrl.observe(2.2, Pose((CUBE_AT[0] - FAR[0], CUBE_AT[1], CUBE_AT[2])))
    assert ctrl.cycle(_at_home(2.4)).status is Status.TRACKING
    assert ik_calls[-1]["random_allowed"].tolist() == [True, False, True, False]
    assert ctrl._ik_failed_at == {(0, False): 2.4, (0, True): 2.4}
    assert ctrl.current == 1


@pytest.mark.parametrize("more_grasps", [0, 1, 2])
def test_more_grasps_tries_further_batches_down_the_ranking(more_grasps):
    """The ranking's first 10 grasps are out of reach, the 11th is reachable."""
    grasps = grasp_set(UR5, [top_grasp(FAR)] * FILTER_SIZE + [top_grasp()])
    ranker = FixedRanker(np.arange(FILTER_SIZE + 1))
    ctrl = _fake_controller(grasps, ranker=ranker, config=ControllerConfig(more_grasps=more_grasps))
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert [size for _, _, size in ranker.calls] == [FILTER_SIZE * (more_grasps + 1)]
    if more_grasps:
        assert cmd.status is Status.TRACKING and ctrl.current == FILTER_SIZE
        # the first batch's 20 IK targets, then the second's 2
        assert ctrl.stats.num_ik_calls == 2 * FILTER_SIZE + 2
    else:
        assert cmd.status is Status.NO_REACHABLE_GRASP and ctrl.current is None
        assert ctrl.stats.num_ik_calls == 2 * FILTER_SIZE


def test_a_capped_search_goes_on_down_the_ranking_in_the_next_cycle():
    """Three batches out of reach, the fourth reachable; one further batch per cycle:
    each cycle tries the first batch and the next further one, and the third cycle finds
    the grasp at rank 31."""
    far = [top_grasp(FAR)] * (3 * FILTER_SIZE)
    grasps = grasp_set(UR5, far + [top_grasp()])
    ranker = FixedRanker(np.arange(3 * FILTER_SIZE + 1))
    cfg = ControllerConfig(more_grasps=3, more_grasps_per_cycle=1)
    ctrl = _fake_controller(grasps, ranker=ranker, config=cfg)
    ctrl.observe(0.0, Pose(CUBE_AT))
    calls, statuses = [], []
    for t in (0.0, 0.5, 1.0):
        before = ctrl.stats.num_ik_calls
        statuses.append(ctrl.cycle(_at_home(t)).status)
        calls.append(ctrl.stats.num_ik_calls - before)
    nr = Status.NO_REACHABLE_GRASP
    assert statuses == [nr, nr, Status.TRACKING] and ctrl.current == 3 * FILTER_SIZE
    # two batches of 20 IK targets a cycle; the last cycle's second batch stops at 2
    assert calls[:2] == [4 * FILTER_SIZE] * 2 and calls[2] == 2 * FILTER_SIZE + 2


def test_waypoints_execution_plays_the_planned_path_as_the_original():
    """Under ``execution`` waypoints a tracking motion is the planned path's OMPL states,
    timed by MoveIt's parameterisation and played one target per step; a robot without
    the original's planner is refused."""
    from dataclasses import replace as replace_spec

    from dyngrasp.planning.waypoint_execution import iptp_durations, ompl_states, stepped

    cfg = ControllerConfig(execution="waypoints")
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), config=cfg)
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is Status.TRACKING
    path = ctrl.previous_path
    states = ompl_states(path, UR5.original.plan_segment_rad)
    played = stepped(
        cmd.trajectory.t0, states, iptp_durations(states, UR5.max_velocity, UR5.max_acceleration)
    )
    np.testing.assert_allclose(cmd.trajectory.positions, played.positions)
    np.testing.assert_allclose(cmd.trajectory.goal, path[-1])
    bare = replace_spec(UR5, original=None)
    other = _fake_controller(grasp_set(bare, [top_grasp()]), robot=bare, config=cfg)
    other.observe(0.0, Pose(CUBE_AT))
    with pytest.raises(DyngraspError, match="execution waypoints needs"):
        other.cycle(_at_home(0.0))


def test_waypoints_execution_plays_chomp_states_when_asked():
    """With ``waypoint_planner`` chomp the tracking motion is the planned path's CHOMP
    states instead, played the same way."""
    from dyngrasp.planning.waypoint_execution import chomp_states, iptp_durations, stepped

    cfg = ControllerConfig(execution="waypoints", waypoint_planner="chomp")
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp()]), config=cfg)
    ctrl.observe(0.0, Pose(CUBE_AT))
    cmd = ctrl.cycle(_at_home(0.0))
    assert cmd.status is Status.TRACKING
    states = chomp_states(ctrl.previous_path)
    played = stepped(
        cmd.trajectory.t0, states, iptp_durations(states, UR5.max_velocity, UR5.max_acceleration)
    )
    np.testing.assert_allclose(cmd.trajectory.positions, played.positions)


@pytest.mark.parametrize("planner", ["ompl", "chomp"])
def test_waypoints_of_the_original_planner_are_the_robots_own(planner):
    """With ``waypoint_planner`` original the states played are those of the planner the
    robot's original ran (its ``original.planner``), the same as naming it."""
    from dataclasses import replace as replace_spec

    robot = replace_spec(UR5, original=replace_spec(UR5.original, planner=planner))
    played = []
    for name in ("original", planner):
        cfg = ControllerConfig(execution="waypoints", waypoint_planner=name)
        ctrl = _fake_controller(grasp_set(robot, [top_grasp()]), robot=robot, config=cfg)
        ctrl.observe(0.0, Pose(CUBE_AT))
        cmd = ctrl.cycle(_at_home(0.0))
        assert cmd.status is Status.TRACKING
        played.append(cmd.trajectory.positions)
    np.testing.assert_array_equal(played[0], played[1])


# ---------------------------------------------------------------------- no physics engine
def test_the_controller_runs_without_pybullet():
    """In a fresh interpreter, importing the controller and running cycles over the fake
    checker leaves PyBullet unimported."""
    code = f"""
import json, sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
import dyngrasp.pipeline.controller as c
imported = "pybullet" in sys.modules
import numpy as np
from controller_fakes import FakeChecker, grasp_set, top_grasp
from dyngrasp.geometry import Pose
from dyngrasp.prediction import make_predictor
from dyngrasp.robots import get_robot
robot = get_robot("ur5")
ctrl = c.DynamicGraspController(
    robot, grasp_set(robot, [top_grasp()]), make_predictor("none"), FakeChecker(robot),
    "cube", -0.025,
)
ctrl.observe(0.0, Pose((0.5, -0.25, 0.1)))
status = ctrl.cycle(c.ArmState(0.0, robot.home, np.zeros(6))).status.value
print(json.dumps([imported, status, "pybullet" in sys.modules]))
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [False, "tracking", False]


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


@pytest.mark.parametrize(
    ("hand_off_m", "now", "kept"),
    [(0.0, 1.0, True), (0.05, 1.0, True), (0.2, 1.0, False), (0.0, 2.5, False)],
)
def test_an_intercept_aim_is_kept_while_the_hand_waits_near_its_pregrasp(hand_off_m, now, kept):
    """The aimed time stays while it is ahead and the hand within ``near_m`` of the
    pre-grasp, so that the object moves into the hand; otherwise it is the latest
    arrival plus the lead."""
    ctrl = _fake_controller(
        grasp_set(UR5, [top_grasp()]), config=ControllerConfig(horizon="intercept")
    )
    hand = fk(UR5, UR5.home)
    pre = hand.copy()
    pre[0, 3] += hand_off_m
    ctrl.planned_pregrasp = pre
    ctrl.arrival_s, ctrl.aim_s = 1.8, 2.0
    aim = ctrl._intercept_s(ArmState(now, UR5.home.copy(), np.zeros(UR5.dof)))
    want = 2.0 if kept else max(now, 1.8) + ctrl.cfg.intercept_lead_s
    assert aim == pytest.approx(want) and ctrl.aim_s == aim


def test_cycle_parts_cover_the_cycle_and_only_the_parts_that_ran(approach):
    """Each computing cycle records every part of ``CYCLE_PARTS``; they sum to no more
    than the cycle; a tracking cycle spends nothing on the final approach, and the
    approaching cycle nothing on the search, the retiming or the trajectory check."""
    ctrl, _, log, k = approach
    stats = ctrl.stats
    assert len(stats.cycle_parts_ms) == len(stats.cycle_ms) == stats.num_cycles
    for parts, total in zip(stats.cycle_parts_ms, stats.cycle_ms, strict=True):
        assert tuple(parts) == controller_module.CYCLE_PARTS
        assert all(v >= 0.0 for v in parts.values())
        assert sum(parts.values()) <= total + 1e-6
    *tracking, approaching = stats.cycle_parts_ms
    assert all(p["approach"] == 0.0 and p["plan"] > 0.0 for p in tracking)
    assert approaching["approach"] > 0.0
    assert approaching["plan"] == approaching["retime"] == approaching["check"] == 0.0


def test_a_cycle_without_a_reachable_grasp_plans_nothing():
    ctrl = _fake_controller(grasp_set(UR5, [top_grasp(FAR)]))
    ctrl.observe(0.0, Pose(CUBE_AT))
    assert ctrl.cycle(_at_home(0.0)).status is Status.NO_REACHABLE_GRASP
    (parts,) = ctrl.stats.cycle_parts_ms
    assert parts["ik"] > 0.0
    assert parts["plan"] == parts["retime"] == parts["check"] == parts["approach"] == 0.0


def test_the_numerical_ik_is_compiled_before_the_first_observation():
    """A fresh process: building a Mico controller compiles (or loads) the IK kernels
    (many targets, and a path) for the argument types its cycles pass, so no cycle pays
    for a compilation (a read-only seed array once made the first PICKGRASP compile
    another signature, 0.7 s)."""
    code = (
        "from controller_fakes import FakeChecker, grasp_set, top_grasp\n"
        "from dyngrasp.robots import ik_compiled, get_robot\n"
        "from dyngrasp.prediction import make_predictor\n"
        "from dyngrasp.pipeline.controller import DynamicGraspController\n"
        "kernels = (ik_compiled.solve_batch, ik_compiled.solve_path)\n"
        "before = min(len(k.signatures) for k in kernels)\n"
        "mico = get_robot('mico')\n"
        "DynamicGraspController(mico, grasp_set(mico, [top_grasp()]), make_predictor('none'),"
        " FakeChecker(mico), 'cube', -0.025)\n"
        "built = [len(k.signatures) for k in kernels]\n"
        "import numpy as np\n"
        "from dyngrasp.robots import fk, solve_ik\n"
        "rng = np.random.default_rng(0)\n"
        "targets = fk(mico, rng.uniform(mico.lower, mico.upper, size=(20, 6)))\n"
        "warm = np.full((20, 6), np.nan)\n"
        "warm[:5] = mico.home\n"
        "solve_ik(mico, targets, seeds=mico.home[None], rng=rng, random_if_unsolved=True,"
        " target_seeds=warm)\n"
        "after = [len(k.signatures) for k in kernels]\n"
        "print(before, min(built), int(after == built))\n"
    )
    tests = Path(__file__).parent
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tests, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out[0] == "0" and int(out[1]) >= 1
    assert out[2] == "1", "a PICKGRASP-like call compiled another kernel signature"


def test_prediction_sources_count_who_answered_each_tracking_cycle():
    """Each tracking cycle counts the predictor that answered it. The LSTM is ready when
    its network answers (the third observation), so every cycle is the network's; the
    Kalman filter's first cycle comes one observation earlier."""
    cycles = {}
    for name in ("lstm", "kf"):
        ctrl = _fake_controller(grasp_set(UR5, [top_grasp(FAR)]), predictor=name)
        obj = _moving(CUBE_AT, (0.0, 0.02, 0.0))
        _drive(ctrl, obj, t_end=8.0)
        sources = ctrl.stats.prediction_sources
        assert set(sources) == {name}
        assert sources[name] == ctrl.stats.num_cycles >= 5  # every cycle tracks here
        cycles[name] = ctrl.stats.num_cycles
    assert cycles["kf"] == cycles["lstm"] + 1


# ---------------------------------------------------------------------- the guard
#: The arm resting with its hand over the conveyor, approaching along +y (a side grasp).
REST_TCP = make_transform(side_grasp()[:3, :3], np.array([0.5, -0.2, 0.2]))


def _resting_controller(scene, config: ControllerConfig, clock: ComputeClock | None = None):
    """A controller whose arm rests at ``REST_TCP`` and whose only grasp is out of reach."""
    from dyngrasp.planning.trajectory import JointTrajectory

    ctrl = _fake_controller(
        grasp_set(UR5, [top_grasp(FAR)]), scene, predictor="cv", config=config, clock=clock
    )
    q = tcp_config(UR5, REST_TCP, UR5.home)
    ctrl.trajectory = JointTrajectory.hold(q)
    return ctrl, q


@pytest.mark.parametrize("guard_s", [0.0, 1.0])
def test_the_guard_retreats_the_resting_arm_from_the_target_s_way(guard_s):
    """No grasp is reachable, and the object runs at 15 cm/s into the palm of the resting
    arm: without the guard the arm stays (no trajectory); with it the cycle retreats the
    hand, and neither the retreat nor the rest after it meets the object, where staying
    would have."""
    palm = REST_TCP[:3, 3] - 0.05 * REST_TCP[:3, 2]
    obj = _moving(palm + np.array([0.2, 0.0, 0.0]), (-0.15, 0.0, 0.0))
    scene = FakeChecker(UR5, target_radius=0.04, palm_m=0.05)
    ctrl, q_rest = _resting_controller(scene, ControllerConfig(guard_s=guard_s))
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    cmd = ctrl.cycle(ArmState(0.0, q_rest, np.zeros(UR5.dof)))
    if guard_s == 0.0:
        assert cmd.status is Status.NO_REACHABLE_GRASP and cmd.trajectory is None
        return
    assert cmd.status is Status.RETREATING and not cmd.status.found_grasp
    traj = cmd.trajectory
    assert traj is ctrl.trajectory and traj.t0 >= cmd.compute_s - 1e-9
    times = np.arange(traj.t0, traj.end_time + guard_s, 0.02)
    for t in times:
        scene.set_target("cube", obj(t))
        assert scene.free(traj.sample(t)[0])[0], t
    stayed = []
    for t in times:
        scene.set_target("cube", obj(t))
        stayed.append(scene.free(q_rest)[0])
    assert not all(stayed)
    assert ctrl.stats.statuses == {"retreating": 1}


def test_the_measured_clock_ends_the_guard_s_search_at_its_plan_cap():
    """On the measured clock the retreat search stops at ``measured_plan_s`` of wall time
    as a plan does: with no time left it finds no retreat and the arm stays, where the
    budget clock's search (the test above) retreats."""
    palm = REST_TCP[:3, 3] - 0.05 * REST_TCP[:3, 2]
    obj = _moving(palm + np.array([0.2, 0.0, 0.0]), (-0.15, 0.0, 0.0))
    scene = FakeChecker(UR5, target_radius=0.04, palm_m=0.05)
    config = ControllerConfig(guard_s=1.0, measured_plan_s=0.0)
    ctrl, q_rest = _resting_controller(scene, config, ComputeClock("measured"))
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    cmd = ctrl.cycle(ArmState(0.0, q_rest, np.zeros(UR5.dof)))
    assert cmd.status is Status.NO_REACHABLE_GRASP and cmd.trajectory is None
    np.testing.assert_array_equal(ctrl.trajectory.goal, q_rest)


def test_the_guard_leaves_a_clear_rest_alone():
    """The object passes 30 cm above the resting hand: the guard checks and keeps it."""
    palm = REST_TCP[:3, 3] - 0.05 * REST_TCP[:3, 2]
    obj = _moving(palm + np.array([0.2, 0.0, 0.3]), (-0.15, 0.0, 0.0))
    scene = FakeChecker(UR5, target_radius=0.04, palm_m=0.05)
    ctrl, q_rest = _resting_controller(scene, ControllerConfig(guard_s=1.0))
    ctrl.observe(-0.2, obj(-0.2))
    ctrl.observe(0.0, obj(0.0))
    cmd = ctrl.cycle(ArmState(0.0, q_rest, np.zeros(UR5.dof)))
    assert cmd.status is Status.NO_REACHABLE_GRASP and cmd.trajectory is None
