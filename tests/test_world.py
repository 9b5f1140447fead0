from dataclasses import replace

import numpy as np
import pytest

from dyngrasp.bullet import pybullet as p
from dyngrasp.motions import sample_tasks, scenario_names
from dyngrasp.robots import fk, get_robot
from dyngrasp.sim import judge
from dyngrasp.sim.world import TIME_STEP, World


@pytest.fixture(scope="module")
def ur5():
    return get_robot("ur5")


@pytest.mark.parametrize("scenario", scenario_names())
def test_every_scenario_builds_and_the_pad_follows_its_path(ur5, scenario):
    task = sample_tasks("ur5", scenario, ["cube"], 1, 4)[0]
    with World(task, ur5, object_kind="primitive") as w:
        assert len(w.obstacles) == (3 if scenario == "obstacles" else 0)
        assert (w.slab is not None) == (scenario == "slab")
        w.step(240)
        pad = np.array(w.body_state(w.pad).pose.position)
        np.testing.assert_allclose(pad, w.motion.position(w.t), atol=0.003)
        # the target rides on the pad, upright
        obj = np.array(w.target_pose().position)
        assert np.linalg.norm(obj[:2] - pad[:2]) < 0.01
        assert w.tilt(w.target, w.target_start) < np.deg2rad(2)
        assert judge.monitor(w, target_in_hand=False) is None


def test_arm_tracks_its_commanded_motion(ur5):
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    with World(task, ur5, object_kind="primitive") as w:
        q0, _ = w.arm_state()
        goal = q0 + np.array([0.3, -0.2, 0.2, 0.1, 0.2, 0.3])
        for k in range(480):
            s = min(1.0, k / 240)
            w.command_arm(q0 + s * (goal - q0), (goal - q0) / 1.0 * (s < 1))
            w.step()
        q, qd = w.arm_state()
        np.testing.assert_allclose(q, goal, atol=0.01)
        assert w.t == pytest.approx(480 * TIME_STEP)


def test_object_resting_on_a_raised_pad_is_not_lifted(ur5):
    """The original judged lifting against the floor: a high pad counted as a lift."""
    task = sample_tasks("ur5", "zmotion", ["cube"], 1, 0)[0]
    task = replace(task, z_start_m=0.3, z_end_m=0.3)
    with World(task, ur5, object_kind="primitive") as w:
        w.step(120)
        assert w.lowest_point_z(w.target) > 0.3
        assert not judge.lifted(w)
        assert not judge.judge_hold(w, was_lifted=False).success


def test_knocked_over_target_and_exploded_scene_are_detected(ur5):
    task = sample_tasks("ur5", "obstacles", ["cube"], 1, 0)[0]
    with World(task, ur5, object_kind="primitive") as w:
        ob = w.obstacles[0]
        pos = w.obstacle_start[0].position
        p.resetBasePositionAndOrientation(
            ob, [pos[0], pos[1], 0.05], [0.7071, 0, 0, 0.7071], physicsClientId=w.client
        )
        assert judge.monitor(w, target_in_hand=False) == "knocked_over"
    with World(task, ur5, object_kind="primitive") as w:
        p.resetBasePositionAndOrientation(
            w.target, [10.0, 0, 0.1], [0, 0, 0, 1], physicsClientId=w.client
        )
        assert judge.monitor(w, target_in_hand=False) == "physics_error"


def test_gripper_opens_to_its_stroke_and_closes(ur5):
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    with World(task, ur5, object_kind="primitive") as w:
        q, _ = w.gripper_state()
        np.testing.assert_allclose(q, ur5.gripper_open, atol=1e-6)
        w.command_gripper(close=True)
        w.step(480)
        q, _ = w.gripper_state()
        np.testing.assert_allclose(q, ur5.gripper_closed, atol=2e-3)
        # The TCP is the robot's FK of the simulated arm (base at the world origin).
        arm, _ = w.arm_state()
        np.testing.assert_allclose(w.tcp_pose().matrix(), fk(ur5, arm), atol=1e-6)


@pytest.mark.parametrize("iterations", [30, 150])
def test_the_solver_runs_at_most_the_iterations_asked(ur5, iterations):
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    with World(task, ur5, object_kind="primitive", solver_iterations=iterations) as w:
        params = p.getPhysicsEngineParameters(physicsClientId=w.client)
        assert params["numSolverIterations"] == iterations


def test_a_world_without_visual_shapes_moves_exactly_as_one_with_them(ur5):
    """Visual shapes are loaded only for a window, a video or an observer; PyBullet
    simulates the collision shapes, so the same commands give the same states, bit for
    bit; without them PyBullet shows the collision mesh in their place."""
    task = sample_tasks("ur5", "obstacles", ["mustard_bottle"], 1, 0)[0]
    states = {}
    for visuals in (True, False):
        with World(task, ur5, object_kind="mesh", visuals=visuals) as w:
            q0, _ = w.arm_state()
            for k in range(240):
                w.command_arm(q0 + 0.002 * k, np.full(ur5.dof, 0.48))
                w.step()
            (shape,) = p.getVisualShapeData(w.target, physicsClientId=w.client)
            assert (b"vhacd" in shape[4]) != visuals
            bodies = [w.target, w.pad, *w.obstacles]
            states[visuals] = (w.arm_state(), [w.body_state(b) for b in bodies])
    (arm_a, bodies_a), (arm_b, bodies_b) = states[True], states[False]
    for a, b in zip(arm_a, arm_b, strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(bodies_a, bodies_b, strict=True):
        assert a.pose == b.pose
        np.testing.assert_array_equal(a.linear_velocity, b.linear_velocity)
