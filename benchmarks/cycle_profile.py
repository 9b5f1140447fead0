"""Wall time of the controller's tracking cycles in trials, pooled over every cycle, and
where it goes.

Runs ``--tasks`` trials per (robot, scenario, method) in one process, one after another
(the task lines are ``sample_task(robot, scenario, object, index, seed)``, the objects in
turn), and wraps :meth:`DynamicGraspController.cycle` to keep each cycle's wall time and
its parts (:data:`~dyngrasp.pipeline.controller.CYCLE_PARTS`). Per (robot, method): the
pooled p50, p99 and max of the full cycle (ms), each part's mean, p50 and p99, the number
of cycles over 20 and 50 ms, the longest cycles with their parts and trials (scenario,
object, task index), and the trials' success. Each cycle's CPU time (``thread_time``, ms)
is kept beside its wall time: on a shared machine a cycle whose wall time is far above
its CPU time waited for the core, which the cycle's own work does not explain. With
``--profile N`` the cycles (only they) also run under cProfile, and the N functions of
most cumulative time print.

Usage: python benchmarks/cycle_profile.py [--robot ur5,mico] [--method rm,rm+]
       [--scenario all] [--tasks 2] [--protocol dyngrasp] [--clock PROTOCOL'S]
       [--profile 0] [--json]

``--clock measured`` runs the trials on the measured clock (the controller's own wall
time, as a robot's loop; its motion plans capped in wall time) instead of the protocol's.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import time
from collections import defaultdict

import numpy as np

from dyngrasp.bench.paper import SCENARIOS
from dyngrasp.motions.sampling import sample_task
from dyngrasp.objects.registry import object_names
from dyngrasp.options import trial_values, with_protocol
from dyngrasp.pipeline import controller as ctl
from dyngrasp.pipeline.clock import CLOCK_MODES
from dyngrasp.pipeline.trial import TrialOptions, run_trial

#: Cycle wall times (ms) counted as over budget.
OVER_MS = (20.0, 50.0)
#: The longest cycles reported with their parts.
WORST = 3


class CycleTap:
    """Wraps ``DynamicGraspController.cycle``: the wall time (ms), parts and trial (the
    label in :attr:`trial`) of every cycle that planned, under the key set in
    :attr:`key`; optionally under a profiler."""

    def __init__(self, profiler: cProfile.Profile | None) -> None:
        self.key: tuple[str, str] = ("", "")
        self.trial = ""
        self.cycles: dict[tuple[str, str], list[float]] = defaultdict(list)
        self.parts: dict[tuple[str, str], list[dict[str, float]]] = defaultdict(list)
        self.trials: dict[tuple[str, str], list[str]] = defaultdict(list)
        self.cpu: dict[tuple[str, str], list[float]] = defaultdict(list)
        self.profiler = profiler
        self._original = ctl.DynamicGraspController.cycle

    def __enter__(self) -> CycleTap:
        tap, original = self, self._original

        def cycle(controller, arm):
            n = len(controller.stats.cycle_ms)
            cpu0 = time.thread_time()
            if tap.profiler is not None:
                tap.profiler.enable()
            try:
                return original(controller, arm)
            finally:
                if tap.profiler is not None:
                    tap.profiler.disable()
                if len(controller.stats.cycle_ms) > n:
                    tap.cycles[tap.key].append(controller.stats.cycle_ms[-1])
                    tap.parts[tap.key].append(controller.stats.cycle_parts_ms[-1])
                    tap.trials[tap.key].append(tap.trial)
                    tap.cpu[tap.key].append(1e3 * (time.thread_time() - cpu0))

        ctl.DynamicGraspController.cycle = cycle
        return self

    def __exit__(self, *exc) -> None:
        ctl.DynamicGraspController.cycle = self._original


def summary(
    cycles: list[float], parts: list[dict[str, float]], trials: list[str], cpu: list[float]
) -> dict:
    c = np.asarray(cycles)
    u = np.asarray(cpu)
    out = {
        "cycles": len(c),
        "p50_ms": round(float(np.percentile(c, 50)), 2),
        "p99_ms": round(float(np.percentile(c, 99)), 2),
        "max_ms": round(float(c.max()), 2),
        **{f"over_{int(ms)}ms": int((c > ms).sum()) for ms in OVER_MS},
        "cpu_p50_p99_max_ms": [round(float(v), 2) for v in (*np.percentile(u, [50, 99]), u.max())],
        **{f"cpu_over_{int(ms)}ms": int((u > ms).sum()) for ms in OVER_MS},
    }
    out["parts_mean_p50_p99_ms"] = {
        k: [round(float(np.mean(v)), 2)] + [round(float(np.percentile(v, q)), 2) for q in (50, 99)]
        for k in ctl.CYCLE_PARTS
        if len(v := [p[k] for p in parts])
    }
    worst = np.argsort(c)[::-1][:WORST]
    out["worst_cycles_ms"] = [
        {
            "cycle_ms": round(float(c[i]), 2),
            "cpu_ms": round(float(u[i]), 2),
            **{k: round(v, 2) for k, v in parts[i].items() if v},
            "trial": trials[i],
        }
        for i in worst
    ]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ur5,mico")
    ap.add_argument("--method", default="rm,rm+")
    ap.add_argument("--scenario", default="all")
    ap.add_argument("--tasks", type=int, default=2, help="trials per robot, scenario, method")
    ap.add_argument("--protocol", default="dyngrasp")
    ap.add_argument("--clock", choices=CLOCK_MODES, help="default: the protocol's")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile", type=int, default=0, help="print the N top functions")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    scenarios = SCENARIOS if a.scenario == "all" else tuple(a.scenario.split(","))
    objects = object_names()
    given = {"protocol": a.protocol} | ({"clock": a.clock} if a.clock else {})
    values = trial_values(with_protocol(given))
    profiler = cProfile.Profile() if a.profile else None
    success: dict[tuple[str, str], list[bool]] = defaultdict(list)
    with CycleTap(profiler) as tap:
        for robot in a.robot.split(","):
            for method in a.method.split(","):
                tap.key = (robot, method)
                for scenario in scenarios:
                    for i in range(a.tasks):
                        obj = objects[i % len(objects)]
                        task = sample_task(robot, scenario, obj, i, a.seed)
                        tap.trial = f"{scenario} {obj} {i}"
                        result = run_trial(task, TrialOptions(method=method, **values))
                        success[tap.key].append(bool(result.success))
    report = {
        f"{r} {m}": {
            "trials": len(success[(r, m)]),
            "success": int(sum(success[(r, m)])),
            **summary(tap.cycles[(r, m)], tap.parts[(r, m)], tap.trials[(r, m)], tap.cpu[(r, m)]),
        }
        for (r, m) in tap.cycles
    }
    if a.json:
        print(json.dumps(report, indent=1))
    else:
        for name, s in report.items():
            parts = " ".join(
                f"{k} {'/'.join(map(str, v))}" for k, v in s["parts_mean_p50_p99_ms"].items()
            )
            print(
                f"{name}: {s['success']}/{s['trials']} trials, {s['cycles']} cycles: "
                f"p50 {s['p50_ms']} p99 {s['p99_ms']} max {s['max_ms']} ms, "
                f">20 ms {s['over_20ms']}, >50 ms {s['over_50ms']}; CPU p50/p99/max "
                f"{'/'.join(map(str, s['cpu_p50_p99_max_ms']))} ms\n  parts mean/p50/p99: {parts}"
            )
            for w in s["worst_cycles_ms"]:
                print("  worst: " + " ".join(f"{k} {v}" for k, v in w.items()))
    if profiler is not None:
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("cumulative").print_stats(a.profile)
        print(out.getvalue())


if __name__ == "__main__":
    main()
