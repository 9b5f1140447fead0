"""UR5 (CB3) with a Robotiq-2F-85-class parallel gripper, generated from published numbers.

Kinematics are the exact standard DH parameters of the UR5: joint ``i+1``'s origin in link
``i`` is ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` and every joint turns about its own z, so the URDF
and a numpy DH product agree to rounding. ``base_link`` is the DH base frame (z up; at
q = 0 the arm stretches along -x) and ``tool0`` the DH flange frame (z out of the flange).
Joint angles equal the UR controller's.

Collision shapes are cylinders sized like the real links: shoulder and elbow housings of
radius 0.06 m, upper arm 0.425 m and forearm 0.392 m long, wrist housings of radius
0.045 m. They sit at the real lateral offsets along the joint axes (upper arm 0.136 m,
forearm 0.016 m, wrist 1 0.109 m), which the DH chain folds into ``d4``. Link masses are
UR's (base 4.0 kg, links 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879 kg); inertias are those of
the shapes with these masses.

Limits: +-2 pi (elbow +-pi), 3.15 rad/s and 150 N m for joints 1-3, 3.2 rad/s and 28 N m
for joints 4-6. UR publishes no joint acceleration limit, so we choose 8 rad/s^2 for
joints 1-3: with the arm stretched and a 1 kg object the shoulder sees about 4 kg m^2 and
60 N m of gravity, so 150 N m allows about 23 rad/s^2 and 8 keeps a 3x margin for gravity
and for PyBullet's motors. Joints 4-6 move far less inertia (about 0.1 kg m^2, 28 N m
allows > 200 rad/s^2); 12 rad/s^2 reaches full wrist speed in 0.27 s and keeps retimed
trajectories smooth.

Gripper (Robotiq 2F-85 numbers): 0.9 kg (palm 0.8 kg, fingers 0.05 kg each), two
prismatic fingers of 0 .. 0.0425 m travel each (opening 0 .. 85 mm; closed = pads
touching), pads 22 x 8 x 37.5 mm (37.5 along the approach), pad centre 0.15 m from the
flange, finger force range 20-235 N with a 100 N default: with friction 0.9 on both pads
that holds 18 kg of weight, far above the heaviest object (1.13 kg), yet it stays low in
the range so boxes are not crushed. Robotiq's closing speed of up to 150 mm/s is read
as the rate of change of the opening, so each finger moves at up to 0.075 m/s (a full
close takes 0.57 s). The TCP (link ``tcp``) is the flange frame moved
0.15 m along its z: z approach, y closing. Back-off 0.075 m.

Home is REFERENCE's ``[0, -1.15, 0.9, -0.66, 0, 0]``. With these DH conventions it puts
the TCP at about (-0.63, -0.34, 0.52) m with the gripper pointing horizontally along -y
(wrist 2 at 0 keeps the flange axis horizontal); it is clear of the floor and of itself,
so we keep it.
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

DH_D = np.array([0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823])
DH_A = np.array([0.0, -0.425, -0.39225, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])

JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
LINKS = (
    "base_link",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
MASSES = (4.0, 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879)
LOWER = np.array([-2 * np.pi, -2 * np.pi, -np.pi, -2 * np.pi, -2 * np.pi, -2 * np.pi])
UPPER = -LOWER
MAX_VELOCITY = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
MAX_ACCELERATION = np.array([8.0, 8.0, 8.0, 12.0, 12.0, 12.0])
#: How the original system moved the UR5: MoveIt retimed every replan with velocity and
#: acceleration scaling 0.1 (0.315-0.32 rad/s), its joint limits gave no acceleration, so
#: the time parameterisation's default of about 1 rad/s^2 applied; its CANGRASP's joint
#: test took every joint within 0.1 rad of the planned pre-grasp IK (REFERENCE.md). Its
#: Table I ran OMPL through MoveIt, which interpolated paths to one state per 0.01 of the
#: joint space's extent (the sum of the joints' ranges).
ORIGINAL = OriginalExecution(
    max_velocity=0.1 * MAX_VELOCITY,
    max_acceleration=np.full(6, 1.0),
    cangrasp_joint_tol_rad=0.1,
    plan_segment_rad=0.01 * float(np.sum(UPPER - LOWER)),
    planner="ompl",
)
MAX_EFFORT = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
HOME = np.array([0.0, -1.15, 0.9, -0.66, 0.0, 0.0])

BACKOFF_M = 0.075
GRIPPER_FORCE_N = 100.0
SHOULDER_OFFSET = 0.13585
"""Lateral offset (m) of the upper arm along the joint-2 axis (UR's link drawings)."""
FOREARM_OFFSET = SHOULDER_OFFSET - 0.1197
"""Lateral offset (m) of the forearm: the elbow steps 0.1197 m back towards the base."""
ARM_RGBA = (0.75, 0.78, 0.82, 1.0)

GRIPPER = TwoFingerGripper(
    palm=(
        z_cylinder(0.0375, 0.0, 0.012),
        box((0.065, 0.09, 0.093), (0.0, 0.0, 0.0585)),
    ),
    palm_mass=0.8,
    finger_mass=0.05,
    mount_z=0.105,
    pad_size=(0.022, 0.008, 0.0375),
    pad_centre_z=0.15,
    stroke=0.085,
    force=GRIPPER_FORCE_N,
    speed=0.075,
)


def _link_shapes() -> list[tuple]:
    """Collision shapes of the seven arm links, each in its URDF link frame."""
    a2, a3 = DH_A[1], DH_A[2]
    d4, d5, d6 = DH_D[3], DH_D[4], DH_D[5]
    up, fore = SHOULDER_OFFSET, FOREARM_OFFSET
    return [
        (z_cylinder(0.075, 0.0, 0.025),),
        (z_cylinder(0.06, 0.025, DH_D[0] + 0.06),),
        (
            z_cylinder(0.06, 0.065, 0.2),
            segment_cylinder((-0.055, 0, up), (a2 + 0.055, 0, up), 0.05),
            z_cylinder(0.06, 0.07, 0.2, x=a2),
        ),
        (
            z_cylinder(0.055, -0.045, 0.065),
            segment_cylinder((-0.05, 0, fore), (a3 + 0.04, 0, fore), 0.04),
            z_cylinder(0.045, -0.03, 0.055, x=a3),
        ),
        (z_cylinder(0.045, d4 - 0.049, d4 + 0.045),),
        (z_cylinder(0.045, d5 - 0.045, d5 + 0.045),),
        (z_cylinder(0.04, 0.0497, d6 - 0.003),),
    ]


def ur5_urdf() -> str:
    """The UR5 + gripper URDF text (deterministic)."""
    shapes = _link_shapes()
    parts = [link_xml(LINKS[0], MASSES[0], shapes[0], rgba=ARM_RGBA)]
    for k, joint in enumerate(JOINTS):
        # joint k+1 sits at Tz(d_k) Tx(a_k) Rx(alpha_k) of the previous DH row
        xyz = (DH_A[k - 1], 0.0, DH_D[k - 1]) if k else (0.0, 0.0, 0.0)
        rpy = (DH_ALPHA[k - 1], 0.0, 0.0) if k else (0.0, 0.0, 0.0)
        limit = (LOWER[k], UPPER[k], MAX_EFFORT[k], MAX_VELOCITY[k])
        parts.append(link_xml(LINKS[k + 1], MASSES[k + 1], shapes[k + 1], rgba=ARM_RGBA))
        parts.append(joint_xml(joint, "revolute", LINKS[k], LINKS[k + 1], xyz, rpy, limit=limit))
    parts.append(link_xml("tool0", 0.0))
    parts.append(joint_xml("tool0_joint", "fixed", LINKS[-1], "tool0", (0, 0, DH_D[5])))
    parts += GRIPPER.xml("tool0", (0, 0, 0), (0, 0, 0))
    return robot_xml("ur5", parts)


def ur5_spec() -> RobotSpec:
    """The UR5 spec; writes (or reuses) its URDF in the cache."""
    return RobotSpec(
        name="ur5",
        urdf_path=cached_urdf("ur5", ur5_urdf()),
        base_link="base_link",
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
        continuous=np.zeros(6, dtype=bool),
        finger_speed_mps=GRIPPER.speed,
        ur_dh=(DH_D.copy(), DH_A.copy(), DH_ALPHA.copy()),
        original=ORIGINAL,
    )
