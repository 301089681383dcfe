"""The fall predictor's feature vectors, from a balance state and the joint torques.

Two feature sets. ``sagittal`` is the paper's (eq. 1): CoM minus mid-sole point in x and z, CoM
velocity in x and z (mid-sole frame), torso pitch and its rate, hip/knee/ankle pitch angle and rate
of each leg; the lead-time components add the pitch torques and the contact point's x. ``omni``
sees the frontal plane too: the CoM and its velocity along both horizontal axes, torso roll and its
rate, hip and ankle roll angles, rates and torques, the contact point in x and y. ``omni-cp`` adds
the capture point's signed distance to the support polygon (positive inside), the quantity the
capture-point rule thresholds: the CNN did not learn it from the CoM and its velocity (validation
of that choice: docs/experiments.md). Every feature is in :data:`ALL_FEATURES`, what the recorder
and the monitor compute; a feature set is a selection of its columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.whole_body import BalanceState
from robots.errors import InvalidConfigError

_LEG_JOINTS = tuple(f"{side}_{joint}" for side in ("left", "right") for joint in ("hip", "knee", "ankle"))
_ROLL_JOINTS = tuple(f"{side}_{joint}" for side in ("left", "right") for joint in ("hip", "ankle"))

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

OMNI_CLASSIFIER_FEATURES: tuple[str, ...] = (
    "com_x_m",
    "com_y_m",
    "com_z_m",
    "com_vel_x_mps",
    "com_vel_y_mps",
    "com_vel_z_mps",
    "torso_pitch_rad",
    "torso_roll_rad",
    "torso_pitch_rate_radps",
    "torso_roll_rate_radps",
    *(f"{j}_pitch_rad" for j in _LEG_JOINTS),
    *(f"{j}_pitch_rate_radps" for j in _LEG_JOINTS),
    *(f"{j}_roll_rad" for j in _ROLL_JOINTS),
    *(f"{j}_roll_rate_radps" for j in _ROLL_JOINTS),
)
OMNI_LEAD_TIME_FEATURES: tuple[str, ...] = (
    *OMNI_CLASSIFIER_FEATURES,
    *(f"{j}_pitch_torque_nm" for j in _LEG_JOINTS),
    *(f"{j}_roll_torque_nm" for j in _ROLL_JOINTS),
    "contact_point_x_m",
    "contact_point_y_m",
)
CAPTURE_POINT_FEATURES: tuple[str, ...] = ("capture_point_margin_m",)
OMNI_CP_CLASSIFIER_FEATURES: tuple[str, ...] = (*OMNI_CLASSIFIER_FEATURES, *CAPTURE_POINT_FEATURES)
OMNI_CP_LEAD_TIME_FEATURES: tuple[str, ...] = (
    *OMNI_CP_CLASSIFIER_FEATURES,
    *OMNI_LEAD_TIME_FEATURES[len(OMNI_CLASSIFIER_FEATURES) :],
)
# Every feature a set uses, in the order the recorder and the monitor compute them.
ALL_FEATURES: tuple[str, ...] = (*OMNI_LEAD_TIME_FEATURES, *CAPTURE_POINT_FEATURES)


@dataclass(frozen=True)
class FeatureSet:
    """The critical-fault classifier's features and the lead-time components' (the classifier's
    first, then the extra ones), by name."""

    name: str
    classifier: tuple[str, ...]
    lead_time: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.lead_time[: len(self.classifier)] != self.classifier:
            raise InvalidConfigError("lead-time features must start with the classifier's", "features")
        unknown = [f for f in self.lead_time if f not in ALL_FEATURES]
        if unknown:
            raise InvalidConfigError(f"unknown features {unknown}", "features")

    @property
    def lead_time_columns(self) -> np.ndarray:
        """Positions of the lead-time features in :data:`ALL_FEATURES`."""
        return np.array([ALL_FEATURES.index(f) for f in self.lead_time])


FEATURE_SETS: dict[str, FeatureSet] = {
    "sagittal": FeatureSet("sagittal", CLASSIFIER_FEATURES, LEAD_TIME_FEATURES),
    "omni": FeatureSet("omni", OMNI_CLASSIFIER_FEATURES, OMNI_LEAD_TIME_FEATURES),
    "omni-cp": FeatureSet("omni-cp", OMNI_CP_CLASSIFIER_FEATURES, OMNI_CP_LEAD_TIME_FEATURES),
}


def feature_set(name: str) -> FeatureSet:
    """The feature set called ``name``; a clear error naming the field otherwise."""
    if not isinstance(name, str) or name not in FEATURE_SETS:  # a list raised a bare TypeError
        raise InvalidConfigError(f"unknown feature set {name!r}; use one of {', '.join(FEATURE_SETS)}", "feature_set")
    return FEATURE_SETS[name]


def all_features(balance: BalanceState, sagittal_tau_nm: np.ndarray, frontal_tau_nm: np.ndarray) -> np.ndarray:
    """:data:`ALL_FEATURES` of one state. ``sagittal_tau_nm``: hip, knee and ankle pitch torques of
    the left then right leg; ``frontal_tau_nm``: hip and ankle roll torques, left then right. The
    contact point is in the mid-sole frame."""
    c, v = balance.com_in_midsole, balance.com_velocity_in_midsole
    yaw = balance.midsole_yaw_rad
    cos, sin = np.cos(yaw), np.sin(yaw)
    offset = balance.contact_point - balance.midsole
    contact = (cos * offset[0] + sin * offset[1], -sin * offset[0] + cos * offset[1])
    return np.concatenate(
        (
            (c[0], c[1], c[2], v[0], v[1], v[2]),
            (balance.torso_pitch_rad, balance.torso_roll_rad),
            (balance.torso_pitch_rate_radps, balance.torso_roll_rate_radps),
            balance.sagittal_q_rad,
            balance.sagittal_v_radps,
            balance.frontal_q_rad,
            balance.frontal_v_radps,
            np.asarray(sagittal_tau_nm),
            np.asarray(frontal_tau_nm),
            contact,
            (balance.capture_point_margin_m,),
        )
    )
