"""Tasks (one trial's setup) and task files.

A task file (``.jsonl``) holds one JSON object per line with exactly the fields of
:class:`Task`, in the robot base frame (x, y on the floor, z up), SI units. The angle
``theta_deg`` is stored in degrees only, as the paper gives it; :attr:`Task.theta_rad`
is derived. Scenario extras (circular arc, sinusoid amplitude and period, speed profile,
slab geometry) are derived from these fields by the rules in :mod:`dyngrasp.motions` and
never stored.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write_text
from dyngrasp.motions.scenarios import PATH_CHORD, get_scenario, scenario_names
from dyngrasp.objects import object_names

#: Pad-centre height (m) of the pad lying on the floor (pad 0.10 x 0.10 x 0.02 m).
FLOOR_PAD_Z_M = 0.01
#: Allowed pad-centre heights (m): from the pad on the floor to 1 m, above the
#: zmotion scenario's 0.4 m and at the height of the robots' shoulders.
Z_LIMITS_M = (0.01, 1.0)
#: Allowed pad speeds (m/s, inclusive): the paper's speeds are 0.01-0.05 m/s; the range
#: is theirs scaled by the ``speed_scale`` option's range [0.1, 10] (a 1 m path then
#: lasts at most 1000 s of simulated time).
SPEED_LIMITS_MPS = (0.001, 0.5)
#: Allowed distances r (m, inclusive) of a path from the base: from the paper's smallest
#: (Mico, 0.15 m; closer, the pad runs into the robot's base) to 1 m, beyond the reach of
#: every registered robot (Panda 0.855 m, UR5 0.85 m, Mico 0.7 m).
DISTANCE_LIMITS_M = (0.15, 1.0)
#: Allowed path lengths l (m, inclusive): the paper's paths are 1 m long; from a tenth
#: to twice that.
LENGTH_LIMITS_M = (0.1, 2.0)
#: The most static obstacles a task may have (the paper's obstacle scenario has 3).
MAX_OBSTACLES = 10
#: Allowed horizontal distances (m, inclusive) of an obstacle's origin from the base
#: axis: no closer than a path may come (:data:`DISTANCE_LIMITS_M`), no further than
#: 1.5 m (a path's far end at 1 m plus the largest obstacle offset, 0.25 m, and margin).
OBSTACLE_DISTANCE_LIMITS_M = (0.15, 1.5)
#: Allowed heights (m, inclusive) of an obstacle's origin: on or above the floor, at most
#: 1 m (:data:`Z_LIMITS_M`).
OBSTACLE_Z_LIMITS_M = (0.0, 1.0)
#: The task fields in file order.
TASK_FIELDS = (
    "robot",
    "scenario",
    "object",
    "speed_mps",
    "theta_deg",
    "distance_m",
    "length_m",
    "direction",
    "z_start_m",
    "z_end_m",
    "object_yaw_rad",
    "obstacles",
    "slab",
    "seed",
)
_OBSTACLE_FIELDS = ("object", "pose")
#: Seeds (a task line's ``seed``, and the sampling seed of ``dyngrasp tasks`` and
#: ``run``) are integers in [0, SEED_LIMIT): what a signed 64-bit integer holds.
SEED_LIMIT = 2**63


def robot_names() -> tuple[str, ...]:
    """Robot names a task may use: the robot registry's."""
    from dyngrasp.robots import robot_names as registered

    return tuple(registered())


def _real(label: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise DyngraspError(f"{label} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise DyngraspError(f"{label} must be a finite number, got {value!r}")
    return value


def _integer(label: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise DyngraspError(f"{label} must be an integer, got {value!r}")
    return int(value)


def _name(label: str, value: Any, known: list[str] | tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in known:
        raise DyngraspError(
            f"{label} has unknown value {value!r}: choose one of {', '.join(known)}"
        )
    return value


def _field(name: str) -> str:
    return f"task field {name!r}"


def _check_keys(where: str, d: Any, fields: tuple[str, ...]) -> None:
    if not isinstance(d, dict):
        raise DyngraspError(
            f"{where} must be a JSON object with fields {', '.join(fields)}, got {type(d).__name__}"
        )
    missing = [f for f in fields if f not in d]
    if missing:
        raise DyngraspError(
            f"{where} is missing field(s) {', '.join(missing)}: add them "
            f"(the fields are {', '.join(fields)})"
        )
    extra = [str(k) for k in d if k not in fields]
    if extra:
        raise DyngraspError(
            f"{where} has unknown field(s) {', '.join(extra)}: remove them "
            f"(the fields are {', '.join(fields)})"
        )


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle: registry ``object`` name and its ``pose``
    ``(x, y, z, qx, qy, qz, qw)`` (m, unit quaternion xyzw) in the base frame, the
    position being the object frame's origin (for obstacles standing on the floor,
    ``z`` is half the object's height). The origin's horizontal distance from the base
    axis is in :data:`OBSTACLE_DISTANCE_LIMITS_M`, its height in
    :data:`OBSTACLE_Z_LIMITS_M`."""

    object: str
    pose: tuple[float, float, float, float, float, float, float]

    def __post_init__(self) -> None:
        _name("obstacle field 'object'", self.object, object_names())
        pose = self.pose
        if isinstance(pose, str | bytes) or not hasattr(pose, "__len__") or len(pose) != 7:
            raise DyngraspError(
                f"obstacle field 'pose' must be 7 numbers [x, y, z, qx, qy, qz, qw], got {pose!r}"
            )
        pose = tuple(_real("obstacle field 'pose'", v) for v in pose)
        norm = math.sqrt(sum(q * q for q in pose[3:]))
        if abs(norm - 1.0) > 1e-6:
            raise DyngraspError(
                "obstacle field 'pose' must end in a unit quaternion (qx, qy, qz, qw), "
                f"got norm {norm:.6g}"
            )
        lo, hi = OBSTACLE_DISTANCE_LIMITS_M
        d = math.hypot(pose[0], pose[1])
        if not lo <= d <= hi:
            raise DyngraspError(
                f"obstacle field 'pose' puts the obstacle {d:.3g} m from the base axis: it "
                f"must be in [{lo}, {hi}] m"
            )
        lo, hi = OBSTACLE_Z_LIMITS_M
        if not lo <= pose[2] <= hi:
            raise DyngraspError(
                f"obstacle field 'pose' has height z {pose[2]:.3g} m: it must be in [{lo}, {hi}] m"
            )
        object.__setattr__(self, "pose", pose)

    @property
    def position(self) -> tuple[float, float, float]:
        """Position (m) in the base frame."""
        return self.pose[:3]

    @property
    def quat(self) -> tuple[float, float, float, float]:
        """Orientation, quaternion xyzw, in the base frame."""
        return self.pose[3:]

    def to_dict(self) -> dict[str, Any]:
        return {"object": self.object, "pose": list(self.pose)}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Obstacle:
        _check_keys("an obstacle", d, _OBSTACLE_FIELDS)
        return Obstacle(d["object"], d["pose"])


def _obstacles(value: Any) -> tuple[Obstacle, ...]:
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__iter__"):
        raise DyngraspError(
            f"task field 'obstacles' must be a list of {{object, pose}}, got {value!r}"
        )
    value = list(value)
    if len(value) > MAX_OBSTACLES:
        raise DyngraspError(
            f"task field 'obstacles' has {len(value)} obstacles: at most {MAX_OBSTACLES}"
        )
    out = []
    for i, o in enumerate(value):
        try:
            out.append(o if isinstance(o, Obstacle) else Obstacle.from_dict(o))
        except DyngraspError as e:
            raise DyngraspError(f"task field 'obstacles[{i}]': {e}") from None
    return tuple(out)


@dataclass(frozen=True)
class Task:
    """One trial's setup; every field is validated on construction.

    ``robot``, ``scenario``, ``object`` (target) are names. ``speed_mps`` (m/s, in
    :data:`SPEED_LIMITS_MPS`) is the pad speed (for varyspeed the final speed).
    ``theta_deg`` in [0, 360) is the counter-clockwise angle from the base x axis of the
    ray to the path's midpoint (linear family) or to its start (circular); ``distance_m``
    (m, in :data:`DISTANCE_LIMITS_M`) is the distance r of the path from the base;
    ``length_m`` (m, in :data:`LENGTH_LIMITS_M`) is l; ``direction`` is +1
    (counter-clockwise about the base) or -1. ``z_start_m`` / ``z_end_m`` (m, in
    :data:`Z_LIMITS_M`) are the pad-centre heights at the path's start and end: 0.01
    (pad on the floor) except in zmotion.
    ``object_yaw_rad`` is the target's yaw on the pad in the base frame. ``obstacles``
    are static obstacles (at least one for scenario obstacles, at most
    :data:`MAX_OBSTACLES`, placed as :class:`Obstacle` says), ``slab`` is true exactly
    for scenario slab, ``seed`` (integer in [0, 2**63)) seeds the trial's randomness.
    """

    robot: str
    scenario: str
    object: str
    speed_mps: float
    theta_deg: float
    distance_m: float
    length_m: float
    direction: int
    z_start_m: float
    z_end_m: float
    object_yaw_rad: float
    obstacles: tuple[Obstacle, ...]
    slab: bool
    seed: int

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        _name(_field("robot"), self.robot, robot_names())
        _name(_field("scenario"), self.scenario, scenario_names())
        _name(_field("object"), self.object, object_names())
        for field in (
            "speed_mps",
            "theta_deg",
            "distance_m",
            "length_m",
            "z_start_m",
            "z_end_m",
            "object_yaw_rad",
        ):
            set_(self, field, _real(_field(field), getattr(self, field)))
        for field, (lo, hi), unit in (
            ("speed_mps", SPEED_LIMITS_MPS, "m/s"),
            ("distance_m", DISTANCE_LIMITS_M, "m"),
            ("length_m", LENGTH_LIMITS_M, "m"),
        ):
            if not lo <= getattr(self, field) <= hi:
                raise DyngraspError(
                    f"task field {field!r} must be in [{lo}, {hi}] {unit}, "
                    f"got {getattr(self, field)!r}"
                )
        if not 0.0 <= self.theta_deg < 360.0:
            raise DyngraspError(
                f"task field 'theta_deg' must be in [0, 360) degrees, got {self.theta_deg!r}"
            )
        direction = _integer(_field("direction"), self.direction)
        if direction not in (1, -1):
            raise DyngraspError(
                f"task field 'direction' must be +1 (counter-clockwise) or -1 (clockwise), "
                f"got {direction!r}"
            )
        set_(self, "direction", direction)
        lo, hi = Z_LIMITS_M
        for field in ("z_start_m", "z_end_m"):
            z = getattr(self, field)
            if not lo <= z <= hi:
                raise DyngraspError(
                    f"task field {field!r} must be in [{lo}, {hi}] m (pad-centre height), got {z!r}"
                )
        scenario = get_scenario(self.scenario)
        if not scenario.z_motion:
            for field in ("z_start_m", "z_end_m"):
                if abs(getattr(self, field) - FLOOR_PAD_Z_M) > 1e-9:
                    raise DyngraspError(
                        f"task field {field!r} must be {FLOOR_PAD_Z_M} (pad on the floor) for "
                        f"scenario {self.scenario!r}: only zmotion moves the pad in z"
                    )
        obstacles = _obstacles(self.obstacles)
        if scenario.obstacles and not obstacles:
            raise DyngraspError(
                f"task field 'obstacles' is empty but scenario {self.scenario!r} needs "
                "obstacles: sample the task with `dyngrasp tasks` or list them"
            )
        set_(self, "obstacles", obstacles)
        if not isinstance(self.slab, bool):
            raise DyngraspError(f"task field 'slab' must be true or false, got {self.slab!r}")
        if self.slab != scenario.slab:
            raise DyngraspError(
                f"task field 'slab' must be {str(scenario.slab).lower()} for scenario "
                f"{self.scenario!r} (only scenario slab has the top slab)"
            )
        if scenario.slab and scenario.path != PATH_CHORD:
            raise DyngraspError(f"scenario {self.scenario!r} cannot have a slab")
        seed = _integer(_field("seed"), self.seed)
        if not 0 <= seed < SEED_LIMIT:
            raise DyngraspError(f"task field 'seed' must be in [0, 2**63), got {seed!r}")
        set_(self, "seed", seed)

    @property
    def theta_rad(self) -> float:
        """``theta_deg`` in radians."""
        return math.radians(self.theta_deg)

    def to_dict(self) -> dict[str, Any]:
        """The task as a JSON-ready dict with the fields in file order."""
        d: dict[str, Any] = {f: getattr(self, f) for f in TASK_FIELDS}
        d["obstacles"] = [o.to_dict() for o in self.obstacles]
        return d

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Task:
        """A task from a dict with exactly :data:`TASK_FIELDS`; DyngraspError otherwise."""
        _check_keys("a task", d, TASK_FIELDS)
        if not isinstance(d["obstacles"], list | tuple):
            raise DyngraspError(
                f"task field 'obstacles' must be a list of {{object, pose}}, got {d['obstacles']!r}"
            )
        return Task(**{f: d[f] for f in TASK_FIELDS})

    def to_json(self) -> str:
        """One task-file line (without the newline)."""
        return json.dumps(self.to_dict(), allow_nan=False)


def read_tasks(path: str | os.PathLike[str]) -> list[Task]:
    """The tasks of a ``.jsonl`` task file (blank lines are skipped).

    Every error is a DyngraspError naming the file and the 1-based line number.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DyngraspError(
            f"task file {path} does not exist: write one with `dyngrasp tasks --out {path}`"
        ) from None
    except UnicodeDecodeError:
        raise DyngraspError(f"task file {path} is not UTF-8 text: give a .jsonl file") from None
    except OSError as e:
        raise DyngraspError(f"cannot read task file {path}: {e.strerror or e}") from None
    tasks = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as e:
            raise DyngraspError(
                f"{path}:{lineno}: not valid JSON ({e.msg}, column {e.colno}): each line "
                "must be one JSON object"
            ) from None
        except RecursionError:
            raise DyngraspError(
                f"{path}:{lineno}: JSON nested too deeply: each line must be one flat task object"
            ) from None
        try:
            tasks.append(Task.from_dict(d))
        except DyngraspError as e:
            raise DyngraspError(f"{path}:{lineno}: {e}") from None
    return tasks


def write_tasks(path: str | os.PathLike[str], tasks: list[Task]) -> None:
    """Write ``tasks`` to ``path`` as a ``.jsonl`` task file, atomically: a failure
    raises DyngraspError and leaves any existing file unchanged."""
    path = Path(path)
    lines = []
    for i, task in enumerate(tasks):
        if not isinstance(task, Task):
            raise DyngraspError(f"task {i} is a {type(task).__name__}, not a Task")
        lines.append(task.to_json() + "\n")
    try:
        atomic_write_text(path, "".join(lines))
    except OSError as e:
        raise DyngraspError(
            f"cannot write task file {path}: {e.strerror or e} (choose a writable path)"
        ) from None
