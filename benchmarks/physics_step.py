"""Where a physics step of the trial's world goes: contact generation against the solver.

For one task per scenario and robot, the trial's world is built (arm at home, the object
on the pad, obstacles and slab as the task has them) and stepped with the pad moving along
its path. Each row gives, in us per 1/240 s step (the best of three runs of ``--steps``):

* ``step``: ``World.step`` with the target on the pad by friction (``target_ride``
  "contact": the pad's constraint moved, PyBullet's step);
* ``riding``: ``World.step`` with the target riding the pad (``target_ride``
  "kinematic", after ``WARM_UP_STEPS``: its pad contact out of the solver; "-" where a
  body stays within the ride's margin, such as an obstacle beside the start);
* ``contacts``: ``performCollisionDetection`` alone on the same state (broad and narrow
  phase, the contact points the solver then works on);
* ``solver``: the rest of the step (``step - contacts``: constraint solving, integration);
* ``arm only``: the same step with the target, the pad and the obstacles removed.

Usage: python benchmarks/physics_step.py [--robot ur5|mico] [--steps 600] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

from dyngrasp.bullet import pybullet as p
from dyngrasp.motions import sample_tasks, scenario_names
from dyngrasp.robots import get_robot
from dyngrasp.sim.world import World

#: Steps before the riding world is timed: the target drops onto the pad and settles
#: (its ride begins after about 0.4 s).
WARM_UP_STEPS = 240


def _best_us(fn, steps: int) -> float:
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(steps):
            fn()
        best = min(best, (time.perf_counter() - t) / steps)
    return round(1e6 * best, 1)


def measure(robot: str, scenario: str, steps: int) -> dict:
    task = sample_tasks(robot, scenario, ["mustard_bottle"], 1, 2021)[0]
    with World(task, get_robot(robot), object_kind="mesh", target_ride="kinematic") as world:
        world.step(WARM_UP_STEPS)
        riding = _best_us(world.step, steps) if world.ride.riding else None
    world = World(task, get_robot(robot), object_kind="mesh", target_ride="contact")
    c = world.client
    try:
        step = _best_us(world.step, steps)
        contacts = _best_us(lambda: p.performCollisionDetection(physicsClientId=c), steps)
        for body in [world.target, world.pad, *world.obstacles]:
            p.removeBody(body, physicsClientId=c)
        arm = _best_us(lambda: p.stepSimulation(physicsClientId=c), steps)
    finally:
        world.close()
    return {
        "robot": robot,
        "scenario": scenario,
        "step_us": step,
        "riding_us": riding,
        "contacts_us": contacts,
        "solver_us": round(step - contacts, 1),
        "arm_only_us": arm,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robot", default="ur5", choices=["ur5", "mico"])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = [measure(a.robot, s, a.steps) for s in scenario_names()]
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    print("robot scenario     step  riding  contacts  solver  arm-only (us per step)")
    for r in rows:
        riding = "   -" if r["riding_us"] is None else f"{r['riding_us']:6.1f}"
        print(
            f"{r['robot']:5s} {r['scenario']:10s} {r['step_us']:6.1f} {riding:>7s} "
            f"{r['contacts_us']:8.1f} {r['solver_us']:7.1f} {r['arm_only_us']:8.1f}"
        )


if __name__ == "__main__":
    main()
