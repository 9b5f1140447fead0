"""Plans played as the original played MoveIt's (:mod:`dyngrasp.planning.waypoint_execution`):
OMPL's waypoints, MoveIt's time parameterisation, one target per physics step."""

import numpy as np
import pytest

from dyngrasp.planning.trajectory import EXECUTION_DT
from dyngrasp.planning.waypoint_execution import (
    CHOMP_STATES,
    chomp_states,
    iptp_durations,
    ompl_states,
    stepped,
)
from dyngrasp.robots import get_robot

MICO = get_robot("mico").moving_at("original")
UR5 = get_robot("ur5").moving_at("original")
V = np.full(6, 0.35)
A = np.full(6, 1.0)


def test_the_interpolation_spacing_is_a_hundredth_of_the_joint_space_extent():
    assert UR5.original.plan_segment_rad == pytest.approx(0.01 * 22 * np.pi)
    # four continuous joints of 2 pi, joints 2 and 3 over 260 and 290 degrees
    assert MICO.original.plan_segment_rad == pytest.approx(0.01 * (8 * np.pi + np.radians(550)))


def test_ompl_keeps_the_vertices_and_spreads_states_by_length():
    path = np.zeros((3, 6))
    path[1, 0], path[2, 0] = 1.0, 4.0  # edges of L1 length 1 and 3
    states = ompl_states(path, 0.5)  # 8 states in all
    assert len(states) == 8
    for vertex in path:
        assert np.any(np.all(np.isclose(states, vertex), axis=1))
    assert np.all(np.diff(states[:, 0]) > 0)
    steps = np.diff(states[:, 0])
    assert steps.max() - steps.min() < 0.2  # about evenly spaced along the path
    # a short move stays one segment; a path already denser than asked is kept
    short = np.array([np.zeros(6), np.full(6, 0.02)])
    np.testing.assert_array_equal(ompl_states(short, MICO.original.plan_segment_rad), short)
    dense = np.linspace(0, 1, 20)[:, None] * np.ones(6)
    np.testing.assert_array_equal(ompl_states(dense, 10.0), dense)


@pytest.mark.parametrize("dq", [0.01, 0.1, 0.5])
def test_a_one_segment_plan_starts_at_full_speed(dq):
    """MoveIt times one segment of ``dq`` at max(dq / v, sqrt(dq / a)): faster than a
    rest-to-rest profile within the same limits (2 sqrt(dq / a) when it never cruises)."""
    states = np.array([np.zeros(6), np.r_[dq, np.zeros(5)]])
    (dt,) = iptp_durations(states, V, A)
    expected = max(dq / 0.35, np.sqrt(dq / 1.0))
    assert dt == pytest.approx(expected, rel=0.02)
    rest_to_rest = 2 * np.sqrt(dq) if dq < 0.35**2 else dq / 0.35 + 0.35
    assert dt < rest_to_rest


def test_durations_respect_the_velocity_limit_and_ramp_at_the_ends():
    states = np.linspace(0, 1.0, 21)[:, None] * np.ones(6)
    dts = iptp_durations(states, V, A)
    assert np.all(0.05 / dts <= 0.35 + 1e-9)  # every segment within the velocity limit
    assert dts[0] > 1.5 * dts[10] and dts[-1] > 1.5 * dts[10]  # slower at both ends
    assert dts[10] == pytest.approx(0.05 / 0.35, rel=1e-6)  # cruising in the middle
    # moving on already, the first segment needs no ramp
    moving = iptp_durations(states, V, A, start_velocity=np.full(6, 0.35))
    assert moving[0] < dts[0]


def test_segments_take_a_step_less_and_short_ones_none():
    """Segments of 2.5, 1.5 and 3.5 steps: the first plays 2 - 1 targets, the second none
    (its one is dropped), the last all its 3, ending at the goal."""
    states = np.arange(4)[:, None] * np.ones((1, 6))
    out = stepped(5.0, states, np.array([2.5, 1.5, 3.5]) * EXECUTION_DT)
    expected = np.vstack([states[0], np.linspace(states[2], states[3], 3)])
    np.testing.assert_allclose(out.positions, expected)
    assert out.t0 == 5.0 and out.dt == EXECUTION_DT
    first = (out.positions[1] - out.positions[0]) / EXECUTION_DT
    np.testing.assert_allclose(out.velocities[0], first)
    assert not out.velocities[-1].any()


def test_a_short_chain_of_segments_runs_faster_than_timed():
    """Many segments under two steps each (a dense path moved slowly) play in a fraction
    of their timed duration: the jumps are left to the motors."""
    states = np.linspace(0, 0.2, 101)[:, None] * np.ones(6)
    dts = iptp_durations(states, V, A)
    out = stepped(0.0, states, dts)
    np.testing.assert_allclose(out.positions[0], states[0])
    np.testing.assert_allclose(out.positions[-1], states[-1])
    assert out.duration < 0.6 * dts.sum()
    assert np.all(np.diff(out.positions[:, 0]) >= 0)


def test_a_plan_that_does_not_move_stays_where_it_is():
    states = np.array([MICO.home, MICO.home])
    out = stepped(2.0, states, iptp_durations(states, V, A))
    np.testing.assert_allclose(out.positions, MICO.home[None])


def test_chomp_spreads_its_fixed_states_evenly_along_the_path():
    path = np.array([np.zeros(6), np.r_[0.3, np.zeros(5)], np.r_[0.3, 0.4, np.zeros(4)]])
    states = chomp_states(path)
    assert len(states) == CHOMP_STATES
    np.testing.assert_allclose(states[[0, -1]], path[[0, -1]])
    along = states[:, 0] + states[:, 1]  # arc length: x on the first edge, 0.3 + y after
    np.testing.assert_allclose(along, np.linspace(0.0, 0.7, CHOMP_STATES), atol=1e-12)
    assert np.allclose(np.minimum(0.3 - states[:, 0], states[:, 1]), 0.0)  # on the path


@pytest.mark.parametrize("dq", [0.02, 0.05, 0.1])
def test_a_short_replan_runs_faster_as_chomp_states_than_as_ompl_states(dq):
    """The same short move: OMPL's one segment plays at the velocity limit; CHOMP's 101
    states, segments mostly under two physics steps, play in a fraction of that."""
    path = np.array([MICO.home, MICO.home + dq])
    seg = MICO.original.plan_segment_rad
    ompl = stepped(0.0, ompl_states(path, seg), iptp_durations(ompl_states(path, seg), V, A))
    chomp = stepped(0.0, chomp_states(path), iptp_durations(chomp_states(path), V, A))
    np.testing.assert_allclose(chomp.positions[-1], path[-1])
    assert chomp.duration < 0.6 * ompl.duration
