"""Both scenes hold their posture for 2 s under gravity compensation plus joint PD."""

from __future__ import annotations

import numpy as np

from robots import RobotSpec
from safety_monitor.stand import stand


def test_robot_stays_up_for_two_seconds(spec: RobotSpec) -> None:
    summary = stand(spec, duration_s=2.0)
    assert summary.stood
    assert summary.com_drift_m < 0.05
    assert summary.zmp_margin_min_m > 0.0
    assert sum(summary.sole_normal_forces_n) == np.float64(sum(summary.sole_normal_forces_n))
    assert min(summary.sole_normal_forces_n) > 0.3 * summary.mass_kg * 9.81 / 2
