"""What the controller and the planner ask of a world model: is a configuration free, is
a motion free (OMPL's state validity checker and motion validator, in one interface).

:class:`CollisionChecker` is the interface; :class:`dyngrasp.planning.scene.PlanningScene`
implements it in its own PyBullet client, and a test can implement it with a few lines of
geometry. The controller and the planner import only this module, so they run without a
physics engine.

Configurations are joint vectors (rad) of the checker's robot; a motion is the straight
joint-space edge between two configurations, checked at most ``EDGE_STEP_RAD`` apart (max
over joints).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np

from dyngrasp.geometry import Pose, pose_rows

#: Largest joint-space step (rad, max over joints) between checked configurations on an edge.
EDGE_STEP_RAD = 0.05


class CollisionChecker(ABC):
    """Collision checks of one robot's configurations against a scene whose target and pad
    move between queries (placed at their estimated or predicted poses).

    ``checks`` counts the configurations checked. Implementations provide
    :meth:`set_target`, :meth:`set_pad`, :meth:`_exact_free`, and optionally a cheap
    :meth:`status` that decides most configurations without it; the rest derive from them
    and may be overridden with faster versions.
    """

    checks: int = 0
    #: Penetration (m) tolerated between the robot and the target or pad by default.
    margin: float = 0.0
    #: Distance (m) the robot must keep from the target: 0 except inside
    #: :meth:`free_moving` called with ``clearance_m``.
    target_clearance: float = 0.0

    @abstractmethod
    def set_target(self, name: str, pose: Pose | None) -> None:
        """Place the target object ``name`` (registry name) at ``pose`` (world frame);
        None removes it."""

    @abstractmethod
    def set_pad(self, position: np.ndarray | None) -> None:
        """Place the conveyor pad's centre at ``position`` (m, world); None removes it."""

    @abstractmethod
    def _exact_free(self, q: np.ndarray, ignore_target: bool) -> bool:
        """Is configuration ``q`` (dof,) free at margin :attr:`margin`? ``ignore_target``:
        contacts with the target do not count (the fingers are meant to touch it)."""

    def free(
        self, q: np.ndarray, ignore_target: bool = False, margin_m: float | None = None
    ) -> np.ndarray:
        """Collision-free flags (N,) of configurations ``q`` (N, dof) or (dof,), with
        ``margin_m`` (m) of penetration tolerated (None: :attr:`margin`)."""
        q = np.atleast_2d(q)
        with self._at_margin(margin_m):
            out = self._free_at_margin(q, ignore_target)
        self.checks += len(q)
        return out

    def free_when_asked(
        self, q: np.ndarray, ignore_target: bool = False, margin_m: float | None = None
    ) -> LazyVerdicts:
        """The flags :meth:`free` gives for configurations ``q`` (N, dof), each computed when
        it is first asked for: :meth:`status` runs on all of them now, :meth:`_exact_free`
        only on an undecided one that is asked for. For a search that stops early (the
        scene must not change while the verdicts are asked for)."""
        return LazyVerdicts(self, np.atleast_2d(q), ignore_target, margin_m)

    @contextmanager
    def _at_margin(self, margin_m: float | None) -> Iterator[None]:
        """:attr:`margin` set to ``margin_m`` (None: unchanged) inside the block."""
        if margin_m is None or margin_m == self.margin:
            yield
            return
        saved, self.margin = self.margin, margin_m
        try:
            yield
        finally:
            self.margin = saved

    def status(self, q: np.ndarray, ignore_target: bool = False) -> np.ndarray:
        """The cheap test's verdicts (N,) int8 on configurations ``q`` (N, dof) at
        :attr:`margin`: 1 proven free, -1 proven colliding, 0 undecided (for
        :meth:`_exact_free`). Here every one undecided (a checker with a cheap test, such
        as a sphere filter, overrides it)."""
        return np.zeros(len(q), np.int8)

    def clear_of_target_shape(self, q: np.ndarray, margin_m: float) -> bool:
        """Does configuration ``q`` (dof,) penetrate the placed target's own shape, the
        geometry its grasps were sampled against, by at most ``margin_m`` (m)? Only the
        target counts. Here the target is checked as the checker models it, everything
        else included (a checker whose planning model of the target is coarser than its
        shape overrides it)."""
        return bool(self.free(q, margin_m=margin_m)[0])

    def free_moving(
        self,
        q: np.ndarray,
        name: str,
        poses: Sequence[Pose] | np.ndarray,
        pads: np.ndarray,
        ignore_target: bool = False,
        clearance_m: float = 0.0,
    ) -> np.ndarray:
        """Collision-free flags (N,) of configurations ``q`` (N, dof), configuration k
        checked with the target ``name`` at ``poses[k]`` (a :class:`Pose`, or a row of
        :func:`~dyngrasp.geometry.pose_rows`) and the pad centre at
        ``pads[k]`` (m, (N, 3)), as the target moves along a timed trajectory; the target
        and pad are left at the last pose. ``clearance_m`` (m): a configuration closer
        than this to the target counts as colliding with it (not with ``ignore_target``).
        Here one placement and check at a time (a checker with a faster test overrides
        it)."""
        q = np.atleast_2d(q)
        out = np.empty(len(q), bool)
        saved, self.target_clearance = self.target_clearance, 0.0 if ignore_target else clearance_m
        try:
            for k, (x, row, pad) in enumerate(zip(q, pose_rows(poses), pads, strict=True)):
                self.set_target(name, Pose.from_list(row))
                self.set_pad(np.asarray(pad, float))
                out[k] = self.free(x, ignore_target)[0]
        finally:
            self.target_clearance = saved
        return out

    def _free_at_margin(self, q: np.ndarray, ignore_target: bool) -> np.ndarray:
        """Collision-free flags (N,) of configurations ``q`` (N, dof) at :attr:`margin`:
        :meth:`status`'s verdicts, and :meth:`_exact_free` for those it leaves undecided."""
        st = self.status(q, ignore_target)
        out = st > 0
        for i in np.flatnonzero(st == 0):
            out[i] = self._exact_free(q[i], ignore_target)
        return out

    def edge_all_free(
        self,
        a: np.ndarray,
        b: np.ndarray,
        step_rad: float = EDGE_STEP_RAD,
        refine: int = 1,
        ignore_target: bool = False,
    ) -> tuple[bool, int]:
        """(are all configurations of the edge a -> b free, how many were checked): the
        configurations :func:`edge_fractions` gives, ``a`` itself not checked, in bisection
        order, stopping at the first in collision."""
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        checked = 0
        for s in edge_fractions(a, b, step_rad, refine):
            checked += 1
            if not self.free(a + s * (b - a), ignore_target)[0]:
                return False, checked
        return True, checked

    def edge_free(self, a: np.ndarray, b: np.ndarray, ignore_target: bool = False) -> bool:
        """Is the straight joint-space segment a -> b collision-free at ``EDGE_STEP_RAD``?"""
        return (
            bool(self.free(a, ignore_target)[0])
            and self.edge_all_free(a, b, ignore_target=ignore_target)[0]
        )

    def path_free(self, path: np.ndarray, ignore_target: bool = False) -> bool:
        """Are all edges of the waypoint path (K, dof) collision-free?"""
        return all(
            self.edge_free(path[i], path[i + 1], ignore_target) for i in range(len(path) - 1)
        )

    def kernel_args(self, ignore_target: bool) -> tuple:
        """The collision arguments of the compiled edge check and search
        (:mod:`dyngrasp.planning.compiled`): here, no sphere filter, every configuration
        decided by a call back into :meth:`_exact_free`."""
        from dyngrasp.planning import compiled
        from dyngrasp.planning.spheres import kernel_args_without_spheres

        key = self.__dict__.get("_exact_key")
        if key is None:
            key = self._exact_key = compiled.register_exact(self)
        return (False, *kernel_args_without_spheres(), key, ignore_target)


class LazyVerdicts:
    """Collision-free flags of configurations (N, dof), from
    :meth:`CollisionChecker.free_when_asked`: ``verdicts[i]`` is :meth:`CollisionChecker.free`'s
    flag for configuration i, its exact check run at the first asking and kept."""

    def __init__(
        self, checker: CollisionChecker, q: np.ndarray, ignore_target: bool, margin_m: float | None
    ) -> None:
        margin_m = checker.margin if margin_m is None else margin_m
        self._checker, self._q, self._ignore, self._margin = checker, q, ignore_target, margin_m
        with checker._at_margin(margin_m):
            self._status = checker.status(q, ignore_target)
        self._exact: dict[int, bool] = {}
        checker.checks += len(q)

    def __len__(self) -> int:
        return len(self._q)

    def __getitem__(self, i: int) -> bool:
        st = self._status[i]
        if st != 0:
            return bool(st > 0)
        if i not in self._exact:
            with self._checker._at_margin(self._margin):
                self._exact[i] = bool(self._checker._exact_free(self._q[i], self._ignore))
        return self._exact[i]


class EdgeChecker:
    """Edge and configuration checks through a :class:`CollisionChecker`, with a count of
    the configurations checked.

    ``checks`` counts every configuration checked through this checker (the collision
    checker's own ``checks`` counts those of every caller).
    """

    def __init__(
        self,
        scene: CollisionChecker,
        ignore_target: bool = False,
        step_rad: float = EDGE_STEP_RAD,
    ) -> None:
        self.scene = scene
        self.ignore_target = ignore_target
        self.step_rad = step_rad
        self.checks = 0

    def free(self, q: np.ndarray) -> np.ndarray:
        """Collision-free flags (N,) of configurations (N, dof)."""
        q = np.atleast_2d(q)
        self.checks += len(q)
        return self.scene.free(q, self.ignore_target)

    def edge_free(self, a: np.ndarray, b: np.ndarray, refine: int = 1) -> bool:
        """Is the straight edge a -> b free at ``step_rad``? ``a`` is assumed free (it is
        not checked); ``b`` is checked. ``refine`` > 1 checks only the configurations a
        ``refine`` times finer grid adds (see :func:`edge_fractions`)."""
        ok, examined = self.scene.edge_all_free(a, b, self.step_rad, refine, self.ignore_target)
        self.checks += examined
        return ok

    def count(self, checked: int) -> None:
        """Count ``checked`` configurations checked for this checker by compiled code
        (here and in the collision checker's total)."""
        self.checks += checked
        self.scene.checks += checked


def edge_fractions(a: np.ndarray, b: np.ndarray, step_rad: float = EDGE_STEP_RAD, refine: int = 1):
    """The fractions f (n,) of the configurations ``a + f (b - a)`` checked on the edge
    a -> b at most ``step_rad`` (rad, max over joints) apart, endpoint ``a`` excluded and
    ``b`` included, in bisection order (``b``, the midpoint, the quarter points, ...) so
    a collision is found early.

    With ``refine`` > 1 the grid is ``refine`` times finer and only the configurations
    that the ``refine = 1`` grid lacks are returned (those it holds were checked)."""
    from dyngrasp.planning import compiled

    n = max(1, int(np.ceil(np.max(np.abs(np.asarray(b) - np.asarray(a))) / step_rad)))
    m = n * refine
    order = compiled.bisection_order(m)
    if refine > 1:
        order = order[np.mod(order, refine) != 0]
    return order / m


def edge_configurations(
    a: np.ndarray, b: np.ndarray, step_rad: float = EDGE_STEP_RAD, refine: int = 1
) -> np.ndarray:
    """The configurations (n, dof) of :func:`edge_fractions`."""
    s = edge_fractions(a, b, step_rad, refine)
    return a + s[:, None] * (b - a)
