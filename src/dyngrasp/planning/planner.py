"""A seeded bidirectional RRT-Connect in joint space (the paper, Sec. IV-D).

The paper seeds each plan with the previous time step's solution, "a new trajectory that
is close to the previous plan and prevents fluctuation". :class:`SeededPlanner` does so in
three stages, cheapest first:

1. **Direct edge.** The straight joint-space edge start -> goal; while the object moves in
   free space this is usually the answer.
2. **Retarget** (``seeded_used='retarget'``). The previous path, cut where the new start
   projects onto it, with its last waypoint (the old goal) replaced by the new goal, or
   kept with the new goal appended: ``[start, seed[j+1:-1], goal]`` then
   ``[start, seed[j+1:], goal]``. If every edge is free it is shortcut and returned.
3. **Seeded trees** (``seeded_used='tree'``). RRT-Connect whose start tree begins as the
   chain start -> seed waypoints that stays free (the valid prefix of the retargeted
   path) and whose goal tree begins as the valid suffix walked back from the goal; the
   remaining free seed waypoints are the first sampling targets. The search only has to
   bridge the part of the old path the moved scene invalidated.

With ``seeding=False`` or no seed path, stage 3 runs on bare trees
(``seeded_used='none'``): the "No Traj. Seeding" ablation. Every result is shortcut
(:mod:`dyngrasp.planning.shortcut`; fewer attempts for a retargeted path, which was
shortcut when it was planned).

Validation: the search checks edges at ``EDGE_STEP_RAD``, which can miss a contact that
lies between two checked configurations (a finger grazing the target or the 2 cm slab).
Every edge of the result is therefore re-checked on a grid ``VALIDATE_REFINE`` times
finer; an edge that fails is replaced by a detour searched at half the step; if no detour
is found, the whole plan is searched again at half the step.

Configuration space: the robot's joint limits (rad); continuous joints carry their
``[-2 pi, 2 pi]`` planning range, so no angle wrapping happens and a path's joint values
are commanded as they are. Samples are drawn from the limits intersected with the box
spanned by start, goal and seed widened by ``pi`` on each joint (every joint may still
turn half a revolution past either end). Edges are checked at ``EDGE_STEP_RAD`` (max over
joints) in bisection order; tree nodes are at most ``step_rad`` (Euclidean, rad) apart.

The RRT-Connect search itself runs compiled (:func:`dyngrasp.planning.compiled.rrt_connect`,
numba): the same algorithm draw for draw as a Python loop over the same ``rng``, measured
at half the time of that loop on the hardest Mico problems of the benchmark (whose
Python loop cost about 30 us per extension, more than its collision checks).

Budget: ``max_checks`` caps the configurations one plan checks, the bound on its time
(each check costs a few us); a search stops after the iteration that reaches it, and the
plan then fails as ``capped``. The direct edge, the retarget, the shortcut and the
validation are counted against it but never cut short (each is bounded by the path's
length). Determinism: the result is a function of the inputs and the draws of ``rng``, as
long as the wall-clock cap ``max_time_s`` does not bind (``max_iters`` and ``max_checks``
are the deterministic caps).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from dyngrasp.planning import compiled
from dyngrasp.planning.collision import EDGE_STEP_RAD, CollisionChecker, EdgeChecker
from dyngrasp.planning.shortcut import shortcut
from dyngrasp.robots import RobotSpec

#: A returned path is re-checked on a grid this many times finer than its edges were.
VALIDATE_REFINE = 2
#: Largest distance (rad, Euclidean) between a tree node and its parent. 0.5 checks fewer
#: configurations on the 200 problems of ``dyngrasp bench planning`` (Mico 99th percentile
#: 1966 against 4956; UR5 873 against 934) but lost Mico top-slab trials with seeding: of
#: the 140 ``rm`` trials, 14 succeeded with 1.0 and failed with 0.5 and 3 the other way
#: (0.714 against 0.793), and 1.0 recovered 10 of those 14 when re-run.
TREE_STEP_RAD = 1.0
#: ``max_checks`` as the compiled search takes "no cap".
_NO_CAP = 2**62


@dataclass(frozen=True)
class PlanResult:
    """A plan: ``path`` (K, dof) waypoints (rad) from start to goal, or None on failure;
    ``seeded_used`` which seeding produced it ('retarget', 'tree' or 'none'); ``iters``
    RRT-Connect iterations; ``checks`` configurations collision-checked (the shortcut's
    included); ``time_s`` wall time (s); ``capped``: the plan failed because a search
    reached a cap (``max_checks``, ``max_iters`` or ``max_time_s``), not because its
    start or goal is not free."""

    path: np.ndarray | None
    seeded_used: str
    iters: int
    checks: int
    time_s: float
    capped: bool = False

    @property
    def success(self) -> bool:
        return self.path is not None


class SeededPlanner:
    """Seeded RRT-Connect over ``scene`` for ``robot``.

    ``rng`` (Generator or seed) drives sampling and shortcutting; ``max_time_s`` (s) and
    ``max_iters`` cap each search, ``max_checks`` the configurations checked per plan (0:
    no cap); ``step_rad`` (rad, Euclidean) is the tree's extension
    step; ``shortcut_iters`` random shortcut attempts; ``edge_step_rad`` (rad, max over
    joints) the spacing of the configurations checked on an edge; ``seeding=False``
    ignores seed paths; ``ignore_target`` plans without the target body (the final
    approach).
    """

    def __init__(
        self,
        scene: CollisionChecker,
        robot: RobotSpec,
        rng: np.random.Generator | int | None = None,
        max_time_s: float = 0.25,
        max_iters: int = 3000,
        max_checks: int = 0,
        step_rad: float = TREE_STEP_RAD,
        shortcut_iters: int = 8,
        edge_step_rad: float = EDGE_STEP_RAD,
        seeding: bool = True,
        ignore_target: bool = False,
    ) -> None:
        self.scene = scene
        self.robot = robot
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.max_time_s = float(max_time_s)
        self.max_iters = int(max_iters)
        self.max_checks = int(max_checks)
        self.step = float(step_rad)
        self.edge_step = float(edge_step_rad)
        self.shortcut_iters = int(shortcut_iters)
        self.seeding = bool(seeding)
        self.ignore_target = bool(ignore_target)
        #: Whether a search of the running plan stopped at a cap without a path.
        self._capped = False

    # ------------------------------------------------------------------ entry point
    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        seed_path: np.ndarray | None = None,
        deadline: float | None = None,
    ) -> PlanResult:
        """A collision-free path start (dof,) -> goal (dof,), seeded by ``seed_path``
        (K, dof), the previous plan, when seeding is on. Start and goal must be within the
        joint limits and collision-free, else the plan fails at once. The search stops at
        ``max_time_s`` after the call or at ``deadline`` (``time.perf_counter()`` s),
        whichever is first."""
        t0 = time.perf_counter()
        stop = t0 + self.max_time_s if deadline is None else min(t0 + self.max_time_s, deadline)
        start = np.asarray(start, float)
        goal = np.asarray(goal, float)
        chk = EdgeChecker(self.scene, self.ignore_target, self.edge_step)
        lo, hi = self.robot.lower, self.robot.upper
        inside = np.all((start >= lo - 1e-9) & (start <= hi + 1e-9)) and np.all(
            (goal >= lo - 1e-9) & (goal <= hi + 1e-9)
        )
        if not inside or not np.all(chk.free(np.stack([start, goal]))):
            return PlanResult(None, "none", 0, chk.checks, time.perf_counter() - t0)
        seed = None
        if self.seeding and seed_path is not None and len(seed_path) >= 2:
            seed = np.asarray(seed_path, float)
        iters, used = 0, "none"
        # A path failing validation is repaired edge by edge; if that fails it is planned
        # again with edges checked twice as finely.
        for step in (self.edge_step, 0.5 * self.edge_step):
            chk.step_rad = step
            self._capped = False
            path, used, it = self._search(chk, stop, start, goal, seed)
            iters += it
            if path is None:
                break
            n_short = self.shortcut_iters // 4 if used == "retarget" else self.shortcut_iters
            path = shortcut(path, chk, self.rng, n_short)
            path, it = self._validated(chk, stop, path)
            iters += it
            if path is not None:
                return PlanResult(path, used, iters, chk.checks, time.perf_counter() - t0)
        capped = self._capped
        return PlanResult(None, used, iters, chk.checks, time.perf_counter() - t0, capped)

    def _validated(self, chk, stop, path) -> tuple[np.ndarray | None, int]:
        """``path`` with every edge free on a ``VALIDATE_REFINE`` times finer grid; an edge
        that is not is replaced by a detour planned at half the step and validated the same
        way. (None, iterations) if a detour is not found."""
        out = [path[0]]
        iters = 0
        for a, b in zip(path[:-1], path[1:], strict=True):
            if chk.edge_free(a, b, refine=VALIDATE_REFINE):
                out.append(b)
                continue
            step = chk.step_rad
            chk.step_rad = 0.5 * step
            try:
                sub, it = self._rrt_connect(chk, stop, a, b, [a], [b], [])
                iters += it
                if sub is None:
                    return None, iters
                sub = shortcut(sub, chk, self.rng, 0)
                if not all(
                    chk.edge_free(x, y, refine=VALIDATE_REFINE)
                    for x, y in zip(sub[:-1], sub[1:], strict=True)
                ):
                    return None, iters
            finally:
                chk.step_rad = step
            out.extend(sub[1:])
        return np.array(out), iters

    def _search(self, chk, stop, start, goal, seed) -> tuple[np.ndarray | None, str, int]:
        """(path, seeding used, iterations) before shortcutting."""
        if chk.edge_free(start, goal):
            return np.stack([start, goal]), "none", 0
        if seed is None:
            path, iters = self._rrt_connect(chk, stop, start, goal, [start], [goal], [])
            return path, "none", iters
        return self._seeded(chk, stop, start, goal, seed)

    # ------------------------------------------------------------------ seeding
    def _seeded(self, chk, stop, start, goal, seed) -> tuple[np.ndarray | None, str, int]:
        j = _nearest_segment(seed, start)
        middle = seed[j + 1 : -1]
        free_mid = chk.free(middle) if len(middle) else np.zeros(0, bool)
        old_goal_free = bool(chk.free(seed[-1])[0])
        # Nodes: 0 = start, 1..m = middle waypoints, m+1 = old goal, m+2 = goal.
        m = len(middle)
        cache: dict[tuple[int, int], bool] = {(0, m + 2): False}
        nodes = np.vstack([start, middle, seed[-1], goal])
        ok_node = np.concatenate([[True], free_mid, [old_goal_free], [True]])

        def edge(a: int, b: int) -> bool:
            key = (a, b)
            if key not in cache:
                cache[key] = bool(ok_node[a] and ok_node[b]) and chk.edge_free(nodes[a], nodes[b])
            return cache[key]

        def chain_ok(idx: list[int]) -> bool:
            return all(edge(a, b) for a, b in zip(idx[:-1], idx[1:], strict=True))

        replace = [0, *range(1, m + 1), m + 2]
        append = [0, *range(1, m + 2), m + 2]
        for idx in (replace, append):
            if all(ok_node[idx]) and chain_ok(idx):
                return nodes[idx], "retarget", 0
        # Valid prefix from the start and valid suffix back from the goal, along the
        # retargeted path with the old goal kept.
        prefix = [0]
        for k in append[1:-1]:
            if not edge(prefix[-1], k):
                break
            prefix.append(k)
        suffix = [m + 2]
        for k in reversed(append[1:-1]):
            if k <= prefix[-1] or not edge(k, suffix[-1]):
                break
            suffix.append(k)
        targets = [
            nodes[k] for k in range(1, m + 2) if ok_node[k] and k not in prefix and k not in suffix
        ]
        path, iters = self._rrt_connect(
            chk, stop, start, goal, list(nodes[prefix]), list(nodes[suffix]), targets, seed
        )
        return path, "tree", iters

    # ------------------------------------------------------------------ RRT-Connect
    def _rrt_connect(
        self,
        chk: EdgeChecker,
        stop: float,
        start: np.ndarray,
        goal: np.ndarray,
        start_chain: list[np.ndarray],
        goal_chain: list[np.ndarray],
        targets: list[np.ndarray],
        seed: np.ndarray | None = None,
    ) -> tuple[np.ndarray | None, int]:
        """Bidirectional RRT-Connect (compiled: :func:`dyngrasp.planning.compiled.rrt_connect`)
        from trees initialised as the chains (each a list of configurations joined by free
        edges, rooted at start / goal); ``targets`` are sampled first, in order; the search
        stops at ``stop`` (``time.perf_counter()`` s). Returns (path or None, iterations)."""
        lo, hi = self._sampling_box(start, goal, seed)
        dof = len(start)

        def stack(qs: list[np.ndarray]) -> np.ndarray:
            return np.ascontiguousarray(np.reshape(qs, (-1, dof)), dtype=float)

        checks_left = self.max_checks - chk.checks if self.max_checks > 0 else _NO_CAP
        if checks_left <= 0:
            self._capped = True
            return None, 0
        path, iters, checks = compiled.rrt_connect(
            stack(start_chain), stack(goal_chain), stack(targets),
            np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float),
            self.step, float(chk.step_rad), self.max_iters, checks_left,
            stop, self.rng, *chk.scene.kernel_args(chk.ignore_target),
        )  # fmt: skip
        chk.count(int(checks))
        if not len(path):
            self._capped = True
            return None, int(iters)
        return path, int(iters)

    def _sampling_box(self, start, goal, seed) -> tuple[np.ndarray, np.ndarray]:
        pts = np.vstack([start, goal] + ([] if seed is None else [seed]))
        lo = np.maximum(self.robot.lower, pts.min(axis=0) - np.pi)
        hi = np.minimum(self.robot.upper, pts.max(axis=0) + np.pi)
        return lo, hi


def _nearest_segment(path: np.ndarray, q: np.ndarray) -> int:
    """Index j of the segment path[j] -> path[j+1] nearest ``q`` (Euclidean)."""
    a = path[:-1]
    d = path[1:] - a
    den = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    s = np.clip(np.einsum("ij,ij->i", q - a, d) / den, 0.0, 1.0)
    proj = a + s[:, None] * d
    return int(np.argmin(np.linalg.norm(proj - q, axis=1)))
