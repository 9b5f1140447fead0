"""Checking a URDF and the choices of ``dyngrasp robot add`` against dyngrasp's conventions.

:func:`check_robot` reads the URDF and raises :class:`~dyngrasp.errors.DyngraspError` at
the first thing dyngrasp cannot use, in one line that names it and says how to fix it:

* the file: readable, XML, a ``<robot>`` whose joints name their parent and child links;
* the arm (``arm_joints``): joints that exist and move (revolute, continuous or
  prismatic), with position limits (lower < upper) and a velocity limit, exactly the
  moving joints of the chain from the URDF's root link to the TCP link, in chain order;
* the hand (``gripper_joints``): two prismatic finger joints with limits, hanging from one
  link (the palm) past the last arm joint, the TCP link part of the palm's subtree, not a
  finger's; each finger link has collision geometry (grasps need it);
* the TCP frame (:mod:`dyngrasp.robots.spec`): its **y** axis the closing axis (the finger
  joints move along +-y of it, one each way), its **+z** axis pointing from the palm
  towards the object, its origin on the fingers' centre line. When an axis is wrong the
  error gives the ``rpy`` that turns the TCP frame into one that follows the convention;
* the numbers: ``home`` one value per arm joint within its limits, with the TCP above the
  floor; ``backoff_m`` in (0, :data:`MAX_BACKOFF_M`].

Everything here only reads; the URDF is never changed.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import invert_transform, make_transform, matrix_to_rpy, rpy_to_matrix
from dyngrasp.robots.kinematics import MOVING

#: The largest back-off (m) a robot may have: the pre-grasp stands this far from the grasp.
MAX_BACKOFF_M = 0.3
#: How far (deg) a finger joint's axis may stand from the TCP's y axis.
AXIS_TOLERANCE_DEG = 5.0
#: How far (m) the TCP may stand off the fingers' centre line (the finger joints' mean).
CENTRE_TOLERANCE_M = 0.01


@dataclass(frozen=True)
class Joint:
    """One URDF ``<joint>``: its origin (4x4, m) in the parent link, unit axis in its own
    frame, and limits (None when absent)."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float | None
    upper: float | None
    velocity: float | None


def _float(el: ET.Element, key: str, where: str) -> float | None:
    text = el.get(key)
    if text is None:
        return None
    try:
        v = float(text)
    except ValueError:
        raise DyngraspError(f"{where}: {key}={text[:40]!r} is not a number: fix it") from None
    if not np.isfinite(v):
        raise DyngraspError(f"{where}: {key}={text[:40]!r} is not finite: give a number")
    return v


def _vector(el: ET.Element | None, key: str, default: str, where: str) -> np.ndarray:
    text = (el.get(key) if el is not None else None) or default
    try:
        v = np.array(text.split(), float)
    except ValueError:
        raise DyngraspError(f"{where}: {key}={text[:40]!r} is not 3 numbers: fix it") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise DyngraspError(f"{where}: {key}={text[:40]!r} is not 3 finite numbers: fix it")
    return v


def read_urdf(path: Path) -> tuple[ET.Element, dict[str, Joint], set[str]]:
    """The root element, the joints by name and the link names of the URDF at ``path``."""
    path = Path(path)
    if not path.is_file():
        raise DyngraspError(f"--urdf {path}: no such file (give the robot's URDF)")
    if not os.access(path, os.R_OK):
        raise DyngraspError(f"--urdf {path}: the file is not readable")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        line, col = e.position
        raise DyngraspError(
            f"--urdf {path}: not valid XML (line {line}, column {col}): fix the file"
        ) from None
    except UnicodeError:
        raise DyngraspError(f"--urdf {path}: not UTF-8 text: give a URDF file") from None
    if root.tag != "robot":
        raise DyngraspError(f"--urdf {path}: the root element is <{root.tag}>, not <robot>")
    links = {lk.get("name") for lk in root.findall("link")}
    joints: dict[str, Joint] = {}
    for el in root.findall("joint"):
        name = el.get("name")
        where = f"{path}: joint {name!r}"
        parent, child = el.find("parent"), el.find("child")
        if not name or parent is None or child is None:
            raise DyngraspError(f"{where} lacks a name, <parent> or <child>: complete it")
        for end in (parent.get("link"), child.get("link")):
            if end not in links:
                raise DyngraspError(f"{where} names link {end!r}, which the URDF lacks")
        origin = el.find("origin")
        xyz = _vector(origin, "xyz", "0 0 0", where)
        rpy = _vector(origin, "rpy", "0 0 0", where)
        axis = _vector(el.find("axis"), "xyz", "1 0 0", where)
        limit = el.find("limit")
        lower, upper, velocity = (
            (None, None, None)
            if limit is None
            else (_float(limit, k, where) for k in ("lower", "upper", "velocity"))
        )
        norm = np.linalg.norm(axis)
        joints[name] = Joint(
            name,
            el.get("type", ""),
            parent.get("link"),
            child.get("link"),
            make_transform(rpy_to_matrix(rpy), xyz),
            axis / norm if norm > 0 else axis,
            lower,
            upper,
            velocity,
        )
    return root, joints, links


def _root_link(path: Path, joints: dict[str, Joint], links: set[str]) -> str:
    roots = sorted(links - {j.child for j in joints.values()})
    if len(roots) != 1:
        raise DyngraspError(
            f"--urdf {path}: {len(roots)} root links ({', '.join(roots[:5])}): a URDF for "
            "dyngrasp is one tree with one root (the robot's base)"
        )
    return roots[0]


def _path_to(link: str, joints: dict[str, Joint]) -> list[Joint]:
    """The joints from the root to ``link``, root first."""
    by_child = {j.child: j for j in joints.values()}
    out = []
    while link in by_child:
        j = by_child[link]
        out.append(j)
        link = j.parent
    return out[::-1]


def _chain_transform(joints: list[Joint]) -> np.ndarray:
    """The product of the joints' origins (their zero positions)."""
    t = np.eye(4)
    for j in joints:
        t = t @ j.origin
    return t


def _moving(joints: dict[str, Joint]) -> str:
    names = [n for n, j in joints.items() if j.kind in MOVING]
    return ", ".join(names[:12]) + (" ..." if len(names) > 12 else "")


def _rpy_text(rot: np.ndarray) -> str:
    return " ".join(f"{v:.4f}" for v in matrix_to_rpy(rot) + 0.0)


@dataclass(frozen=True)
class CheckedRobot:
    """What :func:`check_robot` found: the URDF's root link, the palm, the finger links."""

    base_link: str
    palm_link: str
    finger_links: tuple[str, str]


def check_robot(
    path: Path,
    arm_joints: tuple[str, ...],
    gripper_joints: tuple[str, ...],
    tcp_link: str,
    backoff_m: float,
) -> CheckedRobot:
    """DyngraspError at the first part of the URDF at ``path`` and of the choices that
    does not follow dyngrasp's conventions (the module docstring); what was found."""
    path = Path(path)
    root, joints, links = read_urdf(path)
    base = _root_link(path, joints, links)
    if not 0.0 < backoff_m <= MAX_BACKOFF_M:
        raise DyngraspError(
            f"--backoff-m {backoff_m:g}: the pre-grasp distance must be in (0, {MAX_BACKOFF_M}] m"
        )
    if not arm_joints:
        raise DyngraspError("--arm-joints is empty: name the arm's joints, base to tip")
    if len(set(arm_joints)) != len(arm_joints):
        raise DyngraspError("--arm-joints names a joint twice: name each arm joint once")
    for name in (*arm_joints, *gripper_joints):
        if name not in joints:
            raise DyngraspError(
                f"--urdf {path} has no joint {name!r}: its moving joints are {_moving(joints)}"
            )
    for name in arm_joints:
        j = joints[name]
        if j.kind not in MOVING:
            raise DyngraspError(
                f"arm joint {name!r} is {j.kind or 'untyped'}: --arm-joints takes moving "
                "(revolute, continuous or prismatic) joints"
            )
        if j.kind != "continuous" and (j.lower is None or j.upper is None):
            raise DyngraspError(
                f"arm joint {name!r} has no position limits: add lower= and upper= to its "
                "<limit> (rad or m)"
            )
        if j.kind != "continuous" and not j.lower < j.upper:
            raise DyngraspError(
                f"arm joint {name!r} has lower {j.lower:g} >= upper {j.upper:g}: fix its <limit>"
            )
        if not j.velocity or j.velocity <= 0:
            raise DyngraspError(
                f"arm joint {name!r} has no velocity limit: add velocity= (rad/s or m/s, > 0) "
                "to its <limit>"
            )
    if tcp_link not in links:
        shown = ", ".join(sorted(links)[:12])
        raise DyngraspError(
            f"--tcp-link {tcp_link!r} is not a link of {path}: its links are {shown}"
        )
    chain = _path_to(tcp_link, joints)
    on_chain = [j.name for j in chain if j.kind in MOVING]
    for name in arm_joints:
        if name not in on_chain:
            raise DyngraspError(
                f"arm joint {name!r} is not on the chain from {base!r} to the TCP "
                f"{tcp_link!r}: the chain's moving joints are {', '.join(on_chain)}"
            )
    for name in on_chain:
        if name not in arm_joints:
            raise DyngraspError(
                f"joint {name!r} moves the TCP {tcp_link!r} but is not in --arm-joints: "
                f"give {','.join(on_chain)}"
            )
    if list(arm_joints) != on_chain:
        raise DyngraspError(
            f"--arm-joints out of chain order: from {base!r} to the TCP they are "
            f"{','.join(on_chain)}"
        )
    # ------------------------------------------------------------------ the hand
    if len(gripper_joints) != 2 or len(set(gripper_joints)) != 2:
        raise DyngraspError(
            f"--gripper-joints names {len(set(gripper_joints))} joint(s): dyngrasp's hands "
            "have two fingers, give their two prismatic joints"
        )
    fingers = [joints[n] for n in gripper_joints]
    for j in fingers:
        if j.kind != "prismatic":
            raise DyngraspError(
                f"finger joint {j.name!r} is {j.kind or 'untyped'}: dyngrasp's hands are "
                "parallel grippers, give two prismatic finger joints"
            )
        if j.lower is None or j.upper is None or not j.lower < j.upper:
            raise DyngraspError(
                f"finger joint {j.name!r} needs lower < upper in its <limit> (m): the fingers "
                "close at lower and open at upper"
            )
    palms = {j.parent for j in fingers}
    if len(palms) != 1:
        raise DyngraspError(
            f"the finger joints hang from {' and '.join(sorted(palms))}: both must hang from "
            "one link (the palm)"
        )
    palm = palms.pop()
    chain_links = [base, *(j.child for j in chain)]
    last_arm = max(chain_links.index(joints[n].child) for n in arm_joints)
    if palm not in chain_links or chain_links.index(palm) < last_arm:
        raise DyngraspError(
            f"the TCP {tcp_link!r} is not fixed to the palm {palm!r} (the finger joints' "
            "parent) past the last arm joint: give a TCP link on the palm, between the pads"
        )
    finger_links = tuple(j.child for j in fingers)
    if tcp_link in finger_links or any(
        j.child in finger_links for j in chain[chain_links.index(palm) :]
    ):
        raise DyngraspError(
            f"the TCP {tcp_link!r} rides on a finger: fix it to the palm {palm!r} instead"
        )
    by_name = {lk.get("name"): lk for lk in root.findall("link")}
    for link in finger_links:
        if by_name[link].find("collision") is None:
            raise DyngraspError(
                f"finger link {link!r} has no <collision>: grasps need the fingers' shapes, "
                "add its collision geometry"
            )
    # ------------------------------------------------------------------ the TCP frame
    # The palm -> TCP transform (fixed joints only past the palm).
    palm_to_tcp = _chain_transform(chain[chain_links.index(palm) :])
    tcp_from_palm = invert_transform(palm_to_tcp)
    axes = np.array([tcp_from_palm[:3, :3] @ (j.origin[:3, :3] @ j.axis) for j in fingers])
    cos_tol = np.cos(np.radians(AXIS_TOLERANCE_DEG))
    approach = -tcp_from_palm[:3, 3]  # TCP origin minus palm origin, TCP frame
    if not np.all(np.abs(axes[:, 1]) >= cos_tol):
        closing = axes[0] / np.linalg.norm(axes[0])
        raise DyngraspError(
            f"the finger joints move along ({_v(closing)}) of the TCP {tcp_link!r}, not its y "
            f'axis (the closing axis): turn the TCP frame by rpy="{_fix(closing, approach)}" '
            "in its joint's <origin>"
        )
    if axes[0, 1] * axes[1, 1] > 0:
        raise DyngraspError(
            f"finger joints {gripper_joints[0]!r} and {gripper_joints[1]!r} both open along "
            f"{'+' if axes[0, 1] > 0 else '-'}y of the TCP: one finger must open along +y, "
            "the other along -y"
        )
    if np.linalg.norm(approach) < 1e-3 or approach[2] < 0.5 * np.linalg.norm(approach):
        raise DyngraspError(
            f"the z axis of the TCP {tcp_link!r} does not point from the palm {palm!r} towards "
            f"the fingertips (the palm is at ({_v(-approach)}) m in it): turn the TCP frame by "
            f'rpy="{_fix(axes[0], approach)}" in its joint\'s <origin>'
        )
    mounts = np.array([(tcp_from_palm @ j.origin)[:3, 3] for j in fingers]).mean(axis=0)
    off = float(np.hypot(mounts[0], mounts[1]))
    if off > CENTRE_TOLERANCE_M:
        raise DyngraspError(
            f"the TCP {tcp_link!r} is {100 * off:.1f} cm off the fingers' centre line "
            f"(x, y = {mounts[0]:.3f}, {mounts[1]:.3f} m): put its origin between the fingers"
        )
    return CheckedRobot(base, palm, (finger_links[0], finger_links[1]))


def _v(v: np.ndarray) -> str:
    """A vector as text, two decimals (no "-0.00")."""
    return ", ".join(f"{x:.2f}" for x in np.round(np.asarray(v, float), 2) + 0.0)


def _fix(closing: np.ndarray, approach: np.ndarray) -> str:
    """The rpy (rad) of a frame, in the current TCP frame, whose y is ``closing`` and whose
    z is ``approach`` made orthogonal to it (or any z orthogonal to y when that fails)."""
    y = closing / np.linalg.norm(closing)
    z = approach - (approach @ y) * y
    if np.linalg.norm(z) < 1e-6:
        z = np.cross(y, [1.0, 0.0, 0.0])
        if np.linalg.norm(z) < 1e-6:
            z = np.cross(y, [0.0, 1.0, 0.0])
    z /= np.linalg.norm(z)
    x = np.cross(y, z)
    return _rpy_text(np.column_stack([x, y, z]))


def check_counts(flag: str, values, names, unit: str) -> None:
    """DyngraspError unless ``values`` (given with ``flag``; None: not given) has one value
    per arm joint (``names``)."""
    if values is not None and len(values) != len(names):
        raise DyngraspError(
            f"{flag} has {len(values)} values but the arm has {len(names)} joints "
            f"({','.join(names)}): give one per joint ({unit})"
        )


def check_home(home: np.ndarray, given: bool, lower, upper, continuous, names, tcp_z: float):
    """DyngraspError unless the home configuration ``home`` (``given`` with ``--home``, or
    the default) has each joint (``names``) within its limits (continuous joints
    excepted) and the TCP at height ``tcp_z`` (m) above the floor."""
    what = "--home" if given else "the default home (the middle of the joint limits)"
    for v, lo, hi, c, n in zip(home, lower, upper, continuous, names, strict=True):
        if not c and not lo <= v <= hi:
            raise DyngraspError(
                f"--home puts joint {n!r} at {v:g}, outside its limits [{lo:g}, {hi:g}]"
            )
    if tcp_z <= 0.0:
        raise DyngraspError(
            f"{what} puts the TCP {-tcp_z:.3f} m below the floor: give a --home above it"
        )


__all__ = ["CheckedRobot", "check_counts", "check_home", "check_robot", "read_urdf"]
