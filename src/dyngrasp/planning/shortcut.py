"""Path shortcutting in joint space through an :class:`~dyngrasp.planning.collision.EdgeChecker`.

A path is a waypoint array (K, dof) in radians, joined by straight joint-space edges.
:func:`shortcut` first merges collinear waypoints and drops redundant ones greedily, then
tries random shortcuts (two random points on the path, each anywhere along an edge, joined
by a straight edge that replaces the stretch between them when it is collision-free) and
ends with another redundancy pass. Every edge that enters the result is checked by
:meth:`EdgeChecker.edge_free`, so the result is collision-free at the checker's
resolution whenever the input was; every replacement is a chord of the stretch it
replaces, so the Euclidean joint-space length never grows. The result depends only on
the input and the draws of ``rng``.
"""

from __future__ import annotations

import numpy as np

from dyngrasp.planning.collision import CollisionChecker, EdgeChecker


def path_length(path: np.ndarray) -> float:
    """Euclidean joint-space length (rad) of a waypoint path (K, dof)."""
    path = np.asarray(path, float)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def remove_redundant(path: np.ndarray, checker: EdgeChecker) -> np.ndarray:
    """Greedy visibility pass: from each kept waypoint jump to the farthest later waypoint
    it sees (farthest first, so each kept waypoint costs one free-edge check and the
    blocked ones usually fail after a few configurations)."""
    path = _dedupe(path)
    if len(path) <= 2:
        return path
    kept = [0]
    while kept[-1] < len(path) - 1:
        i = kept[-1]
        j = len(path) - 1
        while j > i + 1 and not checker.edge_free(path[i], path[j]):
            j -= 1
        kept.append(j)
    return path[kept]


def shortcut(
    path: np.ndarray,
    scene: CollisionChecker | EdgeChecker,
    rng: np.random.Generator,
    iters: int = 8,
    ignore_target: bool = False,
) -> np.ndarray:
    """A shorter collision-free path (K', dof) with the same endpoints as ``path`` (K, dof).

    ``iters`` random shortcut attempts between the two redundancy passes; attempts stop
    early once the path is a single edge. ``scene`` may be an :class:`EdgeChecker` to
    accumulate its check count.
    """
    checker = scene if isinstance(scene, EdgeChecker) else EdgeChecker(scene, ignore_target)
    path = remove_redundant(merge_collinear(np.asarray(path, float)), checker)
    changed = False
    for _ in range(iters):
        if len(path) <= 2:
            break
        new = _random_shortcut(path, checker, rng)
        changed = changed or new is not path
        path = new
    return remove_redundant(path, checker) if changed else path


def merge_collinear(path: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Drop interior waypoints lying on the straight edge between their neighbours and
    between them (no check needed: the merged edge is the union of the two)."""
    path = _dedupe(path)
    if len(path) <= 2:
        return path
    kept = [path[0]]
    for i in range(1, len(path) - 1):
        a, b, c = kept[-1], path[i], path[i + 1]
        u, w = b - a, c - b
        nu, nw = np.linalg.norm(u), np.linalg.norm(w)
        if nu > 0 and nw > 0 and u @ w >= (1 - tol) * nu * nw:
            continue
        kept.append(b)
    kept.append(path[-1])
    return np.array(kept)


def _random_shortcut(path: np.ndarray, checker: EdgeChecker, rng: np.random.Generator):
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    s1, s2 = np.sort(rng.uniform(0.0, total, 2))
    i = min(int(np.searchsorted(cum, s1, side="right")) - 1, len(seg) - 1)
    j = min(int(np.searchsorted(cum, s2, side="right")) - 1, len(seg) - 1)
    if j <= i:
        return path
    a = path[i] + (s1 - cum[i]) / max(seg[i], 1e-12) * (path[i + 1] - path[i])
    b = path[j] + (s2 - cum[j]) / max(seg[j], 1e-12) * (path[j + 1] - path[j])
    if not checker.edge_free(a, b):
        return path
    return _dedupe(np.vstack([path[: i + 1], a, b, path[j + 1 :]]))


def _dedupe(path: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Drop waypoints within ``tol`` (rad, max over joints) of the previous kept one; both
    endpoints stay."""
    if len(path) <= 2:
        return path
    out = [path[0]]
    for q in path[1:-1]:
        if np.max(np.abs(q - out[-1])) > tol:
            out.append(q)
    if len(out) > 1 and np.max(np.abs(path[-1] - out[-1])) <= tol:
        out[-1] = path[-1]
    else:
        out.append(path[-1])
    return np.array(out)
