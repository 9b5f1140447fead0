"""The arm's tracking error when CANGRASP held, from a sweep's rows (the last sample of
the tracking traces that the executed approach's motion-aware data replays,
``benchmarks/tracking_traces.py``).

Each row whose final approach was planned carries ``approach_offset``
(:func:`dyngrasp.pipeline.trial.approach_offset`): the TCP's position in the frame of the
chosen pre-grasp at the *true* object pose, the angle between the two, and the conveyor's
true velocity in that frame. From it, per robot, protocol, scenario and method (and per
conveyor speed):

* ``lag_s``: the TCP's offset against the object's motion, in seconds of that motion
  (positive: the hand trails the object);
* ``lateral_mm``: its offset across the motion, in the plane normal to the approach;
* ``approach_mm``: its offset along the approach axis (positive: short of the pre-grasp,
  since the pre-grasp frame's z points toward the object);
* ``angle_deg``: the orientation error.

Each as its 10th, 50th and 90th percentiles, with the number of rows.

Usage: python benchmarks/tracking_error.py --db SWEEP.sqlite [--method rm] [--json]
"""

from __future__ import annotations

import argparse
import json
import sqlite3
from collections import defaultdict

import numpy as np

PERCENTILES = (10, 50, 90)
#: Conveyor speeds (m/s) below this have no direction to trail.
MIN_SPEED_MPS = 1e-3


def offsets(offset: dict) -> dict[str, float] | None:
    """One row's lag (s), lateral and approach offsets (mm) and angle (deg); None where the
    conveyor stood still."""
    tcp = np.asarray(offset["tcp_m"], float)
    v = np.asarray(offset["velocity_mps"], float)
    speed = float(np.linalg.norm(v[:2]))
    if speed < MIN_SPEED_MPS:
        return None
    along = v[:2] / speed
    return {
        "lag_s": float(-tcp[:2] @ along / speed),
        "lateral_mm": float(1e3 * abs(tcp[0] * along[1] - tcp[1] * along[0])),
        "approach_mm": float(-1e3 * tcp[2]),
        "angle_deg": float(offset["angle_deg"]),
        "speed_mps": speed,
    }


def summarise(samples: list[dict[str, float]]) -> dict:
    """Percentiles of each quantity over ``samples``."""
    out: dict = {"n": len(samples)}
    for key in ("lag_s", "lateral_mm", "approach_mm", "angle_deg"):
        v = np.array([s[key] for s in samples])
        out[key] = [round(float(x), 4) for x in np.percentile(v, PERCENTILES)]
    return out


def tracking_errors(db: str, method: str | None = None) -> dict:
    """Per "robot/protocol/scenario/method": the summary over all rows and by speed."""
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    groups: dict[str, list[dict]] = defaultdict(list)
    query = "select robot, scenario, method, result from trials"
    for robot, scenario, m, res in con.execute(query):
        if method is not None and m != method:
            continue
        row = json.loads(res)
        if not row.get("approach_offset"):
            continue
        sample = offsets(row["approach_offset"])
        if sample is None:
            continue
        protocol = row.get("options", {}).get("protocol", "dyngrasp")
        groups[f"{robot}/{protocol}/{scenario}/{m}"].append(sample)
    out = {}
    for key, samples in sorted(groups.items()):
        by_speed = defaultdict(list)
        for s in samples:
            by_speed[round(s["speed_mps"], 2)].append(s)
        out[key] = {
            **summarise(samples),
            "by_speed_mps": {f"{k:.2f}": summarise(v) for k, v in sorted(by_speed.items())},
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", required=True, help="a sweep's SQLite database (read only)")
    ap.add_argument("--method", default=None, help="only this method's rows")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    result = tracking_errors(a.db, a.method)
    if a.json:
        print(json.dumps(result, indent=1))
        return
    for key, r in result.items():
        print(
            f"{key}: n {r['n']}, lag_s {r['lag_s']}, lateral_mm {r['lateral_mm']}, "
            f"approach_mm {r['approach_mm']}, angle_deg {r['angle_deg']}"
        )


if __name__ == "__main__":
    main()
