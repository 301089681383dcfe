"""One rule for numbers in every configuration: NumPy scalars are numbers, bools are not (True
would read as 1), and a configuration keeps the Python type of what it was given a NumPy one for."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from models.plausibility import PlausibilityConfig
from models.simulated_sensors import SensorNoise
from robots import TALOS
from robots.errors import InvalidConfigError
from robots.numbers import is_integer, is_number
from safety_monitor.runtime.capture_point_reflex import CapturePointReflex
from safety_monitor.runtime.verdict import MonitorConfig
from safety_monitor.scenarios.scenario import Scenario, push_scenario


def test_numbers_and_integers() -> None:
    for value in (1, 1.5, np.float32(1.5), np.float64(2), np.int64(3), np.uint8(4), float("nan")):
        assert is_number(value)
    for value in (True, np.bool_(True), "1", None, np.ones(1), 1j):
        assert not is_number(value)
    for value in (1, np.int32(2), np.uint64(3)):
        assert is_integer(value)
    for value in (True, np.bool_(False), 1.0, np.float64(1), "1"):
        assert not is_integer(value)


CONFIGS: list[tuple[str, Callable[[object], object]]] = [
    ("force_noise_n", lambda v: SensorNoise(force_noise_n=v)),  # type: ignore[arg-type]
    ("joint_speed_radps", lambda v: PlausibilityConfig(joint_speed_radps=v)),  # type: ignore[arg-type]
    ("margin_m", lambda v: CapturePointReflex(TALOS, margin_m=v)),  # type: ignore[arg-type]
    ("threshold", lambda v: MonitorConfig(threshold=v)),  # type: ignore[arg-type]
    ("max_gap_s", lambda v: MonitorConfig(max_gap_s=v)),  # type: ignore[arg-type]
    ("severity", lambda v: push_scenario("talos", "abrupt", v)),  # type: ignore[arg-type]
]


@pytest.mark.parametrize(("field", "make"), CONFIGS, ids=[c[0] for c in CONFIGS])
def test_numpy_scalars_are_taken_and_bools_refused_naming_the_field(
    field: str, make: Callable[[object], object]
) -> None:
    make(np.float32(0.25))
    make(np.int64(1) if field != "threshold" else np.float64(0.5))
    with pytest.raises(InvalidConfigError) as err:
        make(True)
    assert err.value.field == field


def test_the_monitor_config_keeps_python_types() -> None:
    config = MonitorConfig(threshold=np.float32(0.5), max_gap_s=np.int64(1), clock_resync_inputs=np.int64(2))
    assert type(config.threshold) is float and type(config.max_gap_s) is float
    assert type(config.clock_resync_inputs) is int
    with pytest.raises(InvalidConfigError) as err:
        MonitorConfig(clock_resync_inputs=True)
    assert err.value.field == "clock_resync_inputs"
    for field in ("threshold", "alarm_fpr", "max_gap_s"):  # an OverflowError from float(10**400)
        with pytest.raises(InvalidConfigError, match="past a float's range") as err:
            MonitorConfig(**{field: 10**400})  # type: ignore[arg-type]
        assert err.value.field == field


def test_a_scenario_takes_a_numpy_seed_and_refuses_a_bool() -> None:
    Scenario("talos", "abrupt", 100.0, seed=np.int64(3))  # type: ignore[arg-type]
    with pytest.raises(InvalidConfigError) as err:
        Scenario("talos", "abrupt", 100.0, seed=True)
    assert err.value.field == "seed"
