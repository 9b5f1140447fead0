"""How many of a shipped grasp database's grasps the controller can use: the share whose
open hand at the grasp penetrates the object deeper than the controller's grasp margin
(:attr:`~dyngrasp.pipeline.config.ControllerConfig.grasp_margin_m`), against each of the
object's two collision models.

* ``mesh``: the YCB mesh's convex decomposition, which the grasp sampler and the
  floating-gripper evaluation check the open hand against, and PICKGRASP too under
  ``--grasp-check shape`` (the default);
* ``primitive``: the procedural stand-in of boxes and cylinders containing the mesh, which
  the planning scene plans against, and which PICKGRASP checks the hand against under
  ``--grasp-check stand-in`` (the check up to 0.12.7).

Per robot and object: the share of the database's grasps over the margin against each
model. Under ``--grasp-check stand-in`` a grasp over the margin against the stand-in is
never chosen in a trial.

Usage: python benchmarks/grasp_standin.py [--robot ur5,mico,panda] [--object all] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from dyngrasp.grasps import FloatingGripper, load_grasp_database
from dyngrasp.objects.models import object_model
from dyngrasp.objects.registry import object_names
from dyngrasp.pipeline.config import ControllerConfig
from dyngrasp.robots import get_robot

KINDS = ("mesh", "primitive")


def over_margin(robot: str, obj: str, margin_m: float) -> dict[str, float]:
    """The share of ``robot``'s database grasps of ``obj`` whose open hand at the grasp
    penetrates each collision model deeper than ``margin_m`` (m)."""
    spec = get_robot(robot)
    grasps = load_grasp_database(robot, obj).grasps
    out = {"grasps": len(grasps)}
    for kind in KINDS:
        hand = FloatingGripper(spec, obj, object_model(obj, kind))
        try:
            out[kind] = float(1.0 - np.mean(hand.hand_clear(grasps, -margin_m)))
        finally:
            hand.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ur5,mico,panda")
    ap.add_argument("--object", default="all")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    objects = object_names() if a.object == "all" else a.object.split(",")
    margin = ControllerConfig().grasp_margin_m
    result = {r: {o: over_margin(r, o, margin) for o in objects} for r in a.robot.split(",")}
    if a.json:
        print(json.dumps({"margin_m": margin, "over_margin": result}, indent=1))
        return
    print(f"share of database grasps over the {margin * 1000:.0f} mm margin (mesh / stand-in)")
    for r, per in result.items():
        cells = " | ".join(f"{o} {v['mesh']:.2f} / {v['primitive']:.2f}" for o, v in per.items())
        print(f"{r}: {cells}")


if __name__ == "__main__":
    main()
