"""Where the loop's state comes from when it is not the simulator's: sensors and an estimator.

:class:`EstimatedState` reads the scene's simulated sensors (:mod:`models.simulated_sensors`),
runs :class:`~models.state_estimator.StateEstimator` on them and hands the estimate to the
controller and the plugins. It also measures the estimate against the simulator's truth, each
tick (:class:`EstimationErrors`): the truth's CoM is computed on the same nominal Pinocchio model,
so the CoM errors are the estimator's alone (a randomised plant's model error is not in them),
and the errors are against the truth at the tick, a sensor latency included. That includes the
IMU's own 1 ms: MuJoCo evaluates its sensors at the start of a step, so the orientation and gyro
read with the tick's joints describe the pose one plant step before it (with ideal sensors,
almost all of the orientation error, RMS 0.7 mrad under a 700 N push, is that step).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from models.mujoco_adapter import MujocoStateReader
from models.simulated_sensors import IDEAL_SENSORS, SensorNoise, SimulatedSensors
from models.state import RobotState
from models.state_estimator import StateEstimator, StateEstimatorConfig
from robots.scene import Scene


@dataclass
class EstimationErrors:
    """Per-tick estimation errors (norms of the error vectors, world axes)."""

    time_s: list[float] = field(default_factory=list)
    base_orientation_rad: list[float] = field(default_factory=list)
    base_velocity_mps: list[float] = field(default_factory=list)
    com_position_m: list[float] = field(default_factory=list)
    com_velocity_mps: list[float] = field(default_factory=list)

    def summary(self, start_s: float = -np.inf, end_s: float = np.inf) -> dict[str, float]:
        """RMS and max of each error over ticks with start_s <= time < end_s (NaN when none)."""
        times = np.asarray(self.time_s)
        mask = (times >= start_s) & (times < end_s)
        out: dict[str, float] = {"ticks": float(mask.sum())}
        for name in ("base_orientation_rad", "base_velocity_mps", "com_position_m", "com_velocity_mps"):
            values = np.asarray(getattr(self, name))[mask]
            out[f"{name}_rms"] = float(np.sqrt(np.mean(values**2))) if len(values) else float("nan")
            out[f"{name}_max"] = float(values.max()) if len(values) else float("nan")
        return out


class EstimatedState:
    """Simulated sensors plus the estimator, as the loop's state source."""

    def __init__(
        self,
        scene: Scene,
        noise: SensorNoise = IDEAL_SENSORS,
        rng: np.random.Generator | None = None,
        config: StateEstimatorConfig | None = None,
        track_errors: bool = True,
    ) -> None:
        self.sensors = SimulatedSensors(scene, noise, rng)
        self.estimator = StateEstimator(scene.spec, config)
        self.track_errors = track_errors
        self.errors = EstimationErrors()
        self._truth = MujocoStateReader(scene)
        self._truth_data = self.estimator.model.createData()

    def reset(self, data: mujoco.MjData, q0: np.ndarray) -> None:
        """A new run from configuration q0 (its base position known, as a controller's is)."""
        del data
        self.sensors.reset()
        self.estimator.reset(np.asarray(q0[:3], dtype=float))
        self.errors = EstimationErrors()

    def read(self, data: mujoco.MjData) -> RobotState:
        state = self.estimator.update(self.sensors.read(data))
        if self.track_errors:
            self._record_errors(data, state)
        return state

    def _record_errors(self, data: mujoco.MjData, estimate: RobotState) -> None:
        q = self._truth.configuration(data)
        v = self._truth.velocity(data)
        true_rotation = pin.Quaternion(q[3:7]).matrix()
        rotation = pin.Quaternion(estimate.q[3:7]).matrix()
        model, truth = self.estimator.model, self._truth_data
        true_com = pin.centerOfMass(model, truth, q, v).copy()
        true_com_velocity = truth.vcom[0].copy()
        com, com_velocity = self.estimator.com()
        e = self.errors
        e.time_s.append(float(data.time))
        e.base_orientation_rad.append(float(np.linalg.norm(pin.log3(true_rotation.T @ rotation))))
        e.base_velocity_mps.append(float(np.linalg.norm(rotation @ estimate.v[:3] - true_rotation @ v[:3])))
        e.com_position_m.append(float(np.linalg.norm(com - true_com)))
        e.com_velocity_mps.append(float(np.linalg.norm(com_velocity - true_com_velocity)))
