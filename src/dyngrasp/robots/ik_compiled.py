"""Damped-least-squares IK compiled with numba: one (target, seed) problem at a time.

The iteration of :func:`dyngrasp.robots.ik.dls_ik`, written as scalar loops over a serial
chain (:class:`dyngrasp.robots.kinematics.Chain`) that allocate nothing per iteration:
FK and the geometric Jacobian from the chain's joint terms (frames kept as their top
three rows, the affine part), the pose error as position (m) and rotation vector (rad)
in the base frame, ``dq = J^T (J J^T + l^2 I)^-1 e`` (the 6x6 system by Cholesky) capped
at ``max_step`` rad, joint limits after every step, and the stopping rules of
:func:`~dyngrasp.robots.ik.dls_ik`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _tcp_and_frames(q, terms, index, prismatic, tail, frames, tcp):
    """Fill ``tcp`` (3, 4) with the TCP pose for ``q`` (top three rows) and ``frames``
    (J, 3, 4) with the moving joints' child frames."""
    n = terms.shape[0]
    for j in range(n):
        v = q[index[j]] if index[j] >= 0 else 0.0
        if prismatic[j]:
            f1, f2 = v, 0.0
        else:
            f1, f2 = math.sin(v), 1.0 - math.cos(v)
        a0, a1, a2 = terms[j, 0], terms[j, 1], terms[j, 2]
        for i in range(3):
            for k in range(4):
                if j == 0:
                    frames[0, i, k] = a0[i, k] + f1 * a1[i, k] + f2 * a2[i, k]
                    continue
                acc = 0.0
                for m in range(3):
                    acc += frames[j - 1, i, m] * (a0[m, k] + f1 * a1[m, k] + f2 * a2[m, k])
                if k == 3:  # the step's bottom row is (0, 0, 0, 1)
                    acc += frames[j - 1, i, 3]
                frames[j, i, k] = acc
    last = frames[n - 1]
    for i in range(3):
        for k in range(4):
            acc = 0.0
            for m in range(3):
                acc += last[i, m] * tail[m, k]
            tcp[i, k] = acc
        tcp[i, 3] += last[i, 3]


@njit(cache=True)
def _rotation_vector(r, out):
    """Write into ``out`` (3,) and return the axis times angle (rad) of rotation ``r``
    (3, 3); near pi through the quaternion."""
    vx = 0.5 * (r[2, 1] - r[1, 2])
    vy = 0.5 * (r[0, 2] - r[2, 0])
    vz = 0.5 * (r[1, 0] - r[0, 1])
    cos = min(1.0, max(-1.0, 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)))
    sin = math.sqrt(vx * vx + vy * vy + vz * vz)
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
def _error(tcp, target, e, r, rv):
    """Fill ``e`` (6,) with the position error (m) and rotation vector (rad) taking
    ``tcp`` to ``target`` (``r`` (3, 3) and ``rv`` (3,) are scratch); return their norms."""
    for i in range(3):
        e[i] = target[i, 3] - tcp[i, 3]
        for k in range(3):
            r[i, k] = target[i, 0] * tcp[k, 0] + target[i, 1] * tcp[k, 1] + target[i, 2] * tcp[k, 2]
    _rotation_vector(r, rv)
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
def _damped_step(jac, e, lam2, a, x, dq):
    """``dq = J^T (J J^T + lam2 I)^-1 e`` for ``jac`` (6, dof), through the Cholesky
    factor of the 6x6 system written into ``a`` (``x`` (6,) scratch)."""
    dof = jac.shape[1]
    for i in range(6):
        for k in range(i + 1):
            acc = 0.0
            for c in range(dof):
                acc += jac[i, c] * jac[k, c]
            a[i, k] = acc
        a[i, i] += lam2
    for i in range(6):
        for k in range(i + 1):
            acc = a[i, k]
            for m in range(k):
                acc -= a[i, m] * a[k, m]
            a[i, k] = math.sqrt(acc) if i == k else acc / a[k, k]
    for i in range(6):
        acc = e[i]
        for m in range(i):
            acc -= a[i, m] * x[m]
        x[i] = acc / a[i, i]
    for i in range(5, -1, -1):
        acc = x[i]
        for m in range(i + 1, 6):
            acc -= a[m, i] * x[m]
        x[i] = acc / a[i, i]
    for c in range(dof):
        acc = 0.0
        for i in range(6):
            acc += jac[i, c] * x[i]
        dq[c] = acc


@njit(cache=True)
def _solve_one(target, q, chain, limits, settings, work):
    """Iterate ``q`` (dof,) in place toward ``target`` (4, 4); True when it ends within
    the tolerances. ``chain`` = (terms, index, prismatic, axes, tail), ``limits`` =
    (continuous, lower, upper), ``settings`` = (pos_tol, rot_tol, max_iters, damping,
    max_step, stall_iters), ``work`` the scratch arrays of :func:`_workspace`."""
    terms, index, prismatic, axes, tail = chain
    continuous, lower, upper = limits
    pos_tol, rot_tol, max_iters, damping, max_step, stall_iters = settings
    frames, tcp, jac, e, r, rv, a, x, dq = work
    dof = q.shape[0]
    nj = terms.shape[0]
    lam2 = damping * damping
    _limit(q, continuous, lower, upper)
    best = np.inf
    stalled = 0
    for _ in range(max_iters):
        _tcp_and_frames(q, terms, index, prismatic, tail, frames, tcp)
        dp, dr = _error(tcp, target, e, r, rv)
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
            f = frames[j]
            ax0 = f[0, 0] * axes[j, 0] + f[0, 1] * axes[j, 1] + f[0, 2] * axes[j, 2]
            ax1 = f[1, 0] * axes[j, 0] + f[1, 1] * axes[j, 1] + f[1, 2] * axes[j, 2]
            ax2 = f[2, 0] * axes[j, 0] + f[2, 1] * axes[j, 1] + f[2, 2] * axes[j, 2]
            if prismatic[j]:
                jac[0, col], jac[1, col], jac[2, col] = ax0, ax1, ax2
                jac[3, col] = jac[4, col] = jac[5, col] = 0.0
            else:
                rx = tcp[0, 3] - f[0, 3]
                ry = tcp[1, 3] - f[1, 3]
                rz = tcp[2, 3] - f[2, 3]
                jac[0, col] = ax1 * rz - ax2 * ry
                jac[1, col] = ax2 * rx - ax0 * rz
                jac[2, col] = ax0 * ry - ax1 * rx
                jac[3, col], jac[4, col], jac[5, col] = ax0, ax1, ax2
        _damped_step(jac, e, lam2, a, x, dq)
        norm = 0.0
        for c in range(dof):
            norm += dq[c] * dq[c]
        scale = min(1.0, max_step / max(math.sqrt(norm), 1e-12))
        for c in range(dof):
            q[c] += scale * dq[c]
        _limit(q, continuous, lower, upper)
    _tcp_and_frames(q, terms, index, prismatic, tail, frames, tcp)
    dp, dr = _error(tcp, target, e, r, rv)
    return dp <= pos_tol and dr <= rot_tol


@njit(cache=True)
def _workspace(nj, dof):
    """The scratch arrays of :func:`_solve_one`."""
    return (
        np.empty((nj, 3, 4)),
        np.empty((3, 4)),
        np.zeros((6, dof)),
        np.empty(6),
        np.empty((3, 3)),
        np.empty(3),
        np.empty((6, 6)),
        np.empty(6),
        np.empty(dof),
    )


@njit(cache=True)
def solve_batch(targets, seeds, chain, limits, settings):
    """Solve every problem ``targets[i]`` (N, 4, 4) from ``seeds[i]`` (N, dof); returns
    ``q`` (N, dof) and ``ok`` (N,): within the tolerances. ``chain``, ``limits`` and
    ``settings`` as :func:`_solve_one` takes them."""
    n, dof = seeds.shape
    work = _workspace(chain[0].shape[0], dof)
    out = np.empty((n, dof))
    ok = np.zeros(n, dtype=np.bool_)
    q = np.empty(dof)
    for p in range(n):
        for c in range(dof):
            q[c] = seeds[p, c]
        ok[p] = _solve_one(targets[p], q, chain, limits, settings, work)
        for c in range(dof):
            out[p, c] = q[c]
    return out, ok


@njit(cache=True)
def solve_path(targets, q0, chain, limits, settings, max_jump):
    """IK along a path of TCP poses ``targets`` (M, 4, 4): waypoint ``k`` from waypoint
    ``k - 1``'s solution (the first from ``q0``), each solution shifted by multiples of
    2 pi to the equivalent within limits nearest the previous configuration (as
    :func:`dyngrasp.robots.ik.nearest_equivalent`). Returns ``q`` (M, dof) and the number
    of waypoints solved before the first that has no solution or is more than
    ``max_jump`` rad (Euclidean) from the previous configuration."""
    m = targets.shape[0]
    dof = q0.shape[0]
    work = _workspace(chain[0].shape[0], dof)
    lower, upper = limits[1], limits[2]
    out = np.zeros((m, dof))
    prev = q0.copy()
    q = np.empty(dof)
    for k in range(m):
        for c in range(dof):
            q[c] = prev[c]
        if not _solve_one(targets[k], q, chain, limits, settings, work):
            return out, k
        jump = 0.0
        for c in range(dof):
            best = q[c] + TWO_PI * np.round((prev[c] - q[c]) / TWO_PI)
            lo = q[c] + TWO_PI * math.ceil((lower[c] - q[c]) / TWO_PI - 1e-12)
            hi = q[c] + TWO_PI * math.floor((upper[c] - q[c]) / TWO_PI + 1e-12)
            if lo <= hi + 1e-12:
                q[c] = min(max(best, lo), hi)
            jump += (q[c] - prev[c]) ** 2
        if math.sqrt(jump) > max_jump:
            return out, k
        for c in range(dof):
            out[k, c] = q[c]
            prev[c] = q[c]
    return out, m


@njit(cache=True)
def nearest_shifted(sols, ref, lower, upper):
    """The row of ``sols`` (K >= 1, dof) nearest ``ref`` (dof,) in joint space once each is
    shifted by multiples of 2 pi toward ``ref`` within ``[lower, upper]``, shifted: the
    first of the nearest where several tie. Each step is the one
    :func:`~dyngrasp.robots.ik.nearest_equivalent` and the joint distance take, in the
    same order, so the row and its values are theirs."""
    dof = sols.shape[1]
    out = np.empty(dof)
    row = np.empty(dof)
    best = np.inf
    for k in range(sols.shape[0]):
        s = 0.0
        for j in range(dof):
            q = sols[k, j]
            near = q + TWO_PI * np.rint((ref[j] - q) / TWO_PI)
            lo = q + TWO_PI * math.ceil((lower[j] - q) / TWO_PI - 1e-12)
            hi = q + TWO_PI * math.floor((upper[j] - q) / TWO_PI + 1e-12)
            if lo <= hi + 1e-12:  # np.clip(near, lo, hi), its comparisons (signed zeros)
                x = near if near > lo else lo
                x = x if x < hi else hi
            else:
                x = q
            row[j] = x
            d = x - ref[j]
            s += d * d
        dist = math.sqrt(s)
        if dist < best:
            best = dist
            out[:] = row
    return out
