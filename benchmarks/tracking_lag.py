"""How far the tracking hand trails the object when CANGRASP is tested: a diagnosis of
sweep rows that timed out.

Replays up to ``--max`` rows of a sweep database that failed with ``timeout`` (one robot,
scenario and method; each row's own task line and options) and, at every tracking cycle
with the hand within 0.1 m of its planned pre-grasp, records:

* ``d_p_m``: CANGRASP's distance (m) from the end effector to the planned grasp, against
  the test's ``1.1 b`` (b the robot's back-off);
* ``lag_s``: the hand's offset behind the object's present pre-grasp along the object's
  motion, in seconds of that motion (offset / speed).

Prints the 10th, 50th and 90th percentiles of both over all such cycles, and per row.

Usage: python benchmarks/tracking_lag.py --db SWEEP.sqlite --robot mico --scenario linear
       --method rm [--max 8] [--json]
"""

from __future__ import annotations

import argparse
import json
import sqlite3

import numpy as np

from dyngrasp.bench.runner import build_grid
from dyngrasp.motions import Task
from dyngrasp.options import TrialOptions, trial_values
from dyngrasp.pipeline.trial import run_trial
from dyngrasp.robots import fk, get_robot

NEAR_M = 0.1


class LagObserver:
    """Records ``(d_p_m, lag_s)`` at each tracking cycle near the pre-grasp."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, float]] = []

    def start(self, world, controller) -> None:
        self.world, self.ctrl = world, controller

    def observe(self, t, pose) -> None:
        pass

    def after_step(self, world) -> None:
        pass

    def cycle(self, cmd) -> None:
        trace, ctrl, world = cmd.trace, self.ctrl, self.world
        if trace is None or trace.cangrasp_m is None or trace.pregrasp is None:
            return
        if ctrl.current is None:
            return
        ee = fk(ctrl.robot, world.arm_state()[0])[:3, 3]
        if np.linalg.norm(ee - trace.pregrasp[:3, 3]) > NEAR_M:
            return
        v = np.asarray(world.motion.velocity(world.t), float)
        speed = float(np.linalg.norm(v))
        if speed <= 0:
            return
        pre_now = (world.target_pose().matrix() @ ctrl.grasps.pregrasps[ctrl.current])[:3, 3]
        lag_s = float(np.dot(pre_now - ee, v / speed) / speed)
        self.samples.append((float(trace.cangrasp_m), lag_s))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", required=True)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--method", required=True)
    ap.add_argument("--max", type=int, default=8)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    uri = f"file:{args.db}?mode=ro"
    with sqlite3.connect(uri, uri=True) as con:
        rows = con.execute(
            "select object, task_index, result from trials where robot=? and scenario=? and "
            "method=? and failure_reason='timeout' order by trial_id limit ?",
            (args.robot, args.scenario, args.method, args.max),
        ).fetchall()
    per_row, samples = [], []
    for obj, index, result in rows:
        options = json.loads(result)["options"]
        grid = build_grid([args.robot], [args.scenario], [args.method], [obj], index + 1, options)
        spec = next(s for s in grid if s.task_index == index)
        observer = LagObserver()
        out = run_trial(
            Task.from_dict(spec.task),
            TrialOptions(method=spec.method, **trial_values(spec.options)),
            observers=[observer],
        )
        s = np.array(observer.samples).reshape(-1, 2)
        samples.append(s)
        per_row.append(
            {
                "object": obj,
                "task_index": index,
                "replayed": out.failure_reason or "success",
                "cycles": len(s),
                "d_p_m_p50": float(np.median(s[:, 0])) if len(s) else None,
                "lag_s_p50": float(np.median(s[:, 1])) if len(s) else None,
            }
        )
    every = np.concatenate(samples) if samples else np.zeros((0, 2))
    summary = {
        "rows": len(rows),
        "cycles": len(every),
        "cangrasp_m": 1.1 * get_robot(args.robot).backoff_m,
        "d_p_m_p10_p50_p90": np.percentile(every[:, 0], [10, 50, 90]).round(4).tolist()
        if len(every)
        else None,
        "lag_s_p10_p50_p90": np.percentile(every[:, 1], [10, 50, 90]).round(3).tolist()
        if len(every)
        else None,
        "per_row": per_row,
    }
    if args.json:
        print(json.dumps(summary, indent=1))
        return
    for r in per_row:
        print(r)
    print({k: v for k, v in summary.items() if k != "per_row"})


if __name__ == "__main__":
    main()
