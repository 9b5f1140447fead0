"""Compare network sizes of the motion-aware model on one object's collected attempts.

For each ``--hidden`` size, trains :func:`dyngrasp.quality.train.train` on the training
split of the first ``--attempts`` attempts of ``--data-protocol`` (collected, or resumed
from the cache, by :func:`dyngrasp.quality.collect.collect`) and prints one JSON line:
held-out AUC, BCE and accuracy, the ranking metrics of :mod:`dyngrasp.quality.ranking`
(per speed bin: held-out attempts in the top 10, their success, the success of all), the
mean number of grasps at or above the tie probability per spread speed, the training
time (s) and the exact network's time on the database's grasps (us, median of 200).

Usage: python benchmarks/motion_aware_network.py --robot ur5 --object bleach_cleanser
       [--data-protocol dyngrasp] [--attempts 10000] [--hidden 32,64,128,512]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from dyngrasp.grasps.database import read_grasp_database
from dyngrasp.quality.build import TRAIN_CONFIGS, dataset_arrays
from dyngrasp.quality.collect import DATA_PROTOCOLS, collect
from dyngrasp.quality.model import MotionAwareModel
from dyngrasp.quality.ranking import model_ranking
from dyngrasp.quality.train import split, train


def compare(robot: str, obj: str, protocol: str, attempts: int, sizes: list[int]) -> list[dict]:
    grasps = read_grasp_database(robot, obj).grasp_set
    cfg = replace(DATA_PROTOCOLS[protocol], n_attempts=attempts)
    data = collect(robot, obj, grasps, cfg, progress=False)
    x, y = dataset_arrays(grasps, data)
    rows = []
    for hidden in sizes:
        tcfg = replace(TRAIN_CONFIGS[protocol], hidden=hidden)
        t0 = time.perf_counter()
        params, meta = train(x, y, tcfg)
        train_s = time.perf_counter() - t0
        speeds = [cfg.speed_min_mps, cfg.speed_max_mps]
        model = MotionAwareModel(params, {"speed_range_mps": speeds})
        _, test = split(y, tcfg.test_fraction, tcfg.seed)
        ranking = model_ranking(model, grasps, data, test, exact=True)
        times = []
        for _ in range(200):
            t = time.perf_counter()
            model.predict(grasps, 0.03, 1.0, exact=True)
            times.append(time.perf_counter() - t)
        held = meta["test_metrics"]
        rows.append(
            {
                "robot": robot,
                "object": obj,
                "attempts": int(len(y)),
                "positive_rate": float(y.mean()),
                "hidden": hidden,
                "auc": held["auc"],
                "bce": held["bce"],
                "accuracy": held["accuracy"],
                "by_speed": ranking["by_speed"],
                "ties": [s["mean_at_or_above_tie"] for s in ranking["spread"]],
                "train_s": round(train_s, 1),
                "infer_exact_us": round(1e6 * float(np.median(times)), 1),
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", required=True)
    ap.add_argument("--object", required=True)
    ap.add_argument("--data-protocol", default="dyngrasp", choices=tuple(DATA_PROTOCOLS))
    ap.add_argument("--attempts", type=int, default=10_000)
    ap.add_argument("--hidden", default="32,64,128,512")
    a = ap.parse_args()
    sizes = [int(h) for h in a.hidden.split(",")]
    for row in compare(a.robot, a.object, a.data_protocol, a.attempts, sizes):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
