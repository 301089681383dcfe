from __future__ import annotations

import numpy as np
import pytest

from models.com_estimator import ComEstimator, ComEstimatorConfig
from robots import InvalidConfigError, InvalidStateError


def _trajectory(dt: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, 4.0, dt)
    freqs = np.array([0.5, 0.3, 0.4])
    amps = np.array([0.03, 0.01, 0.005])
    phase = 2 * np.pi * freqs * t[:, None]
    position = amps * np.sin(phase) + np.array([0.0, 0.0, 0.87])
    velocity = amps * 2 * np.pi * freqs * np.cos(phase)
    return position, velocity


def test_kalman_velocity_beats_finite_differences_fivefold() -> None:
    dt, noise = 0.002, 0.001
    position, velocity = _trajectory(dt)
    measured = position + np.random.default_rng(3).normal(0.0, noise, position.shape)
    estimator = ComEstimator(ComEstimatorConfig(dt_s=dt, position_noise_m=noise, acceleration_noise_mps2=1.0))
    estimates = []
    for z in measured:
        estimator.update(z)
        estimates.append(estimator.com_velocity)
    kalman = np.array(estimates)
    finite = np.vstack([np.zeros(3), np.diff(measured, axis=0) / dt])
    skip = slice(250, None)  # after the filter's transient
    ratio = np.var(finite[skip] - velocity[skip]) / np.var(kalman[skip] - velocity[skip])
    assert ratio >= 5.0
    # The position estimate is no worse than the raw measurement.
    assert np.var(estimator.com - position[-1]) <= noise**2 * 9


def test_velocity_measurements_are_fused() -> None:
    dt = 0.002
    position, velocity = _trajectory(dt)
    rng = np.random.default_rng(4)
    config = ComEstimatorConfig(dt_s=dt, position_noise_m=0.001, velocity_noise_mps=0.05, acceleration_noise_mps2=1.0)
    estimator = ComEstimator(config)
    errors = []
    for p, v in zip(position, velocity, strict=True):
        estimator.update(p + rng.normal(0, 0.001, 3), v + rng.normal(0, 0.05, 3))
        errors.append(estimator.com_velocity - v)
    assert np.var(np.array(errors)[250:]) < 0.05**2 / 5
    with pytest.raises(InvalidStateError) as err:
        estimator.update(position[0])
    assert err.value.field == "com_velocity_measured"


def test_bad_config_and_measurement() -> None:
    with pytest.raises(InvalidConfigError) as err:
        ComEstimatorConfig(position_noise_m=0.0)
    assert err.value.field == "position_noise_m"
    with pytest.raises(InvalidStateError):
        ComEstimator().update(np.array([0.0, np.nan, 0.9]))
