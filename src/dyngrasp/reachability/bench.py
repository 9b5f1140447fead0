"""How well a reachability map predicts collision-free IK, and how fast it answers.

``bench_reachability(robot)`` measures, with the ground truth of
:mod:`dyngrasp.reachability.label` (collision-free IK found exactly as the map's labels
are: floor and self collision, same solver and settings):

* ``auc``: the ROC AUC of the interpolated value for predicting reachability of
  ``n_poses`` TCP poses drawn continuously (not on grid points) and uniformly in the
  grid's workspace cylinder, orientations uniform on SO(3); ``auc_conveyor`` the same on
  the poses within the conveyor zone (``r`` in the robot's path range widened by the
  half path length, ``z <= 0.5`` m).
* ``lookup_us_100``: the time (us) of one :meth:`ReachabilityMap.value` call on 100 poses
  (:func:`time_lookup`: 4000 calls in 20 blocks, the best block's mean wall time;
  ``lookup_us_100_median`` the median block's, ``lookup_cpu_us_100`` the CPU time).
* ``top10_ik_rate`` / ``random10_ik_rate``: on ``n_object_poses`` object poses along the
  scenario paths (tasks from :func:`dyngrasp.motions.sample_tasks` over every scenario
  and target object, the pad at a uniform time of its path, the object upright on the
  pad with a uniform yaw), the fraction of the 10 grasps ranked highest by
  :func:`grasp_reachability` (resp. 10 drawn at random) whose grasp and pre-grasp both
  have collision-free IK. The pad and the object are not in the collision scene, as in
  the map. Grasps: the object's grasp database when
  ``dyngrasp.grasps.database.load_grasp_database`` provides one, otherwise the geometric
  set plus copies turned about the object's z axis by uniform angles (about
  ``GRASPS_PER_OBJECT`` in all).
"""

from __future__ import annotations

import time

import numpy as np

from dyngrasp.grasps.grasp_set import GraspSet
from dyngrasp.reachability.grid import sample_workspace_poses
from dyngrasp.reachability.label import IKSettings, Labeller
from dyngrasp.reachability.lookup import ReachabilityMap
from dyngrasp.reachability.rank import grasp_reachability
from dyngrasp.robots import get_robot

GRASPS_PER_OBJECT = 100
CONVEYOR_Z_MAX_M = 0.5


def roc_auc(score: np.ndarray, truth: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for boolean ``truth`` (ties count half)."""
    from scipy.stats import rankdata

    truth = np.asarray(truth, bool)
    n_pos, n_neg = int(truth.sum()), int((~truth).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(score)
    return float((ranks[truth].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def time_lookup(
    reach_map: ReachabilityMap, poses: np.ndarray, calls: int = 4000, blocks: int = 20
) -> dict[str, float]:
    """Time (us) of one ``value(poses)`` call over ``calls`` calls in ``blocks`` blocks:
    ``best`` the fastest block's mean wall time (the least disturbed by other processes),
    ``median`` the median block's, ``cpu`` the thread's CPU time per call."""
    reach_map.value(poses)
    per_block = max(1, calls // blocks)
    means = []
    cpu0 = time.thread_time()
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(per_block):
            reach_map.value(poses)
        means.append((time.perf_counter() - t0) / per_block)
    cpu = (time.thread_time() - cpu0) / (per_block * blocks)
    return {
        "best": float(np.min(means) * 1e6),
        "median": float(np.median(means) * 1e6),
        "cpu": float(cpu * 1e6),
    }


def _turned_copies(grasps: GraspSet, n_total: int, rng: np.random.Generator) -> GraspSet:
    """``grasps`` plus copies turned about the object's z axis by uniform angles."""
    from dyngrasp.reachability.grid import rz

    n = len(grasps)
    copies = max(0, int(np.ceil(n_total / max(n, 1))) - 1)
    if n == 0 or copies == 0:
        return grasps
    angle = rng.uniform(-np.pi, np.pi, size=(copies, 1))
    rot = np.zeros((copies, 1, 4, 4))
    rot[..., :3, :3] = rz(angle)
    rot[..., 3, 3] = 1.0

    def turn(t: np.ndarray) -> np.ndarray:
        return np.concatenate([t, (rot @ t[None]).reshape(-1, 4, 4)])

    return GraspSet(
        grasps.object,
        grasps.robot,
        turn(grasps.grasps),
        turn(grasps.pregrasps),
        np.tile(grasps.success_rate, copies + 1),
        np.tile(grasps.width_m, copies + 1),
    )


def bench_grasps(robot, obj: str, rng: np.random.Generator) -> tuple[GraspSet, str]:
    """The grasps of ``obj`` used by the benchmark and where they came from."""
    spec = robot if not isinstance(robot, str) else get_robot(robot)
    try:
        from dyngrasp.grasps.database import load_grasp_database

        db = load_grasp_database(spec.name, obj)
        if len(db) > 0:
            return db, "database"
    except Exception:  # noqa: BLE001 - no database yet: fall back to geometric grasps
        pass
    from dyngrasp.grasps.geometric import geometric_grasps
    from dyngrasp.objects.models import object_model

    g = geometric_grasps(object_model(obj, "primitive"), spec)
    return _turned_copies(g, GRASPS_PER_OBJECT, rng), "geometric+turned"


def object_poses(robot: str, n: int, rng: np.random.Generator, seed: int = 0):
    """``n`` (object name, pose (4, 4)) pairs along the scenario paths of ``robot``."""
    from dyngrasp.motions import PAD_SIZE_M, ConveyorMotion, sample_tasks, scenario_names
    from dyngrasp.objects import object_names
    from dyngrasp.objects.models import object_model
    from dyngrasp.reachability.grid import rz

    objects = object_names()
    scenarios = scenario_names()
    per = int(np.ceil(n / (len(scenarios) * len(objects))))
    tasks = [t for s in scenarios for t in sample_tasks(robot, s, objects, per, seed)]
    pick = rng.choice(len(tasks), size=n, replace=len(tasks) < n)
    bottoms = {o: object_model(o, "primitive").bottom_z for o in objects}
    out = []
    for i in pick:
        task = tasks[i]
        motion = ConveyorMotion(task)
        p = motion.position(rng.uniform(0.0, motion.duration))
        t = np.eye(4)
        t[:3, :3] = rz(rng.uniform(-np.pi, np.pi))
        t[:3, 3] = [p[0], p[1], p[2] + 0.5 * PAD_SIZE_M[2] - bottoms[task.object]]
        out.append((task.object, t))
    return out


def bench_reachability(
    robot,
    n_poses: int = 10000,
    n_object_poses: int = 1000,
    seed: int = 0,
    reach_map: ReachabilityMap | None = None,
    progress: bool = False,
) -> dict:
    """The map's accuracy and speed for ``robot`` (see the module docstring)."""
    spec = robot if not isinstance(robot, str) else get_robot(robot)
    m = reach_map or ReachabilityMap.load(spec.name)
    ik = m.meta.get("ik", {})
    settings = IKSettings(**{k: ik[k] for k in IKSettings.__dataclass_fields__ if k in ik})
    lab = Labeller(spec, settings)
    rng = np.random.default_rng([seed, 1])
    try:
        t0 = time.perf_counter()
        poses = sample_workspace_poses(m.grid, n_poses, rng)
        truth = lab.poses(poses, np.random.default_rng([seed, 2]))
        value = m.value(poses)
        auc = roc_auc(value, truth)
        r = np.hypot(poses[:, 0, 3], poses[:, 1, 3])
        zone = _conveyor_zone(spec.name, r, poses[:, 2, 3])
        auc_zone = roc_auc(value[zone], truth[zone])
        heldout_s = time.perf_counter() - t0

        lookup = time_lookup(m, poses[:100])

        t0 = time.perf_counter()
        obj_rng = np.random.default_rng([seed, 3])
        pairs = object_poses(spec.name, n_object_poses, obj_rng, seed)
        grasp_sets: dict[str, tuple[GraspSet, str]] = {}
        top_ok, rand_ok, sources = [], [], set()
        it = pairs
        if progress:
            from tqdm import tqdm

            it = tqdm(pairs, desc=f"bench reachability {spec.name}", unit="pose")
        ik_rng = np.random.default_rng([seed, 4])
        for obj, pose in it:
            if obj not in grasp_sets:
                grasp_sets[obj] = bench_grasps(spec, obj, obj_rng)
            gs, source = grasp_sets[obj]
            sources.add(source)
            k = min(10, len(gs))
            v = grasp_reachability(m, gs, pose)
            top = np.argsort(-v, kind="stable")[:k]
            rand = obj_rng.choice(len(gs), size=k, replace=False)
            both = np.concatenate([top, rand])
            targets = pose @ np.concatenate([gs.grasps[both], gs.pregrasps[both]])
            ok = lab.poses(targets, ik_rng)
            ok = ok[: len(both)] & ok[len(both) :]
            top_ok.append(ok[:k])
            rand_ok.append(ok[k:])
        objects_s = time.perf_counter() - t0
    finally:
        lab.close()
    top_ok, rand_ok = np.concatenate(top_ok), np.concatenate(rand_ok)
    return {
        "robot": spec.name,
        "auc": auc,
        "lookup_us_100": lookup["best"],
        "top10_ik_rate": float(top_ok.mean()),
        "random10_ik_rate": float(rand_ok.mean()),
        "lookup_us_100_median": lookup["median"],
        "lookup_cpu_us_100": lookup["cpu"],
        "auc_conveyor": auc_zone,
        "n_poses": n_poses,
        "reachable_fraction": float(truth.mean()),
        "conveyor_poses": int(zone.sum()),
        "n_object_poses": len(pairs),
        "grasp_source": sorted(sources),
        "grasps_per_object": {o: len(g) for o, (g, _) in grasp_sets.items()},
        "map_cells": m.grid.size,
        "heldout_s": round(heldout_s, 2),
        "object_poses_s": round(objects_s, 2),
        "seed": seed,
    }


def _conveyor_zone(robot: str, r: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Poses near the conveyor paths of ``robot``: its path distance range widened by
    half the path length (chord ends), and below ``CONVEYOR_Z_MAX_M``."""
    from dyngrasp.motions import get_scenario

    lo, hi = get_scenario("linear").distance_range_m(robot)
    half = 0.5 * get_scenario("linear").length_m
    r_hi = float(np.hypot(hi, half))
    return (r >= lo - 0.1) & (r <= r_hi + 0.1) & (z <= CONVEYOR_Z_MAX_M)
