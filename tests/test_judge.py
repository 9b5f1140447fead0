from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest

from dyngrasp.sim import judge


@dataclass
class StillWorld:
    """The state :func:`judge.held_still` reads, held still unless changed."""

    arm: int = 1
    target: int = 2
    pad: int = 3
    t: float = 5.0
    gripper_closed: bool = True
    touching: set = field(default_factory=lambda: {1})
    lowest_z: float = 0.20
    pad_top_z_now: float = 0.10
    pad_top_max: float = 0.12
    target_vel: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    tcp_vel: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    arm_qd: tuple = (0.0,) * 6
    finger_v: tuple = (0.0, 0.0)
    fingers: tuple = (True, True)

    def fingers_touching(self, body):
        return self.fingers

    def lowest_point_z(self, body):
        return self.lowest_z

    def pad_top_z(self):
        return self.pad_top_z_now

    def pad_top_max_z(self, t0, t1):
        assert t0 == self.t and t1 >= t0
        return self.pad_top_max

    def bodies_touching(self, body):
        return set(self.touching)

    def body_state(self, body):
        return SimpleNamespace(
            linear_velocity=self.target_vel[0], angular_velocity=self.target_vel[1]
        )

    def tcp_velocity(self):
        return self.tcp_vel

    def arm_state(self):
        return np.zeros(6), np.array(self.arm_qd)

    def gripper_state(self):
        return np.zeros(2), np.array(self.finger_v)


def test_a_target_moving_with_the_still_hand_is_held_still():
    w = StillWorld(target_vel=((0.01, 0, 0), (0, 0, 0.1)), tcp_vel=((0.0105, 0, 0), (0, 0, 0.11)))
    assert judge.held_still(w, 7.0)


@pytest.mark.parametrize(
    "change",
    [
        {"gripper_closed": False},
        {"fingers": (True, False)},  # held by one finger
        {"lowest_z": 0.14},  # not lifted LIFT_MIN_M above the pad
        {"touching": {1, 3}},  # the pad touches it too
        {"touching": set()},  # the fingers let go
        {"pad_top_max": 0.175},  # the pad will rise within LIFT_MIN_M before the hold ends
        {"target_vel": ((judge.HOLD_STILL_MPS, 0, 0), (0, 0, 0))},
        {"target_vel": ((0, 0, 0), (judge.HOLD_STILL_RADPS, 0, 0))},
        {"arm_qd": (0, 0, judge.HOLD_STILL_ARM_RADPS, 0, 0, 0)},
        {"finger_v": (0, -judge.HOLD_STILL_FINGER_MPS)},
    ],
)
def test_a_target_is_not_held_still_when(change):
    assert not judge.held_still(StillWorld(**change), 7.0)
