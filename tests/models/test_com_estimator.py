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
    estimates, positions = [], []
    for z in measured:
        estimator.update(z)
        estimates.append(estimator.com_velocity)
        positions.append(estimator.com)
    kalman = np.array(estimates)
    finite = np.vstack([np.zeros(3), np.diff(measured, axis=0) / dt])
    skip = slice(250, None)  # after the filter's transient
    # Mean squared error over time, per axis: a bias counts as much as noise does.
    kalman_mse = np.mean((kalman[skip] - velocity[skip]) ** 2, axis=0)
    finite_mse = np.mean((finite[skip] - velocity[skip]) ** 2, axis=0)
    assert (finite_mse >= 5.0 * kalman_mse).all()
    # The position estimate is no worse than the raw measurement, per axis.
    position_mse = np.mean((np.array(positions)[skip] - position[skip]) ** 2, axis=0)
    measured_mse = np.mean((measured[skip] - position[skip]) ** 2, axis=0)
    assert (position_mse <= measured_mse).all()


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
    # Mean squared error per axis (not a variance: a bias must not hide in the mean).
    assert (np.mean(np.array(errors)[250:] ** 2, axis=0) < 0.05**2 / 5).all()
    with pytest.raises(InvalidStateError) as err:
        estimator.update(position[0])
    assert err.value.field == "com_velocity_measured"


def test_bad_config_and_measurement() -> None:
    with pytest.raises(InvalidConfigError) as err:
        ComEstimatorConfig(position_noise_m=0.0)
    assert err.value.field == "position_noise_m"
    with pytest.raises(InvalidStateError):
        ComEstimator().update(np.array([0.0, np.nan, 0.9]))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt_s": float("inf")}, "dt_s"),
        ({"dt_s": True}, "dt_s"),
        ({"dt_s": "0.001"}, "dt_s"),
        ({"position_noise_m": float("inf")}, "position_noise_m"),
        ({"velocity_noise_mps": float("nan")}, "velocity_noise_mps"),
    ],
)
def test_a_config_number_that_is_no_positive_finite_number_is_refused(kwargs: dict[str, object], field: str) -> None:
    """Infinities gave NaN estimates, True read as 1 s, a string raised a bare TypeError."""
    with pytest.raises(InvalidConfigError) as refused:
        ComEstimatorConfig(**kwargs)  # type: ignore[arg-type]
    assert refused.value.field == field


def test_a_nan_start_and_an_estimate_before_any_update_are_refused() -> None:
    estimator = ComEstimator()
    with pytest.raises(InvalidConfigError):
        estimator.com  # noqa: B018 (zeros before: a CoM on the floor at the origin)
    with pytest.raises(InvalidStateError) as refused:
        estimator.reset(np.array([np.nan, 0.0, 0.0]))  # every estimate after it was NaN
    assert refused.value.field == "com"
    estimator.reset(np.array([0.0, 0.0, 0.9]))
    np.testing.assert_array_equal(estimator.com, [0.0, 0.0, 0.9])


@pytest.mark.parametrize(
    "measured",
    [[True, False, True], ["0.1", "0.0", "0.9"], np.array([0.1, 0.0, 0.9]) + 0j, "abc", [[0.1], [0.0, 0.9]]],
    ids=["booleans", "strings", "complex", "text", "ragged"],
)
def test_a_measurement_that_is_not_three_floats_is_refused_by_name(measured: object) -> None:
    """Booleans were read as a CoM of 1 m, strings and complex numbers converted (the text raised a
    bare ValueError)."""
    for call in (lambda e: e.update(measured), lambda e: e.reset(measured)):
        with pytest.raises(InvalidStateError) as err:
            call(ComEstimator())
        assert err.value.field in ("com_measured", "com")
