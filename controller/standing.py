"""Settle a robot in its MuJoCo scene under gravity compensation + joint PD (no QP)."""

from __future__ import annotations

import mujoco
import numpy as np

from controller.posture_pd import PosturePD
from models.mujoco_adapter import MujocoStateReader
from models.whole_body import WholeBodyModel
from robots import RobotSpec
from robots.pinocchio_model import standing_configuration
from robots.scene import Scene, build_scene


def settle(spec: RobotSpec, duration_s: float) -> tuple[Scene, mujoco.MjData, MujocoStateReader, WholeBodyModel]:
    """Stand ``spec`` under gravity compensation + joint PD for ``duration_s``."""
    scene = build_scene(spec)
    data = scene.make_data()
    body = WholeBodyModel(spec)
    reader = MujocoStateReader(scene)
    q0 = standing_configuration(spec, body.model)
    reader.write_configuration(data, q0, np.zeros(body.nv))
    mujoco.mj_forward(scene.model, data)
    pd = PosturePD(body.model, q0, spec.pd_kp, spec.pd_kd)
    for _ in range(round(duration_s / scene.model.opt.timestep)):
        data.ctrl[scene.actuator_ids] = pd.torques(reader.configuration(data), reader.velocity(data))
        mujoco.mj_step(scene.model, data)
    return scene, data, reader, body
