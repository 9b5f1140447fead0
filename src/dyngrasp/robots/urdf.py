"""Deterministic URDF text from primitive shapes, and the cache that stores it.

Every number is rounded to 1e-12 and printed with ``%.12g``, so the same inputs always
give the same text; the text's hash names the cached file, so a changed model never
reuses a stale file.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dyngrasp.files import atomic_write_text, cache_dir
from dyngrasp.geometry import rpy_to_matrix

VIRTUAL_MASS = 1e-3
"""Mass (kg) of frame-only links (tool flange, TCP): tiny but non-zero for PyBullet."""


@dataclass(frozen=True)
class Shape:
    """A collision/visual primitive in its link frame.

    ``kind`` "box": ``size`` = full extents (x, y, z) m; "cylinder": ``size`` = (radius,
    length) m with the axis along the shape's local z. ``xyz`` (m) and ``rpy`` (rad) place
    the shape's centre in the link frame.
    """

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def volume(self) -> float:
        if self.kind == "box":
            return float(np.prod(self.size))
        r, h = self.size
        return float(np.pi * r * r * h)

    def inertia(self, mass: float) -> np.ndarray:
        """Inertia tensor (kg m^2) of a solid shape of ``mass`` about its centre, link axes."""
        if self.kind == "box":
            x, y, z = self.size
            local = mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
        else:
            r, h = self.size
            side = mass * (3 * r * r + h * h) / 12.0
            local = np.diag([side, side, 0.5 * mass * r * r])
        rot = rpy_to_matrix(np.array(self.rpy))
        return rot @ local @ rot.T


def box(size: tuple[float, float, float], xyz=(0.0, 0.0, 0.0)) -> Shape:
    """An axis-aligned box of full extents ``size`` (m) centred at ``xyz`` (m)."""
    return Shape("box", tuple(size), tuple(xyz))


def z_cylinder(radius: float, z0: float, z1: float, x: float = 0.0, y: float = 0.0) -> Shape:
    """A cylinder along the link z axis from ``z0`` to ``z1`` (m) at ``(x, y)``."""
    return Shape("cylinder", (radius, abs(z1 - z0)), (x, y, 0.5 * (z0 + z1)))


def segment_cylinder(p0, p1, radius: float) -> Shape:
    """A cylinder of ``radius`` (m) whose axis runs from point ``p0`` to ``p1`` (m)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    length = float(np.linalg.norm(d))
    # Rz(yaw) Ry(pitch) turns the cylinder's z onto d.
    pitch = float(np.arctan2(np.hypot(d[0], d[1]), d[2]))
    yaw = float(np.arctan2(d[1], d[0]))
    return Shape("cylinder", (radius, length), tuple(0.5 * (p0 + p1)), (0.0, pitch, yaw))


def _f(values) -> str:
    """Numbers rounded to 1e-12 (dropping floating-point noise and -0) as text."""
    return " ".join(f"{float(v):.12g}" for v in np.round(np.atleast_1d(values), 12) + 0.0)


def _geometry(shape: Shape) -> str:
    if shape.kind == "box":
        return f'<box size="{_f(shape.size)}"/>'
    return f'<cylinder radius="{_f(shape.size[0])}" length="{_f(shape.size[1])}"/>'


def link_xml(
    name: str, mass: float, shapes: tuple[Shape, ...] = (), rgba=(0.7, 0.7, 0.7, 1)
) -> str:
    """A ``<link>`` whose inertia is that of ``mass`` (kg) spread over ``shapes`` by volume.

    A link without shapes is a frame: it gets :data:`VIRTUAL_MASS` and a tiny inertia.
    """
    if shapes:
        vols = np.array([s.volume for s in shapes])
        masses = mass * vols / vols.sum()
        centres = np.array([s.xyz for s in shapes])
        com = (masses[:, None] * centres).sum(0) / mass
        inertia = np.zeros((3, 3))
        for s, m, c in zip(shapes, masses, centres, strict=True):
            r = c - com
            inertia += s.inertia(m) + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    else:
        mass, com, inertia = VIRTUAL_MASS, np.zeros(3), 1e-6 * np.eye(3)
    lines = [
        f'  <link name="{name}">',
        "    <inertial>",
        f'      <origin xyz="{_f(com)}" rpy="0 0 0"/>',
        f'      <mass value="{_f(mass)}"/>',
        '      <inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/>'.format(
            *(_f(inertia[i, j]) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))
        ),
        "    </inertial>",
    ]
    for s in shapes:
        origin = f'<origin xyz="{_f(s.xyz)}" rpy="{_f(s.rpy)}"/>'
        lines += [
            "    <visual>",
            f"      {origin}",
            f"      <geometry>{_geometry(s)}</geometry>",
            f'      <material name="{name}_color"><color rgba="{_f(rgba)}"/></material>',
            "    </visual>",
            "    <collision>",
            f"      {origin}",
            f"      <geometry>{_geometry(s)}</geometry>",
            "    </collision>",
        ]
    lines.append("  </link>")
    return "\n".join(lines)


def joint_xml(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz=(0.0, 0.0, 0.0),
    rpy=(0.0, 0.0, 0.0),
    axis=(0.0, 0.0, 1.0),
    limit: tuple[float, float, float, float] | None = None,
) -> str:
    """A ``<joint>``; ``limit`` = (lower, upper, effort, velocity) in rad or m, N m or N,
    rad/s or m/s (continuous joints take only effort and velocity from it)."""
    lines = [
        f'  <joint name="{name}" type="{kind}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>',
    ]
    if kind != "fixed":
        lines.append(f'    <axis xyz="{_f(axis)}"/>')
    if limit is not None:
        lo, hi, effort, velocity = limit
        bounds = "" if kind == "continuous" else f'lower="{_f(lo)}" upper="{_f(hi)}" '
        lines.append(f'    <limit {bounds}effort="{_f(effort)}" velocity="{_f(velocity)}"/>')
    lines.append("  </joint>")
    return "\n".join(lines)


def robot_xml(name: str, parts: list[str]) -> str:
    """The whole URDF document of robot ``name`` from link and joint elements."""
    return "\n".join(['<?xml version="1.0"?>', f'<robot name="{name}">', *parts, "</robot>", ""])


@dataclass(frozen=True)
class TwoFingerGripper:
    """A parallel gripper with two prismatic fingers, described in its own frame.

    The gripper frame has z along the approach axis and y along the closing direction.
    ``palm`` shapes (m, gripper frame) weigh ``palm_mass`` kg. The finger joints sit at
    ``z = mount_z`` on the centre line; each finger travels 0 .. ``stroke / 2`` m along +-y
    (0 = pads touching). A pad is ``pad_size`` = (width x, thickness y, length z) m, its
    centre at ``z = pad_centre_z``; a finger bar of the pad's width joins it to the palm,
    set back ``bar_setback`` m so that only the pads touch a thin object. ``force`` (N) is
    each finger joint's effort limit, ``speed`` (m/s) its velocity limit.
    """

    palm: tuple[Shape, ...]
    palm_mass: float
    finger_mass: float
    mount_z: float
    pad_size: tuple[float, float, float]
    pad_centre_z: float
    stroke: float
    force: float
    speed: float
    bar_setback: float = 0.004

    def finger_shapes(self) -> tuple[Shape, ...]:
        """Shapes of one finger in its joint frame (y points away from the other finger)."""
        w, t, length = self.pad_size
        pad_z = self.pad_centre_z - self.mount_z
        pad = box((w, t, length), (0.0, 0.5 * t, pad_z))
        bar_len = pad_z - 0.5 * length
        bar = box((w, t, bar_len), (0.0, self.bar_setback + 0.5 * t, 0.5 * bar_len))
        return (bar, pad)

    def xml(self, parent: str, xyz, rpy, body: str = "gripper_body") -> list[str]:
        """Links and joints of the gripper fixed to ``parent`` at ``xyz``/``rpy``.

        Creates ``body`` (the palm), ``left_finger``/``right_finger`` on prismatic joints
        ``left_finger_joint``/``right_finger_joint`` and the frame link ``tcp`` at the pad
        centre (TCP frame = gripper frame moved to ``pad_centre_z``).
        """
        limit = (0.0, 0.5 * self.stroke, self.force, self.speed)
        fingers = self.finger_shapes()
        mount = (0.0, 0.0, self.mount_z)
        return [
            link_xml(body, self.palm_mass, self.palm, rgba=(0.15, 0.15, 0.15, 1)),
            joint_xml(f"{body}_joint", "fixed", parent, body, xyz, rpy),
            link_xml("left_finger", self.finger_mass, fingers, rgba=(0.3, 0.3, 0.3, 1)),
            joint_xml(
                "left_finger_joint",
                "prismatic",
                body,
                "left_finger",
                mount,
                (0, 0, 0),
                (0, 1, 0),
                limit,
            ),
            link_xml("right_finger", self.finger_mass, fingers, rgba=(0.3, 0.3, 0.3, 1)),
            joint_xml(
                "right_finger_joint",
                "prismatic",
                body,
                "right_finger",
                mount,
                (0, 0, np.pi),
                (0, 1, 0),
                limit,
            ),
            link_xml("tcp", 0.0),
            joint_xml("tcp_joint", "fixed", body, "tcp", (0.0, 0.0, self.pad_centre_z)),
        ]


def cached_urdf(name: str, text: str) -> Path:
    """The file ``<cache>/urdf/<name>-<hash>.urdf`` holding ``text``, written if missing."""
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = cache_dir("urdf") / f"{name}-{digest}.urdf"
    if not path.exists() or path.read_text() != text:
        atomic_write_text(path, text)
    return path
