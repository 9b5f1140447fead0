"""Noisy floating-gripper trials of grasps, their tallies, and the ranking of grasps.

Noise: each trial moves the object from its nominal rest pose by ``dx, dy`` uniform in
+-``NOISE_XY_M`` (m) and turns it by ``dyaw`` uniform in +-``NOISE_YAW_RAD`` (rad, 20
degrees) about the vertical, as the original did. The noise of trial ``k`` of grasp ``i``
comes from ``numpy.random.default_rng([seed, stream, i, k])``, so every trial's noise is
reproducible on its own and a resumed build draws the same noise; ``stream``
separates the build's trials (``BUILD_STREAM``) from the validation's
(``VALIDATION_STREAM``).

Trials run in chunks (:func:`trial_chunks`, :func:`run_trial_chunk`) on a
:class:`dyngrasp.jobs.Runner` whose per-process state is a :class:`FloatingGripper`. A
hand runs its chunks' trials one after the other, and a trial's outcome can depend on
the trials the same hand ran before it (its PyBullet client is reused), so results
repeat bit for bit when every hand runs the same sequence of trials, as with one
worker.

Ranking (:func:`rank`): by success rate (successes / trials), highest first; ties by the
mean slip of the successful trials (the object's centre-of-mass displacement in the TCP
frame from the end of the close to the end of the shake, m; a grasp the object moves in
is less robust), smallest first; then by the geometric score of
:func:`geometric_score`.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass

import numpy as np

from dyngrasp.grasps.floating import FloatingGripper
from dyngrasp.grasps.sampling import FRICTION_CONE_RAD, Candidates
from dyngrasp.jobs import Arrays, Chunk, ProgressView, Runner
from dyngrasp.robots import RobotSpec, get_robot

NOISE_XY_M = 0.01
NOISE_YAW_RAD = float(np.deg2rad(20.0))
BUILD_STREAM = 0
VALIDATION_STREAM = 1
VALIDATION_SEED = 1
#: Weight (m per unit) of the normalised friction-cone alignment in the geometric score.
ALIGNMENT_WEIGHT_M = 0.02


def trial_noise(seed: int, stream: int, grasp_id: int, trial: int) -> np.ndarray:
    """``(dx, dy, dyaw)`` (m, m, rad) of trial ``trial`` of grasp ``grasp_id``."""
    rng = np.random.default_rng([int(seed), int(stream), int(grasp_id), int(trial)])
    dx, dy = rng.uniform(-NOISE_XY_M, NOISE_XY_M, 2)
    return np.array([dx, dy, rng.uniform(-NOISE_YAW_RAD, NOISE_YAW_RAD)])


@dataclass
class Tally:
    """Per grasp: ``trials`` run, ``successes`` among them, ``slip_sum_m`` the summed slip
    (m) of the successful ones. Arrays (N,)."""

    trials: np.ndarray
    successes: np.ndarray
    slip_sum_m: np.ndarray

    @staticmethod
    def zeros(n: int) -> Tally:
        return Tally(np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n))

    @property
    def success_rate(self) -> np.ndarray:
        """successes / trials (NaN where no trial ran)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.trials > 0, self.successes / np.maximum(self.trials, 1), np.nan)

    @property
    def mean_slip_m(self) -> np.ndarray:
        """Mean slip (m) of the successful trials (inf where none succeeded)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.successes > 0, self.slip_sum_m / self.successes, np.inf)


def geometric_score(c: Candidates) -> np.ndarray:
    """A cheap badness (m, lower is better) of candidates from geometry alone: the centre
    of mass's distance from the closing line (the torque arm gravity and shaking act on),
    plus the TCP's back-off from the contact midpoint, plus ``ALIGNMENT_WEIGHT_M`` times the
    contact normal's angle from the closing line as a fraction of the friction cone."""
    return c.com_distance_m + c.depth_m + ALIGNMENT_WEIGHT_M * c.alignment_rad / FRICTION_CONE_RAD


def rank(tally: Tally, index: np.ndarray, score: np.ndarray) -> np.ndarray:
    """``index`` (grasp ids) sorted most robust first (see the module docstring)."""
    index = np.asarray(index)
    rate = np.nan_to_num(tally.success_rate[index], nan=-1.0)
    slip = tally.mean_slip_m[index]
    order = np.lexsort((score[index], slip, -rate))
    return index[order]


#: Trials per chunk of a build or a validation (a checkpoint every few seconds).
CHUNK_TRIALS = 50


def trial_chunks(
    grasps: np.ndarray, jobs: np.ndarray | list[tuple[int, int]], seed: int, stream: int
) -> list[Chunk]:
    """Trials ``jobs`` (M, 2) = (grasp id, trial index) of ``grasps`` (N, 4, 4) as chunks
    (:class:`dyngrasp.jobs.Chunk`, size in trials) of ``CHUNK_TRIALS`` consecutive jobs.
    A chunk's args are its grasp poses, its jobs, ``seed`` and ``stream``; its name
    ``trials_<hash>`` hashes its jobs, seed and stream."""
    jobs = np.asarray(jobs, np.int64).reshape(-1, 2)
    chunks = []
    for a in range(0, len(jobs), CHUNK_TRIALS):
        part = jobs[a : a + CHUNK_TRIALS]
        h = hashlib.sha256(np.array([seed, stream], np.int64).tobytes() + part.tobytes())
        args = (np.asarray(grasps)[part[:, 0]], part, int(seed), int(stream))
        chunks.append(Chunk(f"trials_{h.hexdigest()[:16]}", args, len(part)))
    return chunks


def run_trial_chunk(hand: FloatingGripper, args: tuple) -> Arrays:
    """Run the trials of a :func:`trial_chunks` chunk in ``hand``, in order. Returns
    ``grasp``, ``trial`` (M,) its jobs, ``success`` (M,) bool, ``slip_m`` (M,) each
    trial's slip (m, NaN when it failed) and ``seconds`` the chunk's wall time (s)."""
    poses, jobs, seed, stream = args
    t0 = time.perf_counter()
    success = np.zeros(len(jobs), bool)
    slip = np.full(len(jobs), np.nan)
    for j, (gid, k) in enumerate(jobs):
        dx, dy, dyaw = trial_noise(seed, stream, gid, k)
        r = hand.trial(poses[j], dx, dy, dyaw)
        success[j], slip[j] = r.success, r.slip_m
    return {
        "grasp": jobs[:, 0],
        "trial": jobs[:, 1],
        "success": success,
        "slip_m": slip,
        "seconds": np.float64(time.perf_counter() - t0),
    }


def add_results(tally: Tally, trials: Arrays) -> None:
    """Add a chunk's trials (:func:`run_trial_chunk`'s arrays) to ``tally`` in place, one
    after the other in their order."""
    for gid, ok, slip in zip(trials["grasp"], trials["success"], trials["slip_m"], strict=True):
        tally.trials[gid] += 1
        if ok:
            tally.successes[gid] += 1
            tally.slip_sum_m[gid] += slip


def validate(
    robot: RobotSpec | str,
    object_name: str,
    grasps: np.ndarray,
    trials: int = 20,
    seed: int = 0,
    workers: int = 1,
    progress: bool | ProgressView = False,
) -> dict:
    """Fresh noisy trials of ``grasps`` (N, 4, 4, object frame), ``trials`` each, drawn from
    the validation noise stream, in a new hand per process (``workers`` processes; 1: in
    this one). Nothing is cached. Returns ``{"trials_per_grasp", "seed", "success",
    "per_grasp"}``: the overall success fraction and each grasp's."""
    robot = get_robot(robot) if isinstance(robot, str) else robot
    n = len(grasps)
    tally = Tally.zeros(n)
    jobs = [(i, k) for i in range(n) for k in range(trials)]
    chunks = trial_chunks(grasps, jobs, seed, VALIDATION_STREAM)
    with Runner(FloatingGripper, (robot, object_name), workers) as runner:
        done = runner.run(
            run_trial_chunk,
            chunks,
            progress=progress,
            desc=f"validate {robot.name}/{object_name}",
            unit="trial",
        )
    for arrays in done.arrays:
        add_results(tally, arrays)
    total = int(tally.trials.sum())
    return {
        "trials_per_grasp": int(trials),
        "seed": int(seed),
        "success": float(tally.successes.sum() / total) if total else float("nan"),
        "per_grasp": [float(v) for v in tally.success_rate],
    }
