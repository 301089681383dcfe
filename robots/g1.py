"""Unitree G1 (29 dof, 33.3 kg): the second, smaller robot."""

from __future__ import annotations

from robots.spec import LegJoints, RobotSpec, SoleSpec

# The URDF's foot is four 5 mm spheres at x in [-0.05, 0.12], y in [-0.03, 0.03], z = -0.03 in
# the ankle roll link: the sole plane is 0.035 m under that link, the rectangle 0.17 x 0.06 m.
_SOLE_OFFSET_M = (0.035, 0.0, -0.035)

G1 = RobotSpec(
    name="g1",
    urdf="g1_description/urdf/g1_29dof_rev_1_0.urdf",
    soles=(
        SoleSpec("left", "left_sole", "left_ankle_roll_link", 0.17, 0.06, _SOLE_OFFSET_M),
        SoleSpec("right", "right_sole", "right_ankle_roll_link", 0.17, 0.06, _SOLE_OFFSET_M),
    ),
    torso_link="torso_link",
    legs=(
        LegJoints(
            "left_hip_pitch_joint",
            "left_knee_joint",
            "left_ankle_pitch_joint",
            "left_hip_roll_joint",
            "left_ankle_roll_joint",
        ),
        LegJoints(
            "right_hip_pitch_joint",
            "right_knee_joint",
            "right_ankle_pitch_joint",
            "right_hip_roll_joint",
            "right_ankle_roll_joint",
        ),
    ),
    # Torso, pelvis, and each upper arm (shoulder-to-elbow link).
    push_links=("torso_link", "pelvis", "left_shoulder_yaw_link", "right_shoulder_yaw_link"),
    # Unitree's nominal standing posture: knees bent, arms down.
    posture=(
        ("left_hip_pitch_joint", -0.312),
        ("left_knee_joint", 0.669),
        ("left_ankle_pitch_joint", -0.363),
        ("right_hip_pitch_joint", -0.312),
        ("right_knee_joint", 0.669),
        ("right_ankle_pitch_joint", -0.363),
        ("left_shoulder_roll_joint", 0.2),
        ("right_shoulder_roll_joint", -0.2),
        ("left_elbow_joint", 0.6),
        ("right_elbow_joint", 0.6),
    ),
    sole_friction=1.0,
    armature_kgm2=0.02,
    joint_damping_nms=0.5,
    pd_kp=300.0,
    pd_kd=30.0,
    # About half the standing CoM height (0.670 m), as Talos; lying, its CoM settles at
    # 0.16-0.20 m (measured).
    fall_height_m=0.34,
    # The URDF's pelvis IMU (Unitree also carries one in the torso; the pelvis one is the base's).
    imu_frame="imu_in_pelvis",
)
