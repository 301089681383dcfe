from __future__ import annotations

import numpy as np
import pytest

from controller.standing import settle
from models.capture_point import capture_point, natural_frequency
from robots import TALOS


def test_capture_point_at_rest_is_the_com_projection() -> None:
    com = np.array([0.03, -0.01, 0.87])
    np.testing.assert_allclose(capture_point(com, np.zeros(3)), com[:2])


def test_capture_point_leads_a_moving_com_by_velocity_over_omega() -> None:
    com = np.array([0.0, 0.0, 0.87])
    velocity = np.array([0.3, -0.1, 0.0])
    omega = natural_frequency(0.87)
    assert omega == pytest.approx(np.sqrt(9.81 / 0.87))
    xi = capture_point(com, velocity)
    np.testing.assert_allclose(xi, com[:2] + velocity[:2] / omega)
    assert xi[0] > com[0] and xi[1] < com[1]


def test_whole_body_capture_point_of_a_still_robot() -> None:
    _, data, reader, body = settle(TALOS, duration_s=3.0)
    balance = body.update(reader.read(data))
    assert np.linalg.norm(balance.capture_point - balance.com[:2]) < 2e-3
    # Give the whole robot a forward velocity: the capture point moves ahead of the CoM.
    state = reader.read(data)
    v = state.v.copy()
    v[0] += 0.2  # base frame is nearly aligned with the world frame
    moving = body.update(type(state)(state.time_s, state.q, v, state.sole_wrenches, state.tau))
    assert moving.capture_point[0] - moving.com[0] > 0.05
    assert moving.capture_point_margin_m < balance.capture_point_margin_m
