"""The mid-sole frame's heading: the floating base's, robust to pitch, roll and feet that spin apart."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from models.feature_extractor import FeatureExtractor
from models.features import ALL_FEATURES, all_features
from models.linalg import heading_rad
from models.state import RobotState
from models.whole_body import WholeBodyModel
from robots import RobotSpec
from robots.pinocchio_model import standing_configuration

_HIP_YAW = {"talos": ("leg_left_1_joint", "leg_right_1_joint"), "g1": ("left_hip_yaw_joint", "right_hip_yaw_joint")}


def _rz(a: float) -> np.ndarray:
    return np.array(pin.rpy.rpyToMatrix(0.0, 0.0, a))


def test_heading_is_the_yaw_whatever_the_pitch_or_roll() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        yaw, tilt = rng.uniform(-3.1, 3.1), rng.uniform(-3.0, 3.0)
        pitched = _rz(yaw) @ pin.rpy.rpyToMatrix(0.0, tilt, 0.0)
        rolled = _rz(yaw) @ pin.rpy.rpyToMatrix(tilt, 0.0, 0.0)
        for rotation in (pitched, rolled):
            assert math.isclose(heading_rad(rotation), yaw, abs_tol=1e-9)
            assert math.isclose(heading_rad(rotation.tolist()), yaw, abs_tol=1e-9)
    # The x axis's heading, the usual shortcut, turns by pi once the pitch passes 90 deg.
    over = _rz(0.3) @ pin.rpy.rpyToMatrix(0.0, 2.0, 0.0)
    assert math.isclose(abs(math.atan2(over[1, 0], over[0, 0]) - 0.3), math.pi, abs_tol=1e-9)


def _state(spec: RobotSpec, body: WholeBodyModel, base_yaw: float, hip_yaw: tuple[float, float]) -> RobotState:
    q = standing_configuration(spec, body.model)
    q[3:7] = pin.Quaternion(_rz(base_yaw)).coeffs()
    for name, angle in zip(_HIP_YAW[spec.name], hip_yaw, strict=True):
        q[body.model.joints[body.model.getJointId(name)].idx_q] = angle
    nv, nu = body.nv, body.nv - 6
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 200.0
    return RobotState(0.0, q, np.zeros(nv), wrenches, np.zeros(nu))


def test_feet_spinning_apart_leave_the_frame_where_the_base_heads(spec: RobotSpec) -> None:
    # Seen in falling episodes: one foot yawed by about +110 deg, the other by about -70 deg.
    # The soles' mean heading is then ill-defined and flipped by pi between samples.
    body, lean = WholeBodyModel(spec), FeatureExtractor(spec)
    sagittal = np.array([body.joint_index(j) for j in spec.sagittal_joints])
    frontal = np.array([body.joint_index(j) for j in spec.frontal_joints])
    out = np.empty(len(ALL_FEATURES))
    for splay in ((0.0, 0.0), (1.9, -1.2), (1.95, -1.15), (-1.2, 1.9)):
        state = _state(spec, body, 0.4, splay)
        balance = body.update(state)
        assert math.isclose(balance.midsole_yaw_rad, 0.4, abs_tol=1e-9), splay
        expected = all_features(balance, state.tau[sagittal], state.tau[frontal])
        np.testing.assert_allclose(
            lean.extract(state.q, state.v, state.sole_wrenches, state.tau, out), expected, atol=1e-9
        )
    # The CoM's forward offset moves smoothly with the splay: no jump between nearby splays.
    xs = [body.update(_state(spec, body, 0.4, (a, -a + 0.7))).com_in_midsole[0] for a in np.linspace(1.6, 2.0, 9)]
    assert np.max(np.abs(np.diff(xs))) < 0.02
