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
    """Each Pinocchio joint's position and velocity land on MuJoCo's joint of the same name: a
    distinct value per joint written through the adapter, read back by name on MuJoCo's side."""
    from robots.pinocchio_model import actuated_joint_names

    scene = build_scene(spec)
    model = scene.model
    body = WholeBodyModel(spec)
    names = actuated_joint_names(body.model)
    assert list(scene.joint_names) == list(names)
    data = scene.make_data()
    reader = MujocoStateReader(scene)
    q = pin.neutral(body.model)
    v = np.zeros(body.nv)
    q[7:] = 0.001 * np.arange(1, len(names) + 1)
    v[6:] = -0.01 * np.arange(1, len(names) + 1)
    reader.write_configuration(data, q, v)
    for k, name in enumerate(names):
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert joint >= 0, name
        pin_joint = body.model.joints[body.model.getJointId(name)]
        assert data.qpos[model.jnt_qposadr[joint]] == q[pin_joint.idx_q] == 0.001 * (k + 1), name
        assert data.qvel[model.jnt_dofadr[joint]] == v[pin_joint.idx_v] == -0.01 * (k + 1), name
