"""The hardware-like domain: a randomised plant, noisy and late sensors, noisy actuators.

Its controller and monitor run on the state estimator's output by default (IMU, encoders and
sole F/T simulated with ``HardwareLikeConfig.sensors``); on the true state, Gaussian noise and a
latency on q and v stand in for the sensors (:class:`NoisySensors`).

It stands in for the paper's hardware set. The controller keeps its nominal Pinocchio model, so
every randomised mass and CoM offset is a model error it has to live with, as on a real robot.
"""

from __future__ import annotations

import copy
import dataclasses
from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np

from models.simulated_sensors import HARDWARE_LIKE_SENSORS, SensorNoise
from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_number
from robots.scene import Scene


@dataclass(frozen=True)
class HardwareLikeConfig:
    """Randomisation ranges and noise levels (uniform ranges are relative, +-)."""

    mass_scale: float = 0.10  # each link's mass (and inertia) scaled by U(1 - s, 1 + s)
    com_offset_scale: float = 0.10  # each link's CoM position scaled by U(1 - s, 1 + s)
    friction_range: tuple[float, float] = (0.7, 1.2)  # sole and floor friction coefficient
    torque_noise_nm: float = 0.5  # white noise on every joint torque [N m]
    torque_noise_fraction: float = 0.01  # plus this fraction of the commanded torque
    joint_position_noise_rad: float = 5e-4
    joint_velocity_noise_radps: float = 0.02
    base_position_noise_m: float = 1e-3
    base_velocity_noise_mps: float = 0.01
    latency_s: float = 0.002  # the controller sees the state this late
    # The IMU, encoders and F/T sensors the estimator reads (state "estimated"); the noise figures
    # above are the true state's (state "true").
    sensors: SensorNoise = HARDWARE_LIKE_SENSORS

    def __post_init__(self) -> None:
        """Every field by name: a mass scale of 1.5 gave 7 Talos links a negative mass, a
        friction range from -0.5 a negative sole friction, a NaN scale an OverflowError."""
        for name in ("mass_scale", "com_offset_scale"):
            value = getattr(self, name)
            if not (is_number(value) and 0 <= value < 1):
                raise InvalidConfigError(f"{name} must be a number in [0, 1), got {value!r}", name)
        pair = self.friction_range
        if not (
            isinstance(pair, tuple | list)
            and len(pair) == 2
            and all(finite_float(x) is not None for x in pair)
            and 0 < pair[0] <= pair[1]
        ):
            raise InvalidConfigError(
                f"friction_range must be (low, high) with 0 < low <= high, got {pair!r}", "friction_range"
            )
        for name in (
            "torque_noise_nm",
            "torque_noise_fraction",
            "joint_position_noise_rad",
            "joint_velocity_noise_radps",
            "base_position_noise_m",
            "base_velocity_noise_mps",
            "latency_s",
        ):
            value = getattr(self, name)
            if not (finite_float(value) is not None and value >= 0):
                raise InvalidConfigError(f"{name} must be a finite number >= 0, got {value!r}", name)
        if not isinstance(self.sensors, SensorNoise):
            raise InvalidConfigError(f"sensors must be a SensorNoise, got {type(self.sensors).__name__}", "sensors")


def randomised_scene(
    scene: Scene, config: HardwareLikeConfig, rng: np.random.Generator
) -> tuple[Scene, dict[str, float]]:
    """A copy of ``scene`` with link masses, CoM offsets and friction drawn from ``config``."""
    model = copy.deepcopy(scene.model)
    n = model.nbody
    mass = rng.uniform(1 - config.mass_scale, 1 + config.mass_scale, n)
    mass[0] = 1.0
    model.body_mass[:] = model.body_mass * mass
    model.body_inertia[:] = model.body_inertia * mass[:, None]
    offset = rng.uniform(1 - config.com_offset_scale, 1 + config.com_offset_scale, (n, 3))
    model.body_ipos[:] = model.body_ipos * offset
    friction = float(rng.uniform(*config.friction_range))
    for geom in (*scene.sole_geom_ids, scene.floor_geom_id):
        model.geom_friction[geom, 0] = friction
    # The constants MuJoCo derives from the masses at compile time, computed again: without it
    # subtree_com divided by the nominal subtree masses (the CoM read (scaled mass / nominal) x
    # too high, +-2 cm at Talos's fall height: each plant had its own fall rule), and the
    # contacts' regularisation kept the nominal inverse weights.
    mujoco.mj_setConst(model, mujoco.MjData(model))
    total = float(model.body_mass.sum())
    nominal = float(scene.model.body_mass.sum())
    return dataclasses.replace(scene, model=model), {
        "mass_scale_total": total / nominal,
        "friction": friction,
    }


class NoisySensors:
    """Gaussian noise on q and v, and a fixed latency (in control ticks)."""

    def __init__(self, config: HardwareLikeConfig, rng: np.random.Generator, nj: int) -> None:
        self.config = config
        self.rng = rng
        self.nj = nj
        self._buffer: deque[tuple[float, np.ndarray, np.ndarray]] = deque()

    def reset(self) -> None:
        """A new run (:meth:`controller.loop.ControlLoop.reset` calls it): the latency buffer
        emptied, whose readings are stamped with the run before's clock (a clock that starts
        again at 0 never passed them, and the run before's last state was read every tick); the
        noise draws run on, as a new run's."""
        self._buffer.clear()

    def measure(self, time_s: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, rng = self.config, self.rng
        q = q.copy()
        v = v.copy()
        q[:3] += rng.normal(0.0, c.base_position_noise_m, 3)
        q[7:] += rng.normal(0.0, c.joint_position_noise_rad, self.nj)
        v[:3] += rng.normal(0.0, c.base_velocity_noise_mps, 3)
        v[6:] += rng.normal(0.0, c.joint_velocity_noise_radps, self.nj)
        self._buffer.append((time_s, q, v))
        while len(self._buffer) > 1 and self._buffer[1][0] <= time_s - c.latency_s + 1e-9:
            self._buffer.popleft()
        _, q_late, v_late = self._buffer[0]
        return q_late, v_late


class NoisyActuators:
    """Torque noise: a constant floor plus a fraction of the command."""

    def __init__(self, config: HardwareLikeConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng

    def apply(self, tau: np.ndarray) -> np.ndarray:
        c = self.config
        sigma = c.torque_noise_nm + c.torque_noise_fraction * np.abs(tau)
        return tau + self.rng.normal(0.0, 1.0, tau.shape) * sigma
