"""The robot's sensors in the MuJoCo scene: IMU, joint encoders, torque sensing, sole F/T.

:class:`SimulatedSensors` reads :class:`~models.sensor_readings.SensorReadings` from ``MjData``
and adds :class:`SensorNoise`. The IMU is the scene's (``robots.scene``: MuJoCo orientation,
gyro and accelerometer sensors on a site at ``spec.imu_frame``). MuJoCo computes sensors at the
start of a step, so after ``mj_step`` they hold the state one plant step (1 ms) old: an IMU on a
1 kHz bus. Encoders read ``qpos`` and ``qvel`` (the state after the step); the sole wrenches are
the contact wrenches (:class:`~models.mujoco_adapter.MujocoStateReader`), as an ankle F/T sensor
moved to the sole and compensated for the foot's weight would give them, from the step's own
contact solve at the pose before it: one plant step old, as the IMU; torques are the applied ones.

Noise: white noise on everything; the gyro's and accelerometer's biases start at a random value
and random-walk; the IMU's orientation output (its own attitude filter's) carries a constant
tilt error and white noise; encoders are quantised; the F/T sensors have a constant offset. All
draws come from the ``rng`` given, in a fixed order: the same seed gives the same readings.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np

from models.mujoco_adapter import MujocoStateReader
from models.sensor_readings import SensorReadings
from robots.errors import InvalidConfigError
from robots.numbers import finite_float
from robots.scene import Scene


@dataclass(frozen=True)
class SensorNoise:
    """Noise figures (standard deviations unless said; 0 turns a term off).

    orientation_tilt_rad: the orientation output's constant roll and pitch error, drawn once per
        run from N(0, s) [rad]; orientation_noise_rad: its white noise per axis [rad].
    gyro_noise_radps, gyro_bias_radps, gyro_bias_walk_radps_per_sqrt_s: white noise, initial
        bias, bias random walk [rad/s, rad/s, rad/s/sqrt(s)].
    accelerometer_noise_mps2, accelerometer_bias_mps2, accelerometer_bias_walk_mps2_per_sqrt_s:
        the same for the accelerometer [m/s^2, m/s^2, m/s^2/sqrt(s)].
    encoder_resolution_rad: quantisation step of the joint encoders [rad] (0: none).
    joint_position_noise_rad, joint_velocity_noise_radps, joint_torque_noise_nm: white noise.
    force_noise_n, force_offset_n, moment_noise_nm, moment_offset_nm: sole F/T white noise and
        constant offset (drawn once per run) of forces [N] and moments [N m].
    latency_s: every reading is this late (a multiple of the read period is exact) [s].
    """

    orientation_tilt_rad: float = 0.0
    orientation_noise_rad: float = 0.0
    gyro_noise_radps: float = 0.0
    gyro_bias_radps: float = 0.0
    gyro_bias_walk_radps_per_sqrt_s: float = 0.0
    accelerometer_noise_mps2: float = 0.0
    accelerometer_bias_mps2: float = 0.0
    accelerometer_bias_walk_mps2_per_sqrt_s: float = 0.0
    encoder_resolution_rad: float = 0.0
    joint_position_noise_rad: float = 0.0
    joint_velocity_noise_radps: float = 0.0
    joint_torque_noise_nm: float = 0.0
    force_noise_n: float = 0.0
    force_offset_n: float = 0.0
    moment_noise_nm: float = 0.0
    moment_offset_nm: float = 0.0
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (finite_float(value) is not None and value >= 0):
                raise InvalidConfigError(f"{name} must be a finite number >= 0", name)


IDEAL_SENSORS = SensorNoise()

# Figures of the hardware-like domain: an industrial MEMS IMU at 1 kHz (gyro noise density about
# 0.01 deg/s/sqrt(Hz) -> 0.005 rad/s per sample, accelerometer about 80 ug/sqrt(Hz) -> 0.02 m/s^2;
# its attitude output good to a few tenths of a degree), the joint noise of the hardware-like
# domain's former noisy state (5e-4 rad, 0.02 rad/s: encoders behind flexible transmissions) on
# 17-bit encoders, and six-axis F/T sensors with newton-level noise and offsets.
HARDWARE_LIKE_SENSORS = SensorNoise(
    orientation_tilt_rad=0.003,
    orientation_noise_rad=0.001,
    gyro_noise_radps=0.005,
    gyro_bias_radps=0.002,
    gyro_bias_walk_radps_per_sqrt_s=1e-4,
    accelerometer_noise_mps2=0.02,
    accelerometer_bias_mps2=0.05,
    accelerometer_bias_walk_mps2_per_sqrt_s=1e-3,
    encoder_resolution_rad=2 * math.pi / 2**17,
    joint_position_noise_rad=5e-4,
    joint_velocity_noise_radps=0.02,
    force_noise_n=2.0,
    force_offset_n=3.0,
    moment_noise_nm=0.2,
    moment_offset_nm=0.3,
    latency_s=0.002,
)


class SimulatedSensors:
    """Reads noisy :class:`SensorReadings` from a scene's ``MjData``; call :meth:`reset` per run."""

    def __init__(self, scene: Scene, noise: SensorNoise = IDEAL_SENSORS, rng: np.random.Generator | None = None):
        if not isinstance(noise, SensorNoise):
            raise InvalidConfigError(f"noise must be a SensorNoise, got {type(noise).__name__}", "noise")
        if rng is not None and not isinstance(rng, np.random.Generator):  # a seed given as the rng
            raise InvalidConfigError(
                f"rng must be a numpy Generator (np.random.default_rng(seed)), got {type(rng).__name__}", "rng"
            )
        if rng is None and dataclasses.replace(noise, latency_s=0.0) != IDEAL_SENSORS:
            raise InvalidConfigError("noisy sensors need an rng (a seed)", "rng")
        self.scene = scene
        self.noise = noise
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.reader = MujocoStateReader(scene)
        self.nj = len(scene.joint_names)
        self._buffer: deque[SensorReadings] = deque()
        self._last_time_s: float | None = None
        self._quat = np.zeros(4)
        self._error = np.zeros(4)
        self._wrench_sigma = np.array([[noise.force_noise_n] * 3 + [noise.moment_noise_nm] * 3] * 2)
        self.reset()

    def reset(self) -> None:
        """Draw this run's biases, tilt and offsets; empty the latency buffer."""
        n, rng = self.noise, self.rng
        tilt = np.array([*rng.normal(0.0, 1.0, 2) * n.orientation_tilt_rad, 0.0])
        self._tilt = np.zeros(4)  # w x y z
        angle = float(np.linalg.norm(tilt))
        mujoco.mju_axisAngle2Quat(self._tilt, tilt / angle if angle > 0 else np.array([1.0, 0.0, 0.0]), angle)
        self._gyro_bias = rng.normal(0.0, 1.0, 3) * n.gyro_bias_radps
        self._accelerometer_bias = rng.normal(0.0, 1.0, 3) * n.accelerometer_bias_mps2
        offsets = rng.normal(0.0, 1.0, (2, 6))
        offsets[:, :3] *= n.force_offset_n
        offsets[:, 3:] *= n.moment_offset_nm
        self._ft_offset = offsets
        self._buffer.clear()
        self._last_time_s = None

    def read(self, data: mujoco.MjData) -> SensorReadings:
        """This tick's readings (``latency_s`` late)."""
        reading = self._measure(data)
        self._buffer.append(reading)
        latency = self.noise.latency_s
        while len(self._buffer) > 1 and self._buffer[1].time_s <= reading.time_s - latency + 1e-9:
            self._buffer.popleft()
        return self._buffer[0]

    def _measure(self, data: mujoco.MjData) -> SensorReadings:
        n, scene, nj = self.noise, self.scene, self.nj
        time_s = float(data.time)
        dt = 0.0 if self._last_time_s is None else max(time_s - self._last_time_s, 0.0)
        self._last_time_s = time_s
        # One draw per tick, in a fixed layout: orientation (3), gyro and accelerometer noise and
        # bias walks (4 x 3), joint positions, velocities, torques (3 nj), sole wrenches (12).
        w = self.rng.standard_normal(15 + 3 * nj + 12)
        a_quat, a_gyro, a_acc = scene.imu_sensor_adr
        sensordata = data.sensordata
        quat = sensordata[a_quat : a_quat + 4]
        if n.orientation_tilt_rad or n.orientation_noise_rad:
            # The world-side error: tilt, then white noise (a small-angle quaternion), w x y z.
            half = 0.5 * n.orientation_noise_rad * w[0:3]
            noise = np.array([1.0, half[0], half[1], half[2]])
            noise /= math.sqrt(float(noise @ noise))
            mujoco.mju_mulQuat(self._error, self._tilt, noise)
            mujoco.mju_mulQuat(self._quat, self._error, quat)
            quat = self._quat
        orientation = np.array([quat[1], quat[2], quat[3], quat[0]])
        root = math.sqrt(dt)
        self._gyro_bias += w[6:9] * (n.gyro_bias_walk_radps_per_sqrt_s * root)
        self._accelerometer_bias += w[12:15] * (n.accelerometer_bias_walk_mps2_per_sqrt_s * root)
        gyro = sensordata[a_gyro : a_gyro + 3] + self._gyro_bias + w[3:6] * n.gyro_noise_radps
        specific_force = sensordata[a_acc : a_acc + 3] + self._accelerometer_bias + w[9:12] * n.accelerometer_noise_mps2
        j = 15
        positions = data.qpos[scene.qpos_adr] + w[j : j + nj] * n.joint_position_noise_rad
        if n.encoder_resolution_rad:
            positions = np.round(positions / n.encoder_resolution_rad) * n.encoder_resolution_rad
        velocities = data.qvel[scene.dof_adr] + w[j + nj : j + 2 * nj] * n.joint_velocity_noise_radps
        torques = self.reader.joint_torques(data) + w[j + 2 * nj : j + 3 * nj] * n.joint_torque_noise_nm
        wrench_noise = w[j + 3 * nj :].reshape(2, 6) * self._wrench_sigma
        return SensorReadings(
            time_s=time_s,
            imu_orientation=orientation,
            imu_angular_velocity_radps=gyro,
            imu_specific_force_mps2=specific_force,
            joint_positions_rad=positions,
            joint_velocities_radps=velocities,
            joint_torques_nm=torques,
            sole_wrenches=self.reader.sole_wrenches(data) + self._ft_offset + wrench_noise,
        )
