"""Kalman filter (filterpy) for CoM position and velocity from noisy kinematic measurements.

A constant-velocity model per axis driven by white acceleration noise. Each update takes the CoM
position computed from joint encoders (and, optionally, the CoM velocity from J_com v, whose noise
is usually much larger than its position counterpart's derivative would suggest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from robots.errors import InvalidConfigError, InvalidStateError
from robots.numbers import finite_float


@dataclass(frozen=True)
class ComEstimatorConfig:
    """Noise model of the estimator.

    dt_s: sample period [s].
    position_noise_m: standard deviation of the measured CoM position [m].
    velocity_noise_mps: standard deviation of the measured CoM velocity [m/s]; None to use
        positions only.
    acceleration_noise_mps2: standard deviation of the white CoM acceleration the model allows
        [m/s^2]: larger tracks faster, smaller smooths more.
    """

    dt_s: float = 0.001
    position_noise_m: float = 0.001
    velocity_noise_mps: float | None = None
    acceleration_noise_mps2: float = 2.0

    def __post_init__(self) -> None:
        for name in ("dt_s", "position_noise_m", "acceleration_noise_mps2", "velocity_noise_mps"):
            value = getattr(self, name)
            if value is None and name == "velocity_noise_mps":
                continue
            # A bool read as 1 s, an infinity gave NaN estimates, a string a bare TypeError.
            if not (finite_float(value) is not None and value > 0):
                raise InvalidConfigError(f"{name} must be a positive finite number, got {value!r}", name)


class ComEstimator:
    """Estimates CoM position [m] and velocity [m/s] in 3D; state order [x, vx, y, vy, z, vz]."""

    def __init__(self, config: ComEstimatorConfig | None = None) -> None:
        self.config = config or ComEstimatorConfig()
        c = self.config
        velocity_noise = c.velocity_noise_mps
        use_velocity = velocity_noise is not None
        self._filter = KalmanFilter(dim_x=6, dim_z=6 if use_velocity else 3)
        kf = self._filter
        block = np.array([[1.0, c.dt_s], [0.0, 1.0]])
        kf.F = np.kron(np.eye(3), block)
        kf.Q = Q_discrete_white_noise(2, dt=c.dt_s, var=c.acceleration_noise_mps2**2, block_size=3)
        h_position = np.kron(np.eye(3), np.array([[1.0, 0.0]]))
        if velocity_noise is not None:
            h_velocity = np.kron(np.eye(3), np.array([[0.0, 1.0]]))
            kf.H = np.vstack([h_position, h_velocity])
            kf.R = np.diag(np.repeat([c.position_noise_m**2, velocity_noise**2], 3))
        else:
            kf.H = h_position
            kf.R = np.eye(3) * c.position_noise_m**2
        self._initialised = False

    def reset(self, com: np.ndarray, com_velocity: np.ndarray | None = None) -> None:
        """Start from a known CoM position (and velocity)."""
        kf = self._filter
        position = _three_finite(com, "com")  # a NaN start made every estimate after it NaN
        velocity = np.zeros(3) if com_velocity is None else _three_finite(com_velocity, "com_velocity")
        kf.x = np.ravel(np.column_stack([position, velocity]))[:, None]
        kf.P = np.kron(
            np.eye(3), np.diag([self.config.position_noise_m**2, 0.1**2 if com_velocity is None else 0.01**2])
        )
        self._initialised = True

    def update(self, com_measured: np.ndarray, com_velocity_measured: np.ndarray | None = None) -> None:
        """Predict one period ahead, then correct with the measurement(s)."""
        com_measured = _three_finite(com_measured, "com_measured")
        use_velocity = self.config.velocity_noise_mps is not None
        if use_velocity:
            if com_velocity_measured is None:
                raise InvalidStateError("this estimator also needs com_velocity_measured", "com_velocity_measured")
            vel = _three_finite(com_velocity_measured, "com_velocity_measured")
            z = np.concatenate([com_measured, vel])
        else:
            z = com_measured
        if not self._initialised:
            self.reset(com_measured, com_velocity_measured if use_velocity else None)
            return
        self._filter.predict()
        self._filter.update(z[:, None])

    @property
    def com(self) -> np.ndarray:
        self._check_started()
        return self._filter.x[0::2, 0].copy()

    @property
    def com_velocity(self) -> np.ndarray:
        self._check_started()
        return self._filter.x[1::2, 0].copy()

    def _check_started(self) -> None:
        if not self._initialised:  # zeros were returned, a CoM on the floor at the origin
            raise InvalidConfigError("no estimate yet: call update (or reset) first", "update")


def _three_finite(value: object, field: str) -> np.ndarray:
    """``value`` as 3 finite floats [m or m/s], or :class:`InvalidStateError` naming ``field``:
    booleans, strings and complex numbers are refused, not converted (True read as 1 m)."""
    try:
        given = np.asarray(value)
    except (TypeError, ValueError):  # ragged
        given = np.empty(0)
    if given.dtype.kind != "f":  # Python floats' lists are float64; ints, bools, str, complex are not
        raise InvalidStateError(f"{field} must be 3 finite floats, got dtype {given.dtype}", field)
    array = given.astype(float)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise InvalidStateError(f"{field} must be 3 finite values", field)
    return array
