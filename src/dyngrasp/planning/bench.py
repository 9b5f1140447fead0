"""Benchmark of motion generation: the seeded planner and the path retimer.

Problems are drawn from the scenarios ``linear``, ``obstacles`` and ``slab`` (tasks from
:func:`~dyngrasp.motions.sample_tasks`, every object, the scene built as a trial builds
its planning scene). The target stands on the pad at a uniformly drawn time of its
conveyor motion. Each task gives two problems: from home to a pre-grasp of the target,
then from that pre-grasp to a pre-grasp of the target at another time. A goal is a
collision-free IK solution of a pre-grasp of the object's geometric grasps (random grasp
order, the solution nearest the start first). Only feasible problems count: start and
goal collision-free. Start states are at rest. Every plan has a trial's budget of
configurations checked (:data:`dyngrasp.planning.PLAN_CHECKS`); ``capped`` counts the
problems it stopped unsolved, which count as failures in ``success_rate``.

Moving-goal cycles: sequences on ``slab`` and ``obstacles`` tasks; the target advances
``CYCLE_DT_S`` = 0.3 s along its path per cycle; each cycle re-solves the goal (the free
IK solution of any grasp nearest the previous goal) and plans from where the arm is after
executing the previous cycle's trajectory for 0.3 s (so ``v0`` is non-zero; retimed with
the scene checking the blend), seeded with the previous path or not. The plan change of a
cycle is the mean Euclidean joint distance (rad) between the new path and what remained
of the previous one from the new start, both resampled to ``CHANGE_POINTS`` points evenly
spaced in arc length. ``seeded_*``/``unseeded_*`` keys count the cycles whose straight
edge start -> goal was blocked (where seeding can make a difference: elsewhere both modes
return that edge); ``*_all`` keys count every cycle.

Per cycle: ``plan_retime_ms_*`` is each problem's planning plus retiming time (planning
alone when it failed), the cost of one replanning cycle; ``*_cycle_plan_retime_ms_p99``
the same over the moving-goal cycles (retimed from the current velocity, the blend
collision-checked).

Limits: ``max_vel_ratio`` and ``max_acc_ratio`` are the peak ``|qdot_j| / v_j`` and
``|qddot_j| / a_j`` over all retimed trajectories, accelerations by differencing the
240 Hz velocities. Times are wall-clock on whatever else the machine runs (noisy):
``check_us`` is the time of one collision check measured alongside, and ``checks_*``
count the checks per plan, which do not depend on the load; ``plan_cpu_ms_*`` are the
same plans' CPU times (of the planning thread), which leave out the stalls when the
process is not running (another process on its core, or the host descheduling the
machine).
When ompl imports, the same problems are solved with ompl's RRT-Connect plus its path
simplifier over the same collision checker (``ompl_*`` keys); toppra retimes the same
paths from rest for comparison (``toppra_*`` keys). Both run after all of ours are timed
(the scenes rebuilt), so that their garbage collections do not land inside our timings.
"""

from __future__ import annotations

import time

import numpy as np

from dyngrasp.geometry import Pose, yaw_quat
from dyngrasp.grasps.geometric import geometric_grasps
from dyngrasp.motions import ConveyorMotion, sample_tasks
from dyngrasp.motions.task import Task
from dyngrasp.objects import object_names
from dyngrasp.objects.models import object_model
from dyngrasp.physical import PAD_HALF_HEIGHT_M
from dyngrasp.planning import PLAN_CHECKS
from dyngrasp.planning.collision import EDGE_STEP_RAD
from dyngrasp.planning.path_retime import retime_path, trajectory_free
from dyngrasp.planning.planner import SeededPlanner
from dyngrasp.planning.scene import PlanningScene, scene_for_task
from dyngrasp.planning.shortcut import path_length
from dyngrasp.planning.trajectory import JointTrajectory
from dyngrasp.robots import RobotSpec, get_robot, nearest_equivalent, solve_ik

SCENARIOS = ("linear", "obstacles", "slab")
CYCLE_DT_S = 0.3
CYCLES = 8
CHANGE_POINTS = 32
#: Wall-clock cap (s) of each plan here: generous, so that the deterministic iteration cap
#: decides success and a loaded machine only shows in the times.
PLAN_TIME_CAP_S = 1.0


# ---------------------------------------------------------------------------- scenes
def place_target(scene: PlanningScene, task: Task, motion: ConveyorMotion, t: float) -> Pose:
    """Put the pad and the target (resting on it) where the conveyor has them at ``t`` s."""
    m = object_model(task.object, "primitive")
    pad = motion.position(t)
    pos = pad.copy()
    pos[2] = pad[2] + PAD_HALF_HEIGHT_M - m.bottom_z
    pose = Pose(
        tuple(float(v) for v in pos), tuple(float(v) for v in yaw_quat(task.object_yaw_rad))
    )
    scene.set_target(task.object, pose)
    scene.set_pad(pad)
    return pose


def _ik_all(robot, targets, ref, rng) -> list[np.ndarray]:
    sols = solve_ik(robot, targets, seeds=ref[None], rng=rng)
    out = []
    for s in sols:
        if len(s):
            s = nearest_equivalent(robot, s, ref)
            s = s[np.argsort(np.linalg.norm(s - ref, axis=1))]
        out.append(s)
    return out


def pregrasp_goal(scene, robot, pregrasps_obj, pose: Pose, ref, rng, nearest_overall=False):
    """A collision-free IK solution of a pre-grasp (object frame, (N, 4, 4)) of the target
    at ``pose``: with ``nearest_overall`` the one nearest ``ref`` over all grasps, else the
    nearest of the first grasp (random order) that has one. None if there is none."""
    targets = pose.matrix() @ pregrasps_obj
    order = rng.permutation(len(targets))
    sols = _ik_all(robot, targets[order], ref, rng)
    if nearest_overall:
        cand = [s for s in sols if len(s)]
        if not cand:
            return None
        allq = np.vstack(cand)
        allq = allq[np.argsort(np.linalg.norm(allq - ref, axis=1))]
        for q in allq[:32]:
            if scene.free(q)[0]:
                return q
        return None
    for s in sols:
        for q in s[:4]:
            if scene.free(q)[0]:
                return q
    return None


# ---------------------------------------------------------------------------- metrics
def resample(path: np.ndarray, n: int) -> np.ndarray:
    """``n`` points evenly spaced in Euclidean arc length along the polyline (K, dof)."""
    path = np.asarray(path, float)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 1e-12:
        return np.repeat(path[:1], n, axis=0)
    s = np.linspace(0.0, cum[-1], n)
    return np.stack([np.interp(s, cum, path[:, j]) for j in range(path.shape[1])], axis=1)


def remaining(path: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The part of ``path`` after the point nearest ``q``, starting at that point."""
    a, d = path[:-1], np.diff(path, axis=0)
    den = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    s = np.clip(np.einsum("ij,ij->i", q - a, d) / den, 0.0, 1.0)
    proj = a + s[:, None] * d
    j = int(np.argmin(np.linalg.norm(proj - q, axis=1)))
    return np.vstack([proj[j], path[j + 1 :]])


def plan_change(prev: np.ndarray, new: np.ndarray, n: int = CHANGE_POINTS) -> float:
    """Mean joint distance (rad) between ``new`` and the rest of ``prev`` from new's start."""
    rest = remaining(prev, new[0])
    return float(np.mean(np.linalg.norm(resample(rest, n) - resample(new, n), axis=1)))


def limit_ratios(traj: JointTrajectory, robot: RobotSpec) -> tuple[float, float]:
    """Peak |velocity| / limit and |acceleration| / limit (finite differences at dt)."""
    v = float(np.max(np.abs(traj.velocities) / robot.max_velocity))
    if len(traj.velocities) < 2:
        return v, 0.0
    acc = np.diff(traj.velocities, axis=0) / traj.dt
    return v, float(np.max(np.abs(acc) / robot.max_acceleration))


def _pct(x, q) -> float | None:
    return None if len(x) == 0 else round(float(np.percentile(x, q)), 3)


# ---------------------------------------------------------------------------- ompl
def _ompl_solver(scene: PlanningScene, robot: RobotSpec, seed: int):
    """An ompl RRT-Connect (default range) + path simplifier over ``scene``'s checker, or
    None if ompl does not import. Its motion validator checks edges every
    ``EDGE_STEP_RAD`` of Euclidean joint distance (ours: of the largest joint's travel)."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:
        return None
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
    dof = robot.dof
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for j in range(dof):
        bounds.setLow(j, float(robot.lower[j]))
        bounds.setHigh(j, float(robot.upper[j]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    counter = [0]

    def valid(state) -> bool:
        counter[0] += 1
        return bool(scene.free(np.array([state[j] for j in range(dof)]))[0])

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(EDGE_STEP_RAD / space.getMaximumExtent())
    ss.setPlanner(og.RRTConnect(si))

    def solve(start, goal, time_s) -> dict:
        ss.clear()
        s, g = space.allocState(), space.allocState()
        for j in range(dof):
            s[j] = float(start[j])
            g[j] = float(goal[j])
        ss.setStartAndGoalStates(s, g)
        counter[0] = 0
        t0 = time.perf_counter()
        ss.solve(time_s)
        t1 = time.perf_counter()
        ok = ss.haveExactSolutionPath()
        length = float("nan")
        if ok:
            ss.simplifySolution()
            length = float(ss.getSolutionPath().length())
        t2 = time.perf_counter()
        return {
            "ok": ok,
            "solve_s": t1 - t0,
            "total_s": t2 - t0,
            "checks": counter[0],
            "length": length,
        }

    return solve


def check_time_us(robot: RobotSpec, n: int = 400, seed: int = 0) -> float:
    """Wall time (us) of one collision check here and now (a calibration for the times)."""
    task = sample_tasks(robot.name, "obstacles", ["cube"], 1, seed)[0]
    scene = scene_for_task(task, robot)
    try:
        place_target(scene, task, ConveyorMotion(task), 0.0)
        q = robot.home + np.random.default_rng(seed).normal(0.0, 0.4, (n, robot.dof))
        t0 = time.perf_counter()
        scene.free(q)
        return 1e6 * (time.perf_counter() - t0) / n
    finally:
        scene.close()


# ---------------------------------------------------------------------------- toppra
def toppra_retime(path: np.ndarray, robot: RobotSpec) -> tuple[float, float] | None:
    """(wall time s, motion time s) of toppra on a cubic spline through ``path`` from rest
    to rest, or None if toppra fails."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    path = np.asarray(path, float)
    t0 = time.perf_counter()
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    s /= max(s[-1], 1e-12)
    if len(path) == 2:
        path = np.vstack([path[0], 0.5 * (path[0] + path[1]), path[1]])
        s = np.array([0.0, 0.5, 1.0])
    geo = ta.SplineInterpolator(s, path)
    vlim = np.stack([-robot.max_velocity, robot.max_velocity], axis=1)
    alim = np.stack([-robot.max_acceleration, robot.max_acceleration], axis=1)
    inst = algo.TOPPRA(
        [constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
        geo,
        parametrizer="ParametrizeConstAccel",
    )
    traj = inst.compute_trajectory(0.0, 0.0)
    dt = time.perf_counter() - t0
    if traj is None:
        return None
    return dt, float(traj.duration)


# ---------------------------------------------------------------------------- bench
def _tasks(robot_name: str, count: int, seed: int) -> list[Task]:
    objs = object_names()
    per = max(1, int(np.ceil(count / (len(SCENARIOS) * len(objs)))))
    by_scenario = [sample_tasks(robot_name, sc, objs, per, seed) for sc in SCENARIOS]
    out = []
    for k in range(per * len(objs)):
        for lst in by_scenario:
            out.append(lst[k])
    return out


def bench_planning(
    robot: str | RobotSpec,
    problems: int = 200,
    seed: int = 0,
    sequences: int | None = None,
    compare: bool = True,
) -> dict:
    """Plan and retime ``problems`` feasible problems and ``sequences`` moving-goal
    sequences of ``CYCLES`` cycles (default ``max(6, problems // 10)``) for ``robot`` (a
    name or a spec); with ``compare`` also run ompl and toppra on the same problems.
    Returns the metrics: times in ms, lengths in rad, motion times in s."""
    spec = robot if isinstance(robot, RobotSpec) else get_robot(robot)
    rng = np.random.default_rng(seed)
    sequences = max(6, problems // 10) if sequences is None else sequences
    plan_ms, retime_ms, lengths, motion_s, checks = [], [], [], [], []
    plan_cpu_ms: list[float] = []
    plan_retime_ms: list[float] = []
    by_scen: dict[str, list[float]] = {s: [] for s in SCENARIOS}
    ok_scen: dict[str, list[bool]] = {s: [] for s in SCENARIOS}
    used = {"retarget": 0, "tree": 0, "none": 0}
    vel_ratio, acc_ratio = 0.0, 0.0
    ompl_runs: list[dict] = []
    toppra_ms: list[float] = []
    feasible = attempted = solved = capped = 0
    tasks = _tasks(spec.name, max(1, problems // 2) + 8, seed)
    # (task index, target time, start, goal, our path or None, its motion time s or None)
    # of every feasible problem:
    # ompl and toppra run on them after ours are timed, so that their garbage and
    # caches do not land in our timings.
    solved_problems: list[tuple] = []
    k = 0
    while feasible < problems and k < 4 * len(tasks):
        task = tasks[k % len(tasks)]
        k += 1
        scene = scene_for_task(task, spec)
        motion = ConveyorMotion(task)
        pre = geometric_grasps(object_model(task.object, "primitive"), spec).pregrasps
        prng = np.random.default_rng(rng.integers(2**63))
        planner = SeededPlanner(
            scene, spec, prng, max_time_s=PLAN_TIME_CAP_S, max_checks=PLAN_CHECKS
        )
        start = spec.home.copy()
        for _ in range(2):
            if feasible >= problems:
                break
            attempted += 1
            t_pose = float(rng.uniform(0, motion.duration))
            pose = place_target(scene, task, motion, t_pose)
            goal = pregrasp_goal(scene, spec, pre, pose, start, rng)
            if goal is None or not scene.free(start)[0]:
                continue
            feasible += 1
            cpu0 = time.thread_time()
            res = planner.plan(start, goal)
            plan_cpu_ms.append(1e3 * (time.thread_time() - cpu0))
            plan_ms.append(1e3 * res.time_s)
            checks.append(res.checks)
            by_scen[task.scenario].append(1e3 * res.time_s)
            ok_scen[task.scenario].append(res.success)
            used[res.seeded_used] += 1
            capped += res.capped
            if not res.success:
                solved_problems.append((k - 1, t_pose, start, goal, None, None))
                plan_retime_ms.append(plan_ms[-1])
                continue
            solved += 1
            t0 = time.perf_counter()
            traj = retime_path(0.0, res.path, np.zeros(spec.dof), spec)
            retime_ms.append(1e3 * (time.perf_counter() - t0))
            plan_retime_ms.append(plan_ms[-1] + retime_ms[-1])
            v, a = limit_ratios(traj, spec)
            vel_ratio, acc_ratio = max(vel_ratio, v), max(acc_ratio, a)
            lengths.append(path_length(res.path))
            motion_s.append(traj.duration)
            solved_problems.append((k - 1, t_pose, start, goal, res.path, traj.duration))
            start = goal
        scene.close()
    cyc = _cycles(spec, sequences, seed)
    if compare:
        ompl_runs, toppra_ms, toppra_s, own_s = _compare(spec, tasks, solved_problems, seed)
    vel_ratio = max(vel_ratio, cyc.pop("vel_ratio"))
    acc_ratio = max(acc_ratio, cyc.pop("acc_ratio"))
    retime_all = retime_ms + cyc.pop("retime_ms")
    out = {
        "robot": spec.name,
        "problems": feasible,
        "attempted": attempted,
        "success_rate": round(solved / max(1, feasible), 4),
        "plan_checks": PLAN_CHECKS,
        "capped": capped,
        "plan_ms_p50": _pct(plan_ms, 50),
        "plan_ms_p99": _pct(plan_ms, 99),
        "plan_cpu_ms_p50": _pct(plan_cpu_ms, 50),
        "plan_cpu_ms_p99": _pct(plan_cpu_ms, 99),
        "retime_ms_p50": _pct(retime_all, 50),
        "retime_ms_p99": _pct(retime_all, 99),
        "plan_retime_ms_p50": _pct(plan_retime_ms, 50),
        "plan_retime_ms_p99": _pct(plan_retime_ms, 99),
        **{k_: cyc.pop(k_) for k_ in list(cyc) if not k_.startswith("_")},
        "max_vel_ratio": round(vel_ratio, 6),
        "max_acc_ratio": round(acc_ratio, 6),
        "path_length_rad_mean": _mean(lengths),
        "motion_s_mean": _mean(motion_s),
        "motion_s_p99": _pct(motion_s, 99),
        "checks_p50": _pct(checks, 50),
        "checks_p99": _pct(checks, 99),
        "check_us": round(check_time_us(spec, seed=seed), 1),
        "success_by_scenario": {
            s: None if not v else round(float(np.mean(v)), 4) for s, v in ok_scen.items()
        },
        "plan_ms_p50_by_scenario": {s: _pct(v, 50) for s, v in by_scen.items()},
        "plan_ms_p99_by_scenario": {s: _pct(v, 99) for s, v in by_scen.items()},
        "seeded_used_problems": used,
    }
    if ompl_runs:
        ok = [r["ok"] for r in ompl_runs]
        out.update(
            {
                "ompl_success_rate": round(float(np.mean(ok)), 4),
                "ompl_plan_ms_p50": _pct([1e3 * r["total_s"] for r in ompl_runs], 50),
                "ompl_plan_ms_p99": _pct([1e3 * r["total_s"] for r in ompl_runs], 99),
                "ompl_solve_ms_p50": _pct([1e3 * r["solve_s"] for r in ompl_runs], 50),
                "ompl_checks_p50": _pct([r["checks"] for r in ompl_runs], 50),
                "ompl_checks_p99": _pct([r["checks"] for r in ompl_runs], 99),
                "ompl_path_length_rad_mean": _mean([r["length"] for r in ompl_runs if r["ok"]]),
            }
        )
    if toppra_ms:
        out.update(
            {
                "toppra_retime_ms_p50": _pct(toppra_ms, 50),
                "toppra_retime_ms_p99": _pct(toppra_ms, 99),
                "toppra_motion_s_mean": _mean(toppra_s),
                "own_motion_s_mean_same_paths": _mean(own_s),
            }
        )
    return out


def _compare(spec: RobotSpec, tasks: list[Task], solved_problems, seed: int):
    """ompl's RRT-Connect on the same problems (the scene rebuilt, the target placed as
    it was) and toppra on the same paths: (ompl runs, toppra ms, toppra motion s, our
    motion s on the same paths)."""
    ompl_runs, toppra_ms, toppra_s, own_s = [], [], [], []
    by_task: dict[int, list] = {}
    for row in solved_problems:
        by_task.setdefault(row[0], []).append(row)
    for k, rows in by_task.items():
        task = tasks[k % len(tasks)]
        scene = scene_for_task(task, spec)
        motion = ConveyorMotion(task)
        solve = _ompl_solver(scene, spec, seed + k + 1)
        for _, t_pose, start, goal, path, own_motion_s in rows:
            place_target(scene, task, motion, t_pose)
            if solve is not None:
                ompl_runs.append(solve(start, goal, PLAN_TIME_CAP_S))
            if path is None:
                continue
            tt = toppra_retime(path, spec)
            if tt is not None:
                toppra_ms.append(1e3 * tt[0])
                toppra_s.append(tt[1])
                own_s.append(own_motion_s)
        scene.close()
    return ompl_runs, toppra_ms, toppra_s, own_s


def _mean(x) -> float | None:
    return None if len(x) == 0 else round(float(np.mean(x)), 4)


def _cycles(spec: RobotSpec, sequences: int, seed: int) -> dict:
    """Seeded vs unseeded planning over moving-goal sequences (see the module doc)."""

    def fresh():
        keys = ("ms", "change", "ok", "ms_all", "change_all", "ok_all", "traj_free", "total")
        return {k: [] for k in keys}

    stats = {True: fresh(), False: fresh()}
    used = {"retarget": 0, "tree": 0, "none": 0}
    retime_ms: list[float] = []
    vel_ratio = acc_ratio = 0.0
    objs = object_names()
    per = 2 * max(1, int(np.ceil(sequences / (2 * len(objs)))))
    pools = [sample_tasks(spec.name, sc, objs, per, seed + 1) for sc in ("slab", "obstacles")]
    candidates = [t for pair in zip(*pools, strict=True) for t in pair]
    n = skipped = 0
    for task in candidates:
        if n >= sequences:
            break
        scene = scene_for_task(task, spec)
        motion = ConveyorMotion(task)
        place_target(scene, task, motion, 0.0)
        if not scene.free(spec.home)[0]:
            skipped += 1
            scene.close()
            continue
        n += 1
        pre = geometric_grasps(object_model(task.object, "primitive"), spec).pregrasps
        t_first = float(np.random.default_rng([seed, n]).uniform(0, 0.5 * motion.duration))
        for seeded in (True, False):
            st = stats[seeded]
            rng = np.random.default_rng([seed, n, 1])
            planner = SeededPlanner(
                scene,
                spec,
                np.random.default_rng([seed, n, 2]),
                seeding=seeded,
                max_checks=PLAN_CHECKS,
            )
            q, v = spec.home.copy(), np.zeros(spec.dof)
            prev_path = prev_goal = traj = None
            for c in range(CYCLES):
                pose = place_target(scene, task, motion, t_first + CYCLE_DT_S * c)
                ref = q if prev_goal is None else prev_goal
                goal = pregrasp_goal(scene, spec, pre, pose, ref, rng, nearest_overall=True)
                if goal is not None:
                    blocked = not scene.edge_free(q, goal)
                    res = planner.plan(q, goal, prev_path)
                    if seeded:
                        used[res.seeded_used] += 1
                    change = None
                    if res.success and prev_path is not None:
                        change = plan_change(prev_path, res.path)
                    for suffix, keep in (("_all", True), ("", blocked)):
                        if keep:
                            st["ms" + suffix].append(1e3 * res.time_s)
                            st["ok" + suffix].append(res.success)
                            if change is not None:
                                st["change" + suffix].append(change)
                    if res.success:
                        t0 = time.perf_counter()
                        traj = retime_path(0.0, res.path, v, spec, scene=scene)
                        retime_ms.append(1e3 * (time.perf_counter() - t0))
                        st["total"].append(1e3 * res.time_s + retime_ms[-1])
                        st["traj_free"].append(trajectory_free(scene, traj))
                        vr, ar = limit_ratios(traj, spec)
                        vel_ratio, acc_ratio = max(vel_ratio, vr), max(acc_ratio, ar)
                        prev_path, prev_goal = res.path, goal
                    else:
                        st["total"].append(1e3 * res.time_s)
                if traj is None:
                    continue
                q, v = traj.sample(CYCLE_DT_S)
                traj = JointTrajectory(
                    traj.t0 - CYCLE_DT_S, traj.dt, traj.positions, traj.velocities
                )
        scene.close()
    s, u = stats[True], stats[False]
    return {
        "seeded_plan_ms_p50": _pct(s["ms"], 50),
        "unseeded_plan_ms_p50": _pct(u["ms"], 50),
        "seeded_plan_change": _mean(s["change"]),
        "unseeded_plan_change": _mean(u["change"]),
        "seeded_plan_ms_p99": _pct(s["ms"], 99),
        "unseeded_plan_ms_p99": _pct(u["ms"], 99),
        "seeded_cycle_success": _mean(s["ok"]),
        "unseeded_cycle_success": _mean(u["ok"]),
        "blocked_cycles": [len(s["ms"]), len(u["ms"])],
        "seeded_plan_ms_p50_all": _pct(s["ms_all"], 50),
        "unseeded_plan_ms_p50_all": _pct(u["ms_all"], 50),
        "seeded_plan_change_all": _mean(s["change_all"]),
        "unseeded_plan_change_all": _mean(u["change_all"]),
        "seeded_cycle_success_all": _mean(s["ok_all"]),
        "unseeded_cycle_success_all": _mean(u["ok_all"]),
        "cycles": [len(s["ms_all"]), len(u["ms_all"])],
        "sequences": n,
        "sequences_skipped_home_in_collision": skipped,
        "seeded_used_cycles": used,
        "seeded_cycle_plan_retime_ms_p99": _pct(s["total"], 99),
        "unseeded_cycle_plan_retime_ms_p99": _pct(u["total"], 99),
        "cycle_retime_ms_p50": _pct(retime_ms, 50),
        "cycle_retime_ms_p99": _pct(retime_ms, 99),
        "cycle_trajectory_free": _mean(s["traj_free"] + u["traj_free"]),
        "retime_ms": retime_ms,
        "vel_ratio": vel_ratio,
        "acc_ratio": acc_ratio,
    }
