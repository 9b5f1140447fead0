"""Inverse kinematics of the TCP: closed form for UR arms, damped least squares otherwise.

Targets are TCP poses (M, 4, 4) in the base frame. IK is kinematic only: solutions respect
joint limits but are not checked for collisions. :func:`solve_ik` is the one entry point.
"""

from __future__ import annotations

import weakref

import numpy as np

from dyngrasp.geometry import invert_transform, matrix_to_quat, wrap_angle
from dyngrasp.robots.kinematics import chain, fk
from dyngrasp.robots.spec import RobotSpec

__all__ = ["nearest_equivalent", "solve_ik", "solve_ik_path", "ur_ik", "ur_ik_candidates"]

POSITION_TOL_M = 1e-4
ORIENTATION_TOL_RAD = 1e-3
#: Damped least squares (:func:`dls_ik`): iteration cap, damping, step cap (rad) and the
#: iterations without a 10 % fall of the error after which a problem stops.
DLS_MAX_ITERS = 200
DLS_DAMPING = 0.01
DLS_MAX_STEP_RAD = 1.0
DLS_STALL_ITERS = 20
TWO_PI = 2.0 * np.pi


def _targets(targets) -> np.ndarray:
    t = np.asarray(targets, dtype=float)
    return t.reshape(1, 4, 4) if t.shape == (4, 4) else t.reshape(-1, 4, 4)


def _clip_cos(c: np.ndarray, ok: np.ndarray, slack: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Cosines clamped to [-1, 1]; values beyond ``1 + slack`` mark the solution invalid."""
    return np.clip(c, -1.0, 1.0), ok & (np.abs(c) <= 1.0 + slack)


def _dh(theta: np.ndarray, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH transforms Rz(theta) Tz(d) Tx(a) Rx(alpha), batched over theta."""
    c, s = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    t = np.zeros(theta.shape + (4, 4))
    t[..., 0, 0], t[..., 0, 1], t[..., 0, 2], t[..., 0, 3] = c, -s * ca, s * sa, a * c
    t[..., 1, 0], t[..., 1, 1], t[..., 1, 2], t[..., 1, 3] = s, c * ca, -c * sa, a * s
    t[..., 2, 1], t[..., 2, 2], t[..., 2, 3] = sa, ca, d
    t[..., 3, 3] = 1.0
    return t


def ur_ik_candidates(
    spec: RobotSpec, targets, singular_theta6: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """All 8 closed-form UR branches for each target TCP pose.

    Returns ``q`` (M, 8, 6) with angles in [-pi, pi) and ``ok`` (M, 8), False where a
    branch does not exist (target out of reach). Branches: shoulder left/right (theta1),
    wrist up/down (theta5), elbow up/down (theta3). At a wrist singularity
    (sin theta5 = 0) only theta4 + theta6 is determined; theta6 is then set to
    ``singular_theta6`` (rad).
    """
    d, a, alpha = spec.ur_dh
    t = _targets(targets)
    m = t.shape[0]
    flange = t @ invert_transform(chain(spec).tail) @ _dh(np.zeros(()), d[5], 0.0, 0.0)
    p6, r6 = flange[:, :3, 3], flange[:, :3, :3]
    p5 = p6 - d[5] * r6[:, :, 2]

    q = np.zeros((m, 2, 2, 2, 6))
    ok = np.ones((m, 2, 2, 2), dtype=bool)
    # theta1: the wrist centre p5 lies in the plane z1 . p = d4.
    rxy = np.hypot(p5[:, 0], p5[:, 1])
    ratio = np.where(rxy > 1e-12, d[3] / np.maximum(rxy, 1e-12), 2.0)
    ratio, ok1 = _clip_cos(ratio, np.ones(m, bool))
    psi = np.arctan2(p5[:, 1], p5[:, 0])
    th1 = psi[:, None] + np.pi / 2 + np.array([1.0, -1.0]) * np.arccos(ratio)[:, None]
    ok &= ok1[:, None, None, None]
    # theta5: z1 . p6 = d4 + d6 cos(theta5).
    s1, c1 = np.sin(th1), np.cos(th1)
    z1p6 = p6[:, 0, None] * s1 - p6[:, 1, None] * c1
    c5, ok5 = _clip_cos((z1p6 - d[3]) / d[5], np.ones((m, 2), bool))
    th5 = np.arccos(c5)[:, :, None] * np.array([1.0, -1.0])
    ok &= ok5[:, :, None, None]
    # theta6 from z1 expressed in the flange frame: (s5 c6, -s5 s6, c5).
    x6, y6 = r6[:, :, 0], r6[:, :, 1]
    zx = (x6[:, 0, None] * s1 - x6[:, 1, None] * c1)[:, :, None]
    zy = (y6[:, 0, None] * s1 - y6[:, 1, None] * c1)[:, :, None]
    s5 = np.sin(th5)
    singular = np.abs(s5) < 1e-9
    s5 = np.where(singular, 1.0, s5)
    th6 = np.where(singular, singular_theta6, np.arctan2(-zy / s5, zx / s5))
    # theta2..4: planar 2R arm in frame 1 reaching the origin of frame 4.
    t01 = _dh(th1, d[0], a[0], alpha[0])[:, :, None]
    t45 = _dh(th5, d[4], a[4], alpha[4])
    t56 = _dh(th6, d[5], a[5], alpha[5])
    t14 = invert_transform(t01) @ flange[:, None, None] @ invert_transform(t45 @ t56)
    px, py = t14[..., 0, 3], t14[..., 1, 3]
    c3, ok3 = _clip_cos((px**2 + py**2 - a[1] ** 2 - a[2] ** 2) / (2 * a[1] * a[2]), ok[..., 0])
    ok = ok3[..., None] & ok
    th3 = np.arccos(c3)[..., None] * np.array([1.0, -1.0])
    th2 = np.arctan2(py, px)[..., None] - np.arctan2(a[2] * np.sin(th3), a[1] + a[2] * np.cos(th3))
    th234 = np.arctan2(t14[..., 1, 0], t14[..., 0, 0])[..., None]
    th4 = th234 - th2 - th3
    q[..., 0] = th1[:, :, None, None]
    q[..., 1] = th2
    q[..., 2] = th3
    q[..., 3] = th4
    q[..., 4] = th5[:, :, :, None]
    q[..., 5] = th6[:, :, :, None]
    return wrap_angle(q).reshape(m, 8, 6), ok.reshape(m, 8)


def nearest_equivalent(spec: RobotSpec, q, reference) -> np.ndarray:
    """Shift each revolute joint of ``q`` (..., dof) by a multiple of 2 pi to the value
    within ``[lower, upper]`` nearest ``reference`` (dof,) or (..., dof). A joint whose
    range holds no equivalent is left unchanged (check limits afterwards)."""
    q = np.asarray(q, dtype=float)
    ref = np.broadcast_to(np.asarray(reference, dtype=float), q.shape)
    best = q + TWO_PI * np.round((ref - q) / TWO_PI)
    lo = q + TWO_PI * np.ceil((spec.lower - q) / TWO_PI - 1e-12)
    hi = q + TWO_PI * np.floor((spec.upper - q) / TWO_PI + 1e-12)
    feasible = lo <= hi + 1e-12
    return np.where(feasible, np.clip(best, lo, hi), q)


def nearest_solution(spec: RobotSpec, sols: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Of the IK solutions ``sols`` (K >= 1, dof), the one nearest ``reference`` (dof,) in
    joint space once each is shifted by :func:`nearest_equivalent` toward it, shifted (the
    first of the nearest on a tie); in one compiled call."""
    from dyngrasp.robots.ik_compiled import nearest_shifted

    return nearest_shifted(
        np.ascontiguousarray(sols, dtype=float),
        np.ascontiguousarray(reference, dtype=float),
        spec.lower,
        spec.upper,
    )


def _within_limits(spec: RobotSpec, q: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    return np.all((q >= spec.lower - eps) & (q <= spec.upper + eps), axis=-1)


def _rotation_vector(r: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) (axis times angle, rad) of rotations (..., 3, 3)."""
    vee = 0.5 * np.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]],
        axis=-1,
    )
    cos = np.clip(0.5 * (np.trace(r, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    sin = np.linalg.norm(vee, axis=-1)
    angle = np.arctan2(sin, cos)
    scale = np.where(sin > 1e-12, angle / np.maximum(sin, 1e-12), 1.0)
    out = vee * scale[..., None]
    near_pi = cos < -0.9
    if np.any(near_pi):
        quat = matrix_to_quat(r[near_pi])
        n = np.linalg.norm(quat[:, :3], axis=-1, keepdims=True)
        out[near_pi] = quat[:, :3] / n * 2.0 * np.arctan2(n, quat[:, 3:])
    return out


def _pose_error(t: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error (..., 3) m and rotation vector (..., 3) rad, both in the base frame,
    taking ``t`` to ``target``."""
    dp = target[..., :3, 3] - t[..., :3, 3]
    r = target[..., :3, :3] @ np.swapaxes(t[..., :3, :3], -1, -2)
    return dp, _rotation_vector(r)


def _accurate(spec, q, target, pos_tol, rot_tol) -> np.ndarray:
    dp, dr = _pose_error(fk(spec, q), target)
    return (np.linalg.norm(dp, axis=-1) <= pos_tol) & (np.linalg.norm(dr, axis=-1) <= rot_tol)


def ur_ik(
    spec: RobotSpec,
    targets,
    reference=None,
    pos_tol: float = 1e-6,
    rot_tol: float = 1e-5,
) -> list[np.ndarray]:
    """Closed-form UR IK: per target an array (k, 6) of distinct solutions within limits.

    Each solution is shifted by multiples of 2 pi to the equivalent nearest ``reference``
    (dof,) (default: angles in [-pi, pi)); at a wrist singularity theta6 keeps the
    reference's value (default 0). Branches whose FK misses the target by more
    than ``pos_tol`` m or ``rot_tol`` rad (numerically degenerate) are dropped.
    """
    return _kept(*_ur_ik_rows(spec, _targets(targets), reference, pos_tol, rot_tol))


def _ur_ik_rows(spec, t, reference, pos_tol=1e-6, rot_tol=1e-5) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ur_ik` as arrays: every branch ``q`` (M, 8, 6) and ``keep`` (M, 8), the
    distinct solutions it returns."""
    q, ok = ur_ik_candidates(spec, t, 0.0 if reference is None else float(reference[5]))
    if reference is not None:
        q = nearest_equivalent(spec, q, reference)
    ok &= _within_limits(spec, q)
    flat_ok = ok.reshape(-1)
    good = np.zeros_like(flat_ok)
    if flat_ok.any():
        tt = np.repeat(t, 8, axis=0)[flat_ok]
        good[flat_ok] = _accurate(spec, q.reshape(-1, 6)[flat_ok], tt, pos_tol, rot_tol)
    return q, _distinct_rows(q, good.reshape(ok.shape))


def _distinct_rows(q: np.ndarray, valid: np.ndarray, tol: float = 1e-4) -> np.ndarray:
    """(M, K) bool: the rows of ``q[m]`` (M, K, dof) that ``valid[m]`` (M, K) marks,
    without later near-duplicates among them (max joint difference < ``tol``)."""
    close = np.abs(q[:, :, None] - q[:, None]).max(axis=-1) < tol
    close &= valid[:, :, None] & valid[:, None, :]
    return valid & ~np.triu(close, k=1).any(axis=1)


def _kept(q: np.ndarray, keep: np.ndarray, ref: np.ndarray | None = None) -> list[np.ndarray]:
    """Per target ``m``, the rows of ``q[m]`` (M, K, dof) that ``keep[m]`` marks: in row
    order, or nearest ``ref`` (dof,) first where given (Euclidean; ties in row order)."""
    if ref is None:
        return [q[m][keep[m]] for m in range(q.shape[0])]
    d = np.where(keep, np.linalg.norm(q - ref, axis=-1), np.inf)
    order = np.argsort(d, axis=1, kind="stable")
    counts = keep.sum(axis=1)
    return [q[m, order[m, : counts[m]]] for m in range(q.shape[0])]


def dls_ik(
    spec: RobotSpec,
    targets,
    seeds,
    pos_tol: float = POSITION_TOL_M,
    rot_tol: float = ORIENTATION_TOL_RAD,
    max_iters: int = DLS_MAX_ITERS,
    damping: float = DLS_DAMPING,
    max_step: float = DLS_MAX_STEP_RAD,
    stall_iters: int = DLS_STALL_ITERS,
) -> tuple[np.ndarray, np.ndarray]:
    """Damped-least-squares IK from every seed to every target, all at once.

    ``targets`` (M, 4, 4), ``seeds`` (S, dof) for every target or (M, S, dof) per target.
    Iterates ``dq = J^T (J J^T + l^2 I)^-1 e``
    (e = position error in m and rotation vector in rad, base frame), each step at most
    ``max_step`` rad in norm, joint limits enforced after every step. A problem stops when
    it is 100x inside the tolerance, when its error (in tolerances) has not fallen by 10%
    for ``stall_iters`` iterations, or after ``max_iters``. Returns ``q`` (M, S, dof) and ``ok``
    (M, S): within ``pos_tol`` m and ``rot_tol`` rad. Compiled
    (:func:`dyngrasp.robots.ik_compiled.solve_batch`), one problem at a time.
    """
    from dyngrasp.robots.ik_compiled import solve_batch

    t = _targets(targets)
    seeds = np.asarray(seeds, dtype=float)
    seeds = seeds.reshape(-1, spec.dof) if seeds.ndim < 3 else seeds
    m, s = t.shape[0], seeds.shape[-2]
    q0 = np.broadcast_to(seeds, (m, s, spec.dof))
    # the iteration is deterministic: a seed equal to an earlier seed of the same target
    # (a warm start that fell back to the common seed) is solved once and copied
    if seeds.ndim < 3:
        same = (seeds[:, None] == seeds[None]).all(axis=-1)
        first = np.broadcast_to(np.argmax(same, axis=1), (m, s))
    else:
        first = np.argmax((q0[:, :, None] == q0[:, None]).all(axis=-1), axis=2)
    own = (first == np.arange(s)).reshape(-1)
    settings = (float(pos_tol), float(rot_tol), int(max_iters), float(damping), float(max_step))
    # Fresh writeable C arrays: numba compiles a kernel per argument type, and a read-only
    # view (a broadcast seed) would be another type than the arrays of a later call.
    q_own, ok_own = solve_batch(
        np.array(np.repeat(t, s, axis=0)[own], dtype=float, order="C"),
        np.array(q0.reshape(-1, spec.dof)[own], dtype=float, order="C"),
        *_kernel_model(spec),
        (*settings, int(stall_iters)),
    )
    q = np.empty((m * s, spec.dof))
    ok = np.empty(m * s, dtype=bool)
    q[own], ok[own] = q_own, ok_own
    source = (first + s * np.arange(m)[:, None]).reshape(-1)
    q, ok = q[source], ok[source]
    return q.reshape(m, s, spec.dof), ok.reshape(m, s)


_KERNEL_MODELS: weakref.WeakKeyDictionary[RobotSpec, tuple[tuple, tuple]] = (
    weakref.WeakKeyDictionary()
)


def _kernel_model(spec: RobotSpec) -> tuple[tuple, tuple]:
    """The compiled kernels' arm: (terms, index, prismatic, axes, tail) of its moving
    joints and (continuous, lower, upper), built once per spec."""
    cached = _KERNEL_MODELS.get(spec)
    if cached is not None:
        return cached
    c = chain(spec)
    arm = (
        np.ascontiguousarray(c.moving_terms),
        np.ascontiguousarray(c.index[c.moving]),
        np.ascontiguousarray(c.prismatic[c.moving]),
        np.ascontiguousarray(c.axes[c.moving], dtype=float),
        np.ascontiguousarray(c.tail),
    )
    limits = tuple(np.ascontiguousarray(a) for a in (spec.continuous, spec.lower, spec.upper))
    _KERNEL_MODELS[spec] = (arm, limits)
    return arm, limits


def solve_ik_path(
    spec: RobotSpec, targets, q0: np.ndarray, max_jump_rad: float
) -> np.ndarray | None:
    """IK along a path of TCP poses ``targets`` (M, 4, 4) in the base frame, from the
    configuration ``q0`` (dof,): per waypoint the solution nearest the previous
    configuration (shifted by 2 pi multiples toward it, within limits), (M, dof); None
    where a waypoint has no solution or its solution is more than ``max_jump_rad``
    (Euclidean, rad) from the previous configuration.

    UR arms solve every waypoint in closed form in one batch (the branches do not depend
    on a seed) and take the branch nearest the previous waypoint's; other arms run
    :func:`dls_ik`'s iteration waypoint by waypoint, each warm-started from the previous
    solution, in one compiled call (:func:`dyngrasp.robots.ik_compiled.solve_path`)."""
    t = _targets(targets)
    q0 = np.asarray(q0, dtype=float).reshape(spec.dof)
    if spec.ur_dh is None:
        from dyngrasp.robots.ik_compiled import solve_path

        settings = (
            POSITION_TOL_M,
            ORIENTATION_TOL_RAD,
            DLS_MAX_ITERS,
            DLS_DAMPING,
            DLS_MAX_STEP_RAD,
            DLS_STALL_ITERS,
        )
        q, solved = solve_path(
            np.array(t, dtype=float, order="C"),
            np.array(q0, dtype=float, order="C"),
            *_kernel_model(spec),
            settings,
            float(max_jump_rad),
        )
        return q if solved == len(t) else None
    out, q = [], q0
    for sols in ur_ik(spec, t, reference=q0):
        if len(sols) == 0:
            return None
        shifted = nearest_equivalent(spec, sols, q)
        q_next = shifted[np.argmin(np.linalg.norm(shifted - q, axis=-1))]
        if np.linalg.norm(q_next - q) > max_jump_rad:
            return None
        out.append(q_next)
        q = q_next
    return np.array(out)


def _per_target_seeds(spec: RobotSpec, m: int, seeds, target_seeds) -> np.ndarray | None:
    """Seeds (m, S, dof): each target's warm seed (a NaN row falls back to ``seeds[0]``,
    or to zeros) followed by the common ``seeds``; None when there are neither."""
    common = None if seeds is None else np.broadcast_to(seeds, (m, *seeds.shape))
    if target_seeds is None:
        return None if common is None else np.asarray(common)
    warm = np.array(target_seeds, dtype=float).reshape(m, 1, spec.dof)
    missing = np.isnan(warm).any(axis=-1)
    warm[missing] = 0.0 if seeds is None else seeds[0]
    return warm if common is None else np.concatenate([warm, common], axis=1)


def solve_ik(
    spec: RobotSpec,
    targets,
    seeds=None,
    rng=None,
    n_random_seeds: int = 8,
    random_if_unsolved: bool = False,
    target_seeds=None,
    random_allowed=None,
) -> list[np.ndarray]:
    """IK of TCP poses ``targets`` (M, 4, 4) (or one (4, 4)) in the base frame.

    Returns per target an array (k, dof) of distinct solutions within joint limits,
    possibly empty, sorted by joint-space distance to ``seeds[0]`` when seeds are given.
    UR arms (``spec.ur_dh``) use the closed form, with each solution shifted by 2 pi
    multiples to the equivalent nearest ``seeds[0]`` (if given). Other arms use
    :func:`dls_ik` from ``seeds`` (S, dof) plus ``n_random_seeds`` uniform random seeds
    drawn from ``rng`` (a Generator or seed; default seed 0, so results are reproducible),
    accepting 1e-4 m and 1e-3 rad. With ``random_if_unsolved`` the random seeds are tried
    only for the targets that no given seed solves: the solution nearest the seeds comes
    at a fraction of the cost, at the price of the other branches of solved targets;
    ``random_allowed`` (M,) bool then limits the random seeds to the unsolved targets it marks.
    ``target_seeds`` (M, dof), NaN rows for none, adds one seed per target (a warm start
    such as the last cycle's solution of the same grasp; numerical IK only).
    """
    t = _targets(targets)
    seeds = None if seeds is None else np.asarray(seeds, float).reshape(-1, spec.dof)
    ref = None if seeds is None else seeds[0]
    if spec.ur_dh is not None:
        return _kept(*_ur_ik_rows(spec, t, ref), ref)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng or 0)
    lo = np.where(spec.continuous, -np.pi, spec.lower)
    hi = np.where(spec.continuous, np.pi, spec.upper)
    random = rng.uniform(lo, hi, size=(n_random_seeds, spec.dof))
    given = _per_target_seeds(spec, len(t), seeds, target_seeds)
    if given is not None and random_if_unsolved:
        n_given = given.shape[1]
        q, ok = dls_ik(spec, t, given)
        allowed = np.ones(len(t), bool) if random_allowed is None else random_allowed
        unsolved = np.flatnonzero(~ok.any(axis=1) & allowed)
        if unsolved.size and n_random_seeds:
            qr, okr = dls_ik(spec, t[unsolved], random)
            q = np.concatenate([q, np.zeros((len(t), n_random_seeds, spec.dof))], axis=1)
            ok = np.concatenate([ok, np.zeros((len(t), n_random_seeds), bool)], axis=1)
            q[unsolved, n_given:], ok[unsolved, n_given:] = qr, okr
    else:
        rand = np.broadcast_to(random, (len(t), *random.shape))
        q, ok = dls_ik(spec, t, rand if given is None else np.concatenate([given, rand], 1))
    if ref is not None:
        q = nearest_equivalent(spec, q, ref)
    return _kept(q, _distinct_rows(q, ok, tol=1e-3), ref)
