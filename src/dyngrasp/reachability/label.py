"""Ground truth of reachability: does a collision-free IK solution of a TCP pose exist?

A pose is *reachable* when :func:`dyngrasp.robots.solve_ik` finds a solution within the
joint limits that :meth:`dyngrasp.planning.scene.PlanningScene.free` accepts (floor and
self collision, the gripper open; no pad, target or obstacles). UR arms use the closed
form (every solution is tried); other arms use damped least squares from the home
configuration plus ``n_random_seeds`` uniform random seeds.

Rolls are solved once. When the TCP frame turns with the last joint about its own z axis
(``fk(q + s g e_last) = fk(q) Rz(g)``, ``s = +-1``; true of the UR5 and the Mico), the
solutions of ``T Rz(g)`` are those of ``T`` with the last joint moved by ``s g``. So IK is
solved for each roll-0 *ray* pose and every roll only costs collision checks. For a UR
arm the solution sets are identical; for a numeric solver the random seeds of the last
joint are uniform on the circle either way. :func:`label_poses` (the held-out ground
truth of the benchmark) goes through the same path as the grid labels.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from dyngrasp.reachability.grid import pose_coordinates, rz
from dyngrasp.robots import RobotSpec, fk, nearest_equivalent, solve_ik


@dataclass(frozen=True)
class IKSettings:
    """Numeric IK settings of the labels (ignored for UR arms, which use the closed form):
    ``n_random_seeds`` uniform seeds per batch of targets plus the home configuration
    when ``home_seed``."""

    n_random_seeds: int = 8
    home_seed: bool = True

    def to_dict(self) -> dict:
        return asdict(self)


def roll_sign(spec: RobotSpec, rng=0) -> int:
    """``s`` with ``fk(q + s g e_last) = fk(q) Rz(g)`` for all q and g, or 0 if neither."""
    rng = np.random.default_rng(rng)
    lo = np.where(spec.continuous, -np.pi, spec.lower)
    hi = np.where(spec.continuous, np.pi, spec.upper)
    q = rng.uniform(lo, hi, size=(8, spec.dof))
    g = rng.uniform(-np.pi, np.pi, size=8)
    rot = np.zeros((8, 4, 4))
    rot[:, :3, :3] = rz(g)
    rot[:, 3, 3] = 1.0
    want = fk(spec, q) @ rot
    for s in (1, -1):
        q2 = q.copy()
        q2[:, -1] += s * g
        if np.abs(fk(spec, q2) - want).max() < 1e-9:
            return s
    return 0


class Labeller:
    """Collision-free IK success of TCP poses for one robot (one planning scene)."""

    def __init__(self, spec: RobotSpec, settings: IKSettings | None = None, scene=None):
        from dyngrasp.planning.scene import PlanningScene

        self.spec = spec
        self.settings = settings or IKSettings()
        # Pruning reads the exact check's contacts after each failed check, so every
        # check must be exact: no sphere filter.
        self.scene = scene if scene is not None else PlanningScene(spec, spheres=False)
        self.sign = roll_sign(spec)
        self.analytic = spec.ur_dh is not None
        self._fixed_links = self._links_not_turned_by_roll()
        self.ik_targets = 0
        self.checks = 0

    def _links_not_turned_by_roll(self) -> set[int] | None:
        """The scene's link indices of the arm that the last arm joint does not move, or
        None when the scene cannot say (then no configuration is pruned)."""
        links = getattr(self.scene, "links_not_moved_by", None)
        return None if links is None else links(len(self.spec.arm_joints) - 1)

    def _collision_ignores_roll(self) -> bool:
        """After a failed check: does a disallowed contact of the last checked
        configuration involve only links the last joint does not move (so the
        configuration collides at every value of that joint)?"""
        if self._fixed_links is None:
            return False
        return self.scene.last_collision_among(self._fixed_links)

    def close(self) -> None:
        self.scene.close()

    def _solve(self, targets: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
        self.ik_targets += len(targets)
        if self.analytic:
            return solve_ik(self.spec, targets)
        seeds = self.spec.home[None] if self.settings.home_seed else None
        return solve_ik(
            self.spec, targets, seeds=seeds, rng=rng, n_random_seeds=self.settings.n_random_seeds
        )

    def _first_free(self, candidates: np.ndarray, start: int, skip=None, dead=None) -> int:
        """Index of a collision-free row of ``candidates`` (k, dof), trying ``start``
        first; -1 when every row collides. Rows marked in ``skip`` or ``dead`` (k,) are
        not checked; a row found colliding whatever the last joint's value is marked in
        ``dead``."""
        k = len(candidates)
        for j in [start, *(i for i in range(k) if i != start)]:
            if (skip is not None and skip[j]) or (dead is not None and dead[j]):
                continue
            self.checks += 1
            if self.scene.free(candidates[j])[0]:
                return j
            if dead is not None and self._collision_ignores_roll():
                dead[j] = True
        return -1

    def rays(self, rays: np.ndarray, rolls: np.ndarray, rng) -> np.ndarray:
        """Reachability (M, K) of ``rays[m] @ Rz(rolls[m, k])`` for roll-0 poses ``rays``
        (M, 4, 4) and rolls (rad) of shape (K,) (shared) or (M, K)."""
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        rays = np.asarray(rays, float).reshape(-1, 4, 4)
        m = len(rays)
        rolls = np.asarray(rolls, float)
        if rolls.ndim <= 1:
            rolls = np.broadcast_to(rolls.reshape(1, -1), (m, rolls.size))
        if rolls.shape[0] != m:
            raise ValueError(f"rolls {rolls.shape} do not match {m} rays")
        if self.sign == 0:
            return self._direct(rays, rolls, rng)
        out = np.zeros(rolls.shape, bool)
        sols = self._solve(rays, rng)
        lo, hi = self.spec.lower - 1e-9, self.spec.upper + 1e-9
        for i, base in enumerate(sols):
            if len(base) == 0:
                continue
            start = 0
            # Solutions colliding with the last joint anywhere: no need to check again.
            dead = np.zeros(len(base), bool)
            for k, g in enumerate(rolls[i]):
                q = base.copy()
                q[:, -1] += self.sign * g
                q = nearest_equivalent(self.spec, q, base)
                outside = ~np.all((q >= lo) & (q <= hi), axis=1)
                if np.all(outside | dead):
                    continue
                j = self._first_free(q, start, outside, dead)
                if j >= 0:
                    out[i, k] = True
                    start = j
        return out

    def _direct(self, rays: np.ndarray, rolls: np.ndarray, rng) -> np.ndarray:
        """Fallback for arms whose TCP does not turn with the last joint: IK per roll."""
        m, k = rolls.shape
        rot = np.zeros((m, k, 4, 4))
        rot[..., :3, :3] = rz(rolls)
        rot[..., 3, 3] = 1.0
        targets = (rays[:, None] @ rot).reshape(-1, 4, 4)
        sols = self._solve(targets, rng)
        out = np.array([len(s) > 0 and self._first_free(s, 0) >= 0 for s in sols], bool)
        return out.reshape(m, k)

    def poses(self, poses: np.ndarray, rng) -> np.ndarray:
        """Reachability (N,) of arbitrary TCP poses (N, 4, 4) in the base frame."""
        poses = np.asarray(poses, float).reshape(-1, 4, 4)
        roll = pose_coordinates(poses)[5]
        undo = np.zeros((len(poses), 4, 4))
        undo[:, :3, :3] = rz(-roll)
        undo[:, 3, 3] = 1.0
        return self.rays(poses @ undo, roll[:, None], rng)[:, 0]


def label_poses(spec: RobotSpec, poses: np.ndarray, settings: IKSettings | None = None, rng=0):
    """Reachability (N,) of TCP poses (N, 4, 4): a one-off :class:`Labeller`."""
    lab = Labeller(spec, settings)
    try:
        return lab.poses(poses, rng)
    finally:
        lab.close()
