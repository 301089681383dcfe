"""Talos survives an impulse at half its measured threshold and falls at 1.5 times it."""

from __future__ import annotations

import pytest

from robots import TALOS
from safety_monitor.calibration import threshold_n
from safety_monitor.simulate import make_push, simulate_push


@pytest.mark.parametrize("direction_deg", [0.0, 180.0], ids=["forward", "backward"])
def test_half_threshold_is_survived_and_one_and_a_half_falls(direction_deg: float) -> None:
    threshold = threshold_n("talos", "abrupt", direction_deg)
    survived, _ = simulate_push(TALOS, make_push(TALOS, "abrupt", 0.5 * threshold, 1.0, direction_deg))
    assert not survived.fell
    assert survived.solver_failures == 0
    fell, loop = simulate_push(TALOS, make_push(TALOS, "abrupt", 1.5 * threshold, 1.0, direction_deg))
    assert fell.fell
    assert fell.fall_time_s is not None and fell.fall_time_s > fell.fault_time_s
    # It fell the way it was pushed.
    base_x = loop.data.qpos[0]
    assert base_x > 0.1 if direction_deg == 0.0 else base_x < -0.1
