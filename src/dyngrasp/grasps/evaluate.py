"""Noisy floating-gripper trials of grasps, their tallies, and the ranking of grasps.

Noise: each trial moves the object from its nominal rest pose by ``dx, dy`` uniform in
+-``NOISE_XY_M`` (m) and turns it by ``dyaw`` uniform in +-``NOISE_YAW_RAD`` (rad, 20
degrees) about the vertical, as the original did. The noise of trial ``k`` of grasp ``i``
comes from ``numpy.random.default_rng([seed, stream, i, k])``, so every trial is
reproducible on its own and a resumed build draws the same noise; ``stream``
separates the build's trials (``BUILD_STREAM``) from the validation's
(``VALIDATION_STREAM``).

Ranking (:func:`rank`): by success rate (successes / trials), highest first; ties by the
mean slip of the successful trials (the object's centre-of-mass displacement in the TCP
frame from the end of the close to the end of the shake, m; a grasp the object moves in
is less robust), smallest first; then by the geometric score of
:func:`geometric_score`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dyngrasp.grasps.floating import FloatingGripper
from dyngrasp.grasps.sampling import FRICTION_CONE_RAD, Candidates
from dyngrasp.objects.models import object_model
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


def run_trials(
    hand: FloatingGripper,
    grasps: np.ndarray,
    jobs: list[tuple[int, int]],
    seed: int,
    stream: int,
) -> list[tuple[int, bool, float]]:
    """Run trials ``jobs`` = [(grasp id, trial index)] of ``grasps`` (N, 4, 4) in ``hand``;
    returns ``(grasp id, success, slip_m)`` per job."""
    out = []
    for gid, k in jobs:
        dx, dy, dyaw = trial_noise(seed, stream, gid, k)
        r = hand.trial(grasps[gid], dx, dy, dyaw)
        out.append((gid, r.success, r.slip_m))
    return out


def add_results(tally: Tally, results: list[tuple[int, bool, float]]) -> None:
    """Add trial results ``(grasp id, success, slip_m)`` to ``tally`` in place."""
    for gid, ok, slip in results:
        tally.trials[gid] += 1
        if ok:
            tally.successes[gid] += 1
            tally.slip_sum_m[gid] += slip


_WORKER: dict = {}


def _worker_init(robot_name: str, object_name: str) -> None:
    _WORKER["hand"] = FloatingGripper(get_robot(robot_name), object_name)


def _worker_run(grasps: np.ndarray, jobs: list, seed: int, stream: int) -> list:
    return run_trials(_WORKER["hand"], grasps, jobs, seed, stream)


class TrialRunner:
    """Runs trials of one robot and object in this process (``workers`` = 1) or in a pool
    of ``workers`` processes, each with its own PyBullet client."""

    def __init__(self, robot: RobotSpec, object_name: str, workers: int = 1):
        self.robot = robot
        self.object_name = object_name
        self.workers = max(1, int(workers))
        self.hand: FloatingGripper | None = None
        self.pool = None
        if self.workers == 1:
            self.hand = FloatingGripper(robot, object_name, object_model(object_name, "mesh"))
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(
                self.workers,
                mp_context=mp.get_context("spawn"),
                initializer=_worker_init,
                initargs=(robot.name, object_name),
            )

    def run(
        self,
        grasps: np.ndarray,
        jobs: list[tuple[int, int]],
        seed: int,
        stream: int,
        on_done: Callable[[int], None] | None = None,
    ) -> list[tuple[int, bool, float]]:
        """Run ``jobs`` = [(grasp id, trial index)]; ``on_done(n)`` after each n finished."""
        if self.hand is not None:
            out = []
            for job in jobs:
                out += run_trials(self.hand, grasps, [job], seed, stream)
                if on_done:
                    on_done(1)
            return out
        size = max(1, len(jobs) // (4 * self.workers))
        chunks = [jobs[i : i + size] for i in range(0, len(jobs), size)]
        futures = [self.pool.submit(_worker_run, grasps, c, seed, stream) for c in chunks]
        out = []
        for f, c in zip(futures, chunks, strict=True):
            out += f.result()
            if on_done:
                on_done(len(c))
        return out

    def close(self) -> None:
        if self.hand is not None:
            self.hand.close()
            self.hand = None
        if self.pool is not None:
            self.pool.shutdown()
            self.pool = None

    def __enter__(self) -> TrialRunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def validate(
    robot: RobotSpec | str,
    object_name: str,
    grasps: np.ndarray,
    trials: int = 20,
    seed: int = 0,
    workers: int = 1,
    progress: bool = False,
) -> dict:
    """Fresh noisy trials of ``grasps`` (N, 4, 4, object frame), ``trials`` each, drawn from
    the validation noise stream. Returns ``{"trials_per_grasp", "seed", "success",
    "per_grasp"}``: the overall success fraction and each grasp's."""
    robot = get_robot(robot) if isinstance(robot, str) else robot
    n = len(grasps)
    tally = Tally.zeros(n)
    jobs = [(i, k) for i in range(n) for k in range(trials)]
    bar = _bar(progress, len(jobs), f"validate {robot.name}/{object_name}")
    with TrialRunner(robot, object_name, workers) as runner:
        add_results(
            tally,
            runner.run(grasps, jobs, seed, VALIDATION_STREAM, bar.update if bar else None),
        )
    if bar is not None:
        bar.close()
    total = int(tally.trials.sum())
    return {
        "trials_per_grasp": int(trials),
        "seed": int(seed),
        "success": float(tally.successes.sum() / total) if total else float("nan"),
        "per_grasp": [float(v) for v in tally.success_rate],
    }


def _bar(progress: bool, total: int, desc: str):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="trial")
