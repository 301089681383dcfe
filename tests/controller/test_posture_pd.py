"""Both scenes hold their posture for 2 s under gravity compensation plus joint PD alone."""

from __future__ import annotations

import numpy as np

from controller.standing import settle
from robots import RobotSpec


def test_robot_stays_up_for_two_seconds(spec: RobotSpec) -> None:
    _, data, reader, body = settle(spec, duration_s=2.0)
    balance = body.update(reader.read(data))
    start = body.update(reader.read(settle(spec, duration_s=0.001)[1]))
    assert balance.com_in_midsole[2] > 0.95 * start.com_in_midsole[2]
    assert np.linalg.norm(balance.com[:2] - start.com[:2]) < 0.05
    assert balance.zmp_margin_m > 0.0
    assert balance.sole_normal_forces_n.min() > 0.3 * body.mass_kg * 9.81 / 2
