import numpy as np
import pytest

from dyngrasp.planning.path_retime import (
    BLEND_DEVIATION_RAD,
    BlendedPath,
    _polyline_distance,
    retime_path,
)
from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory
from dyngrasp.robots import get_robot

ROBOTS = [get_robot("ur5"), get_robot("mico")]


def _random_case(robot, rng, moving: bool):
    k = int(rng.integers(2, 6))
    q0 = robot.home + rng.normal(0, 0.3, robot.dof)
    path = np.vstack([q0, q0 + np.cumsum(rng.normal(0, 0.7, (k - 1, robot.dof)), axis=0)])
    v0 = rng.uniform(-1, 1, robot.dof) * robot.max_velocity if moving else np.zeros(robot.dof)
    return path, v0


def _check_limits_and_ends(traj, path, v0, robot, t0):
    assert traj.t0 == t0 and traj.dt == pytest.approx(EXECUTION_DT)
    np.testing.assert_allclose(traj.positions[0], path[0], atol=1e-12)
    np.testing.assert_allclose(traj.velocities[0], v0, atol=1e-12)
    np.testing.assert_allclose(traj.positions[-1], path[-1], atol=1e-9)
    np.testing.assert_array_equal(traj.velocities[-1], 0.0)
    vel = np.abs(traj.velocities) / robot.max_velocity
    acc = np.abs(np.diff(traj.velocities, axis=0)) / EXECUTION_DT / robot.max_acceleration
    assert vel.max() <= 1.0 + 1e-6
    assert acc.max() <= 1.0 + 1e-6
    # positions are the integral of the velocities (trapezoidal rule, 240 Hz)
    step = np.diff(traj.positions, axis=0)
    mid = 0.5 * (traj.velocities[1:] + traj.velocities[:-1]) * EXECUTION_DT
    assert np.max(np.abs(step - mid)) < 2e-3


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_retimed_from_rest_follows_the_path_within_limits(robot):
    rng = np.random.default_rng(0)
    for _ in range(25):
        path, v0 = _random_case(robot, rng, moving=False)
        traj = retime_path(2.0, path, v0, robot)
        _check_limits_and_ends(traj, path, v0, robot, 2.0)
        # the corner blends keep every sample within their deviation of the polyline
        dist = _polyline_distance(traj.positions, path)
        assert dist.max() <= BLEND_DEVIATION_RAD + 1e-6


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_retimed_from_a_moving_arm_keeps_its_velocity(robot):
    rng = np.random.default_rng(1)
    for _ in range(25):
        path, v0 = _random_case(robot, rng, moving=True)
        traj = retime_path(0.5, path, v0, robot)
        _check_limits_and_ends(traj, path, v0, robot, 0.5)
        q, v = traj.sample(0.5)
        np.testing.assert_allclose(q, path[0], atol=1e-12)
        np.testing.assert_allclose(v, v0, atol=1e-12)


def test_tangent_start_velocity_needs_no_blend():
    robot = ROBOTS[0]
    path = np.stack([robot.home, robot.home + np.array([1.0, -0.5, 0.5, 0.0, 0.3, 0.2])])
    d = (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    v0 = 0.5 * d
    traj = retime_path(0.0, path, v0, robot)
    _check_limits_and_ends(traj, path, v0, robot, 0.0)
    # it stays exactly on the straight edge
    assert _polyline_distance(traj.positions, path).max() < 1e-9


def test_moving_faster_than_the_path_allows_still_respects_limits():
    robot = ROBOTS[0]
    path = np.stack([robot.home, robot.home + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])])
    v0 = np.array([3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    traj = retime_path(0.0, path, v0, robot)
    _check_limits_and_ends(traj, path, v0, robot, 0.0)


def test_straight_edge_is_time_optimal_bang_bang():
    """One joint over a long edge: accelerate, cruise at the limit, decelerate."""
    robot = ROBOTS[0]
    dist = 3.0
    path = np.stack([np.zeros(6), np.array([dist, 0, 0, 0, 0, 0])])
    traj = retime_path(0.0, path, np.zeros(6), robot)
    v, a = robot.max_velocity[0], robot.max_acceleration[0]
    optimum = dist / v + v / a
    assert optimum <= traj.duration <= optimum * 1.01 + 2 * EXECUTION_DT


def test_path_at_its_goal_holds_or_stops():
    robot = ROBOTS[0]
    path = np.stack([robot.home, robot.home])
    still = retime_path(1.0, path, np.zeros(6), robot)
    assert len(still.positions) == 1
    moving = retime_path(1.0, path, np.full(6, 0.5), robot)
    _check_limits_and_ends(moving, path, np.full(6, 0.5), robot, 1.0)


def test_reversal_stops_at_the_turning_waypoint():
    robot = ROBOTS[0]
    a = robot.home
    b = a + np.array([0.5, 0, 0, 0, 0, 0])
    geom = BlendedPath(np.stack([a, b, a]))
    assert len(geom.stops) == 1
    traj = retime_path(0.0, np.stack([a, b, a]), np.zeros(6), robot)
    _check_limits_and_ends(traj, np.stack([a, b, a]), np.zeros(6), robot, 0.0)
    assert traj.positions[:, 0].max() == pytest.approx(b[0], abs=1e-4)


def test_a_path_too_short_for_a_profile_still_ends_at_its_goal_quickly():
    from dyngrasp.planning.path_retime import retime_path
    from dyngrasp.robots import get_robot

    robot = get_robot("ur5")
    start = robot.home.copy()
    goal = start + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 7e-4])
    traj = retime_path(2.0, np.stack([start, goal]), np.zeros(6), robot)
    np.testing.assert_allclose(traj.goal, goal, atol=1e-9)
    assert traj.duration < 0.5


def test_blends_are_checked_until_the_deadline_only(monkeypatch):
    """A blend from a sideways velocity onto the path is collision-checked; from the
    deadline on it is not, and the fastest blend is returned for the caller's check."""
    import time

    import dyngrasp.planning.path_retime as pr

    robot = ROBOTS[0]
    path = np.stack([robot.home, robot.home + np.array([0.8, 0, 0, 0, 0, 0])])
    v0 = np.array([0.0, 1.5, 0.0, 0.0, 0.0, 0.0])
    checked = []
    monkeypatch.setattr(pr, "_blend_free", lambda *a: checked.append(1) or len(checked) > 2)
    slow = retime_path(0.0, path, v0, robot, scene=object())
    assert len(checked) == 3
    checked.clear()
    fast = retime_path(0.0, path, v0, robot, scene=object(), deadline=time.perf_counter())
    assert checked == []
    np.testing.assert_allclose(fast.goal, path[-1])
    np.testing.assert_allclose(fast.velocities[0], v0, atol=1e-6)
    assert fast.duration <= slow.duration


def test_a_start_at_its_goal_within_rounding_holds_where_ruckig_fails():
    """A replan whose start is its goal to 1e-9 rad, at 1e-9 rad/s (a Mico trial on the
    measured clock): Ruckig raises on it; the arm holds the goal."""
    mico = get_robot("mico")
    q0 = np.array(
        [
            5.561052424658465,
            4.219416247127991,
            1.189489701748953,
            5.290085661673047,
            -1.448575157977568,
            0.6363130050778405,
        ]
    )
    goal = np.array(
        [
            5.561052424658413,
            4.219416247128023,
            1.189489701748007,
            5.29008566167352,
            -1.448575157977263,
            0.6363130050887646,
        ]
    )
    v0 = np.array(
        [
            -1.025918480493521e-09,
            1.025918480493497e-09,
            -1.025918480493536e-09,
            1.436285872690945e-09,
            1.436285872690953e-09,
            1.43628587269093e-09,
        ]
    )
    traj = retime_path(2.0, np.stack([q0, goal]), v0, mico)
    assert traj.t0 == 2.0
    np.testing.assert_array_equal(traj.goal, goal)
    np.testing.assert_array_equal(traj.sample(2.5)[1], np.zeros(6))


@pytest.mark.parametrize("samples", [1, 2, 50])
def test_positions_and_velocities_at_give_what_sample_gives_at_each_time(samples):
    """Batched positions and velocities equal :meth:`JointTrajectory.sample`'s, bit for
    bit, before the start, between samples, on them and after the end."""
    rng = np.random.default_rng(samples)
    traj = JointTrajectory(
        1.3, 1 / 240, rng.normal(size=(samples, 6)), rng.normal(size=(samples, 6))
    )
    times = np.concatenate([np.linspace(1.0, traj.end_time + 0.5, 333), [traj.t0, traj.end_time]])
    want = np.array([traj.sample(t)[0] for t in times])
    np.testing.assert_array_equal(traj.positions_at(times), want)
    np.testing.assert_array_equal(
        traj.velocities_at(times), np.array([traj.sample(t)[1] for t in times])
    )


def test_a_trajectory_joined_early_carries_the_previous_one_on_until_its_start():
    """``joined``: from ``t`` the previous trajectory's samples, then the later one's
    from its start unchanged; the later one itself where ``t`` is not before it."""
    robot = ROBOTS[0]
    old = retime_path(0.0, np.stack([robot.home, robot.home + 0.8]), np.zeros(6), robot)
    t_start = 0.3
    q0, v0 = old.sample(t_start)
    new = retime_path(t_start, np.stack([q0, robot.home - 0.5]), v0, robot)
    joined = old.joined(new, 0.2)
    assert joined.t0 <= 0.2 < joined.t0 + joined.dt and joined.dt == new.dt
    times = np.arange(joined.t0, t_start, joined.dt)
    np.testing.assert_allclose(
        joined.positions_at(times), [old.sample(t)[0] for t in times], atol=1e-12
    )
    np.testing.assert_allclose(joined.velocities[: len(times)], [old.sample(t)[1] for t in times])
    later = np.linspace(t_start, new.end_time + 0.2, 97)
    np.testing.assert_allclose(joined.positions_at(later), new.positions_at(later), atol=1e-12)
    # continuous: no step between consecutive commanded positions larger than the speed
    steps = np.abs(np.diff(joined.positions, axis=0)).max(axis=0)
    assert np.all(steps <= robot.max_velocity * joined.dt * 1.01)
    assert old.joined(new, t_start) is new and old.joined(new, 0.5) is new


def test_blended_path_evaluates_any_order_of_s_alike():
    """Arc lengths in order (a trajectory's samples, evaluated run by run) and the same
    arc lengths shuffled give the same positions and tangents, bit for bit."""
    rng = np.random.default_rng(4)
    geom = BlendedPath(np.cumsum(rng.normal(size=(8, 6)), axis=0))
    s = np.linspace(-0.1, geom.length + 0.1, 500)
    q, d = geom.evaluate(s)
    perm = rng.permutation(len(s))
    q_p, d_p = geom.evaluate(s[perm])
    np.testing.assert_array_equal(q_p, q[perm])
    np.testing.assert_array_equal(d_p, d[perm])
    assert len(geom.segments) > 8 and geom.evaluate(np.zeros(0))[0].shape == (0, 6)
