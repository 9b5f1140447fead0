"""Kinova Mico (m1n6s200: 6 DOF, 60 degree wrist) with a two-finger hand.

Joint frames are kinova-ros's (``kinova_description/urdf/m1n6s200.xacro``): joint 1 at
z = 0.15675 m flipped by pi about y, joint 2 at (0, 0.0016, -0.11875), joint 3 at
(0, -0.290, 0), joint 4 at (0, 0.1231, -0.0086), joints 5 and 6 at (0, -0.03703, -0.06414)
each with a 60 degree roll; every joint turns about its own z. Joint angles therefore equal
the Kinova driver's. Joints 1, 4, 5, 6 are continuous (URDF type ``continuous``; the spec
gives them the planning range [-2 pi, 2 pi] as kinova-ros does); joint 2 is limited to
[50, 310] deg and joint 3 to [35, 325] deg.

Speeds 36 deg/s (joints 1-3) and 48 deg/s (joints 4-6). Efforts 30.5 N m and 6.8 N m, the
peak torques published for Kinova's 75 mm and 58 mm actuator sizes (JACO2 generation; the
Mico's own figures may be lower, and kinova-ros carries a 2000 placeholder).
Kinova publishes no acceleration limit; we choose 2.5 rad/s^2 (joints 1-3) and 3.5 rad/s^2
(joints 4-6), full speed within 0.25 s, needing under 2 N m at the shoulder with the arm
stretched and a 0.5 kg object.

Masses: base 0.468 kg, links 1-5 0.748/0.860/0.606/0.426/0.426 kg, hand 0.78 kg (split
into the joint-6 ring 0.08 kg, palm 0.62 kg and fingers 0.04 kg each). Link shapes are
cylinders sized like the real carbon tubes and joint housings (radius 0.03-0.045 m).

Hand: kinova-ros's underactuated two-finger hand is replaced by two prismatic fingers
closing along link 6's y axis, as the real fingers do (they hinge at y = +-0.031 m). We
choose a stroke of 0.12 m (wider than the Robotiq's 0.085 m; the real hand opens further
but its fingertips then stand well off parallel), pads 20 x 8 x 40 mm, a finger force of
40 N (the order of the hand's grip force; with friction 0.9 on both pads it holds 7 kg)
and a finger speed of 0.06 m/s (a full close in about 1 s). The TCP (link ``tcp``) sits
at the pad centre 0.16 m past joint 6 along the hand axis (kinova-ros's end-effector
offset), z approach, y closing; it differs from kinova-ros's ``m1n6s200_end_effector``
frame only by a 90 degree turn about z, made so y is the closing axis. Back-off 0.05 m.

Home is REFERENCE's ``[4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233]`` (the Kinova
"home" pose: arm folded up, hand in front of the base, clear of the floor).
"""

from __future__ import annotations

import numpy as np

from dyngrasp.robots.spec import OriginalExecution, RobotSpec
from dyngrasp.robots.urdf import (
    TwoFingerGripper,
    box,
    cached_urdf,
    joint_xml,
    link_xml,
    robot_xml,
    segment_cylinder,
    z_cylinder,
)

PI = np.pi
PREFIX = "m1n6s200"
JOINTS = tuple(f"{PREFIX}_joint_{i}" for i in range(1, 7))
LINKS = (f"{PREFIX}_link_base",) + tuple(f"{PREFIX}_link_{i}" for i in range(1, 7))
JOINT_XYZ = (
    (0.0, 0.0, 0.15675),
    (0.0, 0.0016, -0.11875),
    (0.0, -0.290, 0.0),
    (0.0, 0.1231, -0.0086),
    (0.0, -0.03703, -0.06414),
    (0.0, -0.03703, -0.06414),
)
JOINT_RPY = (
    (0.0, PI, 0.0),
    (-PI / 2, 0.0, PI),
    (0.0, PI, 0.0),
    (-PI / 2, 0.0, PI),
    (PI / 3, 0.0, PI),
    (PI / 3, 0.0, PI),
)
CONTINUOUS = np.array([True, False, False, True, True, True])
LOWER = np.array([-2 * PI, np.deg2rad(50), np.deg2rad(35), -2 * PI, -2 * PI, -2 * PI])
UPPER = np.array([2 * PI, np.deg2rad(310), np.deg2rad(325), 2 * PI, 2 * PI, 2 * PI])
MAX_VELOCITY = np.deg2rad([36.0, 36.0, 36.0, 48.0, 48.0, 48.0])
MAX_ACCELERATION = np.array([2.5, 2.5, 2.5, 3.5, 3.5, 3.5])
#: How the original system moved the Mico: MoveIt's limit of 0.35 rad/s on every joint
#: (kinova-ros m1n6s200), scaling 1, about 1 rad/s^2; its CANGRASP's joint test took
#: every joint within 0.03 rad of the planned pre-grasp IK (REFERENCE.md). Its Table I
#: played CHOMP's waypoints: its Mico controller seeds a plan only under CHOMP or STOMP,
#: and the paper's seeding ablation loses in all seven Mico columns (docs/protocols.md).
#: OMPL through MoveIt interpolated paths to one state per 0.01 of the joint space's
#: extent (a continuous joint's range is 2 pi there).
ORIGINAL = OriginalExecution(
    max_velocity=np.full(6, 0.35),
    max_acceleration=np.full(6, 1.0),
    cangrasp_joint_tol_rad=0.03,
    plan_segment_rad=0.01 * float(np.sum(np.where(CONTINUOUS, 2 * PI, UPPER - LOWER))),
    planner="chomp",
)
MAX_EFFORT = np.array([30.5, 30.5, 30.5, 6.8, 6.8, 6.8])
MASSES = (0.468, 0.748, 0.860, 0.606, 0.426, 0.426, 0.08)
HOME = np.array([4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233])

BACKOFF_M = 0.05
TCP_OFFSET_M = 0.16
GRIPPER_FORCE_N = 40.0

GRIPPER = TwoFingerGripper(
    palm=(
        z_cylinder(0.04, 0.02, 0.075),
        box((0.06, 0.1, 0.045), (0.0, 0.0, 0.0975)),
    ),
    palm_mass=0.62,
    finger_mass=0.04,
    mount_z=0.12,
    pad_size=(0.02, 0.008, 0.04),
    pad_centre_z=TCP_OFFSET_M,
    stroke=0.12,
    force=GRIPPER_FORCE_N,
    speed=0.06,
)


def _link_shapes() -> list[tuple]:
    """Collision shapes of the seven arm links, each in its URDF (kinova-ros) link frame."""
    j4, j5 = np.array(JOINT_XYZ[3]), np.array(JOINT_XYZ[4])
    wrist_dir = j5 / np.linalg.norm(j5)
    return [
        (z_cylinder(0.045, 0.0, 0.15),),
        (z_cylinder(0.042, -0.09, -0.005),),
        (
            z_cylinder(0.04, -0.045, 0.045),
            segment_cylinder((0, -0.045, 0), (0, -0.25, 0), 0.03),
        ),
        (
            z_cylinder(0.04, -0.045, 0.045),
            segment_cylinder((0, 0.04, j4[2]), j4, 0.03),
        ),
        (segment_cylinder(0.01 * wrist_dir, j5, 0.03),),
        (segment_cylinder(0.01 * wrist_dir, j5, 0.03),),
        (z_cylinder(0.035, -0.02, 0.0),),
    ]


def mico_urdf() -> str:
    """The Mico + hand URDF text (deterministic)."""
    parts = []
    shapes = _link_shapes()
    for i, name in enumerate(LINKS):
        parts.append(link_xml(name, MASSES[i], shapes[i], rgba=(0.2, 0.22, 0.25, 1)))
        if i == 0:
            continue
        j = i - 1
        kind = "continuous" if CONTINUOUS[j] else "revolute"
        limit = (LOWER[j], UPPER[j], MAX_EFFORT[j], MAX_VELOCITY[j])
        parts.append(
            joint_xml(JOINTS[j], kind, LINKS[j], name, JOINT_XYZ[j], JOINT_RPY[j], limit=limit)
        )
    parts += GRIPPER.xml(LINKS[-1], (0, 0, 0), (0, PI, 0), body=f"{PREFIX}_hand")
    return robot_xml("mico", parts)


def mico_spec() -> RobotSpec:
    """The Mico spec; writes (or reuses) its URDF in the cache."""
    return RobotSpec(
        name="mico",
        urdf_path=cached_urdf("mico", mico_urdf()),
        base_link=LINKS[0],
        arm_joints=JOINTS,
        gripper_joints=("left_finger_joint", "right_finger_joint"),
        tcp_link="tcp",
        lower=LOWER,
        upper=UPPER,
        max_velocity=MAX_VELOCITY,
        max_acceleration=MAX_ACCELERATION,
        max_effort=MAX_EFFORT,
        home=HOME,
        backoff_m=BACKOFF_M,
        stroke_m=GRIPPER.stroke,
        finger_depth_m=GRIPPER.pad_size[2],
        gripper_open=np.full(2, 0.5 * GRIPPER.stroke),
        gripper_closed=np.zeros(2),
        gripper_force_n=GRIPPER_FORCE_N,
        continuous=CONTINUOUS.copy(),
        finger_speed_mps=GRIPPER.speed,
        original=ORIGINAL,
    )
