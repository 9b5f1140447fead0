"""Random tasks per the paper's protocol (Section V.A), reproducible from a seed.

Task ``k`` for object ``o`` is drawn from its own generator, seeded by
``numpy.random.SeedSequence([seed, H(robot, scenario, object), k])`` where ``H`` is a
SHA-256 of the names: it does not depend on ``n``, on the other objects in the list or on
``speed_scale`` (which only multiplies the speed). The task's own ``seed`` field (for the
trial's physics and planner randomness) is drawn from a second child of the same
sequence.

Draws: ``theta_deg`` uniform in [0, 360) (the ``"original"`` layout: in the range of the
original code's task files, one draw either way); ``distance_m`` uniform in the robot's
range;
``direction`` +1 or -1 with equal odds; ``object_yaw_rad`` uniform in [0, 2 pi);
zmotion: ``z_start_m``, ``z_end_m`` uniform in [0.01, 0.4] ([0.01, 0.30] in the original
layout, as its task files); obstacles: placed by
:func:`dyngrasp.motions.layout.place_obstacles`; slab: (theta, r) redrawn until the slab
clears the robot at home (:func:`dyngrasp.motions.layout.slab_clear_of_home`).
"""

from __future__ import annotations

import hashlib
import math
import numbers

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.motions.layout import place_obstacles, slab_clear_of_home
from dyngrasp.motions.scenarios import get_scenario
from dyngrasp.motions.task import FLOOR_PAD_Z_M, Task, robot_names
from dyngrasp.objects import get_object
from dyngrasp.options import TASK_LAYOUTS


def _name_hash(*names: str) -> int:
    digest = hashlib.sha256("\0".join(names).encode("utf-8")).digest()
    return int.from_bytes(digest[:16], "little")


def _check_int(label: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise DyngraspError(f"{label} must be an integer >= {minimum}, got {value!r}")
    return int(value)


#: Redraws of (theta, r) allowed to find a slab clear of the robot at home.
MAX_LAYOUT_DRAWS = 100


def _slab_probe(robot: str, scenario: str, object: str, theta_deg: float, distance: float) -> Task:
    """A slab task with only the fields the slab's pose depends on set."""
    return Task(
        robot=robot,
        scenario=scenario,
        object=object,
        speed_mps=0.01,
        theta_deg=theta_deg,
        distance_m=distance,
        length_m=1.0,
        direction=1,
        z_start_m=FLOOR_PAD_Z_M,
        z_end_m=FLOOR_PAD_Z_M,
        object_yaw_rad=0.0,
        obstacles=(),
        slab=True,
        seed=0,
    )


def sample_task(
    robot: str,
    scenario: str,
    object: str,
    index: int,
    seed: int,
    speed_scale: float = 1.0,
    layout: str = TASK_LAYOUTS[0],
) -> Task:
    """Task number ``index`` (>= 0) of ``scenario`` for ``robot`` and target ``object``,
    placed as ``layout`` says (:data:`~dyngrasp.motions.scenarios.TASK_LAYOUTS`)."""
    if robot not in robot_names():
        raise DyngraspError(f"unknown robot {robot!r}: choose one of {', '.join(robot_names())}")
    spec = get_scenario(scenario)
    get_object(object)
    index = _check_int("task index", index, 0)
    seed = _check_int("seed", seed, 0)
    speed = spec.speed_mps(robot, speed_scale)
    r_lo, r_hi = spec.distance_range_m(robot, layout)
    th_lo, th_hi = spec.theta_range_deg(robot, layout)

    sequence = np.random.SeedSequence([seed, _name_hash(robot, scenario, object), index])
    draw_seq, seed_seq = sequence.spawn(2)
    rng = np.random.default_rng(draw_seq)
    for _ in range(MAX_LAYOUT_DRAWS):
        theta_deg = float(rng.uniform(th_lo, th_hi)) % 360.0
        distance = float(rng.uniform(r_lo, r_hi))
        if not spec.slab or slab_clear_of_home(
            _slab_probe(robot, scenario, object, theta_deg, distance)
        ):
            break
    else:
        raise DyngraspError(f"no slab layout clear of {robot}'s home in {MAX_LAYOUT_DRAWS} draws")
    direction = 1 if rng.integers(0, 2) == 1 else -1
    yaw = float(rng.uniform(0.0, 2.0 * math.pi))
    z_start = z_end = FLOOR_PAD_Z_M
    if spec.z_motion:
        z_start, z_end = (float(z) for z in rng.uniform(*spec.z_range_m(layout), size=2))
    obstacles = ()
    if spec.obstacles:
        obstacles = place_obstacles(math.radians(theta_deg), distance, spec.length_m, object, rng)
    trial_seed = int(seed_seq.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
    return Task(
        robot=robot,
        scenario=scenario,
        object=object,
        speed_mps=speed,
        theta_deg=theta_deg,
        distance_m=distance,
        length_m=spec.length_m,
        direction=direction,
        z_start_m=z_start,
        z_end_m=z_end,
        object_yaw_rad=yaw,
        obstacles=obstacles,
        slab=spec.slab,
        seed=trial_seed,
    )


def sample_tasks(
    robot: str,
    scenario: str,
    objects: list[str],
    n: int,
    seed: int,
    speed_scale: float = 1.0,
    layout: str = TASK_LAYOUTS[0],
) -> list[Task]:
    """``n`` tasks per object, ordered index-major: task 0 of every object (in the order
    of ``objects``), then task 1, and so on. The result for a smaller ``n`` is a prefix
    of the result for a larger one. ``speed_scale`` (> 0) multiplies every speed;
    ``layout`` places the paths (:func:`sample_task`)."""
    if isinstance(objects, str):
        objects = [objects]
    objects = list(objects)
    if not objects:
        raise DyngraspError("no objects given: name at least one target object")
    for name in objects:
        get_object(name)
    n = _check_int("number of tasks n", n, 0)
    return [
        sample_task(robot, scenario, obj, k, seed, speed_scale, layout)
        for k in range(n)
        for obj in objects
    ]
