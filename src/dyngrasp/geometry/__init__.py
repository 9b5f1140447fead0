"""Rigid-body geometry: poses, quaternions (x, y, z, w), homogeneous transforms, angle wrap.

Conventions used across the project:

* positions in metres, angles in radians;
* quaternions are ``(x, y, z, w)`` as PyBullet uses them;
* a pose ``T_a_b`` maps coordinates in frame ``b`` to frame ``a`` (``p_a = T_a_b @ p_b``);
* every batched function takes arrays whose leading axes are batch axes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Pose",
    "angle_between_rotations",
    "axis_angle_matrix",
    "invert_transform",
    "make_transform",
    "matrix_to_quat",
    "quat_multiply",
    "quat_slerp",
    "quat_to_matrix",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "rpy_to_matrix",
    "matrix_to_rpy",
    "transform_points",
    "wrap_angle",
    "yaw_quat",
]


#: Up to this many quaternions / matrices convert one by one in Python floats, faster than
#: the batched array path for so few (the results are the same).
_FEW_QUATS = 12
_FEW_MATRICES = 32


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles (rad) to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from quaternions ``(..., 4)`` in xyzw order."""
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):
        return np.array(_quat_to_matrix_one(*q.tolist()))
    if q.ndim == 2 and q.shape[1] == 4 and len(q) <= _FEW_QUATS:
        return np.array([_quat_to_matrix_one(*r) for r in q.tolist()]).reshape(len(q), 3, 3)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def _quat_to_matrix_one(x: float, y: float, z: float, w: float) -> list[list[float]]:
    """:func:`quat_to_matrix` of one quaternion in Python floats (rows): the same
    operations in the same order, so the same results, without the array overhead."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` xyzw with ``w >= 0`` from rotation matrices ``(..., 3, 3)``."""
    m = np.asarray(m, dtype=float)[..., :3, :3]
    if m.shape == (3, 3):
        return np.array(_matrix_to_quat_one(m.tolist()))
    if m.ndim == 3 and len(m) <= _FEW_MATRICES:
        return np.array([_matrix_to_quat_one(r) for r in m.tolist()]).reshape(len(m), 4)
    batch = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    tr = np.trace(m, axis1=1, axis2=2)
    # Shepperd's method: pick the largest of (w, x, y, z) for numerical stability.
    diag = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    k = np.argmax(diag, axis=1)
    q = np.empty((m.shape[0], 4))
    for case in range(4):
        i = np.nonzero(k == case)[0]
        if i.size == 0:
            continue
        r = m[i]
        if case == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            q[i] = np.stack(
                [
                    (r[:, 2, 1] - r[:, 1, 2]) / s,
                    (r[:, 0, 2] - r[:, 2, 0]) / s,
                    (r[:, 1, 0] - r[:, 0, 1]) / s,
                    0.25 * s,
                ],
                axis=1,
            )
        elif case == 1:
            s = 2.0 * np.sqrt(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2])
            q[i] = np.stack(
                [
                    0.25 * s,
                    (r[:, 0, 1] + r[:, 1, 0]) / s,
                    (r[:, 0, 2] + r[:, 2, 0]) / s,
                    (r[:, 2, 1] - r[:, 1, 2]) / s,
                ],
                axis=1,
            )
        elif case == 2:
            s = 2.0 * np.sqrt(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2])
            q[i] = np.stack(
                [
                    (r[:, 0, 1] + r[:, 1, 0]) / s,
                    0.25 * s,
                    (r[:, 1, 2] + r[:, 2, 1]) / s,
                    (r[:, 0, 2] - r[:, 2, 0]) / s,
                ],
                axis=1,
            )
        else:
            s = 2.0 * np.sqrt(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1])
            q[i] = np.stack(
                [
                    (r[:, 0, 2] + r[:, 2, 0]) / s,
                    (r[:, 1, 2] + r[:, 2, 1]) / s,
                    0.25 * s,
                    (r[:, 1, 0] - r[:, 0, 1]) / s,
                ],
                axis=1,
            )
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(batch + (4,))


def _matrix_to_quat_one(r: list[list[float]]) -> list[float]:
    """:func:`matrix_to_quat` of one rotation (rows as Python floats): the same case, the
    same operations in the same order, so the same results, without the array overhead."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    tr = r00 + r11 + r22
    diag = (tr, r00, r11, r22)
    case = diag.index(max(diag))
    if case == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s]
    elif case == 1:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = [0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s]
    elif case == 2:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = [(r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = [(r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    q = [v / n for v in q]
    if q[3] < 0:
        q = [v * -1.0 for v in q]
    return q


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of xyzw quaternions (broadcasting)."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_slerp(a: np.ndarray, b: np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """Unit xyzw quaternion(s) a fraction ``s`` (a float, or (N,) fractions: (N, 4)) of the
    way from ``a`` to ``b`` along the shorter great arc (constant angular speed in ``s``)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    frac = np.asarray(s, float)[..., None]
    dot = float(a @ b)
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 1.0 - 1e-12:
        q = a + frac * (b - a)
    else:
        theta = np.arccos(dot)
        q = (np.sin((1.0 - frac) * theta) * a + np.sin(frac * theta) * b) / np.sin(theta)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def yaw_quat(yaw: np.ndarray | float) -> np.ndarray:
    """Quaternion (xyzw) of a rotation by ``yaw`` rad about world z."""
    yaw = np.asarray(yaw, float)
    z = np.zeros_like(yaw)
    return np.stack([z, z, np.sin(yaw / 2), np.cos(yaw / 2)], axis=-1)


def rotation_x(a: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about x by ``a`` rad."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(a.shape + (3, 3))


def rotation_y(a: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about y by ``a`` rad."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(a.shape + (3, 3))


def rotation_z(a: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about z by ``a`` rad."""
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(a.shape + (3, 3))


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about unit ``axis`` (3,) by ``angle`` rad (Rodrigues)."""
    k = np.asarray(axis, float)
    k = k / np.linalg.norm(k)
    angle = np.asarray(angle, float)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, then y, then z) to rotation matrices."""
    rpy = np.asarray(rpy, float)
    return rotation_z(rpy[..., 2]) @ rotation_y(rpy[..., 1]) @ rotation_x(rpy[..., 0])


def matrix_to_rpy(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2]). At pitch +-pi/2, where
    only roll -+ yaw is defined, roll is 0."""
    m = np.asarray(m, float)
    pitch = np.arcsin(np.clip(-m[..., 2, 0], -1.0, 1.0))
    locked = np.hypot(m[..., 2, 1], m[..., 2, 2]) < 1e-9
    roll = np.where(locked, 0.0, np.arctan2(m[..., 2, 1], m[..., 2, 2]))
    yaw = np.where(
        locked, np.arctan2(-m[..., 0, 1], m[..., 1, 1]), np.arctan2(m[..., 1, 0], m[..., 0, 0])
    )
    return np.stack([roll, pitch, yaw], axis=-1)


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Homogeneous transforms ``(..., 4, 4)`` from rotations and translations."""
    rotation = np.asarray(rotation, float)
    translation = np.asarray(translation, float)
    batch = np.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    t = np.zeros(batch + (4, 4))
    t[..., :3, :3] = rotation
    t[..., :3, 3] = translation
    t[..., 3, 3] = 1.0
    return t


def invert_transform(t: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms ``(..., 4, 4)``."""
    t = np.asarray(t, float)
    r = np.swapaxes(t[..., :3, :3], -1, -2)
    return make_transform(r, -(r @ t[..., :3, 3, None])[..., 0])


def transform_points(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply transforms ``(..., 4, 4)`` to points ``(..., 3)`` (broadcasting)."""
    t = np.asarray(t, float)
    p = np.asarray(p, float)
    return (t[..., :3, :3] @ p[..., None])[..., 0] + t[..., :3, 3]


def angle_between_rotations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between rotation matrices ``a`` and ``b`` (broadcasting)."""
    r = np.swapaxes(np.asarray(a, float)[..., :3, :3], -1, -2) @ np.asarray(b, float)[..., :3, :3]
    c = (np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


@dataclass(frozen=True)
class Pose:
    """A rigid pose: ``position`` (3,) in metres and ``quat`` (4,) xyzw."""

    position: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @staticmethod
    def from_matrix(t: np.ndarray) -> Pose:
        t = np.asarray(t, float)
        return Pose(tuple(map(float, t[:3, 3])), tuple(map(float, matrix_to_quat(t[:3, :3]))))

    @staticmethod
    def from_list(v: list[float] | np.ndarray) -> Pose:
        """From ``[x, y, z, qx, qy, qz, qw]``."""
        v = [float(x) for x in v]
        if len(v) != 7:
            raise ValueError(f"a pose has 7 numbers [x, y, z, qx, qy, qz, qw], got {len(v)}")
        return Pose((v[0], v[1], v[2]), (v[3], v[4], v[5], v[6]))

    def to_list(self) -> list[float]:
        return [*self.position, *self.quat]

    def matrix(self) -> np.ndarray:
        return make_transform(quat_to_matrix(np.array(self.quat)), np.array(self.position))

    def __matmul__(self, other: Pose) -> Pose:
        return Pose.from_matrix(self.matrix() @ other.matrix())

    def inverse(self) -> Pose:
        return Pose.from_matrix(invert_transform(self.matrix()))


def pose_rows(poses: Sequence[Pose] | np.ndarray) -> np.ndarray:
    """Poses as rows (N, 7) ``[x, y, z, qx, qy, qz, qw]`` (m, xyzw): from a sequence of
    :class:`Pose`, or rows already (returned as a float array)."""
    if isinstance(poses, np.ndarray):
        return np.asarray(poses, float).reshape(-1, 7)
    return np.array([[*x.position, *x.quat] for x in poses], float).reshape(-1, 7)
