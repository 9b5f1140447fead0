"""Inverse kinematics as a cycle uses it: per problem, per controller-sized call, per path.

For one robot, on fixed problems (seed 0): TCP targets of random configurations within
the limits, a quarter moved out of reach, each row the best of ``--repeat`` runs:

* ``problem_us``: one damped-least-squares problem (a target from one random seed), us;
* ``iteration_us``: one iteration of it (problems capped at 11 iterations, never stalling,
  less those capped at 1, over 10 iterations), us;
* ``pick_ms``: a PICKGRASP-sized call, ms: 20 targets (10 pre-grasps, 10 grasps) from the
  arm's configuration and a warm seed near each target's solution, random seeds for
  the targets those miss (``solve_ik`` as the controller calls it);
* ``path_ms``: a 30-waypoint Cartesian path, each waypoint from the previous solution
  (``solve_ik_path``, the final approach), ms.

UR arms solve in closed form: their ``problem_us`` is one target's eight branches.

Usage: python benchmarks/ik.py [--robot mico|ur5] [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from dyngrasp.robots import fk, get_robot, solve_ik, solve_ik_path
from dyngrasp.robots.ik import dls_ik


def _best_s(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def measure(robot: str, repeat: int) -> dict:
    spec = get_robot(robot)
    rng = np.random.default_rng(0)
    lo = np.where(spec.continuous, -np.pi, spec.lower)
    hi = np.where(spec.continuous, np.pi, spec.upper)
    q = rng.uniform(lo, hi, size=(200, spec.dof))
    targets = fk(spec, q)
    targets[::4, :3, 3] *= 3.0  # out of reach
    seeds = rng.uniform(lo, hi, size=(200, spec.dof))
    row: dict = {"robot": robot}
    if spec.ur_dh is None:
        per_target = seeds[:, None]
        dls_ik(spec, targets[:1], per_target[:1])  # compiled or loaded before timing
        row["problem_us"] = 1e6 * _best_s(lambda: dls_ik(spec, targets, per_target), repeat) / 200

        def capped(iters: int) -> float:
            return _best_s(
                lambda: dls_ik(spec, targets, per_target, max_iters=iters, stall_iters=10**6),
                repeat,
            )

        row["iteration_us"] = 1e6 * (capped(11) - capped(1)) / (10 * 200)
    else:
        solve_ik(spec, targets[:1])
        row["problem_us"] = 1e6 * _best_s(lambda: solve_ik(spec, targets), repeat) / 200
        row["iteration_us"] = None
    arm = q[0]
    pick = targets[1:21]
    warm = q[1:21] + rng.normal(scale=0.05, size=(20, spec.dof))

    def pick_call() -> None:
        solve_ik(
            spec,
            pick,
            seeds=arm[None],
            rng=np.random.default_rng(1),
            random_if_unsolved=True,
            target_seeds=warm,
        )

    row["pick_ms"] = 1e3 * _best_s(pick_call, repeat)
    step = rng.normal(scale=0.01, size=spec.dof)
    path_q = np.clip(arm + np.arange(1, 31)[:, None] * step, spec.lower, spec.upper)
    path = fk(spec, path_q)
    solve_ik_path(spec, path[:1], arm, 0.5)
    row["path_ms"] = 1e3 * _best_s(lambda: solve_ik_path(spec, path, arm, 0.5), repeat)
    return {k: (round(v, 2) if isinstance(v, float) else v) for k, v in row.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robot", default="mico", choices=["mico", "ur5"])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    row = measure(a.robot, a.repeat)
    if a.json:
        print(json.dumps(row, indent=2))
        return
    print(" ".join(f"{k} {v}" for k, v in row.items()))


if __name__ == "__main__":
    main()
