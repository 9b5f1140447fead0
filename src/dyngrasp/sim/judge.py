"""Success judgement and failure monitoring of a trial, from the simulator's ground truth.

A grasp succeeds when, at the end of the hold, the target's lowest point is at least
``LIFT_MIN_M`` above the pad's top face (the pad itself may be high in the z-motion
scenario: the original judged against the floor, wrongly) and both fingers touch it.

The hold can end early (trial option ``hold_end`` "settled"): once the target has been
:func:`held_still` for ``HOLD_SETTLED_S``, the trial is a success then. A success is then
"lifted and held still for HOLD_SETTLED_S, or held for the whole hold": a target can
still turn in the fingers later (3 of the 9,966 holds that ended early in the
``dyngrasp`` Table I of 0.20.0 would have been judged ``slipped`` at the hold's end). A
held target is never perfectly still (it creeps in the fingers at a few tenths of a mm/s
and a few mrad/s); the thresholds are an order of magnitude above that creep and below a
grasp that slides.

Failures, one reason each (``FAILURE_REASONS``):

* ``timeout``: the conveyor path ended before the final approach began;
* ``unreachable``: no grasp was ever reachable (no IK solution in any cycle);
* ``collision``: a robot link touched an obstacle or the slab;
* ``missed``: the final approach and lift ran but the target was never lifted;
* ``slipped``: the target was lifted, then dropped or held by one finger only;
* ``knocked_over``: the target tipped over or fell off the pad before the lift, or an
  obstacle tipped or was pushed away;
* ``physics_error``: the simulation blew up (non-finite state, a body left the scene).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FAILURE_REASONS = (
    "timeout",
    "unreachable",
    "collision",
    "missed",
    "slipped",
    "knocked_over",
    "physics_error",
)
LIFT_MIN_M = 0.03
#: Tipping angles (rad) that count as knocked over: the target before the grasp, obstacles.
TARGET_TIP_RAD = np.deg2rad(45.0)
OBSTACLE_TIP_RAD = np.deg2rad(20.0)
#: An obstacle pushed further than this (m) counts as knocked over too.
OBSTACLE_SHIFT_M = 0.05
#: Below this height (m) under the pad's top face the target has fallen off the pad.
FELL_OFF_PAD_M = 0.02
#: The original's test of a knocked-down target: its centre this far (m) below where it
#: rested. Here relative to the pad's top face, so that a descending pad (z motion) is no
#: fall.
FALLEN_M = 0.03
#: "Held still": the target's speed relative to the hand's TCP below these (m/s, rad/s),
#: every arm joint below HOLD_STILL_ARM_RADPS and every finger joint below
#: HOLD_STILL_FINGER_MPS (m/s).
HOLD_STILL_MPS = 2e-3
HOLD_STILL_RADPS = 5e-2
HOLD_STILL_ARM_RADPS = 1e-2
HOLD_STILL_FINGER_MPS = 1e-2
#: Held still this long (s) ends the hold under ``hold_end`` "settled".
HOLD_SETTLED_S = 0.25


def original_verdict(row: dict) -> bool | None:
    """The original code's judgement of a result row, as far as the row tells it: a
    success, or a final approach that ran to its verdict (missed or slipped) with the
    target ``LIFT_MIN_M`` higher than it started (``object_rise_m``), as an object left on
    a rising pad is (z motion). A lower bound: a trial we end early (knocked over) the
    original judged after its lift. None for a row without ``object_rise_m``."""
    rise = row.get("object_rise_m")
    if rise is None:
        return None
    if row["success"]:
        return True
    ran = row.get("grasp_time_s") is not None and row["failure_reason"] in ("missed", "slipped")
    return bool(ran and rise >= LIFT_MIN_M)


@dataclass(frozen=True)
class Verdict:
    success: bool
    failure_reason: str | None


def monitor(world, target_in_hand: bool) -> str | None:
    """A failure reason if the trial must end now, else None. Called every few steps."""
    if world.exploded():
        return "physics_error"
    for body in [*world.obstacles, *([world.slab] if world.slab is not None else [])]:
        if world.robot_touching(body):
            return "collision"
    for body, start in zip(world.obstacles, world.obstacle_start, strict=True):
        pos = world.position(body)
        shift = math.hypot(pos[0] - start.position[0], pos[1] - start.position[1])
        if world.tilt(body, start) > OBSTACLE_TIP_RAD or shift > OBSTACLE_SHIFT_M:
            return "knocked_over"
    if not target_in_hand:
        upright = world.tilt(world.target, world.target_start) <= TARGET_TIP_RAD
        lowest = world.lowest_point_z(world.target)
        on_pad = lowest > world.pad_top_z() - FELL_OFF_PAD_M
        if not (upright and on_pad):
            return "knocked_over"
    return None


def rest_height(world) -> float:
    """The target's centre above the pad's top face (m), to compare with later by
    :func:`fallen`."""
    return world.position(world.target)[2] - world.pad_top_z()


def fallen(world, rest_height_m: float) -> bool:
    """Has the target's centre fallen ``FALLEN_M`` below ``rest_height_m`` (its height above
    the pad's top face when it rested, :func:`rest_height`)?"""
    return rest_height(world) < rest_height_m - FALLEN_M


def lifted(world) -> bool:
    """Is the target's lowest point at least LIFT_MIN_M above the pad's top face?"""
    return world.lowest_point_z(world.target) >= world.pad_top_z() + LIFT_MIN_M


def held_still(world, until_s: float) -> bool:
    """Is the target held still in the closed hand, a success that the scene does not
    undo: between both fingers, touching the robot and no other body, ``LIFT_MIN_M``
    above the highest the pad's top face reaches until ``until_s`` (s, the hold's end),
    and moving with the TCP, the arm and fingers at rest (the HOLD_STILL_* thresholds)?"""
    if not world.gripper_closed or not all(world.fingers_touching(world.target)):
        return False
    if world.bodies_touching(world.target) != {world.arm}:
        return False
    top = world.pad_top_max_z(world.t, until_s)
    if world.lowest_point_z(world.target) < top + LIFT_MIN_M:
        return False
    target = world.body_state(world.target)
    tcp_lin, tcp_ang = world.tcp_velocity()
    lin = math.dist(target.linear_velocity, tcp_lin)
    if lin >= HOLD_STILL_MPS or math.dist(target.angular_velocity, tcp_ang) >= HOLD_STILL_RADPS:
        return False
    _, qd = world.arm_state()
    _, fd = world.gripper_state()
    return bool(
        np.all(np.abs(qd) < HOLD_STILL_ARM_RADPS) and np.all(np.abs(fd) < HOLD_STILL_FINGER_MPS)
    )


def judge_hold(world, was_lifted: bool) -> Verdict:
    """The verdict at the end of the hold: lifted and held between both fingers."""
    touching = world.fingers_touching(world.target)
    if lifted(world) and all(touching):
        return Verdict(True, None)
    return Verdict(False, "slipped" if was_lifted else "missed")
