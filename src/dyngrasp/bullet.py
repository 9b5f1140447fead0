"""Quiet PyBullet import and a few helpers shared by every PyBullet client we open
(the physics world, the planning scene, model preprocessing)."""

from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def quiet_stdout(fds: tuple[int, ...] = (1,)):
    """Silence C-level output on ``fds`` (PyBullet prints its build time, V-HACD its
    progress)."""
    try:
        saved = [os.dup(fd) for fd in fds]
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        for fd, s in zip(fds, saved, strict=True):
            os.dup2(s, fd)
            os.close(s)


@contextlib.contextmanager
def stdout_to_stderr():
    """Send C-level output on stdout to stderr (PyBullet's window reports its OpenGL
    driver and threads there), so stdout stays a command's output."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


with quiet_stdout((1, 2)):
    import pybullet  # noqa: E402
    import pybullet_data  # noqa: E402

__all__ = [
    "pybullet",
    "pybullet_data",
    "quiet_stdout",
    "stdout_to_stderr",
    "connect_direct",
    "joint_indices",
]


def connect_direct() -> int:
    """A new headless PyBullet client id."""
    with quiet_stdout():
        return pybullet.connect(pybullet.DIRECT)


def joint_indices(body: int, names: tuple[str, ...], client: int) -> list[int]:
    """PyBullet joint indices of the joints ``names`` of ``body`` (KeyError names a missing one)."""
    by_name = {}
    for j in range(pybullet.getNumJoints(body, physicsClientId=client)):
        info = pybullet.getJointInfo(body, j, physicsClientId=client)
        by_name[info[1].decode()] = j
    missing = [n for n in names if n not in by_name]
    if missing:
        raise KeyError(f"joints {missing} not in the URDF (has {sorted(by_name)})")
    return [by_name[n] for n in names]


def link_index(body: int, link_name: str, client: int) -> int:
    """PyBullet link index of ``link_name`` (-1 for the base link)."""
    if pybullet.getBodyInfo(body, physicsClientId=client)[0].decode() == link_name:
        return -1
    for j in range(pybullet.getNumJoints(body, physicsClientId=client)):
        if pybullet.getJointInfo(body, j, physicsClientId=client)[12].decode() == link_name:
            return j
    raise KeyError(f"link {link_name!r} not in the URDF")


def drive_fingers(body: int, joints, targets, robot, client: int) -> None:
    """Position-control the finger ``joints`` of ``body`` toward ``targets`` (m) under the
    robot's grip force (N) and finger speed (m/s): the one way every client moves fingers."""
    for j, q in zip(joints, targets, strict=True):
        pybullet.setJointMotorControl2(
            body,
            j,
            pybullet.POSITION_CONTROL,
            targetPosition=float(q),
            force=robot.gripper_force_n,
            maxVelocity=robot.finger_speed_mps,
            physicsClientId=client,
        )
