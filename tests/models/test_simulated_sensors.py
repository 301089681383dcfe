"""The scene's IMU and the simulated sensors, against MuJoCo's state and against physics."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from models.mujoco_adapter import MujocoStateReader
from models.sensor_readings import SensorReadings
from models.simulated_sensors import HARDWARE_LIKE_SENSORS, IDEAL_SENSORS, SensorNoise, SimulatedSensors
from robots import RobotSpec
from robots.errors import InvalidConfigError, InvalidStateError
from robots.pinocchio_model import build_pinocchio_model, standing_configuration
from robots.scene import build_scene


def _moving_data(spec: RobotSpec, seed: int = 0) -> tuple[mujoco.MjData, np.ndarray, np.ndarray]:
    """A robot in the air with a random twist and joint velocities, stepped once; the state
    before the step (which MuJoCo's sensors describe) is returned beside the data."""
    scene = build_scene(spec)
    data = scene.make_data()
    rng = np.random.default_rng(seed)
    q = standing_configuration(spec)
    q[2] += 1.0
    rotation = pin.rpy.rpyToMatrix(*rng.uniform(-0.3, 0.3, 3))
    q[3:7] = pin.Quaternion(rotation).coeffs()
    v = np.concatenate((rng.normal(0, 0.5, 6), rng.normal(0, 0.3, len(q) - 7)))
    MujocoStateReader(scene).write_configuration(data, q, v)
    before_qpos, before_qvel = data.qpos.copy(), data.qvel.copy()
    mujoco.mj_step(scene.model, data)
    return data, before_qpos, before_qvel


def test_ideal_imu_reads_the_base_orientation_and_angular_velocity(spec: RobotSpec) -> None:
    data, qpos, qvel = _moving_data(spec)
    scene = build_scene(spec)
    readings = SimulatedSensors(scene).read(data)
    # The IMU is on the base with the frame's rotation (identity for both robots).
    imu_in_base = np.eye(3)
    if spec.imu_frame is not None:
        model = build_pinocchio_model(spec)
        imu_in_base = model.frames[model.getFrameId(spec.imu_frame)].placement.rotation
    base = pin.Quaternion(np.array([qpos[4], qpos[5], qpos[6], qpos[3]])).matrix()
    imu = pin.Quaternion(readings.imu_orientation).matrix()
    np.testing.assert_allclose(imu, base @ imu_in_base, atol=1e-9)
    np.testing.assert_allclose(readings.imu_angular_velocity_radps, imu_in_base.T @ qvel[3:6], atol=1e-9)
    np.testing.assert_allclose(readings.joint_positions_rad, data.qpos[scene.qpos_adr])
    np.testing.assert_allclose(readings.joint_velocities_radps, data.qvel[scene.dof_adr])


def test_the_accelerometer_reads_zero_in_free_fall_and_the_site_acceleration_otherwise(spec: RobotSpec) -> None:
    """Physics, not MuJoCo's word: a robot falling freely from rest feels no specific force; a
    tumbling one feels its IMU site's acceleration (finite differences of the site's world
    velocity) minus gravity, in the IMU frame."""
    scene = build_scene(spec)
    data = scene.make_data()
    q = standing_configuration(spec)
    q[2] += 2.0
    MujocoStateReader(scene).write_configuration(data, q, np.zeros(len(q) - 1))
    mujoco.mj_step(scene.model, data)
    np.testing.assert_allclose(SimulatedSensors(scene).read(data).imu_specific_force_mps2, 0.0, atol=1e-6)

    data, _, _ = _moving_data(spec, seed=1)
    sensors = SimulatedSensors(scene)
    velocity = np.zeros(6)

    def site_velocity() -> np.ndarray:
        mujoco.mj_objectVelocity(scene.model, data, mujoco.mjtObj.mjOBJ_SITE, scene.imu_site_id, velocity, 0)
        return velocity[3:].copy()

    mujoco.mj_forward(scene.model, data)
    before = site_velocity()
    mujoco.mj_step(scene.model, data)  # its sensors: the state the step started from
    readings = sensors.read(data)
    mujoco.mj_forward(scene.model, data)
    acceleration = (site_velocity() - before) / scene.model.opt.timestep
    rotation = pin.Quaternion(readings.imu_orientation).matrix()
    expected = rotation.T @ (acceleration - np.array([0.0, 0.0, -9.81]))
    np.testing.assert_allclose(readings.imu_specific_force_mps2, expected, atol=0.05 * np.linalg.norm(expected))


def test_noise_is_seeded_and_has_the_configured_spread() -> None:
    from robots import TALOS

    scene = build_scene(TALOS)
    data, _, _ = _moving_data(TALOS)
    noise = dataclasses.replace(HARDWARE_LIKE_SENSORS, latency_s=0.0)
    first = [SimulatedSensors(scene, noise, np.random.default_rng(3)).read(data) for _ in range(2)]
    np.testing.assert_array_equal(first[0].imu_angular_velocity_radps, first[1].imu_angular_velocity_radps)
    np.testing.assert_array_equal(first[0].sole_wrenches, first[1].sole_wrenches)
    sensors = SimulatedSensors(scene, noise, np.random.default_rng(4))
    ideal = SimulatedSensors(scene).read(data)
    gyro = np.array([sensors.read(data).imu_angular_velocity_radps for _ in range(4000)])
    # The data's time does not move: the bias does not walk, the spread is the white noise's.
    assert np.std(gyro - ideal.imu_angular_velocity_radps, axis=0) == pytest.approx(
        [noise.gyro_noise_radps] * 3, rel=0.1
    )
    joints = np.array([sensors.read(data).joint_positions_rad for _ in range(200)])
    steps = joints / noise.encoder_resolution_rad
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # quantised


def test_readings_come_latency_late() -> None:
    from robots import TALOS

    scene = build_scene(TALOS)
    data = scene.make_data()
    sensors = SimulatedSensors(scene, dataclasses.replace(IDEAL_SENSORS, latency_s=0.002))
    times = []
    for _ in range(6):
        mujoco.mj_step(scene.model, data)
        times.append(sensors.read(data).time_s)
    np.testing.assert_allclose(times, [0.001, 0.001, 0.001, 0.002, 0.003, 0.004], atol=1e-12)


def test_noisy_sensors_need_a_seed_and_noise_must_be_sane() -> None:
    from robots import TALOS

    with pytest.raises(InvalidConfigError) as err:
        SimulatedSensors(build_scene(TALOS), HARDWARE_LIKE_SENSORS)
    assert err.value.field == "rng"
    with pytest.raises(InvalidConfigError) as err:
        SensorNoise(gyro_noise_radps=-1.0)
    assert err.value.field == "gyro_noise_radps"
    with pytest.raises(InvalidConfigError) as err:
        SensorNoise(latency_s=float("nan"))
    assert err.value.field == "latency_s"
    # A seed where the generator belongs, a dict for the noise: an AttributeError or a TypeError.
    for kwargs, field in (({"rng": 7}, "rng"), ({"noise": {"gyro_noise_radps": 0.1}}, "noise")):
        with pytest.raises(InvalidConfigError) as err:
            SimulatedSensors(build_scene(TALOS), **kwargs)  # type: ignore[arg-type]
        assert err.value.field == field


def _readings(nj: int, **changes: object) -> SensorReadings:
    base = SensorReadings(
        0.0,
        np.array([0.0, 0.0, 0.0, 1.0]),
        np.zeros(3),
        np.array([0.0, 0.0, 9.81]),
        np.zeros(nj),
        np.zeros(nj),
        np.zeros(nj),
        np.zeros((2, 6)),
    )
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("imu_orientation", np.array([0.0, 0.0, 0.0, 2.0])),
        ("imu_orientation", np.array([0, 0, 0, 1])),
        ("imu_angular_velocity_radps", np.array([0.0, np.nan, 0.0])),
        ("imu_specific_force_mps2", np.zeros(4)),
        ("joint_positions_rad", np.zeros(5)),
        ("joint_velocities_radps", np.array([True] * 7)),
        ("sole_wrenches", np.full((2, 6), np.inf)),
        ("time_s", float("nan")),
    ],
)
def test_bad_readings_are_refused_naming_the_field(field: str, value: object) -> None:
    readings = _readings(7, **{field: value})
    with pytest.raises(InvalidStateError) as err:
        readings.validate(7)
    assert err.value.field == field
    _readings(7).validate(7)
