"""Build a grasp database: sample candidates, screen, evaluate in stages, keep, validate.

The plan (:data:`FULL_PLAN`; :data:`QUICK_PLAN` for a first version and for tests):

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

Resumable: the checkpoint directory is ``cache_dir('grasps')/<robot>_<object>_<key>``,
the key hashing the candidate count, the seed, the database version and the robot's and
object's models (:func:`_models`). It holds the
candidates (``candidates.npz``) and the trials, in chunks of ``evaluate.CHUNK_TRIALS``
named by a hash of their (grasp, trial) pairs (:func:`~.evaluate.trial_chunks`), each
saved by :class:`dyngrasp.jobs.Runner` as it finishes. A stage's grasps and trials follow
from the plan and the trials of the stages before it, so a rerun derives them again,
loads the chunks already saved and runs only the missing ones. A plan with the same
candidates loads the chunks it shares with another: its stages up to the first that
differs, and the leading chunks of that stage when only its trial count differs (the
trials of a stage go trial index by trial index over its grasps). With one worker, the
build's trials run in one hand in stage, chunk and trial order; a resumed build's hand
starts afresh at the first missing chunk, and as a trial's outcome can depend on the
trials its hand ran before (:mod:`dyngrasp.grasps.evaluate`), the trials after that can
come out differently from an uninterrupted build's. ``build_s`` in the statistics is the
sampling's seconds plus the trial chunks' (summed over chunks, so more than the wall
time with several workers).
"""

from __future__ import annotations

import hashlib
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import cache_dir
from dyngrasp.geometry import angle_between_rotations
from dyngrasp.grasps import floating, sampling
from dyngrasp.grasps.database import DATABASE_VERSION, database_path, save_grasp_database
from dyngrasp.grasps.evaluate import (
    BUILD_STREAM,
    NOISE_XY_M,
    NOISE_YAW_RAD,
    VALIDATION_SEED,
    Tally,
    add_results,
    geometric_score,
    rank,
    run_trial_chunk,
    trial_chunks,
    validate,
)
from dyngrasp.grasps.floating import FloatingGripper
from dyngrasp.grasps.sampling import Candidates, sample_candidates
from dyngrasp.jobs import ProgressView, Runner, load_npz, params_key, save_npz
from dyngrasp.objects import object_names
from dyngrasp.objects.models import ObjectModel, object_model
from dyngrasp.physical import SOLVER_ITERATIONS
from dyngrasp.robots import RobotSpec, get_robot
from dyngrasp.sim.world import TIME_STEP

DUPLICATE_M = 0.005
DUPLICATE_RAD = float(np.deg2rad(15.0))


@dataclass(frozen=True)
class BuildPlan:
    """How much work a build does (counts; ``stages`` = ((grasps, total trials), ...))."""

    candidates: int
    pool: int
    stages: tuple[tuple[int, int], ...]
    keep: int
    validation_trials: int
    seed: int = 0

    def candidate_key(self, models: str = "") -> str:
        """A hash of what fixes the candidates and the trial noise (with ``models``, the
        digest of the hand's and the object's models): plans sharing it share a
        checkpoint directory, and with it the candidates and the trial chunks."""
        return params_key(
            {"candidates": self.candidates, "seed": self.seed, "v": DATABASE_VERSION, "m": models}
        )


FULL_PLAN = BuildPlan(
    candidates=5000,
    pool=200,
    stages=((200, 2), (130, 10), (104, 50)),
    keep=100,
    validation_trials=20,
)
#: A usable first version in seconds (``dyngrasp build all --quick``, and the tests): ten
#: grasps from around the object, each with two trials.
QUICK_PLAN = BuildPlan(
    candidates=200, pool=24, stages=((24, 1), (12, 2)), keep=10, validation_trials=1
)


def _models(spec: RobotSpec, model: ObjectModel) -> str:
    """A digest of the robot's URDF and the object's model (its URDF and, for a user's
    object, its mesh): a robot or object registered again under the same name, with
    other geometry, gets new checkpoints."""
    h = hashlib.sha256(Path(spec.urdf_path).read_bytes())
    h.update(Path(model.urdf_path).read_bytes())
    if model.spec.mesh is not None:
        h.update(Path(model.spec.mesh).read_bytes())
    return h.hexdigest()[:16]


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


def _candidates(
    spec: RobotSpec,
    object: str,
    model: ObjectModel,
    plan: BuildPlan,
    folder: Path,
    progress: bool | ProgressView,
) -> tuple[Candidates, float]:
    """The plan's candidates and the seconds (s) their sampling took: loaded from
    ``folder/candidates.npz``, else sampled and saved there."""
    fields = list(Candidates.__dataclass_fields__)
    path = folder / "candidates.npz"
    saved = load_npz(path, [*fields, "seconds"])
    if saved is not None:
        cand, seconds = Candidates(**{k: saved[k] for k in fields}), float(saved["seconds"])
    else:
        started = time.monotonic()
        cand = sample_candidates(spec, model, plan.candidates, plan.seed, progress=progress)
        seconds = time.monotonic() - started
    if len(cand) == 0:
        raise DyngraspError(f"no collision-free antipodal grasp of {object} for {spec.name}")
    if saved is None:
        save_npz(path, {**{k: getattr(cand, k) for k in fields}, "seconds": np.float64(seconds)})
    return cand, seconds


def build_grasps(
    robot: str | RobotSpec,
    object: str,
    quick: bool = False,
    workers: int = 1,
    progress: bool | ProgressView = True,
    directory: str | Path | None = None,
    plan: BuildPlan | None = None,
) -> dict:
    """Build (or resume) and save the grasp database of ``object`` ('all' for every
    object) for ``robot``; returns the build statistics (JSON-ready). ``directory``
    overrides the output root (default: the package's ``data/grasps``; with ``quick``, a
    new temporary directory, never over a shipped database)."""
    if directory is None and quick:
        directory = tempfile.mkdtemp(prefix="dyngrasp-grasps-")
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
    folder = cache_dir("grasps", f"{spec.name}_{object}_{plan.candidate_key(_models(spec, model))}")
    cand, sampling_s = _candidates(spec, object, model, plan, folder, progress)
    score = geometric_score(cand)
    pool = diverse_pool(cand, plan.pool, score)
    tally = Tally.zeros(len(cand))
    members: list[np.ndarray] = []
    trials_s = 0.0
    with Runner(FloatingGripper, (spec, object), workers) as runner:
        for s, (n, total) in enumerate(plan.stages):
            previous = pool if s == 0 else rank(tally, members[-1], score)
            members.append(previous[:n])
            jobs = [(int(i), k) for k in range(total) for i in members[-1] if tally.trials[i] <= k]
            done = runner.run(
                run_trial_chunk,
                trial_chunks(cand.grasps, jobs, plan.seed, BUILD_STREAM),
                folder,
                progress=progress,
                desc=f"{spec.name}/{object} stage {s + 1}",
                unit="trial",
            )
            for arrays in done.arrays:
                add_results(tally, arrays)
                trials_s += float(arrays["seconds"])
    ranked = rank(tally, members[-1], score)
    kept = ranked[: plan.keep]
    build_s = sampling_s + trials_s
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


__all__ = ["BuildPlan", "FULL_PLAN", "QUICK_PLAN", "build_grasps", "database_path"]
