"""What a humanoid's sensors give one control tick: IMU, joint encoders, joint torques, sole F/T.

This is the input of :class:`~models.state_estimator.StateEstimator`, and what a user's stack
fills from its own drivers. Conventions: quaternions are (x, y, z, w) (Pinocchio's); the IMU's
orientation is its frame's in the world (z up); its angular velocity and specific force
(acceleration minus gravity: +9.81 m/s^2 up when at rest) are in its own frame. Joints follow
Pinocchio's order (``WholeBodyModel.joint_names``). Sole wrenches are ``[fx fy fz tx ty tz]`` in
the sole frame about its origin, left then right, as :class:`~models.state.RobotState` has them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidStateError
from robots.numbers import finite_float

# Past these no IMU reads a robot (a high-g one's range, and 3 to 6 times what MuJoCo's falls give:
# 349 m/s^2 and 32 rad/s at the most over eight falls of both robots): a garbled packet. One of
# 10^4 m/s^2 integrated into a metre of base height that no later update took back.
MAX_SPECIFIC_FORCE_MPS2 = 2000.0
MAX_ANGULAR_VELOCITY_RADPS = 100.0
# Single or double precision only: long double arrays gave a float128 state the models refuse.
_FLOATS = (np.dtype(np.float64), np.dtype(np.float32))


@dataclass(frozen=True)
class SensorReadings:
    """One tick of sensor data at ``time_s`` [s].

    Attributes
    ----------
    imu_orientation: (4,) IMU frame in the world, quaternion x y z w [-].
    imu_angular_velocity_radps: (3,) gyro, IMU frame [rad/s].
    imu_specific_force_mps2: (3,) accelerometer, IMU frame [m/s^2].
    joint_positions_rad, joint_velocities_radps, joint_torques_nm: (nj,) encoders and torque
        sensing (or the commanded torques where the robot measures none) [rad, rad/s, N m].
    sole_wrenches: (2, 6) left then right sole F/T [N, N m].
    """

    time_s: float
    imu_orientation: np.ndarray
    imu_angular_velocity_radps: np.ndarray
    imu_specific_force_mps2: np.ndarray
    joint_positions_rad: np.ndarray
    joint_velocities_radps: np.ndarray
    joint_torques_nm: np.ndarray
    sole_wrenches: np.ndarray

    def validate(self, nj: int) -> None:
        """Raise :class:`InvalidStateError` naming the first field of wrong type, size, non-finite
        value, or (the orientation) not a unit quaternion."""
        if self._plausible(nj):
            return
        stamp = self.time_s
        if finite_float(stamp) is None:  # no number, not finite, or an integer past a float's range
            raise InvalidStateError(f"time_s must be a finite number, got {stamp!r:.40}", "time_s")
        for name, shape in (
            ("imu_orientation", (4,)),
            ("imu_angular_velocity_radps", (3,)),
            ("imu_specific_force_mps2", (3,)),
            ("joint_positions_rad", (nj,)),
            ("joint_velocities_radps", (nj,)),
            ("joint_torques_nm", (nj,)),
            ("sole_wrenches", (2, 6)),
        ):
            value = getattr(self, name)
            if not isinstance(value, np.ndarray) or value.dtype not in _FLOATS:
                raise InvalidStateError(f"{name} must be a float64 or float32 numpy array", name)
            if value.shape != shape:
                raise InvalidStateError(f"{name} has shape {value.shape}, expected {shape}", name)
            if not np.isfinite(value).all():
                raise InvalidStateError(f"{name} has a NaN or infinite value", name)
        norm = float(np.linalg.norm(self.imu_orientation))
        if abs(norm - 1.0) > 1e-3:
            raise InvalidStateError(f"imu_orientation has norm {norm:.4f}, not 1", "imu_orientation")
        for name, bound, unit in (
            ("imu_specific_force_mps2", MAX_SPECIFIC_FORCE_MPS2, "m/s^2"),
            ("imu_angular_velocity_radps", MAX_ANGULAR_VELOCITY_RADPS, "rad/s"),
        ):
            largest = float(np.abs(getattr(self, name)).max())
            if largest > bound:
                raise InvalidStateError(f"{name} reads {largest:.4g} {unit}, past any IMU's range ({bound:g})", name)

    def _plausible(self, nj: int) -> bool:
        """The fast path of :meth:`validate` (every tick): float arrays of the right shapes, a
        finite sum of everything, a unit quaternion; False sends it through the field checks."""
        arrays = (
            self.imu_orientation,
            self.imu_angular_velocity_radps,
            self.imu_specific_force_mps2,
            self.joint_positions_rad,
            self.joint_velocities_radps,
            self.joint_torques_nm,
            self.sole_wrenches,
        )
        shapes = ((4,), (3,), (3,), (nj,), (nj,), (nj,), (2, 6))
        stamp = finite_float(self.time_s)  # a bool is no time (True would read as 1 s): the field checks refuse it
        total = math.nan if stamp is None else stamp
        for array, shape in zip(arrays, shapes, strict=True):
            if not (isinstance(array, np.ndarray) and array.dtype in _FLOATS and array.shape == shape):
                return False
            total += float(array.sum())
        x, y, z, w = self.imu_orientation.tolist()
        fx, fy, fz = self.imu_specific_force_mps2.tolist()
        gx, gy, gz = self.imu_angular_velocity_radps.tolist()
        return (
            math.isfinite(total)
            and abs(x * x + y * y + z * z + w * w - 1.0) < 2e-3
            and max(abs(fx), abs(fy), abs(fz)) <= MAX_SPECIFIC_FORCE_MPS2
            and max(abs(gx), abs(gy), abs(gz)) <= MAX_ANGULAR_VELOCITY_RADPS
        )
