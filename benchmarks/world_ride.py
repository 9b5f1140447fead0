"""Objects riding the conveyor pad, and the world's step rate.

For each object on a UR5 linear task (1 m at 5 cm/s, the arm at home), the slip of the
object relative to the pad (m) and its tilt (degrees) at the end of the path; then the
step rate of a world with the UR5, the target and three obstacles (steps per second on
one core). Usage: python benchmarks/world_ride.py [--objects mesh|primitive] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from dyngrasp.motions import sample_tasks
from dyngrasp.objects import object_names
from dyngrasp.options import option
from dyngrasp.robots import get_robot
from dyngrasp.sim.world import World


def ride(obj: str, kind: str) -> dict:
    task = replace(sample_tasks("ur5", "linear", [obj], 1, 0)[0], speed_mps=0.05)
    with World(task, get_robot("ur5"), object_kind=kind) as w:
        pad0 = np.array(w.body_state(w.pad).pose.position)
        obj0 = np.array(w.target_pose().position)
        steps = int(np.ceil(w.motion.duration / (1 / 240))) + 240
        w.step(steps)
        pad1 = np.array(w.body_state(w.pad).pose.position)
        obj1 = np.array(w.target_pose().position)
        slip = float(np.linalg.norm((obj1 - pad1)[:2] - (obj0 - pad0)[:2]))
        tilt = float(np.degrees(w.tilt(w.target, w.target_start)))
        travelled = float(np.linalg.norm((pad1 - pad0)[:2]))
    return {"object": obj, "slip_m": slip, "tilt_deg": tilt, "pad_travel_m": travelled}


def step_rate(kind: str, steps: int = 2400) -> float:
    task = sample_tasks("ur5", "obstacles", ["mustard_bottle"], 1, 0)[0]
    with World(task, get_robot("ur5"), object_kind=kind) as w:
        t = time.perf_counter()
        w.step(steps)
        return steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    kind = option("object_kind")
    ap.add_argument(kind.cli_flag, dest="objects", type=kind.parse, default=kind.default)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = [ride(o, a.objects) for o in object_names()]
    out = {"ride": rows, "steps_per_s_ur5_target_3_obstacles": step_rate(a.objects)}
    if a.json:
        print(json.dumps(out, indent=2))
        return
    for r in rows:
        print(
            f"{r['object']:16s} slip {1000 * r['slip_m']:6.2f} mm  tilt {r['tilt_deg']:5.2f} deg"
            f"  pad travel {r['pad_travel_m']:.3f} m"
        )
    print(
        f"step rate (UR5, target, 3 obstacles): {out['steps_per_s_ur5_target_3_obstacles']:.0f}/s"
    )


if __name__ == "__main__":
    main()
