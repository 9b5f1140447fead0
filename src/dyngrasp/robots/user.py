"""Robots the user registers (``dyngrasp robot add``), kept in the user data directory.

A registration is the folder ``<data>/robots/<name>/`` (:func:`dyngrasp.files.data_home`):

* ``robot.urdf``: the URDF dyngrasp simulates, made from the user's: its mesh file names
  made absolute and, when its collision geometry is not all boxes and cylinders, each
  collision mesh replaced by fitted primitives (:mod:`dyngrasp.robots.collision_model`);
* ``robot.json``: the choices (:class:`RobotChoices`: joints, TCP, back-off, home and the
  optional limits), where the URDF came from (its path and SHA-256), the arm's reach, the
  paper robot whose conveyor parameters its tasks use, and what the fitting did.

The folder is written whole into a temporary folder beside it and renamed into place, so a
registration is there entirely or not at all; the user's URDF and meshes are only read.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.files import atomic_write_text, check_registration_name, data_home
from dyngrasp.robots.collision_model import fitted_model
from dyngrasp.robots.from_urdf import robot_from_urdf
from dyngrasp.robots.spec import RobotSpec
from dyngrasp.robots.validate import check_counts, check_home, check_robot

FORMAT_VERSION = 1
#: The back-off (m) of a robot added without ``--backoff-m``: the Mico's and the Panda's.
DEFAULT_BACKOFF_M = 0.05
#: The paper's robots whose conveyor parameters (speeds, distances) a user robot's tasks
#: can take: the one whose reach is nearest its own (:func:`reach_m`).
PAPER_ROBOTS = ("ur5", "mico")
#: Random configurations :func:`reach_m` samples.
REACH_SAMPLES = 4096


@dataclass(frozen=True)
class RobotChoices:
    """What ``robot add`` is told: joint names (base to tip), the TCP link, the back-off
    (m), and optionally the home configuration (rad/m), joint accelerations (rad/s^2),
    the finger force (N) and the pad length along the approach axis (m); None keeps the
    defaults of :func:`dyngrasp.robots.robot_from_urdf`."""

    arm_joints: tuple[str, ...]
    gripper_joints: tuple[str, ...]
    tcp_link: str
    backoff_m: float = DEFAULT_BACKOFF_M
    home: tuple[float, ...] | None = None
    max_acceleration: tuple[float, ...] | None = None
    gripper_force_n: float | None = None
    finger_depth_m: float | None = None


def robots_dir() -> Path:
    """``<data>/robots``: one folder per registered robot."""
    return data_home() / "robots"


def user_robot_names() -> list[str]:
    """The names of the user's robots, sorted."""
    d = robots_dir()
    if not d.is_dir():
        return []
    return sorted(p.name for p in d.iterdir() if (p / "robot.json").is_file())


def robot_record(name: str) -> dict:
    """The ``robot.json`` of the user's robot ``name``."""
    path = robots_dir() / name / "robot.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise DyngraspError(
            f"robot {name!r}'s registration {path} is unreadable ({e}): remove it with "
            f"`dyngrasp robot remove {name}` and add it again"
        ) from None


def _spec(name: str, urdf: Path, choices: RobotChoices) -> RobotSpec:
    kw = {
        k: v
        for k, v in (
            ("finger_depth_m", choices.finger_depth_m),
            ("gripper_force_n", choices.gripper_force_n),
        )
        if v is not None
    }
    return robot_from_urdf(
        urdf,
        arm_joints=choices.arm_joints,
        gripper_joints=choices.gripper_joints,
        tcp_link=choices.tcp_link,
        backoff_m=choices.backoff_m,
        home=None if choices.home is None else np.asarray(choices.home, float),
        max_acceleration=(
            None if choices.max_acceleration is None else np.asarray(choices.max_acceleration)
        ),
        name=name,
        **kw,
    )


def user_robot(name: str) -> RobotSpec:
    """The spec of the user's robot ``name``."""
    record = robot_record(name)
    choices = RobotChoices(**{k: _tuple(v) for k, v in record["choices"].items()})
    return _spec(name, robots_dir() / name / "robot.urdf", choices)


def _tuple(v):
    return tuple(v) if isinstance(v, list) else v


def reach_m(spec: RobotSpec, samples: int = REACH_SAMPLES) -> float:
    """The arm's reach (m): the largest horizontal distance of its TCP from the base's z
    axis over ``samples`` random configurations within its limits (seed 0) with the TCP
    above the floor."""
    from dyngrasp.robots.kinematics import fk

    rng = np.random.default_rng(0)
    q = rng.uniform(spec.lower, spec.upper, size=(samples, spec.dof))
    t = fk(spec, q)[:, :3, 3]
    up = t[:, 2] >= 0.0
    return float(np.hypot(t[up, 0], t[up, 1]).max()) if up.any() else 0.0


def tasks_as(reach: float) -> str:
    """The paper robot (:data:`PAPER_ROBOTS`) whose reach is nearest ``reach`` (m)."""
    from dyngrasp.robots.registry import get_robot

    return min(PAPER_ROBOTS, key=lambda r: abs(reach_m(get_robot(r)) - reach))


def add_robot(
    name: str, urdf: Path, choices: RobotChoices, builtin: list[str], tasks: str | None = None
) -> dict:
    """Check the URDF at ``urdf`` and ``choices`` (:func:`dyngrasp.robots.validate.check_robot`),
    build its simulated URDF and register it as ``name`` (not one of dyngrasp's ``builtin``
    robots nor the user's); ``tasks`` the paper robot whose conveyor parameters its tasks
    use (default: nearest reach). Returns the registration record. Nothing is written
    when a check fails."""
    check_registration_name(name, "robot", builtin, user_robot_names())
    if tasks is not None and tasks not in PAPER_ROBOTS:
        raise DyngraspError(f"--tasks-as {tasks!r}: choose one of {', '.join(PAPER_ROBOTS)}")
    urdf = Path(urdf).expanduser().resolve()
    checked = check_robot(
        urdf, choices.arm_joints, choices.gripper_joints, choices.tcp_link, choices.backoff_m
    )
    check_counts("--home", choices.home, choices.arm_joints, "rad or m")
    check_counts("--max-acceleration", choices.max_acceleration, choices.arm_joints, "rad/s^2")
    source = urdf.read_bytes()
    model = fitted_model(urdf, checked.finger_links)
    folder = robots_dir() / name
    tmp = robots_dir() / f".{name}.{os.getpid()}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        atomic_write_text(tmp / "robot.urdf", model.text)
        spec = _spec(name, tmp / "robot.urdf", choices)
        from dyngrasp.robots.kinematics import fk

        check_home(
            spec.home,
            choices.home is not None,
            spec.lower,
            spec.upper,
            spec.continuous,
            spec.arm_joints,
            float(fk(spec, spec.home)[2, 3]),
        )
        reach = reach_m(spec)
        record = {
            "format": FORMAT_VERSION,
            "name": name,
            "source": {"urdf": str(urdf), "sha256": hashlib.sha256(source).hexdigest()},
            "choices": asdict(choices),
            "base_link": checked.base_link,
            "palm_link": checked.palm_link,
            "reach_m": round(reach, 4),
            "tasks_as": tasks or tasks_as(reach),
            "collision_model": {
                "fitted": bool(model.fitted),
                "primitives": {k: [kind for kind, _ in v] for k, v in model.fitted.items()},
                "volume_over_mesh_hull": {
                    k: round(sum(v for _, v in fits) / model.hull_volume[k], 3)
                    for k, fits in model.fitted.items()
                    if model.hull_volume.get(k)
                },
            },
        }
        atomic_write_text(tmp / "robot.json", json.dumps(record, indent=2) + "\n")
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return record


def remove_robot(name: str) -> list[Path]:
    """Remove the user's robot ``name`` and the artifacts built for it (grasp databases,
    reachability map, motion-aware models in the user's artifacts); returns what went."""
    from dyngrasp.files import ARTIFACT_KINDS, user_artifact_dir

    if name not in user_robot_names():
        raise DyngraspError(
            f"no robot {name!r} of yours to remove: yours are "
            f"{', '.join(user_robot_names()) or '(none)'}"
        )
    gone = []
    for kind in ARTIFACT_KINDS:
        d = user_artifact_dir(kind)
        for p in [d / name, d / f"{name}.npz", d / f"{name}.json"]:
            if p.is_dir():
                shutil.rmtree(p)
                gone.append(p)
            elif p.exists():
                p.unlink()
                gone.append(p)
    folder = robots_dir() / name
    trash = robots_dir() / f".{name}.{os.getpid()}.removed"
    os.replace(folder, trash)
    shutil.rmtree(trash)
    gone.append(folder)
    return gone


__all__ = [
    "DEFAULT_BACKOFF_M",
    "RobotChoices",
    "add_robot",
    "reach_m",
    "remove_robot",
    "robot_record",
    "robots_dir",
    "tasks_as",
    "user_robot",
    "user_robot_names",
]
