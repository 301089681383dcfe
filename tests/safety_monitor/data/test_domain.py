"""The hardware-like domain's randomised plant: its CoM as MuJoCo reports it, and its config's refusals."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from models.mujoco_adapter import MujocoStateReader
from robots import G1, TALOS, RobotSpec
from robots.errors import InvalidConfigError
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.data.domain import HardwareLikeConfig, randomised_scene


@pytest.mark.parametrize("spec", [TALOS, G1], ids=lambda s: s.name)
def test_a_randomised_plants_com_is_its_masses_mean(spec: RobotSpec) -> None:
    """MuJoCo's subtree_com divides by subtree masses computed when the model was compiled: a plant
    whose masses were scaled afterwards read its CoM (scaled / nominal mass) times too high, +-2 cm
    at Talos's fall height, and every fall rule and label read that height."""
    nominal = build_scene(spec)
    q0 = standing_configuration(spec)
    for seed in range(3):
        scene, info = randomised_scene(nominal, HardwareLikeConfig(), np.random.default_rng(seed))
        assert abs(info["mass_scale_total"] - 1.0) > 1e-3  # the masses did change
        model = scene.model
        data = mujoco.MjData(model)
        MujocoStateReader(scene).write_configuration(data, q0)
        mujoco.mj_forward(model, data)
        mean = (model.body_mass[:, None] * data.xipos).sum(axis=0) / model.body_mass.sum()
        np.testing.assert_allclose(data.subtree_com[0], mean, atol=1e-12)
        np.testing.assert_allclose(data.subtree_com[scene.base_body_id], mean, atol=1e-12)
        assert model.body_subtreemass[0] == pytest.approx(model.body_mass.sum(), rel=1e-12)
    assert nominal.model.body_subtreemass[0] == pytest.approx(nominal.model.body_mass.sum(), rel=1e-12)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"mass_scale": 1.5}, "mass_scale"),
        ({"mass_scale": float("nan")}, "mass_scale"),
        ({"com_offset_scale": -0.1}, "com_offset_scale"),
        ({"friction_range": (-0.5, 0.1)}, "friction_range"),
        ({"friction_range": (1.2, 0.7)}, "friction_range"),
        ({"friction_range": (0.7,)}, "friction_range"),
        ({"torque_noise_nm": float("inf")}, "torque_noise_nm"),
        ({"latency_s": -0.002}, "latency_s"),
        ({"joint_velocity_noise_radps": "0.02"}, "joint_velocity_noise_radps"),
        ({"sensors": None}, "sensors"),
    ],
)
def test_the_hardware_like_config_refuses_nonsense_by_name(change: dict[str, object], field: str) -> None:
    with pytest.raises(InvalidConfigError) as refused:
        HardwareLikeConfig(**change)  # type: ignore[arg-type]
    assert refused.value.field == field
