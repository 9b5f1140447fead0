"""MoveIt's iterative parabolic time parameterisation, compiled with numba: the passes
of :func:`dyngrasp.planning.waypoint_execution.iptp_durations`, kept apart so that
importing the waypoint model (and the options that name it) does not load numba."""

from __future__ import annotations

from numba import njit

from dyngrasp.planning.waypoint_execution import (
    IPTP_GROWTH,
    IPTP_MAX_ITERATIONS,
    IPTP_MAX_TIME_CHANGE_S,
)


@njit(cache=True)
def _grown(dq1: float, dq2: float, dt1: float, dt2: float, a_max: float, second: bool) -> float:
    """The first (``second`` False) or second segment's duration grown by
    :data:`IPTP_GROWTH` until the acceleration at their joint is within ``a_max``."""
    for _ in range(10_000):
        a = 2.0 * (dq2 / dt2 - dq1 / dt1) / (dt1 + dt2)
        if abs(a) <= a_max:
            break
        if second:
            dt2 *= IPTP_GROWTH
        else:
            dt1 *= IPTP_GROWTH
    return dt2 if second else dt1


@njit(cache=True)
def iptp_passes(dq, dt, max_acceleration, v0, given):
    """The passes of :func:`~dyngrasp.planning.waypoint_execution.iptp_durations` over the
    initial durations ``dt`` (K - 1,) of the segments ``dq`` (K - 1, dof), in place (the
    joints' accelerations ``max_acceleration``; the start velocity ``v0`` where ``given``);
    returns ``dt``."""
    n = dq.shape[0] + 1
    for _ in range(IPTP_MAX_ITERATIONS):
        updates = 0
        for backwards in (False, True):
            for j in range(dq.shape[1]):
                a_max = max_acceleration[j]
                for count in range(n):
                    i = n - 1 - count if backwards else count
                    if i == 0:
                        d1, d2, t1, t2 = 0.0, dq[0, j], dt[0], dt[0]
                    elif i < n - 1:
                        d1, d2, t1, t2 = dq[i - 1, j], dq[i, j], dt[i - 1], dt[i]
                    else:
                        d1, d2, t1, t2 = dq[i - 1, j], 0.0, dt[i - 1], dt[i - 1]
                    v1 = d1 / t1
                    if i == 0 and given:
                        v1 = v0[j]
                    a = 2.0 * (d2 / t2 - v1) / (t1 + t2)
                    if abs(a) <= a_max + 1e-9:
                        continue
                    if not backwards and i < n - 1:
                        found = _grown(d1, d2, t1, t2, a_max, True)
                        dt[i] = min(t2 + IPTP_MAX_TIME_CHANGE_S, found)
                        updates += 1
                    elif backwards and i > 0:
                        found = _grown(d1, d2, t1, t2, a_max, False)
                        dt[i - 1] = min(t1 + IPTP_MAX_TIME_CHANGE_S, found)
                        updates += 1
        if updates == 0:
            break
    return dt
