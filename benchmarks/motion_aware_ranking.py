"""How a shipped motion-aware model ranks grasps on fresh attempts of a data protocol.

Collects (or resumes from the cache) ``--attempts`` attempts of ``--data-protocol`` with
the attempt seed ``--seed`` (the models were trained on seed 0's attempts, so seed 1's
are new to them), and prints one JSON line: the ranking metrics of
:mod:`dyngrasp.quality.ranking` of the model of ``--model-protocol`` on all of them (per
speed bin: attempts whose grasp is in the model's top 10, their success, the success of
all), and the mean number of grasps at or above the tie probability per spread speed.

Usage: python benchmarks/motion_aware_ranking.py --robot ur5 --object bleach_cleanser
       [--data-protocol paper] [--model-protocol paper] [--attempts 1000] [--seed 1]
       [--model-dir DIR]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

from dyngrasp.grasps.database import read_grasp_database
from dyngrasp.quality.collect import DATA_PROTOCOLS, collect
from dyngrasp.quality.model import MODEL_PROTOCOLS, MotionAwareModel
from dyngrasp.quality.ranking import model_ranking


def evaluate(
    robot: str, obj: str, data: str, model: str, attempts: int, seed: int, directory=None
) -> dict:
    grasps = read_grasp_database(robot, obj).grasp_set
    cfg = replace(DATA_PROTOCOLS[data], n_attempts=attempts, seed=seed)
    d = collect(robot, obj, grasps, cfg, progress=False)
    m = MotionAwareModel.load(robot, obj, directory, protocol=model)
    r = model_ranking(m, grasps, d)
    return {
        "robot": robot,
        "object": obj,
        "data_protocol": data,
        "model_protocol": model,
        "attempts": attempts,
        "seed": seed,
        "positive_rate": float(d["success"].mean()),
        "by_speed": r["by_speed"],
        "ties": [s["mean_at_or_above_tie"] for s in r["spread"]],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", required=True)
    ap.add_argument("--object", required=True)
    ap.add_argument("--data-protocol", default="paper", choices=tuple(DATA_PROTOCOLS))
    ap.add_argument("--model-protocol", default="paper", choices=MODEL_PROTOCOLS)
    ap.add_argument("--attempts", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--model-dir", default=None, help="the models' folder (default: shipped)")
    a = ap.parse_args()
    row = evaluate(
        a.robot, a.object, a.data_protocol, a.model_protocol, a.attempts, a.seed, a.model_dir
    )
    print(json.dumps(row))


if __name__ == "__main__":
    main()
