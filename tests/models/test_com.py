"""Pinocchio's CoM and CoM velocity against MuJoCo's, through the adapter: proves the mapping."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from models.mujoco_adapter import MujocoStateReader
from models.whole_body import WholeBodyModel
from robots import RobotSpec
from robots.scene import build_scene


def _random_state(body: WholeBodyModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    model = body.model
    lower = np.clip(model.lowerPositionLimit, -3, 3)
    upper = np.clip(model.upperPositionLimit, -3, 3)
    q = lower + rng.random(body.nq) * (upper - lower)
    q[:3] = rng.normal(size=3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs()
    v = rng.normal(size=body.nv)
    return q, v


def test_com_position_and_velocity_match_mujoco(spec: RobotSpec) -> None:
    scene = build_scene(spec)
    data = scene.make_data()
    reader = MujocoStateReader(scene)
    body = WholeBodyModel(spec)
    rng = np.random.default_rng(7)
    for _ in range(60):
        q, v = _random_state(body, rng)
        reader.write_configuration(data, q, v)
        mujoco.mj_forward(scene.model, data)
        mujoco.mj_subtreeVel(scene.model, data)
        # The reader's round trip must give back exactly the Pinocchio state.
        np.testing.assert_allclose(reader.configuration(data), q, atol=1e-12)
        np.testing.assert_allclose(reader.velocity(data), v, atol=1e-12)
        com = pin.centerOfMass(body.model, body.data, q, v)
        np.testing.assert_allclose(com, data.subtree_com[scene.base_body_id], atol=1e-6)
        np.testing.assert_allclose(body.data.vcom[0], data.subtree_linvel[scene.base_body_id], atol=1e-6)


def test_joint_order_is_matched_by_name(spec: RobotSpec) -> None:
    scene = build_scene(spec)
    model = scene.model
    for name, adr in zip(scene.joint_names, scene.qpos_adr, strict=True):
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.jnt_qposadr[joint] == adr
