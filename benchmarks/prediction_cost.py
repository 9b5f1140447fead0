"""Wall time of a predictor per controller cycle: one observation in, the predictions a
tracking cycle asks for out, each predictor built as a trial builds it
(:func:`~dyngrasp.prediction.factory.predictor_for_sensor`).

Each cycle feeds the predictor one pose observation (5 Hz, the paper's rate) of a
synthetic conveyor track (:mod:`dyngrasp.prediction.synthetic`, the kinds the trials
use), then asks what a tracking cycle asks: the pose at a 1 s horizon, the velocity,
who answered, and the 20 positions of the traced path. Cycles before the predictor is
ready, and the first three of each track, are not counted. Per predictor: p50, p99 and
max (us) over the counted cycles, and the fraction answered by each source.

Usage: python benchmarks/prediction_cost.py [--tracks 4] [--noise-mm 0] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from dyngrasp.prediction.factory import predictor_for_sensor
from dyngrasp.prediction.synthetic import observe, standard_tracks

PREDICTORS = ("kf", "lstm")
TRACE_POINTS = 20
#: Cycles of each track not counted (the predictor's first observations).
SKIP_CYCLES = 3


def cycle_costs(name: str, tracks, noise_mm: float, seed: int) -> dict:
    """p50, p99 and max of one predictor's cycle (us), and its sources' shares."""
    rng = np.random.default_rng(seed)
    costs, sources = [], {}
    horizons = np.linspace(0.0, 2.0, TRACE_POINTS)
    for track in tracks:
        obs = observe(track, noise_m=noise_mm / 1e3, rng=rng)
        pred = predictor_for_sensor(name, noise_mm / 1e3)
        for k, (t, pose) in enumerate(zip(obs.t, obs.poses, strict=True)):
            t0 = time.perf_counter()
            pred.update(float(t), pose)
            if pred.ready:
                pred.predict(1.0)
                pred.velocity()
                source = pred.source()
                pred.predict_many(horizons)
            dt = time.perf_counter() - t0
            if pred.ready and k >= SKIP_CYCLES:
                costs.append(1e6 * dt)
                sources[source] = sources.get(source, 0) + 1
    c = np.array(costs)
    n = max(1, sum(sources.values()))
    return {
        "cycles": len(c),
        "p50_us": round(float(np.percentile(c, 50)), 1),
        "p99_us": round(float(np.percentile(c, 99)), 1),
        "max_us": round(float(c.max()), 1),
        "sources": {k: round(v / n, 3) for k, v in sorted(sources.items())},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", type=int, default=4, help="tracks per kind; default 4")
    ap.add_argument("--noise-mm", type=float, default=0.0, help="observation noise (mm)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    tracks = standard_tracks(a.tracks, seed=a.seed)
    rows = {n: cycle_costs(n, tracks, a.noise_mm, a.seed) for n in PREDICTORS}
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    for n, r in rows.items():
        print(
            f"{n:5s} {r['cycles']:5d} cycles: p50 {r['p50_us']} us, p99 {r['p99_us']} us, "
            f"max {r['max_us']} us; answered by {r['sources']}"
        )


if __name__ == "__main__":
    main()
