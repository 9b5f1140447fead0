import numpy as np
import pytest

from dyngrasp.errors import DyngraspError
from dyngrasp.pipeline.clock import ComputeClock
from dyngrasp.planning.ruckig_goal import ruckig_to_goal
from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory

VMAX = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
AMAX = np.full(6, 8.0)


def test_retimed_motion_starts_at_the_current_state_and_respects_limits():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q0 = rng.uniform(-2, 2, 6)
        v0 = rng.uniform(-1, 1, 6)
        goal = rng.uniform(-2, 2, 6)
        traj = ruckig_to_goal(3.0, q0, v0, goal, VMAX, AMAX)
        assert traj is not None
        q, v = traj.sample(3.0)
        np.testing.assert_allclose(q, q0, atol=1e-9)
        np.testing.assert_allclose(v, v0, atol=1e-9)
        np.testing.assert_allclose(traj.goal, goal, atol=1e-6)
        assert np.all(np.abs(traj.velocities) <= VMAX + 1e-6)
        acc = np.diff(traj.velocities, axis=0) / EXECUTION_DT
        assert np.all(np.abs(acc) <= AMAX * 1.01)
        # positions are the integral of velocities
        np.testing.assert_allclose(
            np.diff(traj.positions, axis=0),
            0.5 * (traj.velocities[1:] + traj.velocities[:-1]) * EXECUTION_DT,
            atol=2e-4,
        )


def test_trajectory_holds_its_ends():
    traj = JointTrajectory.from_waypoints(
        1.0, np.array([0.0, 0.5, 1.0]), np.array([[0.0], [1.0], [2.0]])
    )
    assert traj.sample(0.0)[0][0] == pytest.approx(0.0)
    q, v = traj.sample(10.0)
    assert q[0] == pytest.approx(2.0) and v[0] == 0.0
    assert traj.sample(1.5)[0][0] == pytest.approx(1.0, abs=1e-6)


def test_budget_clock_charges_the_papers_costs_and_measured_charges_wall_time():
    """The paper's budget: 0.135 s per grasp ranking, 0.01 s per IK call, 0.14 s per motion
    plan, whatever the calls really took; the measured clock charges wall time x scale."""
    c = ComputeClock("budget")
    c.start_cycle()
    assert c.charge("rank", 0.001) == pytest.approx(0.135)
    assert c.charge("ik", 0.001, count=10) == pytest.approx(0.1)
    assert c.charge("plan", 0.5) == pytest.approx(0.14)
    assert c.charged_s == pytest.approx(0.135 + 10 * 0.01 + 0.14)
    assert c.wall_s == {"rank": [0.001], "ik": [0.001], "plan": [0.5]}
    c.start_cycle()
    assert c.charged_s == 0.0
    c.charge("ik", 0.2, count=3)
    assert c.charged_s == pytest.approx(0.03)
    m = ComputeClock("measured", scale=2.0)
    m.start_cycle()
    assert m.charge("plan", 0.01) == pytest.approx(0.02)
    m.charge("ik", 0.003, count=10)
    assert m.charged_s == pytest.approx(0.02 + 0.006)
    with pytest.raises(DyngraspError, match="unknown clock"):
        ComputeClock("wall")
    with pytest.raises(DyngraspError, match="clock scale must be > 0"):
        ComputeClock("measured", scale=0)
