"""Time-optimal, jerk-limited motion to a goal from the current joint position and velocity.

Ruckig computes the fastest trajectory that starts at the arm's current position,
velocity and acceleration and stops at the goal within the joint velocity, acceleration
and jerk limits, all joints synchronised to finish together. Starting from the current
state is what lets a replan blend with the motion in progress instead of stopping the arm.
Ruckig was chosen over toppra here because it starts from a non-zero velocity natively
and solves in about 80 us.
"""

from __future__ import annotations

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory

#: Jerk limit (rad/s^3) as a multiple of the acceleration limit (1/s).
JERK_PER_ACCEL = 10.0


def ruckig_to_goal(
    t0: float,
    q0: np.ndarray,
    v0: np.ndarray,
    goal: np.ndarray,
    max_velocity: np.ndarray,
    max_acceleration: np.ndarray,
    a0: np.ndarray | None = None,
    dt: float = EXECUTION_DT,
) -> JointTrajectory | None:
    """The time-optimal trajectory from (q0, v0, a0) at time ``t0`` to rest at ``goal``,
    sampled every ``dt`` s; None if Ruckig finds no solution (or fails on the input)."""
    dof = len(q0)
    inp = InputParameter(dof)
    inp.current_position = np.asarray(q0, float).tolist()
    # A start velocity marginally beyond the limit (from tracking) is clipped to it.
    inp.current_velocity = np.clip(v0, -max_velocity, max_velocity).tolist()
    inp.current_acceleration = (np.zeros(dof) if a0 is None else np.asarray(a0, float)).tolist()
    inp.target_position = np.asarray(goal, float).tolist()
    inp.target_velocity = [0.0] * dof
    inp.target_acceleration = [0.0] * dof
    inp.max_velocity = np.asarray(max_velocity, float).tolist()
    inp.max_acceleration = np.asarray(max_acceleration, float).tolist()
    inp.max_jerk = (JERK_PER_ACCEL * np.asarray(max_acceleration, float)).tolist()
    traj = Trajectory(dof)
    try:
        result = Ruckig(dof).calculate(inp, traj)
    except RuckigError:  # raised, not returned, on some numerically degenerate inputs
        return None
    if result not in (Result.Working, Result.Finished):
        return None
    n = int(np.ceil(traj.duration / dt)) + 1
    pos = np.empty((n, dof))
    vel = np.empty((n, dof))
    for k in range(n):
        p_, v_, _ = traj.at_time(min(k * dt, traj.duration))
        pos[k], vel[k] = p_, v_
    return JointTrajectory(t0, dt, pos, vel)
