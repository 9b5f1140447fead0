"""Plans played as the original played its planner's waypoints
(:mod:`dyngrasp.planning.waypoint_execution`)."""

import numpy as np
import pytest

from dyngrasp.planning.path_retime import retime_path
from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory
from dyngrasp.planning.waypoint_execution import stepped, waypoint_times
from dyngrasp.robots import get_robot

MICO = get_robot("mico").moving_at("original")
UR5 = get_robot("ur5").moving_at("original")


def _straight(robot, length_rad: float, t0: float = 3.0) -> tuple[JointTrajectory, np.ndarray]:
    """A rest-to-rest retimed move of every joint by ``length_rad`` from home."""
    path = np.array([robot.home, robot.home + length_rad])
    return retime_path(t0, path, np.zeros(robot.dof), robot), path


def test_segments_take_a_step_less_and_short_ones_none():
    """Waypoints 2.5, 1.5 and 3.5 steps apart: the first segment plays 2 - 1 targets, the
    second none (its 1 is dropped), the last all its 3, and the plan ends at the goal."""
    q = np.linspace(0.0, 1.0, 300)[:, None] * np.ones(6)
    traj = JointTrajectory(0.0, EXECUTION_DT, q, np.zeros_like(q))
    times = np.array([0.0, 2.5, 4.0, 7.5]) * EXECUTION_DT
    out = stepped(traj, times)
    wp = np.array([traj.sample(t)[0] for t in times[:-1]] + [traj.goal])
    np.testing.assert_allclose(out.positions, np.vstack([wp[0], np.linspace(wp[2], wp[3], 3)]))
    assert out.t0 == traj.t0 and out.dt == EXECUTION_DT
    np.testing.assert_allclose(
        out.velocities[0], (out.positions[1] - out.positions[0]) / EXECUTION_DT
    )
    assert not out.velocities[-1].any()


@pytest.mark.parametrize(("length_rad", "faster_than"), [(0.05, 0.3), (0.2, 0.5), (1.0, 0.9)])
def test_chomp_plans_of_short_moves_run_much_faster_than_timed(length_rad, faster_than):
    """101 states per plan (the Mico's CHOMP): a short move's segments are mostly under
    two steps, so it runs in a fraction of its timed duration; a long one nearly as timed."""
    traj, path = _straight(MICO, length_rad)
    times = waypoint_times(traj, path, MICO.original.plan_states)
    assert len(times) == 101
    assert times[0] == pytest.approx(traj.t0) and times[-1] == pytest.approx(traj.end_time)
    assert np.all(np.diff(times) >= 0)
    out = stepped(traj, times)
    np.testing.assert_allclose(out.positions[0], traj.positions[0])
    np.testing.assert_allclose(out.positions[-1], traj.goal)
    assert out.duration < faster_than * traj.duration
    # the waypoints lie on the timed trajectory, in its order
    progress = np.abs(out.positions - traj.positions[0]).max(axis=1)
    assert np.all(np.diff(progress) >= -1e-12)


def test_ompl_paths_keep_their_vertices_and_run_about_as_timed():
    """The UR5's OMPL interpolation: one state per 0.01 of the joint space's L1 extent
    (0.69 rad), the path's vertices kept; its few long segments lose a step each."""
    assert UR5.original.plan_segment_rad == pytest.approx(0.01 * 22 * np.pi)
    corner = UR5.home + np.array([0.6, 0.0, 0.0, 0.0, 0.0, 0.0])
    path = np.array([UR5.home, corner, corner + np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])])
    traj = retime_path(0.0, path, np.zeros(6), UR5)
    times = waypoint_times(traj, path, 0, UR5.original.plan_segment_rad)
    assert len(times) == 3  # 1.1 rad of L1 length: two states, and the corner kept
    q_mid = traj.sample(times[1])[0]
    assert np.abs(q_mid - corner).max() < 0.02  # the blended corner
    out = stepped(traj, times)
    assert traj.duration - 4 * EXECUTION_DT <= out.duration <= traj.duration
    assert stepped(traj, waypoint_times(traj, path, 0, 0.1)).positions.shape[0] > 0
    assert len(waypoint_times(traj, path, 0, 0.1)) == 12  # 1.1 / 0.1 states, by length


def test_a_trajectory_at_rest_stays_where_it_is():
    traj = JointTrajectory.hold(MICO.home, t0=2.0)
    out = stepped(traj, waypoint_times(traj, np.array([MICO.home, MICO.home]), 101))
    np.testing.assert_allclose(out.positions, MICO.home[None])
