"""An integer past a float's range (JSON, a config file, an expression) is refused by the field
that holds it: ``math.isfinite(10**400)`` raises an OverflowError, which went out of the range
checks of these configurations and calls unnamed (one helper, robots.numbers.finite_float, now)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from robots.errors import InvalidConfigError

HUGE = 10**400


def _cases() -> list[tuple[str, Callable[[], object], str]]:
    from controller.backoff import FailureBackoff
    from controller.step_fallback import StepConfig
    from controller.step_plan import StepLimits
    from controller.swing_trajectory import SwingTrajectory
    from models.com_estimator import ComEstimatorConfig
    from models.plausibility import PlausibilityConfig
    from models.simulated_sensors import SensorNoise
    from models.state_estimator import StateEstimatorConfig
    from models.whole_body import WholeBodyConfig
    from robots import TALOS
    from safety_monitor.data.domain import HardwareLikeConfig
    from safety_monitor.data.protocol import calibrated_protocol

    zero = np.zeros(3)
    return [
        # Named as the loop names it.
        ("FailureBackoff", lambda: FailureBackoff(fallen_fraction=HUGE), "backoff_below_com_fraction"),
        ("StepLimits", lambda: StepLimits(HUGE, 0.2, 0.15, 0.4), "max_forward_m"),
        ("SwingTrajectory", lambda: SwingTrajectory(zero, zero, HUGE, 0.05), "duration_s"),
        ("SwingTrajectory clearance", lambda: SwingTrajectory(zero, zero, 0.2, HUGE), "clearance_m"),
        ("ComEstimatorConfig", lambda: ComEstimatorConfig(dt_s=HUGE), "dt_s"),
        ("PlausibilityConfig", lambda: PlausibilityConfig(joint_speed_radps=HUGE), "joint_speed_radps"),
        ("SensorNoise", lambda: SensorNoise(latency_s=HUGE), "latency_s"),
        ("StateEstimatorConfig", lambda: StateEstimatorConfig(odometry_gate=HUGE), "odometry_gate"),
        ("WholeBodyConfig", lambda: WholeBodyConfig(contact_force_n=HUGE), "contact_force_n"),
        ("HardwareLikeConfig", lambda: HardwareLikeConfig(torque_noise_nm=HUGE), "torque_noise_nm"),
        ("FaultProtocol", lambda: calibrated_protocol(TALOS, settle_s=HUGE), "settle_s"),
        ("StepConfig", lambda: StepConfig(swing_s=HUGE), "swing_s"),
    ]


@pytest.mark.parametrize("case", range(12))
def test_an_integer_past_a_floats_range_is_refused_by_its_field(case: int) -> None:
    cases = _cases()
    assert len(cases) == 12
    _, build, field = cases[case]
    with pytest.raises(InvalidConfigError) as refused:
        build()
    assert refused.value.field == field, str(refused.value)
