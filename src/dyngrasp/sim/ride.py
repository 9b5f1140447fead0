"""The target carried rigidly on the pad while nothing else can reach it.

A target resting on the moving pad costs the solver its contact with the pad on every
physics step (about half of a step's cost, ``benchmarks/physics_step.py``), though nothing
happens there: friction keeps it still on the pad. While no other body is near, the ride takes it
out of the solver: its contact with the pad is filtered out, and after each step it is
put back at its settled pose in the pad's frame, with the pad's velocity. As soon as any
body but the pad and the floor comes within :data:`RIDE_CLEARANCE_M` of the target (the
shapes' closest distance, looked up for the bodies within :data:`RIDE_MARGIN_M` of its
bounding box), the contact is restored and PyBullet's physics carries it again; once
nothing is near and the target is again at rest on the pad for :data:`RIDE_SETTLE_STEPS`
steps, the ride takes it back from its new pose.

Frames: world; distances in m, velocities in m/s and rad/s.
"""

from __future__ import annotations

import math

from dyngrasp.bullet import pybullet as p

#: Another body's shape this close (m) to the target's ends the ride. The fastest arm link
#: moves under 3 m/s, 12.5 mm per 1/240 s step: two steps of warning. A hand tracking
#: its pre-grasp is often 2.5-5 cm from the target, and the target rides meanwhile.
RIDE_CLEARANCE_M = 0.025
#: The bodies whose bounding boxes come this close (m) to the target's bounding box are
#: those whose shapes' distance to it is looked up (a cheap broad phase before the exact
#: distance).
RIDE_MARGIN_M = 0.05
#: Physics steps of calm (the target at rest on the pad, nothing near) before a ride.
RIDE_SETTLE_STEPS = 24
#: "At rest on the pad": the target's velocity relative to the pad below these.
RIDE_CALM_MPS = 2e-3
RIDE_CALM_RADPS = 2e-2
#: The target rides only after this many steps of a trial (its drop onto the pad, 0.2 s).
RIDE_FIRST_STEP = 48


class KinematicRide:
    """The ride of one world's target on its pad; :meth:`before_step` and
    :meth:`after_step` bracket every physics step."""

    def __init__(self, client: int, target: int, pad: int, ignored: tuple[int, ...]) -> None:
        """``ignored``: bodies that never end a ride (the floor, which the target on the
        pad cannot reach)."""
        self.client = client
        self.target = target
        self.pad = pad
        self._ignored = {target, pad, *ignored}
        #: The target's pose in the pad's frame while riding, else None.
        self.offset: tuple | None = None
        self._calm = 0
        #: Physics steps taken riding.
        self.steps_riding = 0

    @property
    def riding(self) -> bool:
        return self.offset is not None

    def _near(self) -> bool:
        """Is any body but the target, the pad and the floor within the clearance?"""
        c, m = self.client, RIDE_MARGIN_M
        lo, hi = p.getAABB(self.target, -1, physicsClientId=c)
        found = p.getOverlappingObjects([v - m for v in lo], [v + m for v in hi], physicsClientId=c)
        return any(
            body not in self._ignored
            and p.getClosestPoints(self.target, body, RIDE_CLEARANCE_M, -1, link, physicsClientId=c)
            for body, link in found or ()
        )

    def _at_rest_on_pad(self) -> bool:
        """Is the target touching the pad and still relative to it?"""
        c = self.client
        if not p.getContactPoints(self.target, self.pad, physicsClientId=c):
            return False
        lin_t, ang_t = p.getBaseVelocity(self.target, physicsClientId=c)
        lin_p, ang_p = p.getBaseVelocity(self.pad, physicsClientId=c)
        dv = math.dist(lin_t, lin_p)
        dw = math.dist(ang_t, ang_p)
        return dv < RIDE_CALM_MPS and dw < RIDE_CALM_RADPS

    def before_step(self, step: int) -> None:
        """Start or end the ride before physics step ``step`` (1-based)."""
        c = self.client
        if self.offset is not None:
            if self._near():
                self._calm = 0
                self.offset = None
                p.setCollisionFilterPair(self.target, self.pad, -1, -1, 1, physicsClientId=c)
                lin, ang = p.getBaseVelocity(self.pad, physicsClientId=c)
                p.resetBaseVelocity(self.target, lin, ang, physicsClientId=c)
            return
        if step <= RIDE_FIRST_STEP:
            return
        # calm: at rest on the pad with nothing near; the cheaper test first (a target
        # lifted or tumbling is never at rest, whatever is near it)
        calm = self._at_rest_on_pad() and not self._near()
        self._calm = self._calm + 1 if calm else 0
        if self._calm >= RIDE_SETTLE_STEPS:
            pad_pos, pad_quat = p.getBasePositionAndOrientation(self.pad, physicsClientId=c)
            pos, quat = p.getBasePositionAndOrientation(self.target, physicsClientId=c)
            inv_pos, inv_quat = p.invertTransform(pad_pos, pad_quat)
            self.offset = p.multiplyTransforms(inv_pos, inv_quat, pos, quat)
            p.setCollisionFilterPair(self.target, self.pad, -1, -1, 0, physicsClientId=c)

    def after_step(self) -> None:
        """While riding: the target back at its pose on the pad, with the pad's velocity."""
        if self.offset is None:
            return
        c = self.client
        self.steps_riding += 1
        pad_pos, pad_quat = p.getBasePositionAndOrientation(self.pad, physicsClientId=c)
        pos, quat = p.multiplyTransforms(pad_pos, pad_quat, *self.offset)
        p.resetBasePositionAndOrientation(self.target, pos, quat, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self.pad, physicsClientId=c)
        p.resetBaseVelocity(self.target, lin, ang, physicsClientId=c)
