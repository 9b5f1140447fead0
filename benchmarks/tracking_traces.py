"""Record the arm's tracking traces before CANGRASP in trials: the sample that the
motion-aware data of the executed approach replays (:mod:`dyngrasp.quality.tracking`).

Runs ``--tasks`` trials per scenario and method (task ``i`` of a scenario is
``sample_task(robot, scenario, objects[i mod 7], i, --seed)``), each watched by a
:class:`~dyngrasp.quality.tracking.TraceRecorder`, and writes the traces of the trials
whose final approach was planned on a moving conveyor to ``--out``. Prints a summary:
trials, traces, and percentiles (10, 50, 90) of the recorded length and of the hand's
offset from the pre-grasp along the motion (u), along the approach (w) and across (n),
in mm, over every recorded sample.

Usage: python benchmarks/tracking_traces.py --robot ur5 [--methods rm,rm+] [--tasks 20]
       [--seed 0] [--protocol dyngrasp] --out src/dyngrasp/data/quality/tracking_ur5.npz
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from dyngrasp.bench.paper import SCENARIOS
from dyngrasp.motions.sampling import sample_task
from dyngrasp.objects.registry import object_names
from dyngrasp.options import trial_values, with_protocol
from dyngrasp.pipeline.trial import TrialOptions, run_trial
from dyngrasp.quality.tracking import TraceRecorder, TrackingSample

PERCENTILES = (10, 50, 90)


def record(
    robot: str, methods: list[str], tasks: int, seed: int, protocol: str
) -> tuple[list[dict], int]:
    """The traces of the trials (and the number of trials run)."""
    values = trial_values(with_protocol({"protocol": protocol}))
    objects = object_names()
    traces, n = [], 0
    for scenario in SCENARIOS:
        for i in range(tasks):
            task = sample_task(robot, scenario, objects[i % len(objects)], i, seed)
            for method in methods:
                recorder = TraceRecorder()
                run_trial(task, TrialOptions(method=method, **values), observers=[recorder])
                n += 1
                if recorder.trace is not None:
                    traces.append(recorder.trace)
    return traces, n


def summary(sample: TrackingSample) -> dict:
    """Percentiles of the recorded lengths (samples) and offsets (mm)."""
    mask = np.arange(sample.hand_m.shape[1])[None, :] >= (
        sample.hand_m.shape[1] - sample.valid[:, None]
    )
    offsets = 1e3 * sample.hand_m[mask]
    pct = lambda v: [round(float(x), 2) for x in np.percentile(v, PERCENTILES)]  # noqa: E731
    return {
        "traces": len(sample),
        "valid_samples": pct(sample.valid),
        "u_mm": pct(offsets[:, 0]),
        "w_mm": pct(offsets[:, 1]),
        "n_mm": pct(offsets[:, 2]),
        "speed_mps": pct(sample.speed_mps),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", required=True)
    ap.add_argument("--methods", default="rm,rm+")
    ap.add_argument("--tasks", type=int, default=20, help="tasks per scenario")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--protocol", default="dyngrasp")
    ap.add_argument("--out", required=True, help="the sample's .npz")
    a = ap.parse_args()
    t0 = time.perf_counter()
    traces, n = record(a.robot, a.methods.split(","), a.tasks, a.seed, a.protocol)
    sample = TrackingSample.from_traces(traces)
    sample.save(a.out)
    out = {"robot": a.robot, "trials": n, **summary(sample), "wall_s": time.perf_counter() - t0}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
