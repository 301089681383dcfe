"""The recorded columns of a trajectory: names, units, shapes. One schema, documented here.

Scalar columns are float64; vector columns are fixed-size lists of float64. Names carry their
units. Positions and velocities of the features are in the mid-sole frame (x forward, z up).
"""

from __future__ import annotations

from models.features import ALL_FEATURES

# 2.1: the state the controller and monitor ran on ("state" in info.json and each episode's
# metadata); data sets run on the estimate also record the truth (true_q, true_v, true_com). A 2.0
# data set is read as one on the true state: its columns are those of 2.1's.
# 2.0: the frontal-plane features (CoM y and its velocity, torso roll and its rate, hip and
# ankle roll angles, rates and torques, the contact point's y) and per-fault azimuths and pushed
# links in the episode metadata. 1.1: the mid-sole frame's heading is the floating base's; Talos
# and G1 fall heights 0.45 m and 0.34 m. Older data sets are refused, not reinterpreted.
FORMAT_VERSION = "2.1"
READABLE_VERSIONS = ("2.0", "2.1")

INDEX_COLUMNS = ("episode_index", "frame_index")  # int64
EXTRA_SCALARS = (
    "com_height_m",  # world z of the CoM (the fall criterion)
    "zmp_margin_m",
    "capture_point_margin_m",  # also a feature (omni-cp): it keeps its place in the files
    "applied_force_x_n",
    "applied_force_y_n",
    "applied_force_z_n",
)
# The scalar columns in their order in the files (a data set's shards must agree on it).
SCALAR_COLUMNS: tuple[str, ...] = (
    "time_s",
    *(f for f in ALL_FEATURES if f not in EXTRA_SCALARS),
    *EXTRA_SCALARS,
)


def vector_columns(nq: int, nv: int, estimated: bool = False) -> dict[str, int]:
    """Vector columns and their sizes for a robot with configuration size nq, velocity size nv.

    Every column but the true_* ones is what the controller and monitor saw: the estimate on an
    ``estimated`` data set, which also records the simulator's truth beside it."""
    truth = {"true_q": nq, "true_v": nv, "true_com": 3} if estimated else {}
    return {
        "q": nq,  # Pinocchio convention
        "v": nv,
        "tau": nv - 6,  # applied joint torques [N m], Pinocchio joint order
        "sole_wrenches": 12,  # left then right [fx fy fz tx ty tz] in the sole frame
        "com": 3,  # world frame [m]
        "zmp": 3,
        "capture_point": 2,
        "contact_point": 3,
        **truth,
    }
