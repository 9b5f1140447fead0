"""Build a grasp database: sample candidates, screen, evaluate in stages, keep, validate.

The plan (:data:`FULL_PLAN`; :data:`QUICK_PLAN` for tests):

1. ``candidates`` antipodal, collision-free candidates (:mod:`dyngrasp.grasps.sampling`).
2. Geometric screen of every candidate (:func:`dyngrasp.grasps.evaluate.geometric_score`):
   a pool of ``pool`` candidates, picked round-robin over 26 approach-direction bins (the
   directions to the faces, edges and corners of a cube) best score first, skipping
   near-duplicates of a picked grasp (TCP within ``DUPLICATE_M`` and rotation within
   ``DUPLICATE_RAD``), so the pool covers every side of the object the hand can reach.
   A floating-gripper trial costs about 50-150 ms on this machine (PyBullet at the
   world's 150 solver iterations), so noisy trials of all 5000 candidates would take
   hours per object and gripper; the physics starts on the pool.
3. Physics stages ``stages`` = ((n, t), ...): the best ``n`` of the previous ranking (the
   pool order for the first stage) get noisy trials until each has ``t`` in total
   (:mod:`dyngrasp.grasps.evaluate`: +-1 cm, +-20 degrees), then are ranked by success
   rate, ties by mean slip, then by the geometric score. In the full plan 200 grasps get
   2 trials, the best 130 get 10 and the best 104 get 50, so every kept grasp has at
   least 50.
4. The best ``keep`` are stored (:mod:`dyngrasp.grasps.database`), most robust first.
5. Validation: ``validation_trials`` fresh noisy trials per kept grasp from a separate
   noise stream; the result goes into the JSON sidecar.

Resumable: the candidates, the tallies and the stage reached are checkpointed atomically
to ``cache_dir('grasps')`` every ``CHECKPOINT_S`` seconds; a rerun with the same plan
continues where it stopped (trial noise depends only on the seed, grasp and trial index).
The checkpoint is shared by every plan with the same candidate count and seed, so a
bigger plan reuses the trials a smaller one ran and only adds the missing ones.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import angle_between_rotations
from dyngrasp.grasps import floating, sampling
from dyngrasp.grasps.database import DATABASE_VERSION, database_path, save_grasp_database
from dyngrasp.grasps.evaluate import (
    BUILD_STREAM,
    NOISE_XY_M,
    NOISE_YAW_RAD,
    VALIDATION_SEED,
    Tally,
    TrialRunner,
    add_results,
    geometric_score,
    rank,
    validate,
)
from dyngrasp.grasps.sampling import Candidates, sample_candidates
from dyngrasp.objects import object_names
from dyngrasp.objects.models import object_model
from dyngrasp.paths import cache_dir
from dyngrasp.robots import RobotSpec, get_robot
from dyngrasp.sim.world import SOLVER_ITERATIONS, TIME_STEP

DUPLICATE_M = 0.005
DUPLICATE_RAD = float(np.deg2rad(15.0))
CHECKPOINT_S = 30.0
#: Trials run between checkpoint opportunities.
JOB_CHUNK = 50


@dataclass(frozen=True)
class BuildPlan:
    """How much work a build does (counts; ``stages`` = ((grasps, total trials), ...))."""

    candidates: int
    pool: int
    stages: tuple[tuple[int, int], ...]
    keep: int
    validation_trials: int
    seed: int = 0

    def key(self) -> str:
        """A hash of the whole plan (which stage a checkpoint reached is per plan)."""
        return _hash({**asdict(self), "version": DATABASE_VERSION})

    def candidate_key(self) -> str:
        """A hash of what fixes the candidates and the trial noise: plans sharing it share
        a checkpoint, so a bigger plan reuses a smaller one's trials."""
        return _hash({"candidates": self.candidates, "seed": self.seed, "v": DATABASE_VERSION})


def _hash(value: dict) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:12]


FULL_PLAN = BuildPlan(
    candidates=5000,
    pool=200,
    stages=((200, 2), (130, 10), (104, 50)),
    keep=100,
    validation_trials=20,
)
QUICK_PLAN = BuildPlan(candidates=40, pool=8, stages=((8, 1), (4, 2)), keep=3, validation_trials=1)


def _approach_bins() -> np.ndarray:
    d = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)], float)
    d = d[np.any(d != 0, axis=1)]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def diverse_pool(c: Candidates, size: int, score: np.ndarray) -> np.ndarray:
    """Indices of up to ``size`` candidates: round-robin over approach-direction bins,
    best ``score`` first within a bin, skipping near-duplicates of picked ones."""
    bins = np.argmax(c.grasps[:, :3, 2] @ _approach_bins().T, axis=1)
    queues = [list(np.flatnonzero(bins == b)[np.argsort(score[bins == b])]) for b in range(26)]
    queues = [q for q in queues if q]
    picked: list[int] = []
    while len(picked) < size and queues:
        for q in list(queues):
            while q:
                i = q.pop(0)
                if not picked or not _near(c.grasps[i], c.grasps[picked]):
                    picked.append(i)
                    break
            if not q:
                queues.remove(q)
            if len(picked) >= size:
                break
    return np.array(picked, dtype=np.int64)


def _near(g: np.ndarray, others: np.ndarray) -> bool:
    close = np.linalg.norm(others[:, :3, 3] - g[:3, 3], axis=1) < DUPLICATE_M
    if not np.any(close):
        return False
    return bool(np.any(angle_between_rotations(others[close], g) < DUPLICATE_RAD))


class _Checkpoint:
    """The resumable state of one build, saved atomically as an npz in the cache."""

    def __init__(self, path: Path):
        self.path = path
        self.last = time.monotonic()

    def load(self) -> dict | None:
        if not self.path.exists():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as z:
                return {k: np.array(z[k]) for k in z.files}
        except (OSError, ValueError):
            return None

    def save(self, state: dict, force: bool = False) -> None:
        if not force and time.monotonic() - self.last < CHECKPOINT_S:
            return
        tmp = self.path.with_name(f".{self.path.stem}.{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, **state)
        os.replace(tmp, self.path)
        self.last = time.monotonic()


def _state(c: Candidates, plan: BuildPlan, members, tally: Tally, stage: int, elapsed) -> dict:
    return {
        **{f"cand_{k}": getattr(c, k) for k in Candidates.__dataclass_fields__},
        **{f"members_{s}": np.asarray(m, np.int64) for s, m in enumerate(members)},
        "plan_key": np.array(plan.key()),
        "trials": tally.trials,
        "successes": tally.successes,
        "slip_sum_m": tally.slip_sum_m,
        "stage": np.array(stage),
        "elapsed_s": np.array(elapsed),
    }


def build_grasps(
    robot: str | RobotSpec,
    object: str,
    quick: bool = False,
    workers: int = 1,
    progress: bool = True,
    directory: str | Path | None = None,
    plan: BuildPlan | None = None,
) -> dict:
    """Build (or resume) and save the grasp database of ``object`` ('all' for every
    object) for ``robot``; returns the build statistics (JSON-ready). ``directory``
    overrides the output root (default: the package's ``data/grasps``)."""
    if object == "all":
        return {
            "objects": [
                build_grasps(robot, o, quick, workers, progress, directory, plan)
                for o in object_names()
            ]
        }
    spec = get_robot(robot) if isinstance(robot, str) else robot
    plan = plan or (QUICK_PLAN if quick else FULL_PLAN)
    model = object_model(object, "mesh")
    ckpt = _Checkpoint(cache_dir("grasps") / f"{spec.name}_{object}_{plan.candidate_key()}.npz")
    saved = ckpt.load()
    started = time.monotonic()
    elapsed0 = float(saved["elapsed_s"]) if saved is not None else 0.0

    def elapsed() -> float:
        return elapsed0 + time.monotonic() - started

    if saved is not None:
        cand = Candidates(**{k: saved[f"cand_{k}"] for k in Candidates.__dataclass_fields__})
        tally = Tally(saved["trials"], saved["successes"], saved["slip_sum_m"])
        stage, members = 0, []
        if str(saved["plan_key"]) == plan.key():
            stage = int(saved["stage"])
            members = [saved[f"members_{s}"] for s in range(stage + 1) if f"members_{s}" in saved]
    else:
        cand = sample_candidates(spec, model, plan.candidates, plan.seed, progress=progress)
        tally = Tally.zeros(len(cand))
        stage, members = 0, []
    if len(cand) == 0:
        raise DyngraspError(f"no collision-free antipodal grasp of {object} for {spec.name}")
    score = geometric_score(cand)
    pool = diverse_pool(cand, plan.pool, score)
    ckpt.save(_state(cand, plan, members, tally, stage, elapsed()), force=True)

    with TrialRunner(spec, object, workers) as runner:
        for s, (n, total) in enumerate(plan.stages):
            if s < stage:
                continue
            if len(members) <= s:
                previous = pool if s == 0 else rank(tally, members[s - 1], score)
                members.append(previous[:n])
            entering = members[s]
            jobs = [(int(i), k) for k in range(total) for i in entering if tally.trials[i] <= k]
            bar = _bar(progress, len(jobs), f"{spec.name}/{object} stage {s + 1}")
            for a in range(0, len(jobs), JOB_CHUNK):
                chunk = jobs[a : a + JOB_CHUNK]
                add_results(tally, runner.run(cand.grasps, chunk, plan.seed, BUILD_STREAM))
                if bar is not None:
                    bar.update(len(chunk))
                ckpt.save(_state(cand, plan, members, tally, s, elapsed()))
            if bar is not None:
                bar.close()
            stage = s + 1
            ckpt.save(_state(cand, plan, members, tally, stage, elapsed()), force=True)
    ranked = rank(tally, members[-1], score)
    kept = ranked[: plan.keep]
    build_s = elapsed()
    t_valid = time.monotonic()
    check = validate(
        spec,
        object,
        cand.grasps[kept],
        plan.validation_trials,
        VALIDATION_SEED,
        workers,
        progress,
    )
    validation_s = time.monotonic() - t_valid
    rate = tally.success_rate[kept]
    stats = {
        "robot": spec.name,
        "object": object,
        "candidates": int(len(cand)),
        "pool": int(len(pool)),
        "stage_sizes": [int(min(n, len(pool))) for n, _ in plan.stages],
        "trials_total": int(tally.trials.sum()),
        "kept": int(len(kept)),
        "kept_trials_min": int(tally.trials[kept].min()),
        "success_rate_min": float(rate.min()),
        "success_rate_median": float(np.median(rate)),
        "success_rate_mean": float(rate.mean()),
        "validation_success": check["success"],
        "validation_trials_per_grasp": check["trials_per_grasp"],
        "build_s": round(build_s, 1),
        "validation_s": round(validation_s, 1),
    }
    meta = {
        "plan": asdict(plan),
        "noise": {"xy_m": NOISE_XY_M, "yaw_rad": NOISE_YAW_RAD},
        "physics": {
            "time_step_s": TIME_STEP,
            "solver_iterations": SOLVER_ITERATIONS,
            "approach_speed_mps": floating.APPROACH_SPEED_MPS,
            "lift_m": floating.LIFT_M,
            "lift_s": floating.LIFT_S,
            "shake": {
                "radius_m": floating.SHAKE_AMPLITUDE_M,
                "hz": floating.SHAKE_HZ,
                "duration_s": floating.SHAKE_S,
            },
        },
        "sampling": {
            "friction_cone_rad": sampling.FRICTION_CONE_RAD,
            "approach_rotations": sampling.APPROACH_ROTATIONS,
            "width_margin_m": sampling.WIDTH_MARGIN_M,
            "clearance_m": sampling.CLEARANCE_M,
            "floor_clearance_m": sampling.FLOOR_CLEARANCE_M,
        },
        "ranking": "success rate, then mean slip (m), then geometric score",
        "object_model": model.kind,
        "built": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "stats": stats,
        "validation": {k: check[k] for k in ("trials_per_grasp", "seed", "success")},
    }
    path = save_grasp_database(
        spec.name,
        object,
        {
            "grasps": cand.grasps[kept],
            "pregrasps": cand.pregrasps[kept],
            "success_rate": rate,
            "trials": tally.trials[kept],
            "width_m": cand.width_m[kept],
            "slip_m": np.where(
                np.isfinite(tally.mean_slip_m[kept]), tally.mean_slip_m[kept], np.nan
            ),
        },
        meta,
        directory,
    )
    stats["path"] = str(path)
    stats["size_bytes"] = path.stat().st_size
    return stats


def _bar(progress: bool, total: int, desc: str):
    if not progress or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="trial")


__all__ = ["BuildPlan", "FULL_PLAN", "QUICK_PLAN", "build_grasps", "database_path"]
