"""The target's kinematic ride on the pad: on while nothing is near, off when a body
comes close, and the same path as riding by friction."""

import numpy as np
import pytest

from dyngrasp.bullet import pybullet as p
from dyngrasp.motions import sample_tasks
from dyngrasp.robots import get_robot
from dyngrasp.sim import judge
from dyngrasp.sim.ride import (
    RIDE_CLEARANCE_M,
    RIDE_FIRST_STEP,
    RIDE_MARGIN_M,
    RIDE_SETTLE_STEPS,
)
from dyngrasp.sim.world import World


@pytest.fixture(scope="module")
def ur5():
    return get_robot("ur5")


@pytest.mark.parametrize("scenario", ["linear", "circular", "zmotion"])
def test_riding_target_follows_the_same_path_as_by_friction(ur5, scenario):
    task = sample_tasks("ur5", scenario, ["mustard_bottle"], 1, 3)[0]
    path = {}
    for ride in ("contact", "kinematic"):
        with World(task, ur5, object_kind="mesh", target_ride=ride) as w:
            xs = []
            for _ in range(5):
                w.step(96)
                xs.append(w.target_pose().position)
            path[ride] = np.array(xs)
            if ride == "kinematic":
                assert w.ride.riding
                assert w.ride.steps_riding >= 480 - RIDE_FIRST_STEP - RIDE_SETTLE_STEPS - 1
                assert judge.monitor(w, target_in_hand=False) is None
            else:
                assert w.ride is None
    np.testing.assert_allclose(path["kinematic"], path["contact"], atol=1e-3)


def _box_beside(w: World, gap_m: float, half: float = 0.01) -> int:
    """A small static box ``gap_m`` beyond the target's bounding box along x, level with
    the target's middle (the target's shape is at least that far from it)."""
    c = w.client
    lo, hi = p.getAABB(w.target, -1, physicsClientId=c)
    centre = [hi[0] + gap_m + half, 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[half] * 3, physicsClientId=c)
    return p.createMultiBody(0.0, shape, basePosition=centre, physicsClientId=c)


def test_a_body_beyond_the_clearance_leaves_the_target_riding(ur5):
    """Inside the broad phase's margin but farther than the clearance from the target's
    shape: the ride goes on."""
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    with World(task, ur5, object_kind="primitive", target_ride="kinematic") as w:
        w.step(120)
        assert w.ride.riding
        _box_beside(w, 0.5 * (RIDE_CLEARANCE_M + RIDE_MARGIN_M))
        w.step(24)
        assert w.ride.riding


def test_a_body_near_the_target_ends_the_ride_and_friction_carries_it(ur5):
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    with World(task, ur5, object_kind="primitive", target_ride="kinematic") as w:
        w.step(120)
        assert w.ride.riding
        c = w.client
        # a small static box well inside the clearance beside the target
        box = _box_beside(w, 0.3 * RIDE_CLEARANCE_M)
        w.step(1)
        assert not w.ride.riding
        # the contact with the pad is back: the target stays on the pad, not through it
        w.step(120)
        assert w.lowest_point_z(w.target) > w.pad_top_z() - 0.002
        assert judge.monitor(w, target_in_hand=False) is None
        # gone again, the target rides again once it is at rest on the pad
        p.removeBody(box, physicsClientId=c)
        w.step(RIDE_SETTLE_STEPS + 24)
        assert w.ride.riding


def test_unknown_ride_is_refused(ur5):
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    with pytest.raises(ValueError, match="target_ride"):
        World(task, ur5, object_kind="primitive", target_ride="teleport")


def test_a_target_off_the_pad_never_rides(ur5):
    """Knocked onto the floor and at rest there, with the pad stopped beside it, the
    target is still relative to the pad but not on it."""
    task = sample_tasks("ur5", "linear", ["cube"], 1, 0)[0]
    with World(task, ur5, object_kind="primitive", target_ride="kinematic") as w:
        c = w.client
        p.setCollisionFilterPair(w.pad, w.floor, -1, -1, 1, physicsClientId=c)
        pad_pos, _ = p.getBasePositionAndOrientation(w.pad, physicsClientId=c)
        p.resetBasePositionAndOrientation(
            w.target, [pad_pos[0] + 0.3, pad_pos[1], 0.05], [0, 0, 0, 1], physicsClientId=c
        )
        p.removeConstraint(w.pad_constraint, physicsClientId=c)
        w.pad_constraint = p.createConstraint(
            w.pad, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pad_pos, physicsClientId=c
        )
        w._pad_target = lambda step: list(pad_pos)
        w.step(240)
        assert not w.ride.riding
        assert w.ride.steps_riding == 0
