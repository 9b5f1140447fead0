"""Batched forward kinematics and geometric Jacobians from a robot's URDF.

The chain ``base_link -> tcp_link`` is read once per :class:`RobotSpec` (cached) into
arrays: each joint's fixed origin transform, its axis and type. All results are in the
base frame, positions in metres; every function takes ``q`` of shape ``(N, dof)`` (or
``(dof,)``, which drops the batch axis in the result) and loops over chain joints only,
never over configurations.
"""

from __future__ import annotations

import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.errors import DyngraspError
from dyngrasp.geometry import make_transform, rpy_to_matrix
from dyngrasp.robots.spec import RobotSpec

__all__ = ["Chain", "chain", "fk", "fk_jacobian", "jacobian", "link_frames", "parse_joints"]

MOVING = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of a URDF: origin (m, rad rpy), unit axis, limits (None if absent)."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None

    @property
    def origin(self) -> np.ndarray:
        return make_transform(rpy_to_matrix(self.rpy), self.xyz)


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def parse_joints(urdf_path: Path) -> dict[str, UrdfJoint]:
    """All joints of a URDF file, by name."""
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as e:
        raise DyngraspError(f"cannot read URDF {urdf_path}: {e}") from e
    joints = {}
    for j in root.iter("joint"):
        origin = j.find("origin")
        axis = j.find("axis")
        limit = j.find("limit")
        a = _floats(None if axis is None else axis.get("xyz"), "1 0 0")

        def lim(key: str, el=limit) -> float | None:
            return None if el is None or el.get(key) is None else float(el.get(key))

        joints[j.get("name")] = UrdfJoint(
            name=j.get("name"),
            kind=j.get("type"),
            parent=j.find("parent").get("link"),
            child=j.find("child").get("link"),
            xyz=_floats(None if origin is None else origin.get("xyz"), "0 0 0"),
            rpy=_floats(None if origin is None else origin.get("rpy"), "0 0 0"),
            axis=a / np.linalg.norm(a) if np.linalg.norm(a) > 0 else a,
            lower=lim("lower"),
            upper=lim("upper"),
            effort=lim("effort"),
            velocity=lim("velocity"),
        )
    return joints


@dataclass(frozen=True)
class Chain:
    """The kinematic chain base -> TCP as arrays.

    ``links`` are the link names base first; chain joint ``k`` moves ``links[k + 1]``
    relative to ``links[k]``. ``index[k]`` is its column in ``q`` (-1 for a fixed joint),
    ``prismatic[k]`` its type, ``axes[k]`` its unit axis in its own frame.

    A joint's transform is written ``A0 + f1(q) A1 + f2(q) A2`` with constant 4x4 terms
    ``terms[k] = (A0, A1, A2)``: ``A0`` is the joint origin, and for a revolute joint
    (Rodrigues) ``A1 = A0 K``, ``A2 = A0 K^2``, ``f1 = sin q``, ``f2 = 1 - cos q`` with
    ``K`` the axis' cross-product matrix; for a prismatic joint ``A1 = A0 P`` (``P`` puts
    the axis in the translation column), ``f1 = q``, ``f2 = 0``; a fixed joint has
    ``A1 = A2 = 0``. For the TCP alone the fixed joints are folded in: ``moving`` holds the
    chain positions of the moving joints, ``moving_terms`` their terms with the preceding
    fixed origins multiplied in, and ``tail`` the constant transform after the last one.
    """

    links: tuple[str, ...]
    index: np.ndarray
    prismatic: np.ndarray
    axes: np.ndarray
    terms: np.ndarray
    moving: np.ndarray
    moving_terms: np.ndarray
    tail: np.ndarray


_CHAINS: weakref.WeakKeyDictionary[RobotSpec, Chain] = weakref.WeakKeyDictionary()


def chain(spec: RobotSpec) -> Chain:
    """The parsed chain of ``spec`` (parsed on first use, then cached per spec object)."""
    c = _CHAINS.get(spec)
    if c is None:
        c = _build_chain(spec)
        _CHAINS[spec] = c
    return c


def _joint_terms(origin: np.ndarray, kind: str, axis: np.ndarray) -> np.ndarray:
    terms = np.zeros((3, 4, 4))
    terms[0] = origin
    if kind == "prismatic":
        p = np.zeros((4, 4))
        p[:3, 3] = axis
        terms[1] = origin @ p
    elif kind in MOVING:
        k = np.zeros((4, 4))
        k[:3, :3] = [[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]
        terms[1] = origin @ k
        terms[2] = origin @ k @ k
    return terms


def _build_chain(spec: RobotSpec) -> Chain:
    joints = parse_joints(spec.urdf_path)
    by_child = {j.child: j for j in joints.values()}
    path = []
    link = spec.tcp_link
    while link != spec.base_link:
        if link not in by_child:
            raise DyngraspError(
                f"{spec.urdf_path}: link '{spec.tcp_link}' is not below '{spec.base_link}'"
            )
        j = by_child[link]
        path.append(j)
        link = j.parent
    path.reverse()
    column = {name: i for i, name in enumerate(spec.arm_joints)}
    index = []
    for j in path:
        if j.kind in MOVING and j.name not in column:
            raise DyngraspError(f"joint '{j.name}' moves the TCP but is not an arm joint")
        if j.kind not in MOVING and j.kind != "fixed":
            raise DyngraspError(f"joint '{j.name}' has unsupported type '{j.kind}'")
        index.append(column[j.name] if j.kind in MOVING else -1)
    missing = set(spec.arm_joints) - {j.name for j in path}
    if missing:
        raise DyngraspError(f"arm joints {sorted(missing)} are not on the chain to the TCP")
    moving_terms, pending = [], np.eye(4)
    for j in path:
        if j.kind in MOVING:
            moving_terms.append(_joint_terms(pending @ j.origin, j.kind, j.axis))
            pending = np.eye(4)
        else:
            pending = pending @ j.origin
    return Chain(
        links=(spec.base_link, *(j.child for j in path)),
        index=np.array(index, dtype=int),
        prismatic=np.array([j.kind == "prismatic" for j in path], dtype=bool),
        axes=np.array([j.axis for j in path]).reshape(-1, 3),
        terms=np.array([_joint_terms(j.origin, j.kind, j.axis) for j in path]).reshape(-1, 3, 4, 4),
        moving=np.nonzero(np.array(index, dtype=int) >= 0)[0],
        moving_terms=np.array(moving_terms).reshape(-1, 3, 4, 4),
        tail=pending,
    )


def _batch(spec: RobotSpec, q) -> tuple[np.ndarray, bool]:
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    if q.ndim != 2 or q.shape[1] != spec.dof:
        raise ValueError(f"{spec.name} has {spec.dof} arm joints, q has {q.shape[-1]}")
    return q, single


def _steps(terms: np.ndarray, index: np.ndarray, prismatic: np.ndarray, q: np.ndarray):
    """Per-joint transforms (N, K, 4, 4) for ``q`` (N, dof) from ``terms`` (K, 3, 4, 4)."""
    value = q[:, np.maximum(index, 0)] * (index >= 0)
    f1 = np.where(prismatic, value, np.sin(value))
    f2 = np.where(prismatic, 0.0, 1.0 - np.cos(value))
    return terms[:, 0] + f1[..., None, None] * terms[:, 1] + f2[..., None, None] * terms[:, 2]


def link_frames(spec: RobotSpec, q) -> np.ndarray:
    """Poses (N, L, 4, 4) in the base frame of every link on the chain, base first
    (names: ``chain(spec).links``). ``q`` (N, dof) rad/m, or (dof,) giving (L, 4, 4)."""
    q, single = _batch(spec, q)
    c = chain(spec)
    steps = _steps(c.terms, c.index, c.prismatic, q)
    frames = np.empty((q.shape[0], len(c.links), 4, 4))
    frames[:, 0] = np.eye(4)
    for k in range(len(c.links) - 1):
        frames[:, k + 1] = frames[:, k] @ steps[:, k]
    return frames[0] if single else frames


def _moving_frames(spec: RobotSpec, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP poses (N, 4, 4) and the child frames (N, J, 4, 4) of the J moving joints."""
    c = chain(spec)
    steps = _steps(c.moving_terms, c.index[c.moving], c.prismatic[c.moving], q)
    frames = np.empty_like(steps)
    frames[:, 0] = steps[:, 0]
    for m in range(1, steps.shape[1]):
        frames[:, m] = frames[:, m - 1] @ steps[:, m]
    return frames[:, -1] @ c.tail, frames


def fk(spec: RobotSpec, q) -> np.ndarray:
    """TCP poses (N, 4, 4) in the base frame for ``q`` (N, dof); (4, 4) for ``q`` (dof,)."""
    q, single = _batch(spec, q)
    t, _ = _moving_frames(spec, q)
    return t[0] if single else t


def fk_jacobian(spec: RobotSpec, q) -> tuple[np.ndarray, np.ndarray]:
    """TCP poses (N, 4, 4) and geometric Jacobians (N, 6, dof), base frame, in one pass.

    Jacobian rows 0-2 map joint rates to the TCP origin's linear velocity (m/s), rows 3-5
    to its angular velocity (rad/s). ``q`` (dof,) drops the batch axis.
    """
    q, single = _batch(spec, q)
    c = chain(spec)
    t, frames = _moving_frames(spec, q)
    # A joint's motion leaves its axis (and a revolute joint's origin) in place, so each
    # moving joint's child frame gives its world axis and origin.
    axis = np.einsum("njab,jb->nja", frames[..., :3, :3], c.axes[c.moving])
    r = t[:, None, :3, 3] - frames[..., :3, 3]
    linear = np.stack(
        [
            axis[..., 1] * r[..., 2] - axis[..., 2] * r[..., 1],
            axis[..., 2] * r[..., 0] - axis[..., 0] * r[..., 2],
            axis[..., 0] * r[..., 1] - axis[..., 1] * r[..., 0],
        ],
        axis=-1,
    )
    prismatic = c.prismatic[c.moving][None, :, None]
    cols = np.concatenate(
        [np.where(prismatic, axis, linear), np.where(prismatic, 0.0, axis)], axis=-1
    )
    jac = np.zeros((q.shape[0], 6, spec.dof))
    jac[:, :, c.index[c.moving]] = np.swapaxes(cols, 1, 2)
    return (t[0], jac[0]) if single else (t, jac)


def jacobian(spec: RobotSpec, q) -> np.ndarray:
    """Geometric Jacobians (N, 6, dof) of the TCP in the base frame.

    Rows 0-2 map joint rates to the TCP origin's linear velocity (m/s), rows 3-5 to its
    angular velocity (rad/s), both expressed in the base frame. ``q`` (dof,) gives (6, dof).
    """
    return fk_jacobian(spec, q)[1]
