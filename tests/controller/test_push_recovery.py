"""Talos survives an impulse at half its measured threshold and falls at 1.5 times it."""

from __future__ import annotations

import numpy as np
import pytest

from robots import TALOS
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push, simulate_push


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


@pytest.mark.parametrize(
    ("direction_deg", "body"),
    [(90.0, "base_link"), (225.0, "arm_left_3_link"), (112.5, None)],
    ids=["pelvis-left", "left-arm-back-right", "torso-between-grid-points"],
)
def test_each_link_and_azimuth_threshold_separates_stand_from_fall(direction_deg: float, body: str | None) -> None:
    # The calibration per link and azimuth (interpolated between the 45 deg grid) is a real bracket.
    threshold = threshold_n("talos", "abrupt", direction_deg, body)
    survived, _ = simulate_push(TALOS, make_push(TALOS, "abrupt", 0.8 * threshold, 1.0, direction_deg, body))
    assert not survived.fell
    fell, loop = simulate_push(TALOS, make_push(TALOS, "abrupt", 1.25 * threshold, 1.0, direction_deg, body))
    assert fell.fell
    # It fell the way it was pushed: the base moved along the push's azimuth.
    angle = np.deg2rad(direction_deg)
    assert float(loop.data.qpos[0] * np.cos(angle) + loop.data.qpos[1] * np.sin(angle)) > 0.1
