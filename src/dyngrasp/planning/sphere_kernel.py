"""The compiled sphere test: sphere model of a robot against world primitives, per
configuration, in numba.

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

import numpy as np
from numba import njit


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
    neither."""
    out = np.zeros(q.shape[0], np.int8)
    frames = np.empty((terms.shape[0] + 1, 4, 4))
    c = np.empty((centre.shape[0], 3))
    bc = np.empty((bound.shape[0], 3))
    ci = np.empty((in_centre.shape[0], 3))
    for i in range(q.shape[0]):
        out[i] = _status(
            q[i], terms, index, prismatic, link, centre, radius, floor, first, bound,
            in_link, in_centre, in_radius, in_first,
            box, box_tested, cyl, cyl_tested, pairs, slack, frames, c, bc, ci,
        )  # fmt: skip
    return out


@njit(cache=True)
def edge_first_unproven(
    a, b, fractions, start, terms, index, prismatic, link, centre, radius, floor, first,
    bound, in_link, in_centre, in_radius, in_first,
    box, box_tested, cyl, cyl_tested, pairs, slack,
):  # fmt: skip
    """(i, status): the first configuration ``a + f (b - a)`` of the edge a -> b, ``f``
    running through ``fractions`` from index ``start``, that the spheres do not prove
    free, and its status (-1 proven in collision, 0 unknown); (len(fractions), 1) if
    they prove all the rest free."""
    frames = np.empty((terms.shape[0] + 1, 4, 4))
    c = np.empty((centre.shape[0], 3))
    bc = np.empty((bound.shape[0], 3))
    ci = np.empty((in_centre.shape[0], 3))
    q = np.empty(a.shape[0])
    for i in range(start, fractions.shape[0]):
        f = fractions[i]
        for j in range(a.shape[0]):
            q[j] = a[j] + f * (b[j] - a[j])
        st = _status(
            q, terms, index, prismatic, link, centre, radius, floor, first, bound,
            in_link, in_centre, in_radius, in_first,
            box, box_tested, cyl, cyl_tested, pairs, slack, frames, c, bc, ci,
        )  # fmt: skip
        if st != 1:
            return i, st
    return fractions.shape[0], 1
