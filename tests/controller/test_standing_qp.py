"""The standing QP holds the robots up, rock-steady, with the ZMP strictly inside the soles."""

from __future__ import annotations

import numpy as np
import pytest

from controller.plugins import Tick
from models.whole_body import WholeBodyModel
from robots import G1, TALOS, RobotSpec
from safety_monitor.faults import Push
from safety_monitor.simulate import simulate_push


class ZmpWatch:
    """Observer: ZMP margin and CoM at every controller tick."""

    name = "zmp-watch"

    def __init__(self, spec: RobotSpec) -> None:
        self.body = WholeBodyModel(spec)
        self.margins: list[float] = []
        self.coms: list[np.ndarray] = []

    def on_tick(self, tick: Tick) -> None:
        balance = self.body.update(tick.state())
        if tick.time_s > 0.01:  # the first contact forces build up during the first steps
            self.margins.append(balance.zmp_margin_m)
        self.coms.append(balance.com)


@pytest.mark.parametrize(("spec", "duration_s"), [(TALOS, 30.0), (G1, 10.0)], ids=["talos", "g1"])
def test_stands_undisturbed(spec: RobotSpec, duration_s: float) -> None:
    watch = ZmpWatch(spec)
    no_push = Push("abrupt", start_s=duration_s + 1.0, force_n=0.0)
    result, loop = simulate_push(spec, no_push, duration_s=duration_s, plugins=(watch,))
    assert not result.fell
    assert result.solver_failures == 0
    assert loop.counters.ticks == pytest.approx(duration_s * loop.controller.gains.rate_hz, abs=1)
    assert min(watch.margins) > 0.0  # strictly inside at every tick
    # After the first second (the CoM moves to the soles' centre), it stays within 1 cm.
    settled = np.array(watch.coms[int(loop.controller.gains.rate_hz) :])
    assert np.linalg.norm(settled[:, :2] - settled[0, :2], axis=1).max() < 0.01
    assert abs(settled[-1, 2] - settled[0, 2]) < 0.01
