"""The input features of the motion-aware grasp quality model, one order everywhere.

:func:`motion_features` is the only place the features are assembled: data collection,
training and run time all call it, so the grasp and the pre-grasp cannot be swapped (the
original code swapped them at run time) and the direction cannot leave its training
range (the original fed an unwrapped angle).

Columns (:data:`FEATURE_NAMES`), all in the object frame (origin at the centre of mass,
z up):

* 0-2: grasp TCP position (m);
* 3-8: grasp TCP orientation, the first two columns of its rotation matrix (the TCP's x
  and y axes, column-major: ``R[:, 0]`` then ``R[:, 1]``);
* 9-11: pre-grasp TCP position (m);
* 12-17: pre-grasp orientation, encoded the same way;
* 18: the object's speed (m/s);
* 19-20: ``sin`` and ``cos`` of the direction of motion (rad) about the object's z axis.

Orientation encoding: two columns of the rotation matrix determine it (the third is their
cross product) and are a continuous function of the rotation, so poses that are close are
close in feature space everywhere. Euler angles (the paper's roll, pitch, yaw) jump by
2 pi at the wrap-around and are singular at gimbal lock, so two nearly equal grasps can
get very different features; quaternions have the q / -q ambiguity. The same holds for
the direction: ``(sin, cos)`` is continuous across 0 = 2 pi, a raw angle is not.
"""

from __future__ import annotations

import numpy as np

FEATURE_NAMES: tuple[str, ...] = (
    "grasp_x_m",
    "grasp_y_m",
    "grasp_z_m",
    "grasp_r00",
    "grasp_r10",
    "grasp_r20",
    "grasp_r01",
    "grasp_r11",
    "grasp_r21",
    "pregrasp_x_m",
    "pregrasp_y_m",
    "pregrasp_z_m",
    "pregrasp_r00",
    "pregrasp_r10",
    "pregrasp_r20",
    "pregrasp_r01",
    "pregrasp_r11",
    "pregrasp_r21",
    "speed_mps",
    "direction_sin",
    "direction_cos",
)
N_FEATURES = len(FEATURE_NAMES)


def _pose_block(t: np.ndarray) -> np.ndarray:
    """(N, 9): position (3) and the first two rotation columns (6) of transforms (N, 4, 4)."""
    r = t[:, :3, :3]
    return np.concatenate([t[:, :3, 3], r[:, :, 0], r[:, :, 1]], axis=1)


def pose_features(grasps: np.ndarray, pregrasps: np.ndarray) -> np.ndarray:
    """The motion-independent columns 0-17 of :func:`motion_features`, (N, 18)."""
    g = np.asarray(grasps, float)
    pg = np.asarray(pregrasps, float)
    if g.ndim != 3 or g.shape[1:] != (4, 4):
        raise ValueError(f"grasps must be (N, 4, 4), got {g.shape}")
    if pg.shape != g.shape:
        raise ValueError(f"pregrasps {pg.shape} must match grasps {g.shape}")
    return np.concatenate([_pose_block(g), _pose_block(pg)], axis=1)


def motion_columns(speed_mps, direction_obj_rad, n: int) -> np.ndarray:
    """The motion columns 18-20 of :func:`motion_features`, (n, 3): speed (m/s), sin and
    cos of the direction (rad); scalars are broadcast to ``n`` rows."""
    v = np.broadcast_to(np.asarray(speed_mps, float), (n,))
    a = np.broadcast_to(np.asarray(direction_obj_rad, float), (n,))
    return np.stack([v, np.sin(a), np.cos(a)], axis=1)


def motion_features(grasps, pregrasps, speed_mps, direction_obj_rad) -> np.ndarray:
    """Features (N, 21) in the order of :data:`FEATURE_NAMES`.

    ``grasps``, ``pregrasps``: TCP poses (N, 4, 4) in the object frame; ``speed_mps``:
    the object's planar speed (m/s), a scalar or (N,); ``direction_obj_rad``: its
    direction of motion about the object's z axis (rad, any range: see
    :func:`direction_in_object_frame`), a scalar or (N,).
    """
    pose = pose_features(grasps, pregrasps)
    return np.concatenate([pose, motion_columns(speed_mps, direction_obj_rad, len(pose))], axis=1)


def direction_in_object_frame(velocity_world, object_pose) -> float:
    """Direction (rad, in [0, 2 pi)) of a velocity about the object's z axis.

    ``velocity_world`` (3,) m/s in the world frame; ``object_pose`` (4, 4) the object's
    pose in the world frame. The velocity is expressed in the object frame and its
    component in the object's x-y plane gives the angle from the object's x axis,
    counter-clockwise about its z axis. A zero planar velocity gives 0.
    """
    v = np.asarray(velocity_world, float).reshape(3)
    r = np.asarray(object_pose, float)[:3, :3]
    local = r.T @ v
    a = float(np.mod(np.arctan2(local[1], local[0]), 2.0 * np.pi))
    return 0.0 if a >= 2.0 * np.pi else a


__all__ = [
    "FEATURE_NAMES",
    "N_FEATURES",
    "direction_in_object_frame",
    "motion_columns",
    "motion_features",
    "pose_features",
]
