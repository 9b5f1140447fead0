"""Success rate and mean grasp time of seeded trials (the end-to-end check of one method).

Usage: python benchmarks/trials.py --robot ur5 --scenario linear --object cube --n 20
       [--method simple] [--predictor kf] [--objects mesh|primitive] [any trial option] [--json]
Tasks are tasks 0..n-1 sampled with seed 0 (those of `dyngrasp run --task-index K`). The
trial-option flags, their defaults and checks are those of ``dyngrasp run``
(:data:`dyngrasp.options.OPTIONS`).
"""

from __future__ import annotations

import argparse
import collections
import json

from dyngrasp.cli.common import add_trial_options, option_values
from dyngrasp.motions import sample_tasks
from dyngrasp.options import TrialOptions, trial_values
from dyngrasp.pipeline.trial import run_trial


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robot", default="ur5")
    ap.add_argument("--scenario", default="linear")
    ap.add_argument("--object", default="cube")
    ap.add_argument("--n", type=int, default=20)
    add_trial_options(ap)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    values = option_values(a)
    opts = TrialOptions(method=a.method, **trial_values(values))
    tasks = sample_tasks(a.robot, a.scenario, [a.object], a.n, 0, values["speed_scale"])
    rows = [run_trial(t, opts) for t in tasks]
    ok = [r for r in rows if r.success]
    summary = {
        "robot": a.robot,
        "scenario": a.scenario,
        "object": a.object,
        "method": a.method,
        "n": len(rows),
        "success_rate": len(ok) / len(rows),
        "mean_grasp_time_s": sum(r.grasp_time_s for r in ok) / len(ok) if ok else None,
        "failures": dict(collections.Counter(r.failure_reason for r in rows if not r.success)),
        "mean_wall_s": sum(r.wall_s for r in rows) / len(rows),
    }
    print(json.dumps(summary, indent=None if not a.json else 2))


if __name__ == "__main__":
    main()
