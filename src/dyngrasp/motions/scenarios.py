"""The paper's seven conveyor scenarios (Section V.A) and their per-robot parameters.

Every scenario moves the conveyor pad along a path of length ``length_m`` = 1 m whose
placement is drawn from the paper's four parameters: the angle ``theta`` (rad,
counter-clockwise from the base x axis, uniform in [0, 2 pi)), the distance ``r`` (m,
uniform in the robot's range), the direction ``d`` (+1 counter-clockwise about the base,
-1 clockwise) and the length ``l``. The path shapes themselves are defined in
:mod:`dyngrasp.motions.paths`.

Speeds (m/s), from the paper, Mico / UR5: linear 0.03 / 0.05, obstacles 0.03 / 0.05,
slab 0.02 / 0.03, zmotion 0.03 / 0.05, varyspeed 0.01 -> 0.03 / 0.03 -> 0.05
(accelerating, as the paper says; the original code decelerated), circular 0.02 / 0.03,
sinusoid 0.01 / 0.01.

Distance ``r`` (m): Mico [0.15, 0.4], UR5 [0.3, 0.7], the same range for the linear,
circular and sinusoidal families. Other robots use one of these two robots' parameters
(:func:`dyngrasp.robots.registry.tasks_robot`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from dyngrasp.errors import DyngraspError
from dyngrasp.options import TASK_LAYOUTS

#: Path families (see :class:`dyngrasp.motions.paths.ConveyorMotion`).
PATH_CHORD = "chord"
PATH_CIRCLE = "circle"
PATH_SINE = "sine"

#: Path length l (m) of every scenario (paper).
LENGTH_M = 1.0
#: Range (m) of the pad-centre start and end heights in the zmotion scenario (paper).
Z_MOTION_RANGE_M = (0.01, 0.4)
#: The same range in the original code's task files (both robots: 0.010-0.300 m).
ORIGINAL_Z_MOTION_RANGE_M = (0.01, 0.30)
#: Speed gained (m/s) over the varyspeed path: 1 -> 3 cm/s Mico, 3 -> 5 cm/s UR5 (paper).
VARYSPEED_GAIN_MPS = 0.02

#: The robot distance ranges r (m) of the paper.
DISTANCE_RANGE_M: dict[str, tuple[float, float]] = {
    "mico": (0.15, 0.4),
    "ur5": (0.3, 0.7),
}

#: The theta ranges (degrees, our base frame) of the original code's task files, per
#: robot and scenario (REFERENCE.md). The UR5's files measure theta in the UR DH base
#: frame turned by pi about z, so their [-90, 90] is our [90, 270], the side where the hand
#: starts at home; their z motion file spans +-60 degrees; the circular file all around.
#: The Mico's files span +-60 degrees (the hand at home is at -43 degrees) but for its
#: circular file.
ORIGINAL_THETA_DEG: dict[str, dict[str, tuple[float, float]]] = {
    "ur5": {"zmotion": (120.0, 240.0), "circular": (0.0, 360.0), "*": (90.0, 270.0)},
    "mico": {"circular": (0.0, 360.0), "*": (-60.0, 60.0)},
}
#: Distance ranges (m) of the original's task files where they leave the paper's: the
#: Mico's circular file has radii 0.30-0.50 m (the paper's text: 0.15-0.4 m).
ORIGINAL_DISTANCE_M: dict[str, dict[str, tuple[float, float]]] = {
    "mico": {"circular": (0.30, 0.50)},
}


def varyspeed_start_speed(end_speed_mps: float) -> float:
    """The start speed v0 (m/s) of the varyspeed scenario for end speed v1 = ``speed_mps``.

    ``v0 = max(v1 - 0.02, v1 / 3)``: for the paper's speeds this is exactly
    ``v1 - 0.02`` (1 -> 3 cm/s Mico, 3 -> 5 cm/s UR5); the ``v1 / 3`` floor keeps the pad
    moving forward when a speed scale brings v1 to 3 cm/s or below.
    """
    v1 = float(end_speed_mps)
    return max(v1 - VARYSPEED_GAIN_MPS, v1 / 3.0)


def parameter_robot(robot: str) -> str:
    """The robot whose scenario parameters ``robot`` uses (itself, or the one it takes
    them from: :func:`dyngrasp.robots.registry.tasks_robot`)."""
    if robot in DISTANCE_RANGE_M:
        return robot
    from dyngrasp.robots.registry import tasks_robot

    name = tasks_robot(robot)
    if name not in DISTANCE_RANGE_M:
        known = ", ".join(sorted(DISTANCE_RANGE_M))
        raise DyngraspError(f"no scenario parameters for robot {robot!r}: choose one of {known}")
    return name


@dataclass(frozen=True)
class Scenario:
    """One scenario of the paper.

    ``path`` is the path family (``"chord"``, ``"circle"`` or ``"sine"``),
    ``speeds_mps`` the (robot, speed m/s) pairs (for varyspeed: the final speed),
    ``varying_speed`` / ``z_motion`` / ``obstacles`` / ``slab`` switch the scenario's
    extras on.
    """

    name: str
    path: str
    description: str
    speeds_mps: tuple[tuple[str, float], ...]
    varying_speed: bool = False
    z_motion: bool = False
    obstacles: bool = False
    slab: bool = False

    def speed_mps(self, robot: str, speed_scale: float = 1.0) -> float:
        """The task speed (m/s) for ``robot``, multiplied by ``speed_scale``."""
        if (
            isinstance(speed_scale, bool)
            or not isinstance(speed_scale, numbers.Real)
            or not math.isfinite(speed_scale)
        ):
            raise DyngraspError(f"speed scale must be a finite number, got {speed_scale!r}")
        if speed_scale <= 0:
            raise DyngraspError(f"speed scale must be > 0, got {speed_scale!r}")
        return dict(self.speeds_mps)[parameter_robot(robot)] * float(speed_scale)

    def distance_range_m(self, robot: str, layout: str = TASK_LAYOUTS[0]) -> tuple[float, float]:
        """The range (m) of the distance r from the base for ``robot`` in ``layout``."""
        name = parameter_robot(robot)
        if _layout(layout) == "original":
            found = ORIGINAL_DISTANCE_M.get(name, {}).get(self.name)
            if found is not None:
                return found
        return DISTANCE_RANGE_M[name]

    def theta_range_deg(self, robot: str, layout: str = TASK_LAYOUTS[0]) -> tuple[float, float]:
        """The range (degrees, counter-clockwise from the base x axis) theta is drawn
        from uniformly for ``robot`` in ``layout``."""
        if _layout(layout) == "all-around":
            return (0.0, 360.0)
        by_scenario = ORIGINAL_THETA_DEG[parameter_robot(robot)]
        return by_scenario.get(self.name, by_scenario["*"])

    def z_range_m(self, layout: str = TASK_LAYOUTS[0]) -> tuple[float, float]:
        """The range (m) the pad's start and end heights are drawn from (z motion) in
        ``layout``: the paper's text, or the original's task files."""
        if _layout(layout) == "original":
            return ORIGINAL_Z_MOTION_RANGE_M
        return Z_MOTION_RANGE_M

    @property
    def length_m(self) -> float:
        """Path length l (m)."""
        return LENGTH_M


def _layout(layout: str) -> str:
    """``layout`` checked: "all-around" (theta in [0, 360) degrees, r in
    :data:`DISTANCE_RANGE_M`, the paper's text) or "original" (:data:`ORIGINAL_THETA_DEG`,
    :data:`ORIGINAL_DISTANCE_M`, :data:`ORIGINAL_Z_MOTION_RANGE_M`)."""
    if layout not in TASK_LAYOUTS:
        raise DyngraspError(
            f"unknown task layout {layout!r}: choose one of {', '.join(TASK_LAYOUTS)}"
        )
    return layout


def _speeds(mico: float, ur5: float) -> tuple[tuple[str, float], ...]:
    return (("mico", mico), ("ur5", ur5))


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in [
        Scenario("linear", PATH_CHORD, "linear motion at constant speed", _speeds(0.03, 0.05)),
        Scenario(
            "obstacles",
            PATH_CHORD,
            "linear motion among 3 static obstacles",
            _speeds(0.03, 0.05),
            obstacles=True,
        ),
        Scenario(
            "slab",
            PATH_CHORD,
            "linear motion under a top slab",
            _speeds(0.02, 0.03),
            slab=True,
        ),
        Scenario(
            "zmotion",
            PATH_CHORD,
            "linear motion with the pad height changing linearly",
            _speeds(0.03, 0.05),
            z_motion=True,
        ),
        Scenario(
            "varyspeed",
            PATH_CHORD,
            "linear motion at constant acceleration",
            _speeds(0.03, 0.05),
            varying_speed=True,
        ),
        Scenario("circular", PATH_CIRCLE, "circular arc about the base", _speeds(0.02, 0.03)),
        Scenario("sinusoid", PATH_SINE, "linear motion plus a lateral sine", _speeds(0.01, 0.01)),
    ]
}


def scenario_names() -> list[str]:
    """The seven scenario names in the paper's order."""
    return list(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; a clear error lists the known names otherwise."""
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise DyngraspError(
            f"unknown scenario {name!r}: choose one of {', '.join(SCENARIOS)}"
        ) from None
