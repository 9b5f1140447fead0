"""Executing a planned path as the original system executed MoveIt's plans.

The original (``REFERENCE.md``, "How the original executed motions"; its Table I runs
planned with OMPL through MoveIt) turned each plan into motion in three steps, each
modelled here:

1. **Waypoints** (:func:`ompl_states`). OMPL kept the solution path's vertices and
   interpolated it to ``max(2, round(length / segment))`` states in all, each edge getting
   states in proportion to its length; ``segment`` is 0.01 of the joint space's extent
   (the sum of the joints' ranges; 2 pi for a continuous joint) and lengths are L1 joint
   distances. A short replan is therefore one straight segment. CHOMP, which the
   original's Mico ran (:attr:`~dyngrasp.robots.spec.OriginalExecution.planner`), returned a fixed
   :data:`CHOMP_STATES` states per plan whatever its length (:func:`chomp_states`), so a
   short replan became many tiny segments, most of them shorter than a physics step.
2. **Timing** (:func:`iptp_durations`). MoveIt's iterative parabolic time
   parameterisation: each segment as long as its fastest joint needs at the velocity
   limit, then segments around any waypoint whose finite-difference acceleration
   (``2 (v2 - v1) / (dt1 + dt2)``, zero velocity before the start unless given, zero
   after the end) exceeds a joint's limit are stretched, forward and backward, until none
   does. A one-segment plan of ``dq`` takes ``max(dq / v, sqrt(dq / a))``: it starts at
   full speed, where a rest-to-rest profile within the same limits needs
   ``2 sqrt(dq / a)``.
3. **Playing** (:func:`stepped`). One position target per 1/240 s physics step: segment
   ``k`` of duration ``dt_k`` became ``np.linspace(q_k, q_k+1, n_k)``, ``n_k = floor(240
   dt_k)``, every segment but the last dropping its final point (the next starts there).
   The joint motors, under position control at their force limits, then close any jump
   between targets as fast as they can.
"""

from __future__ import annotations

import numpy as np

from dyngrasp.planning import CHOMP_STATES
from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory

#: MoveIt's time parameterisation: at most this many passes, each segment growing by at
#: most this much (s) per pass, by factors of this while searching for a feasible time.
IPTP_MAX_ITERATIONS = 100
IPTP_MAX_TIME_CHANGE_S = 0.01
IPTP_GROWTH = 1.01


def ompl_states(path: np.ndarray, segment_rad: float) -> np.ndarray:
    """The waypoints OMPL's interpolation makes of ``path`` (K, dof): its vertices, and
    evenly spaced states on each edge until there are about ``length / segment_rad``
    (L1, rad) in all, shared among the edges in proportion to their lengths."""
    path = np.asarray(path, float)
    lengths = np.abs(np.diff(path, axis=0)).sum(axis=1)
    total = float(lengths.sum())
    count = max(2, int(np.floor(0.5 + total / segment_rad))) if segment_rad > 0 else 0
    if count <= len(path) or total <= 0:
        return path.copy()
    states = [path[:1]]
    left, remaining = count, total
    for k, length in enumerate(lengths):
        last = k == len(lengths) - 1
        inner = left - 2 if last else int(np.floor(0.5 + left * length / remaining)) - 1
        inner = max(0, inner)
        f = np.arange(1, inner + 2)[:, None] / (inner + 1)
        states.append(path[k] + f * (path[k + 1] - path[k]))
        left -= inner + 1
        remaining -= length
    return np.concatenate(states)


def chomp_states(path: np.ndarray, states: int = CHOMP_STATES) -> np.ndarray:
    """``states`` waypoints evenly spaced in (Euclidean) arc length along ``path`` (K,
    dof), its ends included: CHOMP's fixed discretisation of a plan."""
    path = np.asarray(path, float)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    s = np.linspace(0.0, cum[-1], max(2, int(states)))
    return np.stack([np.interp(s, cum, path[:, j]) for j in range(path.shape[1])], axis=1)


def iptp_durations(
    states: np.ndarray,
    max_velocity: np.ndarray,
    max_acceleration: np.ndarray,
    start_velocity: np.ndarray | None = None,
) -> np.ndarray:
    """Segment durations (s) MoveIt's iterative parabolic time parameterisation gives the
    waypoints ``states`` (K, dof) within the joint limits (rad/s, rad/s^2), starting at
    ``start_velocity`` (rad/s; None: at rest) and ending at rest. Compiled
    (:func:`dyngrasp.planning.iptp_compiled.iptp_passes`)."""
    from dyngrasp.planning.iptp_compiled import iptp_passes

    q = np.ascontiguousarray(states, dtype=float)
    if len(q) < 2:
        return np.zeros(0)
    dq = np.diff(q, axis=0)
    dt = np.max(np.abs(dq) / max_velocity, axis=1)
    dt = np.maximum(dt, 1e-6)
    given = start_velocity is not None
    v0 = np.ascontiguousarray(start_velocity if given else np.zeros(q.shape[1]), dtype=float)
    # contiguous float arrays throughout: numba compiles one kernel per argument layout
    a_max = np.ascontiguousarray(max_acceleration, dtype=float)
    return iptp_passes(np.ascontiguousarray(dq), np.ascontiguousarray(dt), a_max, v0, given)


def stepped(t0: float, states: np.ndarray, durations: np.ndarray) -> JointTrajectory:
    """The waypoints ``states`` (K, dof), segment ``k`` lasting ``durations[k]`` (s), played
    as the original played them from ``t0`` (s): segment ``k`` over ``floor(dt_k /
    EXECUTION_DT)`` targets, every segment but the last dropping its final one, then the
    goal where the last fell short of it. Velocities are the targets' differences (rad/s),
    zero at the end."""
    states = np.asarray(states, float)
    counts = np.floor(np.asarray(durations, float) / EXECUTION_DT + 1e-9).astype(int)
    pieces = []
    for k, n in enumerate(counts):
        seg = np.linspace(states[k], states[k + 1], n) if n > 0 else states[:0]
        pieces.append(seg if k == len(counts) - 1 else seg[:-1])
    pos = np.concatenate(pieces) if pieces else states[:0]
    if len(pos) == 0 or not np.array_equal(pos[0], states[0]):
        pos = np.vstack([states[:1], pos])
    if not np.array_equal(pos[-1], states[-1]):
        pos = np.vstack([pos, states[-1:]])
    vel = np.zeros_like(pos)
    vel[:-1] = np.diff(pos, axis=0) / EXECUTION_DT
    return JointTrajectory(t0, EXECUTION_DT, pos, vel)
