"""Damped-least-squares IK compiled with numba: one (target, seed) problem at a time.

The same iteration as :func:`dyngrasp.robots.ik.dls_ik`, written as scalar loops over a
serial chain (:class:`dyngrasp.robots.kinematics.Chain`): FK and the geometric Jacobian
from the chain's joint terms, the pose error as position (m) and rotation vector (rad) in
the base frame, ``dq = J^T (J J^T + l^2 I)^-1 e`` capped at ``max_step`` rad, joint limits
after every step, and the same stopping rules. Its floating-point operations are not in
numpy's order, so a solution can differ from the numpy version's in the last digits.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _tcp_and_frames(q, terms, index, prismatic, tail, frames):
    """TCP pose (4, 4) for ``q``; ``frames`` (J, 4, 4) receives the moving joints' child
    frames."""
    n = terms.shape[0]
    cur = np.eye(4)
    for j in range(n):
        v = q[index[j]] if index[j] >= 0 else 0.0
        if prismatic[j]:
            f1, f2 = v, 0.0
        else:
            f1, f2 = math.sin(v), 1.0 - math.cos(v)
        step = terms[j, 0] + f1 * terms[j, 1] + f2 * terms[j, 2]
        cur = cur @ step
        frames[j] = cur
    return cur @ tail


@njit(cache=True)
def _rotation_vector(r):
    """Axis times angle (rad) of rotation ``r`` (3, 3); near pi through the quaternion."""
    vx = 0.5 * (r[2, 1] - r[1, 2])
    vy = 0.5 * (r[0, 2] - r[2, 0])
    vz = 0.5 * (r[1, 0] - r[0, 1])
    cos = min(1.0, max(-1.0, 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)))
    sin = math.sqrt(vx * vx + vy * vy + vz * vz)
    out = np.empty(3)
    if cos >= -0.9:
        scale = math.atan2(sin, cos) / sin if sin > 1e-12 else 1.0
        out[0], out[1], out[2] = vx * scale, vy * scale, vz * scale
        return out
    # Shepperd's method: the largest of (w, x, y, z) first, w >= 0
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    diag = (tr, r[0, 0], r[1, 1], r[2, 2])
    k = 0
    for i in range(1, 4):
        if diag[i] > diag[k]:
            k = i
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = (
            0.25 * s,
            (r[2, 1] - r[1, 2]) / s,
            (r[0, 2] - r[2, 0]) / s,
            (r[1, 0] - r[0, 1]) / s,
        )
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        w, x, y, z = (
            (r[2, 1] - r[1, 2]) / s,
            0.25 * s,
            (r[0, 1] + r[1, 0]) / s,
            (r[0, 2] + r[2, 0]) / s,
        )
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        w, x, y, z = (
            (r[0, 2] - r[2, 0]) / s,
            (r[0, 1] + r[1, 0]) / s,
            0.25 * s,
            (r[1, 2] + r[2, 1]) / s,
        )
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        w, x, y, z = (
            (r[1, 0] - r[0, 1]) / s,
            (r[0, 2] + r[2, 0]) / s,
            (r[1, 2] + r[2, 1]) / s,
            (0.25 * s),
        )
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(n, w)
    out[0], out[1], out[2] = x / n * angle, y / n * angle, z / n * angle
    return out


@njit(cache=True)
def _error(tcp, target, e):
    """Fill ``e`` (6,) with the position error (m) and rotation vector (rad) taking
    ``tcp`` to ``target``; return their norms."""
    for i in range(3):
        e[i] = target[i, 3] - tcp[i, 3]
    r = np.ascontiguousarray(target[:3, :3]) @ np.ascontiguousarray(tcp[:3, :3].T)
    rv = _rotation_vector(r)
    e[3], e[4], e[5] = rv[0], rv[1], rv[2]
    dp = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    dr = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
    return dp, dr


@njit(cache=True)
def _limit(q, continuous, lower, upper):
    for i in range(q.shape[0]):
        if continuous[i]:
            if abs(q[i]) > TWO_PI:
                q[i] = (q[i] + math.pi) % TWO_PI - math.pi
        else:
            q[i] = min(upper[i], max(lower[i], q[i]))


@njit(cache=True)
def solve_batch(
    targets,
    seeds,
    terms,
    index,
    prismatic,
    axes,
    tail,
    continuous,
    lower,
    upper,
    pos_tol,
    rot_tol,
    max_iters,
    damping,
    max_step,
    stall_iters,
):
    """Solve every problem ``targets[i]`` (N, 4, 4) from ``seeds[i]`` (N, dof); returns
    ``q`` (N, dof) and ``ok`` (N,): within ``pos_tol`` m and ``rot_tol`` rad."""
    n, dof = seeds.shape
    nj = terms.shape[0]
    out = np.empty((n, dof))
    ok = np.zeros(n, dtype=np.bool_)
    frames = np.empty((nj, 4, 4))
    jac = np.zeros((6, dof))
    e = np.empty(6)
    lam = damping * damping * np.eye(6)
    for p in range(n):
        q = seeds[p].copy()
        _limit(q, continuous, lower, upper)
        best = np.inf
        stalled = 0
        for _ in range(max_iters):
            tcp = _tcp_and_frames(q, terms, index, prismatic, tail, frames)
            dp, dr = _error(tcp, targets[p], e)
            err = dp / pos_tol + dr / rot_tol
            if err < 0.9 * best:
                stalled = 0
            else:
                stalled += 1
            best = min(best, err)
            if err <= 0.01 or stalled >= stall_iters:
                break
            jac[:] = 0.0
            for j in range(nj):
                col = index[j]
                if col < 0:
                    continue
                ax = np.ascontiguousarray(frames[j, :3, :3]) @ axes[j]
                if prismatic[j]:
                    jac[0:3, col] = ax
                    jac[3:6, col] = 0.0
                else:
                    rx = tcp[0, 3] - frames[j, 0, 3]
                    ry = tcp[1, 3] - frames[j, 1, 3]
                    rz = tcp[2, 3] - frames[j, 2, 3]
                    jac[0, col] = ax[1] * rz - ax[2] * ry
                    jac[1, col] = ax[2] * rx - ax[0] * rz
                    jac[2, col] = ax[0] * ry - ax[1] * rx
                    jac[3:6, col] = ax
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam, e)
            norm = math.sqrt(np.sum(dq * dq))
            dq *= min(1.0, max_step / max(norm, 1e-12))
            q += dq
            _limit(q, continuous, lower, upper)
        tcp = _tcp_and_frames(q, terms, index, prismatic, tail, frames)
        dp, dr = _error(tcp, targets[p], e)
        out[p] = q
        ok[p] = dp <= pos_tol and dr <= rot_tol
    return out, ok
