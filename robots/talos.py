"""PAL Robotics Talos (``talos_reduced``: 32 actuated joints, 90.3 kg): the primary robot."""

from __future__ import annotations

from robots.spec import LegJoints, RobotSpec, SoleSpec

TALOS = RobotSpec(
    name="talos",
    urdf="talos_data/robots/talos_reduced.urdf",
    srdf="talos_data/srdf/talos.srdf",
    srdf_posture="half_sitting",
    # The SRDF's sole frames sit 0.107 m under the ankle; 0.20 x 0.13 m is the sole used by TSID.
    soles=(
        SoleSpec("left", "left_sole_link", "leg_left_6_link", 0.20, 0.13),
        SoleSpec("right", "right_sole_link", "leg_right_6_link", 0.20, 0.13),
    ),
    torso_link="torso_2_link",
    legs=(
        LegJoints("leg_left_3_joint", "leg_left_4_joint", "leg_left_5_joint", "leg_left_2_joint", "leg_left_6_joint"),
        LegJoints(
            "leg_right_3_joint", "leg_right_4_joint", "leg_right_5_joint", "leg_right_2_joint", "leg_right_6_joint"
        ),
    ),
    # Torso, pelvis, and each upper arm (shoulder-to-elbow link).
    push_links=("torso_2_link", "base_link", "arm_left_3_link", "arm_right_3_link"),
    sole_friction=1.0,
    armature_kgm2=0.1,
    joint_damping_nms=1.0,
    pd_kp=1500.0,
    pd_kd=180.0,
    # About half the standing CoM height (0.877 m): crossed at 1.5-2.5 m/s in the free descent and
    # never regained (1900 episodes). Lower levels sit among the heights a robot on the floor
    # bounces or lies at (0.19-0.39 m measured), which made the fall time a bounce's.
    fall_height_m=0.45,
    # The base link's frame: the reduced URDF's only IMU (imu_link) sits on the torso, behind two
    # torso joints; the robot carries its estimator's IMU in the base.
    imu_frame=None,
)
