"""The paper's feature vectors, from a balance state and the joint torques.

Critical-fault classifier (paper eq. 1): CoM minus mid-sole point in x and z, CoM velocity in x
and z (both in the mid-sole frame), torso pitch and its rate, hip/knee/ankle pitch angle and rate
of each leg. The lead-time components add hip/knee/ankle pitch torques and the contact point.
"""

from __future__ import annotations

import numpy as np

from models.whole_body import BalanceState

_LEG_JOINTS = tuple(f"{side}_{joint}" for side in ("left", "right") for joint in ("hip", "knee", "ankle"))

CLASSIFIER_FEATURES: tuple[str, ...] = (
    "com_x_m",
    "com_z_m",
    "com_vel_x_mps",
    "com_vel_z_mps",
    "torso_pitch_rad",
    "torso_pitch_rate_radps",
    *(f"{j}_pitch_rad" for j in _LEG_JOINTS),
    *(f"{j}_pitch_rate_radps" for j in _LEG_JOINTS),
)
LEAD_TIME_EXTRA_FEATURES: tuple[str, ...] = (
    *(f"{j}_pitch_torque_nm" for j in _LEG_JOINTS),
    "contact_point_x_m",
)
LEAD_TIME_FEATURES: tuple[str, ...] = CLASSIFIER_FEATURES + LEAD_TIME_EXTRA_FEATURES


def classifier_features(balance: BalanceState) -> np.ndarray:
    """The critical-fault classifier's features, in ``CLASSIFIER_FEATURES`` order."""
    c, v = balance.com_in_midsole, balance.com_velocity_in_midsole
    return np.concatenate(
        (
            (c[0], c[2], v[0], v[2], balance.torso_pitch_rad, balance.torso_pitch_rate_radps),
            balance.sagittal_q_rad,
            balance.sagittal_v_radps,
        )
    )


def lead_time_features(balance: BalanceState, sagittal_tau_nm: np.ndarray) -> np.ndarray:
    """The lead-time components' features, in ``LEAD_TIME_FEATURES`` order.

    ``sagittal_tau_nm`` are the hip, knee and ankle pitch torques of the left then right leg; the
    contact point's x is in the mid-sole frame.
    """
    yaw = balance.midsole_yaw_rad
    offset = balance.contact_point - balance.midsole
    contact_x = np.cos(yaw) * offset[0] + np.sin(yaw) * offset[1]
    return np.concatenate((classifier_features(balance), np.asarray(sagittal_tau_nm), (contact_x,)))
