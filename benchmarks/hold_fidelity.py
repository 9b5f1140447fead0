"""Would ending the hold once the target is held still change a verdict?

Re-runs stored sweep rows (the first task lines of each robot, scenario, object and
method of a sweep database) with the whole 2 s hold (``hold_end`` "full"), and at every
monitor check of the hold (every :data:`~dyngrasp.pipeline.trial.MONITOR_EVERY_STEPS`
physics steps) records :func:`dyngrasp.sim.judge.held_still` and the verdict if the trial
were judged then. A trial *settles* at the check where the target has been held still for
:data:`~dyngrasp.sim.judge.HOLD_SETTLED_S` (what ``hold_end`` "settled" ends on); its
verdict then is compared with the verdict at the hold's end. Each re-run is also compared
with its stored row in every reproducible field (the rows must come from a version whose
hold was full).

Usage: python benchmarks/hold_fidelity.py --db SWEEP.sqlite [--robot ur5,mico]
       [--method rm,baseline] [--protocol dyngrasp] [--trials-in-sweep 20] [--tasks 3]
       [--scenario all] [--json]

Prints the trials, those with a hold, those that settle, the verdicts that differ, the
hold time settling saves (s of simulated time) and the rows that differ from the stored
ones.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
from collections import Counter
from dataclasses import replace

from dyngrasp.bench.runner import build_grid
from dyngrasp.motions.scenarios import SCENARIOS
from dyngrasp.motions.task import Task
from dyngrasp.objects.registry import builtin_object_names
from dyngrasp.options import TrialOptions, trial_values, with_protocol
from dyngrasp.pipeline.trial import HOLD_SETTLED_CHECKS, MONITOR_EVERY_STEPS, run_trial
from dyngrasp.sim import judge

#: The reproducible fields of a row compared with the stored one.
FIELDS = (
    "success",
    "failure_reason",
    "grasp_time_s",
    "sim_time_s",
    "num_replans",
    "num_ik_calls",
    "num_grasp_switches",
    "object_rise_m",
    "knocked_over_s",
    "first_touch",
    "num_retreats",
    "approach_offset",
    "prediction_sources",
)


class HoldWatch:
    """At every monitor check of the hold: (time into the hold s, held still, verdict's
    success, verdict's failure reason)."""

    def __init__(self) -> None:
        self.done_at: float | None = None
        self.hold_s = 0.0
        self.was_lifted = False
        self.checks: list[tuple[float, bool, bool, str | None]] = []

    def start(self, world, controller) -> None:
        self.hold_s = controller.cfg.hold_s

    def observe(self, t, pose) -> None:
        pass

    def cycle(self, cmd) -> None:
        if cmd.done_at is not None:
            self.done_at = cmd.done_at

    def after_step(self, world) -> None:
        if self.done_at is None or world.step_count % MONITOR_EVERY_STEPS:
            return
        if world.gripper_closed and judge.lifted(world):
            self.was_lifted = True
        into = world.t - (self.done_at - self.hold_s)
        if into < 0:
            return
        v = judge.judge_hold(world, self.was_lifted)
        self.checks.append(
            (into, judge.held_still(world, self.done_at), v.success, v.failure_reason)
        )


def settling(checks: list[tuple[float, bool, bool, str | None]]) -> int | None:
    """The index of the check at which the hold settles, or None."""
    run = 0
    for i, (_, still, _, _) in enumerate(checks):
        run = run + 1 if still else 0
        if run >= HOLD_SETTLED_CHECKS:
            return i
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", required=True, help="a sweep database whose rows held in full")
    ap.add_argument("--robot", default="ur5,mico")
    ap.add_argument("--method", default="rm,baseline")
    ap.add_argument("--protocol", default="dyngrasp")
    ap.add_argument("--trials-in-sweep", type=int, default=20)
    ap.add_argument("--tasks", type=int, default=3, help="first task lines per cell")
    ap.add_argument("--scenario", default="all")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    scenarios = list(SCENARIOS) if a.scenario == "all" else a.scenario.split(",")
    con = sqlite3.connect(a.db)
    stored = {
        tuple(k): json.loads(r)
        for *k, r in con.execute(
            "select robot, scenario, object, method, task_index, result from trials"
        )
    }
    grid = build_grid(
        a.robot.split(","),
        scenarios,
        a.method.split(","),
        builtin_object_names(),
        a.trials_in_sweep,
        with_protocol({"protocol": a.protocol}),
    )
    outcomes: Counter = Counter()
    out = {"trials": 0, "with_hold": 0, "settled": 0, "verdict_differs": [], "saved_s": 0.0}
    out["row_differs"] = []
    for spec in (s for s in grid if s.task_index < a.tasks):
        key = (spec.task["robot"], spec.task["scenario"], spec.task["object"], spec.method)
        key = (*key, spec.task_index)
        watch = HoldWatch()
        opts = replace(
            TrialOptions(method=spec.method, **trial_values(spec.options)), hold_end="full"
        )
        row = run_trial(Task.from_dict(spec.task), opts, observers=[watch]).to_dict()
        out["trials"] += 1
        old = stored.get(key)
        if old is not None and any(old.get(f) != row.get(f) for f in FIELDS):
            out["row_differs"].append(list(key))
        if not watch.checks:
            continue
        out["with_hold"] += 1
        i = settling(watch.checks)
        final = (row["success"], row["failure_reason"])
        outcomes[("settled" if i is not None else "held in full", *final)] += 1
        if i is None:
            continue
        out["settled"] += 1
        out["saved_s"] += watch.hold_s - watch.checks[i][0]
        if (watch.checks[i][2], watch.checks[i][3]) != final:
            out["verdict_differs"].append(list(key))
    out["saved_s"] = round(out["saved_s"], 1)
    out["outcomes"] = {" ".join(map(str, k)): v for k, v in sorted(outcomes.items(), key=str)}
    if a.json:
        print(json.dumps(out, indent=1))
        return
    print(
        f"{out['trials']} trials, {out['with_hold']} with a hold, {out['settled']} settled, "
        f"{len(out['verdict_differs'])} verdicts differ, {out['saved_s']} s of hold saved "
        f"(mean {out['saved_s'] / max(1, out['settled']):.2f} s); "
        f"{len(out['row_differs'])} rows differ from the stored ones"
    )
    for k, v in out["outcomes"].items():
        print(f"  {k}: {v}")
    for k in out["verdict_differs"]:
        print("  verdict differs:", *k)


if __name__ == "__main__":
    main()
