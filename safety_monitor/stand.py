"""Stand a robot in MuJoCo under a standing controller and summarise its balance figures."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from controller.posture_pd import PosturePD
from models.mujoco_adapter import MujocoStateReader
from models.whole_body import WholeBodyModel
from robots.errors import InvalidConfigError
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from robots.spec import RobotSpec


@dataclass(frozen=True)
class StandSummary:
    """Balance figures of a standing run, sampled every ``sample_period_s``."""

    robot: str
    mass_kg: float
    duration_s: float
    com_height_m: float  # final
    com_drift_m: float  # horizontal distance from the initial CoM at the end
    zmp_com_distance_max_m: float  # over the last half of the run
    zmp_margin_min_m: float  # over the last half of the run
    capture_point_margin_min_m: float
    support_area_m2: float
    sole_normal_forces_n: tuple[float, float]  # final, left and right
    stood: bool


def stand(spec: RobotSpec, duration_s: float = 3.0, sample_period_s: float = 0.01) -> StandSummary:
    """Run the posture controller for ``duration_s`` [s] from the nominal posture."""
    if not duration_s > 0:
        raise InvalidConfigError("duration_s must be positive", "duration_s")
    scene = build_scene(spec)
    model, data = scene.model, scene.make_data()
    body = WholeBodyModel(spec)
    reader = MujocoStateReader(scene)
    q0 = standing_configuration(spec, body.model)
    reader.write_configuration(data, q0, np.zeros(body.nv))
    mujoco.mj_forward(model, data)
    controller = PosturePD(body.model, q0, spec.pd_kp, spec.pd_kd)
    start = body.update(reader.read(data))
    steps = round(duration_s / model.opt.timestep)
    every = max(1, round(sample_period_s / model.opt.timestep))
    samples = []
    for k in range(steps):
        q, v = reader.configuration(data), reader.velocity(data)
        data.ctrl[scene.actuator_ids] = controller.torques(q, v)
        mujoco.mj_step(model, data)
        if (k + 1) % every == 0 and k >= steps // 2:
            samples.append(body.update(reader.read(data)))
    end = samples[-1] if samples else body.update(reader.read(data))
    return StandSummary(
        robot=spec.name,
        mass_kg=body.mass_kg,
        duration_s=duration_s,
        com_height_m=float(end.com_in_midsole[2]),
        com_drift_m=float(np.linalg.norm(end.com[:2] - start.com[:2])),
        zmp_com_distance_max_m=max(float(np.linalg.norm(s.zmp[:2] - s.com[:2])) for s in samples),
        zmp_margin_min_m=min(s.zmp_margin_m for s in samples),
        capture_point_margin_min_m=min(s.capture_point_margin_m for s in samples),
        support_area_m2=end.support_polygon.area_m2,
        sole_normal_forces_n=(float(end.sole_normal_forces_n[0]), float(end.sole_normal_forces_n[1])),
        stood=bool(end.com_in_midsole[2] > spec.fall_height_m),
    )
