"""Compiled kernels of motion generation, in numba: the sphere test of the planning
scene, the edge check built on it, and the RRT-Connect search that uses the edge check.
They share one module because numba's on-disk cache is keyed by source file: a cached
kernel that called a kernel of another file would not be recompiled when that file
changed.

:func:`status` takes configurations (N, dof) and returns, per configuration,
whether the sphere model proves it free or in collision (see
:mod:`dyngrasp.planning.spheres` for the model and why its answer is conservative).
Each configuration costs a forward kinematics pass over the chain and the sphere tests,
stopping at the first that fails. Tests go shape by shape: a shape's bounding sphere
(enclosing all its spheres) is tested first, and its spheres only when that one does
not clear. A configuration the covering
spheres do not prove free is then tested with spheres *inside* the shapes: if one of
those penetrates something, so does the robot, and the configuration is proven in
collision.

:func:`edge_free` checks the configurations of a straight joint-space edge in bisection
order and :func:`rrt_connect` searches with it; the configurations the spheres do not
decide get the scene's exact PyBullet check, called back in numba's object mode (about
1 us per call on top of the check) through :func:`register_exact`.

Inputs, all float64 unless stated (base frame, metres):

* chain: ``terms`` (K, 3, 4, 4) the joint terms of :class:`dyngrasp.robots.kinematics.Chain`,
  ``index`` (K,) int64 the column of ``q`` each joint reads (-1 fixed), ``prismatic``
  (K,) bool;
* covering spheres (S), grouped by shape (H): ``link`` (S,) int64 chain frame each
  rides (0 = base), ``centre`` (S, 3) in that frame, ``radius`` (S,); ``floor`` (H,)
  bool which shapes must clear the floor z = 0; ``first`` (H + 1,) int64 shape h owns
  spheres ``first[h]:first[h + 1]``; ``bound`` (H, 4) each shape's bounding sphere
  (centre in its chain frame, radius);
* inner spheres (inside the shapes), grouped the same way: ``in_link``, ``in_centre``,
  ``in_radius``, ``in_first``;
* boxes (B): ``box`` (B, 16) rows of centre (3), rotation (9, row-major), half extents
  (3), clearance (1); ``box_tested`` (B, H) bool;
* cylinders (C): ``cyl`` (C, 9) rows of centre (3), unit axis (3), radius, half length,
  clearance; ``cyl_tested`` (C, H) bool;
* ``pairs`` (P, 2) int64: shape pairs whose spheres must stay apart;
* ``slack`` (m): an inner sphere proves a collision only where it penetrates deeper than
  this (the exact check's tolerated penetration plus PyBullet's numeric tolerance).
"""

from __future__ import annotations

import itertools
import time
import weakref

import numpy as np
from numba import njit, objmode


@njit(cache=True)
def _frames(q, terms, index, prismatic, out):
    """Chain frames (K + 1, 4, 4) of one configuration into ``out``."""
    for i in range(4):
        for j in range(4):
            out[0, i, j] = 1.0 if i == j else 0.0
    step = np.empty((4, 4))
    for k in range(terms.shape[0]):
        col = index[k]
        v = q[col] if col >= 0 else 0.0
        if prismatic[k]:
            f1, f2 = v, 0.0
        else:
            f1, f2 = np.sin(v), 1.0 - np.cos(v)
        for i in range(4):
            for j in range(4):
                step[i, j] = terms[k, 0, i, j] + f1 * terms[k, 1, i, j] + f2 * terms[k, 2, i, j]
        for i in range(3):
            for j in range(4):
                acc = 0.0
                for m in range(4):
                    acc += out[k, i, m] * step[m, j]
                out[k + 1, i, j] = acc
        out[k + 1, 3, 0] = 0.0
        out[k + 1, 3, 1] = 0.0
        out[k + 1, 3, 2] = 0.0
        out[k + 1, 3, 3] = 1.0


@njit(cache=True)
def _place(f, local, out, row):
    for a in range(3):
        out[row, a] = f[a, 0] * local[0] + f[a, 1] * local[1] + f[a, 2] * local[2] + f[a, 3]


@njit(cache=True)
def _box_d2(p, box, b):
    """Squared distance from point p to box b (0 inside)."""
    d2 = 0.0
    for a in range(3):
        x = (
            (p[0] - box[b, 0]) * box[b, 3 + a]
            + (p[1] - box[b, 1]) * box[b, 6 + a]
            + (p[2] - box[b, 2]) * box[b, 9 + a]
        )
        e = abs(x) - box[b, 12 + a]
        if e > 0.0:
            d2 += e * e
    return d2


@njit(cache=True)
def _cyl_d2(p, cyl, k):
    """Squared distance from point p to cylinder k (0 inside)."""
    rx = p[0] - cyl[k, 0]
    ry = p[1] - cyl[k, 1]
    rz = p[2] - cyl[k, 2]
    ax = rx * cyl[k, 3] + ry * cyl[k, 4] + rz * cyl[k, 5]
    dr = np.sqrt(max(rx * rx + ry * ry + rz * rz - ax * ax, 0.0)) - cyl[k, 6]
    dz = abs(ax) - cyl[k, 7]
    d2 = 0.0
    if dr > 0.0:
        d2 += dr * dr
    if dz > 0.0:
        d2 += dz * dz
    return d2


@njit(cache=True)
def _d2(a, b):
    dx = a[0] - b[0]
    dy = a[1] - b[1]
    dz = a[2] - b[2]
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def _outer_clear(
    link, centre, radius, floor, first, bound, box, box_tested, cyl, cyl_tested, pairs,
    frames, c, bc,
):  # fmt: skip
    """Do the covering spheres clear everything (the configuration is free)?"""
    n_shapes = bound.shape[0]
    for h in range(n_shapes):
        _place(frames[link[first[h]]], bound[h], bc, h)
        for s in range(first[h], first[h + 1]):
            _place(frames[link[s]], centre[s], c, s)
            if floor[h] and c[s, 2] <= radius[s]:
                return False
    for b in range(box.shape[0]):
        for h in range(n_shapes):
            if not box_tested[b, h]:
                continue
            need = bound[h, 3] + box[b, 15]
            if _box_d2(bc[h], box, b) > need * need:
                continue
            for s in range(first[h], first[h + 1]):
                need = radius[s] + box[b, 15]
                if _box_d2(c[s], box, b) <= need * need:
                    return False
    for k in range(cyl.shape[0]):
        for h in range(n_shapes):
            if not cyl_tested[k, h]:
                continue
            need = bound[h, 3] + cyl[k, 8]
            if _cyl_d2(bc[h], cyl, k) > need * need:
                continue
            for s in range(first[h], first[h + 1]):
                need = radius[s] + cyl[k, 8]
                if _cyl_d2(c[s], cyl, k) <= need * need:
                    return False
    for p in range(pairs.shape[0]):
        ha, hb = pairs[p, 0], pairs[p, 1]
        need = bound[ha, 3] + bound[hb, 3]
        if _d2(bc[ha], bc[hb]) > need * need:
            continue
        for sa in range(first[ha], first[ha + 1]):
            for sb in range(first[hb], first[hb + 1]):
                need = radius[sa] + radius[sb]
                if _d2(c[sa], c[sb]) <= need * need:
                    return False
    return True


@njit(cache=True)
def _inner_hit(
    link, centre, radius, floor, first, box, box_tested, cyl, cyl_tested, pairs, slack,
    frames, c,
):  # fmt: skip
    """Does an inner sphere penetrate something deeper than ``slack`` (the configuration
    is in collision)?"""
    n_shapes = first.shape[0] - 1
    for h in range(n_shapes):
        for s in range(first[h], first[h + 1]):
            _place(frames[link[s]], centre[s], c, s)
            if floor[h] and c[s, 2] < radius[s] - slack:
                return True
    for b in range(box.shape[0]):
        for h in range(n_shapes):
            if not box_tested[b, h]:
                continue
            for s in range(first[h], first[h + 1]):
                reach = radius[s] - slack
                if reach > 0.0 and _box_d2(c[s], box, b) < reach * reach:
                    return True
    for k in range(cyl.shape[0]):
        for h in range(n_shapes):
            if not cyl_tested[k, h]:
                continue
            for s in range(first[h], first[h + 1]):
                reach = radius[s] - slack
                if reach > 0.0 and _cyl_d2(c[s], cyl, k) < reach * reach:
                    return True
    for p in range(pairs.shape[0]):
        ha, hb = pairs[p, 0], pairs[p, 1]
        for sa in range(first[ha], first[ha + 1]):
            for sb in range(first[hb], first[hb + 1]):
                reach = radius[sa] + radius[sb] - slack
                if reach > 0.0 and _d2(c[sa], c[sb]) < reach * reach:
                    return True
    return False


@njit(cache=True)
def _status(
    q, terms, index, prismatic, link, centre, radius, floor, first, bound,
    in_link, in_centre, in_radius, in_first,
    box, box_tested, cyl, cyl_tested, pairs, slack, frames, c, bc, ci,
):  # fmt: skip
    """1: proven free; -1: proven in collision; 0: neither (needs the exact check)."""
    _frames(q, terms, index, prismatic, frames)
    if _outer_clear(
        link, centre, radius, floor, first, bound, box, box_tested, cyl, cyl_tested, pairs,
        frames, c, bc,
    ):  # fmt: skip
        return 1
    if _inner_hit(
        in_link, in_centre, in_radius, floor, in_first, box, box_tested, cyl, cyl_tested,
        pairs, slack, frames, ci,
    ):  # fmt: skip
        return -1
    return 0


@njit(cache=True)
def status(
    q, terms, index, prismatic, link, centre, radius, floor, first, bound,
    in_link, in_centre, in_radius, in_first,
    box, box_tested, cyl, cyl_tested, pairs, slack,
):  # fmt: skip
    """Per configuration of ``q`` (N, dof): 1 proven free, -1 proven in collision, 0
    neither (:func:`status_moving` with nothing moving)."""
    none = np.empty(0, np.int64)
    return status_moving(
        q, terms, index, prismatic, link, centre, radius, floor, first, bound,
        in_link, in_centre, in_radius, in_first,
        box, box_tested, cyl, cyl_tested, pairs, slack,
        none, np.empty((q.shape[0], 0, 16)), none, np.empty((q.shape[0], 0, 9)),
        none, np.empty((q.shape[0], 3)),
    )  # fmt: skip


@njit(cache=True)
def status_moving(
    q, terms, index, prismatic, link, centre, radius, floor, first, bound,
    in_link, in_centre, in_radius, in_first,
    box, box_tested, cyl, cyl_tested, pairs, slack,
    moved_box, boxes_at, moved_cyl, cyls_at, pad_box, pads_at,
):  # fmt: skip
    """:func:`status` of configuration i (N, dof) with part of the world where it is at
    that configuration's time: the rows ``moved_box`` of ``box`` set to ``boxes_at[i]``
    (N, k, 16), the rows ``moved_cyl`` of ``cyl`` to ``cyls_at[i]`` (N, m, 9), and the
    boxes ``pad_box`` centred at ``pads_at[i]`` (N, 3) m. Written in place: the world is
    left as at the last configuration."""
    out = np.zeros(q.shape[0], np.int8)
    frames = np.empty((terms.shape[0] + 1, 4, 4))
    c = np.empty((centre.shape[0], 3))
    bc = np.empty((bound.shape[0], 3))
    ci = np.empty((in_centre.shape[0], 3))
    for i in range(q.shape[0]):
        for j in range(moved_box.shape[0]):
            box[moved_box[j], :] = boxes_at[i, j]
        for j in range(moved_cyl.shape[0]):
            cyl[moved_cyl[j], :] = cyls_at[i, j]
        for j in range(pad_box.shape[0]):
            box[pad_box[j], 0:3] = pads_at[i]
        out[i] = _status(
            q[i], terms, index, prismatic, link, centre, radius, floor, first, bound,
            in_link, in_centre, in_radius, in_first,
            box, box_tested, cyl, cyl_tested, pairs, slack, frames, c, bc, ci,
        )  # fmt: skip
    return out


@njit(cache=True)
def _sphere_status(q, robot, world, slack, scratch):
    """:func:`_status` of one configuration with the argument tuples of
    :meth:`dyngrasp.planning.scene.PlanningScene.kernel_args`."""
    (
        terms, index, prismatic, link, centre, radius, floor, first, bound,
        in_link, in_centre, in_radius, in_first,
    ) = robot  # fmt: skip
    box, box_tested, cyl, cyl_tested, pairs = world
    frames, c, bc, ci, _ = scratch
    return _status(
        q, terms, index, prismatic, link, centre, radius, floor, first, bound,
        in_link, in_centre, in_radius, in_first,
        box, box_tested, cyl, cyl_tested, pairs, slack, frames, c, bc, ci,
    )  # fmt: skip


@njit(cache=True)
def work_arrays(robot, dof):
    """Work arrays of :func:`_sphere_status` (frames, sphere centres) and a configuration."""
    return (
        np.empty((robot[0].shape[0] + 1, 4, 4)),
        np.empty((robot[4].shape[0], 3)),
        np.empty((robot[8].shape[0], 3)),
        np.empty((robot[10].shape[0], 3)),
        np.empty(dof),
    )


# ---------------------------------------------------------------------------- exact check
#: The exact checks compiled code calls back into (through numba's object mode): a key
#: of :func:`register_exact` -> weak reference to an object with
#: ``_exact_free(q, ignore_target) -> bool``.
_EXACT: dict[int, weakref.ref] = {}
_KEYS = itertools.count()


def register_exact(checker) -> int:
    """A key under which compiled code reaches ``checker._exact_free`` (dropped when the
    checker is garbage-collected, or by :func:`unregister_exact`)."""
    key = next(_KEYS)
    _EXACT[key] = weakref.ref(checker)
    weakref.finalize(checker, unregister_exact, key)
    return key


def unregister_exact(key: int) -> None:
    _EXACT.pop(key, None)


def _exact_free(key: int, q: np.ndarray, ignore_target: bool) -> bool:
    return bool(_EXACT[key]()._exact_free(q, ignore_target))


def _now() -> float:
    return time.perf_counter()


# ---------------------------------------------------------------------------- edges
@njit(cache=True)
def bisection_order(n):
    """The indices 1..n (int64) in coarse-to-fine order: n first (the far endpoint), then
    the midpoints of ever finer halvings of [0, n]."""
    out = np.empty(n, np.int64)
    out[0] = n
    k = 1
    lo = np.empty(n + 2, np.int64)
    hi = np.empty(n + 2, np.int64)
    nlo = np.empty(n + 2, np.int64)
    nhi = np.empty(n + 2, np.int64)
    lo[0], hi[0], m = 0, n, 1
    while m > 0:
        mm = 0
        for i in range(m):
            if hi[i] - lo[i] < 2:
                continue
            mid = (lo[i] + hi[i]) // 2
            out[k] = mid
            k += 1
            nlo[mm], nhi[mm] = lo[i], mid
            nlo[mm + 1], nhi[mm + 1] = mid, hi[i]
            mm += 2
        lo, nlo = nlo, lo
        hi, nhi = nhi, hi
        m = mm
    return out


@njit(cache=True)
def edge_free(a, b, step, refine, spheres_on, robot, world, slack, key, ignore_target, scratch):
    """(free, configurations checked) of the straight edge a -> b (rad), ``a`` not
    checked: the configurations ``a + (k / n) (b - a)``, ``n`` the number of steps of at
    most ``step`` (rad, max over joints) times ``refine``, ``k`` in :func:`bisection_order`
    (with ``refine`` > 1 only those a ``refine`` times coarser grid lacks), stopping at
    the first in collision. The sphere filter's verdicts stand (when ``spheres_on``); the
    rest get the exact check registered under ``key``."""
    dof = a.shape[0]
    span = 0.0
    for j in range(dof):
        span = max(span, abs(b[j] - a[j]))
    n = max(1, int(np.ceil(span / step))) * refine
    order = bisection_order(n)
    q = scratch[4]
    checked = 0
    for i in range(n):
        k = order[i]
        if refine > 1 and k % refine == 0:
            continue
        f = k / n
        for j in range(dof):
            q[j] = a[j] + f * (b[j] - a[j])
        checked += 1
        st = _sphere_status(q, robot, world, slack, scratch) if spheres_on else 0
        if st == 1:
            continue
        if st < 0:
            return False, checked
        with objmode(ok="boolean"):
            ok = _exact_free(key, q, ignore_target)
        if not ok:
            return False, checked
    return True, checked


# ---------------------------------------------------------------------------- RRT-Connect
_TRAPPED, _ADVANCED, _REACHED = 0, 1, 2
#: Iterations between two looks at the clock.
_CLOCK_EVERY = 4


@njit(cache=True)
def _nearest(tq, n, q):
    best, best_d = 0, np.inf
    for i in range(n):
        d = 0.0
        for j in range(q.shape[0]):
            x = tq[i, j] - q[j]
            d += x * x
        if d < best_d:
            best, best_d = i, d
    return best


@njit(cache=True)
def _add(tq, tp, n, q, parent):
    """Node ``q`` with ``parent`` appended to the tree (tq, tp) of ``n`` nodes; the
    arrays are doubled when full. Returns (tq, tp, n + 1)."""
    if n == tq.shape[0]:
        bigger_q = np.empty((2 * n, tq.shape[1]))
        bigger_p = np.empty(2 * n, np.int64)
        bigger_q[:n] = tq
        bigger_p[:n] = tp
        tq, tp = bigger_q, bigger_p
    tq[n] = q
    tp[n] = parent
    return tq, tp, n + 1


@njit(cache=True)
def _extend(tq, tp, n, q, step, edge_step, spheres_on, robot, world, slack, key, ignore, scratch):
    """One RRT extension of the tree toward ``q``: (status, node, tq, tp, n, checked)."""
    i = _nearest(tq, n, q)
    d = q - tq[i]
    dist = np.sqrt(np.sum(d * d))
    if dist < 1e-12:
        return _REACHED, i, tq, tp, n, 0
    if dist > step:
        b = tq[i] + d * (step / dist)
        status = _ADVANCED
    else:
        b = q.copy()
        status = _REACHED
    ok, checked = edge_free(
        tq[i], b, edge_step, 1, spheres_on, robot, world, slack, key, ignore, scratch
    )
    if not ok:
        return _TRAPPED, -1, tq, tp, n, checked
    tq, tp, n = _add(tq, tp, n, b, i)
    return status, n - 1, tq, tp, n, checked


@njit(cache=True)
def _branch_length(tp, i):
    k = 0
    while i >= 0:
        k += 1
        i = tp[i]
    return k


@njit(cache=True)
def _joined(qs, ps, i_s, qg, pg, i_g):
    """The path root(start tree) -> node i_s, then node i_g of the goal tree -> its root
    (the two nodes are the same configuration, kept once)."""
    ns, ng = _branch_length(ps, i_s), _branch_length(pg, i_g)
    path = np.empty((ns + ng - 1, qs.shape[1]))
    k, i = ns - 1, i_s
    while i >= 0:
        path[k] = qs[i]
        k -= 1
        i = ps[i]
    k, i = ns, pg[i_g]
    while i >= 0:
        path[k] = qg[i]
        k += 1
        i = pg[i]
    return path


@njit(cache=True)
def _tree(chain):
    n = chain.shape[0]
    tq = np.empty((max(256, 2 * n), chain.shape[1]))
    tp = np.empty(tq.shape[0], np.int64)
    for k in range(n):
        tq[k] = chain[k]
        tp[k] = k - 1
    return tq, tp, n


@njit(cache=True)
def rrt_connect(
    start_chain, goal_chain, targets, lo, hi, step, edge_step, max_iters, max_checks,
    deadline, rng, spheres_on, robot, world, slack, key, ignore_target,
):  # fmt: skip
    """Bidirectional RRT-Connect in joint space (rad).

    The start tree begins as ``start_chain`` (M, dof), a chain rooted at the start whose
    edges are free, the goal tree as ``goal_chain`` rooted at the goal. Each iteration
    draws a configuration, ``targets`` (T, dof) first in order, then uniformly in the
    box [lo, hi], extends one tree toward it by at most ``step`` (rad, Euclidean) and
    connects the other tree to the new node; the trees swap roles every iteration. Edges
    are checked by :func:`edge_free` at ``edge_step``. Stops after ``max_iters``
    iterations, after the iteration in which the configurations checked reach
    ``max_checks``, or at ``deadline`` (``time.perf_counter`` s). Draws come from ``rng`` (a
    numpy Generator, advanced as ``rng.uniform(lo, hi)`` per draw would advance it).

    Returns (path (K, dof) start -> goal, K = 0 on failure; iterations; configurations
    checked)."""
    dof = start_chain.shape[1]
    scratch = work_arrays(robot, dof)
    qa, pa, na = _tree(start_chain)
    qb, pb, nb = _tree(goal_chain)
    a_is_start = True
    q_rand = np.empty(dof)
    it = checks = used = 0
    while it < max_iters and checks < max_checks:
        if it % _CLOCK_EVERY == 0:
            with objmode(now="float64"):
                now = _now()
            if now >= deadline:
                break
        it += 1
        if used < targets.shape[0]:
            q_rand[:] = targets[used]
            used += 1
        else:
            for j in range(dof):
                q_rand[j] = rng.uniform(lo[j], hi[j])
        status, new, qa, pa, na, k = _extend(
            qa, pa, na, q_rand, step, edge_step, spheres_on, robot, world, slack, key,
            ignore_target, scratch,
        )  # fmt: skip
        checks += k
        if status != _TRAPPED:
            q_new = qa[new].copy()
            status_b = _ADVANCED
            new_b = -1
            while status_b == _ADVANCED:
                status_b, new_b, qb, pb, nb, k = _extend(
                    qb, pb, nb, q_new, step, edge_step, spheres_on, robot, world, slack,
                    key, ignore_target, scratch,
                )  # fmt: skip
                checks += k
            if status_b == _REACHED:
                if a_is_start:
                    return _joined(qa, pa, new, qb, pb, new_b), it, checks
                return _joined(qb, pb, new_b, qa, pa, new), it, checks
        qa, qb = qb, qa
        pa, pb = pb, pa
        na, nb = nb, na
        a_is_start = not a_is_start
    return np.empty((0, dof)), it, checks
