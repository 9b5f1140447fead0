"""The controller on its own: observations in, commands out, no physics simulator."""

import numpy as np
import pytest

from dyngrasp.geometry import Pose
from dyngrasp.grasps.database import load_grasp_database
from dyngrasp.motions import sample_tasks
from dyngrasp.pipeline.controller import ArmState, ControllerConfig, DynamicGraspController
from dyngrasp.pipeline.methods import get_method
from dyngrasp.planning.scene import scene_for_task
from dyngrasp.prediction import make_predictor
from dyngrasp.robots import get_robot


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


def _drive(ctrl, robot, cycles: int):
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
        goals = _drive(ctrl, robot, 6)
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
