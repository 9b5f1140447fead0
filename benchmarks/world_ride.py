"""Objects riding the conveyor pad, and the world's step rate.

For each object on a UR5 linear task (1 m at 5 cm/s, the arm at home), the slip of the
object relative to the pad (m) and its tilt (degrees) at the end of the path, under each
``target_ride``: held by friction on every step ("contact", the physics the kinematic
ride stands in for) and riding ("kinematic"); then the step rate of a world with the UR5,
the target and three obstacles (steps per second on one core), and of the same world
without obstacles, under each ride. Usage:
python benchmarks/world_ride.py [--objects mesh|primitive] [--json]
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


def ride(obj: str, kind: str, target_ride: str) -> dict:
    task = replace(sample_tasks("ur5", "linear", [obj], 1, 0)[0], speed_mps=0.05)
    with World(task, get_robot("ur5"), object_kind=kind, target_ride=target_ride) as w:
        pad0 = np.array(w.body_state(w.pad).pose.position)
        obj0 = np.array(w.target_pose().position)
        steps = int(np.ceil(w.motion.duration / (1 / 240))) + 240
        w.step(steps)
        pad1 = np.array(w.body_state(w.pad).pose.position)
        obj1 = np.array(w.target_pose().position)
        slip = float(np.linalg.norm((obj1 - pad1)[:2] - (obj0 - pad0)[:2]))
        tilt = float(np.degrees(w.tilt(w.target, w.target_start)))
        travelled = float(np.linalg.norm((pad1 - pad0)[:2]))
    return {
        "object": obj,
        "target_ride": target_ride,
        "slip_m": slip,
        "tilt_deg": tilt,
        "pad_travel_m": travelled,
    }


def step_rate(kind: str, scenario: str, target_ride: str, steps: int = 2400) -> float:
    task = sample_tasks("ur5", scenario, ["mustard_bottle"], 1, 0)[0]
    with World(task, get_robot("ur5"), object_kind=kind, target_ride=target_ride) as w:
        t = time.perf_counter()
        w.step(steps)
        return steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    kind = option("object_kind")
    ap.add_argument(kind.cli_flag, dest="objects", type=kind.parse, default=kind.default)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rides = option("target_ride").names()
    rows = [ride(o, a.objects, r) for o in object_names() for r in rides]
    rates = {
        f"{scenario}/{r}": step_rate(a.objects, scenario, r)
        for scenario in ("obstacles", "linear")
        for r in rides
    }
    out = {"ride": rows, "steps_per_s_ur5": rates}
    if a.json:
        print(json.dumps(out, indent=2))
        return
    for r in rows:
        print(
            f"{r['object']:16s} {r['target_ride']:9s} slip {1000 * r['slip_m']:6.2f} mm  "
            f"tilt {r['tilt_deg']:5.2f} deg  pad travel {r['pad_travel_m']:.3f} m"
        )
    for name, rate in rates.items():
        print(f"step rate (UR5, target, {name}): {rate:.0f}/s")


if __name__ == "__main__":
    main()
