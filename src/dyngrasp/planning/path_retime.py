"""Time-optimal retiming of a joint-space waypoint path from the arm's current velocity.

:func:`retime_path` turns a planned path (K, dof) into a :class:`JointTrajectory` sampled
at ``EXECUTION_DT`` (240 Hz) that starts at the current joint position ``path[0]`` *and*
the current joint velocity ``v0`` (a replan never stops the arm) and ends at ``path[-1]``
at rest, within the joint velocity and acceleration limits of the robot.

Method (written for this package). toppra was measured on the same paths (see
``dyngrasp.planning.bench``): 25-30 ms per call here against about 1 ms, and its cubic
spline through the waypoints left the collision-checked polyline by a median 0.34 rad
(up to 2 rad) on obstacle and slab paths, 14 % of those splines colliding; chained
Ruckig segments through the waypoints leave the straight edges too. This retimer follows
the checked polyline except for small corner blends:

1. **Geometry.** The polyline is blended at each interior waypoint by a circular arc
   tangent to both edges (Kunz and Stilman's construction), at most ``deviation_rad``
   (Euclidean, rad) from the waypoint and using at most half of each adjacent edge. The
   path is C1 and parameterised by Euclidean joint-space arc length ``s`` (rad). A path
   that turns back on itself stops at the turning waypoint.
2. **Time-optimal parameterisation.** On a grid of ``s`` (``GRID_STEP_RAD``, finer on
   arcs) the squared path speed ``x = sdot^2`` is bounded by the velocity limits
   ``|q'_j| sdot <= v_j`` and, on arcs, by the centripetal share of the acceleration
   limits ``|q''_j| x <= CENTRIPETAL_SHARE a_j``; the path acceleration ``sddot`` by the
   rest, ``|q'_j sddot| <= (1 - share) a_j`` (the whole limit on straight edges, so the
   straight parts are exactly time-optimal). With these bounds the fastest profile is the
   minimum of a forward pass at maximum acceleration and a backward pass at maximum
   deceleration from rest at the goal, both computed in closed form with cumulative
   minima. Limits are used at ``LIMIT_FRACTION`` to absorb grid discretisation.
3. **Blend from the current velocity.** When ``v0`` is not along the path's tangent at
   the start, a Ruckig segment (time-optimal within velocity and acceleration limits,
   jerk unlimited) goes from (``path[0]``, ``v0``) to a point of the path moving along it.
   Join points and join speeds are tried; the earliest arrival at the goal wins among
   the blends whose excursion from the polyline stays within ``BLEND_TOLERANCE_RAD``
   plus twice the stopping distance of the velocity component normal to the path (the
   excursion no blend can avoid), else the one with the smallest excursion. With a
   ``scene`` the blends are also collision-checked.

If no blend candidate is feasible the trajectory falls back to Ruckig straight to the
goal (:func:`~dyngrasp.planning.ruckig_goal.ruckig_to_goal`). ``v0`` beyond the velocity limit
is clipped to it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from dyngrasp.planning.collision import EDGE_STEP_RAD, CollisionChecker
from dyngrasp.planning.ruckig_goal import ruckig_to_goal
from dyngrasp.planning.trajectory import EXECUTION_DT, JointTrajectory
from dyngrasp.robots import RobotSpec

#: Largest distance (rad, Euclidean) of a corner blend from its waypoint.
BLEND_DEVIATION_RAD = 0.01
#: Path-parameter grid step (rad of Euclidean arc length).
GRID_STEP_RAD = 0.01
#: Largest turn (rad) of the tangent between grid points on an arc.
ARC_STEP_ANGLE_RAD = 0.05
#: Share of each joint's acceleration limit given to centripetal acceleration on arcs.
CENTRIPETAL_SHARE = 0.5
#: Fraction of the limits used by the path parameterisation.
LIMIT_FRACTION = 0.995
#: Join points tried for the blend from ``v0``: fractions of the path length, and
#: multiples of the distance covered while the normal velocity is cancelled.
BLEND_FRACTIONS = (0.02, 0.05, 0.1, 0.2, 0.4)
BLEND_REACH_FACTORS = (0.5, 1.0, 1.5, 2.0, 3.0)
#: Excursion (rad, Euclidean) of the blend from the polyline accepted beyond twice the
#: stopping distance of the normal velocity.
BLEND_TOLERANCE_RAD = 0.05
#: Join speeds (fractions of the fastest feasible speed there) tried for the blend.
BLEND_SPEEDS = (1.0, 0.5)


@dataclass(frozen=True)
class _Segment:
    """A line (``r == 0``: ``p + s u``) or an arc (``c + r (x cos(s/r) + y sin(s/r))``)
    of length ``length`` starting at arc length ``s0``."""

    s0: float
    length: float
    p: np.ndarray
    u: np.ndarray
    r: float = 0.0

    def evaluate(self, s: np.ndarray):
        """q, q' and q'' (n, dof) at path parameters ``s`` (n,) within this segment."""
        ls = (np.asarray(s, float) - self.s0)[:, None]
        if self.r == 0.0:
            n = len(ls)
            return self.p + ls * self.u, np.broadcast_to(self.u, (n, len(self.u))), None
        c, x, y, r = self.p, self.u[0], self.u[1], self.r
        th = ls / r
        cos, sin = np.cos(th), np.sin(th)
        radial = x * cos + y * sin
        return c + r * radial, -x * sin + y * cos, -radial / r


class BlendedPath:
    """The waypoint polyline (K, dof) with circular corner blends, parameterised by
    Euclidean joint-space arc length ``s`` in [0, length] (rad)."""

    def __init__(self, waypoints: np.ndarray, deviation_rad: float = BLEND_DEVIATION_RAD):
        w = np.asarray(waypoints, float)
        seg = np.diff(w, axis=0)
        lens = np.linalg.norm(seg, axis=1)
        keep = np.concatenate([[True], lens > 1e-9])
        last = w[-1]
        w = w[keep]
        w[-1] = last
        self.waypoints = w
        self.segments: list[_Segment] = []
        #: Arc lengths (rad) where the path must be at rest (turning back).
        self.stops: list[float] = []
        if len(w) < 2:
            self.length = 0.0
            return
        seg = np.diff(w, axis=0)
        lens = np.linalg.norm(seg, axis=1)
        dirs = seg / lens[:, None]
        n = len(w)
        blend = np.zeros(n)
        arcs: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, float, float]] = {}
        stop_at = set()
        for i in range(1, n - 1):
            y1, y2 = dirs[i - 1], dirs[i]
            alpha = float(np.arccos(np.clip(y1 @ y2, -1.0, 1.0)))
            if alpha < 1e-9:
                continue
            if alpha > np.pi - 1e-6:
                stop_at.add(i)
                continue
            half = 0.5 * alpha
            l_ = min(
                0.5 * lens[i - 1], 0.5 * lens[i], deviation_rad * np.sin(half) / (1 - np.cos(half))
            )
            if l_ <= 1e-12:
                stop_at.add(i)
                continue
            r = l_ / np.tan(half)
            bis = (y2 - y1) / np.linalg.norm(y2 - y1)
            centre = w[i] + bis * (r / np.cos(half))
            x = (w[i] - l_ * y1 - centre) / r
            blend[i] = l_
            arcs[i] = (centre, x, y1, r, alpha)
        s = 0.0
        for k in range(n - 1):
            start = w[k] + blend[k] * dirs[k]
            length = lens[k] - blend[k] - blend[k + 1]
            if length > 1e-12:
                self.segments.append(_Segment(s, length, start, dirs[k]))
                s += length
            if k + 1 in stop_at:
                self.stops.append(s)
            if k + 1 in arcs:
                centre, x, y, r, alpha = arcs[k + 1]
                self.segments.append(_Segment(s, r * alpha, centre, np.stack([x, y]), r))
                s += r * alpha
        self.length = s
        self.s_starts = np.array([g.s0 for g in self.segments])

    def segment_index(self, s: np.ndarray) -> np.ndarray:
        """Index of the segment holding each ``s`` (n,)."""
        i = np.searchsorted(self.s_starts, s, side="right") - 1
        return np.clip(i, 0, len(self.segments) - 1)

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions q(s) and unit tangents q'(s), (n, dof) each."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        idx = self.segment_index(s)
        dof = self.waypoints.shape[1]
        q = np.empty((len(s), dof))
        d = np.empty((len(s), dof))
        if len(idx) and np.all(idx[1:] >= idx[:-1]):  # s in order (trajectory samples): runs
            cuts = [0, *(np.flatnonzero(np.diff(idx)) + 1).tolist(), len(s)]
            for a, b in zip(cuts[:-1], cuts[1:], strict=True):
                q[a:b], d[a:b], _ = self.segments[int(idx[a])].evaluate(s[a:b])
            return q, d
        for k in np.unique(idx):
            m = idx == k
            qk, dk, _ = self.segments[k].evaluate(s[m])
            q[m], d[m] = qk, dk
        return q, d


class _Profile:
    """The time-optimal path-speed profile on a grid of ``s``: bounds ``xmax`` on
    ``sdot^2`` at the grid points and ``U`` on ``|sddot|`` per interval."""

    def __init__(self, path: BlendedPath, vmax: np.ndarray, amax: np.ndarray) -> None:
        s_parts, u_parts, x_left, x_right = [], [], [], []
        for g in path.segments:
            if g.r == 0.0:
                n = max(1, int(np.ceil(g.length / GRID_STEP_RAD)))
            else:
                n = max(
                    2,
                    int(np.ceil(g.length / GRID_STEP_RAD)),
                    int(np.ceil(g.length / g.r / ARC_STEP_ANGLE_RAD)),
                )
            s = g.s0 + g.length * np.arange(n + 1) / n
            _, d, c = g.evaluate(s)
            ad = np.maximum(np.abs(d), 1e-12)
            xv = np.min((vmax / ad) ** 2, axis=1)
            if c is None:
                xa = np.full(n + 1, np.inf)
                acc = amax / ad
            else:
                xa = np.min(CENTRIPETAL_SHARE * amax / np.maximum(np.abs(c), 1e-12), axis=1)
                acc = (1 - CENTRIPETAL_SHARE) * amax / ad
            x = np.minimum(xv, xa)
            ua = np.min(acc, axis=1)
            s_parts.append(s[:-1])
            u_parts.append(np.minimum(ua[:-1], ua[1:]))
            x_left.append(x[:-1])
            x_right.append(x[1:])
        self.s = np.concatenate(s_parts + [[path.length]])
        self.u = np.concatenate(u_parts)
        left = np.concatenate(x_left + [[np.inf]])
        right = np.concatenate([[np.inf]] + x_right)
        self.xmax = np.minimum(left, right)
        for s_stop in path.stops:
            self.xmax[np.argmin(np.abs(self.s - s_stop))] = 0.0
        self.xmax[-1] = 0.0
        self.ds = np.diff(self.s)
        a = 2.0 * self.u * self.ds
        d = np.concatenate([np.cumsum(a[::-1])[::-1], [0.0]])
        self.k = d + np.minimum.accumulate((self.xmax - d)[::-1])[::-1]
        self.k = np.maximum(self.k, 0.0)
        self._a = a

    def forward(self, b: int, x_b: float) -> tuple[np.ndarray, np.ndarray]:
        """From grid point ``b`` at ``sdot^2 = x_b`` (<= k[b]): the profile x (from b on)
        and the cumulative times (s) at its grid points."""
        a = self._a[b:]
        c = np.concatenate([[0.0], np.cumsum(a)])
        kk = self.k[b:].copy()
        kk[0] = x_b
        x = c + np.minimum.accumulate(kk - c)
        x = np.maximum(x, 0.0)
        sd = np.sqrt(x)
        dt = 2.0 * self.ds[b:] / np.maximum(sd[:-1] + sd[1:], 1e-12)
        return x, np.concatenate([[0.0], np.cumsum(dt)])


def _ruckig_blend(q0, v0, q1, v1, vmax, amax):
    """Time-optimal (jerk-unlimited) Ruckig trajectory (q0, v0) -> (q1, v1), or None."""
    dof = len(q0)
    inp = InputParameter(dof)
    inp.current_position = q0.tolist()
    inp.current_velocity = v0.tolist()
    inp.current_acceleration = [0.0] * dof
    inp.target_position = q1.tolist()
    inp.target_velocity = v1.tolist()
    inp.target_acceleration = [0.0] * dof
    inp.max_velocity = vmax.tolist()
    inp.max_acceleration = amax.tolist()
    inp.max_jerk = [np.inf] * dof
    traj = Trajectory(dof)
    try:
        result = Ruckig(dof).calculate(inp, traj)
    except RuckigError:
        return None
    return traj if result in (Result.Working, Result.Finished) else None


#: Paths shorter than this (rad) are timed by Ruckig directly, not by the path profile.
MIN_PROFILE_PATH_RAD = 1e-3
#: A profile longer than this (s) is degenerate (a speed bound of zero inside the path):
#: such a path is timed by Ruckig straight to its end instead (and checked by the caller).
MAX_PROFILE_S = 60.0


class _DegenerateProfile(Exception):
    pass


def retime_path(
    t0: float,
    path: np.ndarray,
    v0: np.ndarray,
    robot: RobotSpec,
    deviation_rad: float = BLEND_DEVIATION_RAD,
    dt: float = EXECUTION_DT,
    scene: CollisionChecker | None = None,
    ignore_target: bool = False,
    deadline: float | None = None,
) -> JointTrajectory:
    """The fastest trajectory along ``path`` (K, dof) (rad) from ``path[0]`` moving at
    ``v0`` (dof,) (rad/s) at absolute time ``t0`` (s) to rest at ``path[-1]``, within
    ``robot``'s velocity and acceleration limits, sampled every ``dt`` s.

    With a ``scene``, the blend from ``v0`` onto the path is collision-checked (its
    samples at most ``EDGE_STEP_RAD`` apart): the fastest collision-free blend is taken,
    the last resort being to stop and come back to ``path[0]``; if none is free the
    fastest is returned (check it with :func:`trajectory_free`). From ``deadline``
    (``time.perf_counter()`` s) on, blends are no longer checked: the fastest one left
    is returned, for the caller's check."""
    try:
        return _retime_along_path(
            t0, path, v0, robot, deviation_rad, dt, scene, ignore_target, deadline
        )
    except _DegenerateProfile:
        vlim = np.asarray(robot.max_velocity, float)
        alim = np.asarray(robot.max_acceleration, float)
        path = np.asarray(path, float)
        v0 = np.clip(np.asarray(v0, float), -vlim, vlim)
        return _fallback(t0, path[0], v0, path[-1], vlim, alim, dt)


def _retime_along_path(
    t0: float,
    path: np.ndarray,
    v0: np.ndarray,
    robot: RobotSpec,
    deviation_rad: float = BLEND_DEVIATION_RAD,
    dt: float = EXECUTION_DT,
    scene: CollisionChecker | None = None,
    ignore_target: bool = False,
    deadline: float | None = None,
) -> JointTrajectory:
    """:func:`retime_path` by the time-optimal profile along the blended path."""

    def checking() -> bool:
        return scene is not None and (deadline is None or time.perf_counter() < deadline)

    path = np.asarray(path, float)
    vlim = np.asarray(robot.max_velocity, float)
    alim = np.asarray(robot.max_acceleration, float)
    q0 = path[0]
    v0 = np.clip(np.asarray(v0, float), -vlim, vlim)
    moving = bool(np.any(np.abs(v0) > 1e-12))
    geom = BlendedPath(path, deviation_rad)
    if geom.length <= 1e-9 and not moving:
        return JointTrajectory.hold(path[-1], t0)
    if geom.length <= MIN_PROFILE_PATH_RAD:
        # Too short to resolve a speed profile along: Ruckig goes straight to the end.
        return _fallback(t0, q0, v0, path[-1], vlim, alim, dt)
    vmax, amax = LIMIT_FRACTION * vlim, LIMIT_FRACTION * alim
    prof = _Profile(geom, vmax, amax)
    _, d0 = geom.evaluate(np.zeros(1))
    sd_p = float(v0 @ d0[0])
    normal = v0 - sd_p * d0[0]
    tangent = np.max(np.abs(normal)) <= 1e-9 + 1e-6 * np.max(np.abs(v0))
    if not moving:
        return _sample(t0, geom, prof, 0, 0.0, None, v0, dt)
    if tangent and sd_p >= 0 and sd_p**2 <= prof.k[0] * (1 + 1e-9):
        return _sample(t0, geom, prof, 0, min(sd_p**2, prof.k[0]), None, v0, dt)
    # Join points near where the velocity normal to the path can be cancelled, and some
    # fractions of the path; the fastest candidate whose excursion from the polyline stays
    # within the tolerance wins (else the one with the smallest excursion).
    t_n = float(np.max(np.abs(normal) / amax))
    d_n = float(np.max(normal**2 / (2.0 * amax)))
    tolerance = BLEND_TOLERANCE_RAD + 2.0 * d_n
    reach = max(sd_p, 0.0) * t_n + d_n
    cands = [reach * f for f in BLEND_REACH_FACTORS] + [geom.length * f for f in BLEND_FRACTIONS]
    n = len(prof.s)
    idx = sorted({min(n - 2, max(1, int(np.searchsorted(prof.s, c)))) for c in cands})
    q_c, d_c = geom.evaluate(prof.s[idx])
    timed = []
    for j, b in enumerate(idx):
        for frac in BLEND_SPEEDS:
            x_b = prof.k[b] * frac**2 * (1.0 - 1e-9)
            traj = _ruckig_blend(q0, v0, q_c[j], d_c[j] * np.sqrt(x_b), vmax, amax)
            if traj is not None:
                _, times = prof.forward(b, x_b)
                timed.append((traj.duration + times[-1], b, x_b, traj))
    # Fastest first; a candidate's excursion is measured only when it is reached.
    timed.sort(key=lambda c: c[0])
    inside, over = [], []
    for _, b, x_b, traj in timed:
        probe = np.array(
            [traj.at_time(traj.duration * f)[0] for f in np.linspace(0.0, 1.0, 10)[1:-1]]
        )
        excursion = float(np.max(_polyline_distance(probe, geom.waypoints)))
        if excursion > tolerance:
            over.append((excursion, b, x_b, traj))
            continue
        if not checking() or _blend_free(scene, traj, ignore_target, dt):
            return _sample(t0, geom, prof, b, x_b, traj, v0, dt)
        inside.append((b, x_b, traj))
    over.sort(key=lambda c: c[0])
    if scene is not None:
        stop = _ruckig_blend(q0, v0, q0, np.zeros_like(v0), vmax, amax)
        if stop is not None:
            over.append((np.inf, 0, 0.0, stop))
        for _, b, x_b, traj in over:
            if not checking():
                break
            if _blend_free(scene, traj, ignore_target, dt):
                return _sample(t0, geom, prof, b, x_b, traj, v0, dt)
        # None is free: the fastest within the tolerance, else the least excursion.
        if inside:
            b, x_b, traj = inside[0]
            return _sample(t0, geom, prof, b, x_b, traj, v0, dt)
    if not over:
        return _fallback(t0, q0, v0, path[-1], vlim, alim, dt)
    _, b, x_b, traj = over[0]
    return _sample(t0, geom, prof, b, x_b, traj, v0, dt)


def _blend_free(scene: CollisionChecker, traj, ignore_target: bool, dt: float) -> bool:
    """Is the Ruckig blend free, sampled every ``dt`` and checked ``EDGE_STEP_RAD`` apart?"""
    t = np.append(np.arange(0.0, traj.duration, dt), traj.duration)
    pos = np.array([traj.at_time(tk)[0] for tk in t.tolist()])
    return bool(np.all(scene.free(_spaced(pos, EDGE_STEP_RAD), ignore_target)))


def _spaced(pos: np.ndarray, step_rad: float) -> np.ndarray:
    """A subsequence of the samples (N, dof), first and last kept, at most about
    ``step_rad`` (rad, max over joints) of travel apart."""
    if len(pos) <= 2:
        return pos
    step = np.max(np.abs(np.diff(pos, axis=0)), axis=1)
    acc = np.concatenate([[0.0], np.cumsum(step)])
    spacing = max(0.5 * step_rad, step_rad - float(step.max()))
    marks = np.floor(acc / spacing)
    pick = np.concatenate([[True], marks[1:] != marks[:-1]])
    pick[-1] = True
    return pos[pick]


def _polyline_distance(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Euclidean distance (M,) of each point (M, dof) to the polyline (K, dof)."""
    if len(path) < 2:
        return np.linalg.norm(points - path[0], axis=1)
    a = path[:-1]
    d = path[1:] - a
    den = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    rel = points[:, None, :] - a[None]
    s = np.clip(np.einsum("mij,ij->mi", rel, d) / den, 0.0, 1.0)
    gap = rel - s[..., None] * d[None]
    return np.sqrt(np.min(np.einsum("mij,mij->mi", gap, gap), axis=1))


#: A start this close to its goal (rad) and this slow (rad/s) on every joint is at its
#: goal: where Ruckig finds no trajectory for it, the arm holds the goal.
AT_GOAL_RAD = 1e-6


def _fallback(t0, q0, v0, goal, vlim, alim, dt) -> JointTrajectory:
    """Ruckig straight from (q0, v0) at ``t0`` to rest at ``goal``."""
    traj = ruckig_to_goal(t0, q0, v0, goal, vlim, alim, dt=dt)
    if traj is None:
        if np.all(np.abs(goal - q0) <= AT_GOAL_RAD) and np.all(np.abs(v0) <= AT_GOAL_RAD):
            return JointTrajectory.hold(goal, t0)
        raise RuntimeError("no trajectory from the current state to the goal")
    traj.positions[-1] = goal
    traj.velocities[-1] = 0.0
    return traj


def _sample(t0, geom, prof, b, x_b, blend, v0, dt) -> JointTrajectory:
    """Samples every ``dt``: the blend (if any) then the path profile from grid point b."""
    x, times = prof.forward(b, x_b)
    t_blend = 0.0 if blend is None else blend.duration
    total = t_blend + times[-1]
    if not np.isfinite(total) or total > MAX_PROFILE_S:
        raise _DegenerateProfile
    n = int(np.ceil(total / dt - 1e-9)) + 1
    t = np.minimum(np.arange(n) * dt, total)
    dof = len(v0)
    pos = np.empty((n, dof))
    vel = np.empty((n, dof))
    in_blend = t < t_blend
    if in_blend.any():
        states = [blend.at_time(tk) for tk in t[in_blend].tolist()]
        pos[in_blend] = [st[0] for st in states]
        vel[in_blend] = [st[1] for st in states]
    tau = t[~in_blend] - t_blend
    i = np.clip(np.searchsorted(times, tau, side="right") - 1, 0, len(times) - 2)
    sd = np.sqrt(x)
    ds = prof.ds[b:]
    sdd = (x[i + 1] - x[i]) / (2.0 * ds[i])
    lt = tau - times[i]
    s_loc = np.clip(sd[i] * lt + 0.5 * sdd * lt**2, 0.0, ds[i])
    sd_t = np.maximum(sd[i] + sdd * lt, 0.0)
    q, d = geom.evaluate(prof.s[b:][i] + s_loc)
    pos[~in_blend] = q
    vel[~in_blend] = d * sd_t[:, None]
    pos[0] = geom.waypoints[0]
    vel[0] = v0
    pos[-1] = geom.waypoints[-1]
    vel[-1] = 0.0
    return JointTrajectory(t0, dt, pos, vel)


def trajectory_free(
    scene: CollisionChecker,
    traj: JointTrajectory,
    ignore_target: bool = False,
    step_rad: float = EDGE_STEP_RAD,
) -> bool:
    """Is every sample of ``traj`` collision-free, checked at most ``step_rad`` (rad, max
    over joints) apart along the trajectory (the blends leave the checked polyline)?"""
    if len(traj.positions) == 0:
        return True
    return bool(np.all(scene.free(_spaced(traj.positions, step_rad), ignore_target)))
