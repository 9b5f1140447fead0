"""Executing a timed trajectory as the original system executed MoveIt's plans.

The original (``REFERENCE.md``, "How the original executed motions") received each plan
from MoveIt as a list of timed waypoints and played it one position target per 1/240 s
physics step: segment ``k``, of duration ``dt_k``, became ``np.linspace(q_k, q_k+1, n_k)``
with ``n_k = floor(240 dt_k)`` points, of which every segment but the last dropped its
final point (the next segment starts there). A segment shorter than 2/240 s therefore
took no step at all, and every other one took a step less than planned, so a plan of many
short segments ran much faster than its timing: the joint motors, under position control
at their force limits, then close the jumps between targets as fast as they can.

How many waypoints a plan had depended on the planner:

- CHOMP (the Mico's runs) returns a fixed number of states, 101 (its trajectory of 3 s
  discretised every 0.03 s), whatever the path's length;
- OMPL (the UR5's) keeps its path's vertices and interpolates states so that the count is
  at least ``length / segment`` (``segment`` = 0.01 of the joint space's extent, the sum
  of the joints' ranges) and at least 2.

:func:`waypoint_times` places those waypoints on a timed trajectory (our retimed one
stands in for MoveIt's time parameterisation: both are time-optimal within the same
limits) and :func:`stepped` plays them as the original did.
"""

from __future__ import annotations

import numpy as np

from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory


def waypoint_times(
    traj: JointTrajectory,
    path: np.ndarray,
    states: int = 0,
    segment_rad: float = 0.0,
) -> np.ndarray:
    """Times (s, absolute) of the planner's waypoints along ``traj``.

    ``states`` > 0: that many waypoints evenly spaced in arc length (CHOMP). Otherwise the
    vertices of ``path`` (K, dof), the planned polyline ``traj`` follows, with states
    added to its edges in proportion to their length until there are about ``length /
    segment_rad`` (L1 joint distance, rad) in all (OMPL's interpolation)."""
    q = traj.positions
    ds = np.linalg.norm(np.diff(q, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    times = traj.t0 + traj.dt * np.arange(len(q))
    total = float(s[-1])
    if total <= 0.0:
        return np.array([traj.t0, traj.end_time])
    if states > 0:
        targets = np.linspace(0.0, total, max(2, states))
    else:
        path = np.asarray(path, float)
        edges = np.diff(path, axis=0)
        l1 = np.abs(edges).sum(axis=1)
        l2 = np.linalg.norm(edges, axis=1)
        pieces = np.ones(len(edges), int)
        if segment_rad > 0 and l1.sum() > 0:
            count = max(2, int(np.floor(0.5 + l1.sum() / segment_rad)))
            pieces = np.maximum(1, np.floor(0.5 + count * l1 / l1.sum())).astype(int)
        # the trajectory is shorter than the polyline by its corner blends: scale
        scale = total / max(float(l2.sum()), 1e-12)
        bounds = np.concatenate([[0.0], np.cumsum(l2)]) * scale
        parts = [
            np.linspace(bounds[k], bounds[k + 1], pieces[k] + 1)[:-1] for k in range(len(edges))
        ]
        targets = np.concatenate([*parts, [total]])
    # arc length is non-decreasing in time; a trajectory at rest keeps the first time
    return np.interp(targets, s, times)


def stepped(traj: JointTrajectory, times: np.ndarray) -> JointTrajectory:
    """``traj`` as the original played it: its positions at ``times`` (the waypoints),
    segment ``k`` over ``floor(dt_k / EXECUTION_DT)`` steps of which every segment but the
    last drops its final one, then the goal (where the last segment fell short of it);
    the first position is the waypoint the trajectory starts at. Velocities are the steps'
    differences (rad/s), zero at the end."""
    times = np.asarray(times, float)
    wp = np.array([traj.sample(t)[0] for t in times])
    wp[-1] = traj.goal
    counts = np.floor(np.diff(times) / EXECUTION_DT + 1e-9).astype(int)
    pieces = []
    for k, n in enumerate(counts):
        seg = np.linspace(wp[k], wp[k + 1], n) if n > 0 else np.empty((0, wp.shape[1]))
        pieces.append(seg if k == len(counts) - 1 else seg[:-1])
    pos = np.concatenate(pieces)
    if len(pos) == 0 or not np.array_equal(pos[-1], wp[-1]):
        pos = np.vstack([pos, wp[-1:]])
    vel = np.zeros_like(pos)
    vel[:-1] = np.diff(pos, axis=0) / EXECUTION_DT
    return JointTrajectory(traj.t0, EXECUTION_DT, pos, vel)
