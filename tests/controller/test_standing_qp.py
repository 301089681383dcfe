"""The standing QP holds the robots up, rock-steady, with the ZMP strictly inside the soles."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.gains import gains_for
from controller.plugins import Tick
from controller.standing_qp import StandingQP
from models.whole_body import WholeBodyModel
from robots import G1, TALOS, RobotSpec
from safety_monitor.data.faults import Push
from safety_monitor.data.simulate import simulate_push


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


# 10 s each: the 30 s stand is on the estimate (tests/controller/test_state_source.py), the harder case.
@pytest.mark.parametrize(("spec", "duration_s"), [(TALOS, 10.0), (G1, 10.0)], ids=["talos", "g1"])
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


def _pattern(controller: StandingQP) -> np.ndarray:
    backend = controller.backend
    mask = np.zeros((controller.m, controller.n), dtype=bool)
    mask[backend._a_rows, backend._a_cols] = True  # type: ignore[attr-defined]
    return mask


def test_sparsity_pattern_holds_every_entry_of_the_qp(spec: RobotSpec) -> None:
    """OSQP is handed only the pattern's entries: any other non-zero would be dropped silently."""
    controller = StandingQP(spec, gains_for(spec.name))
    mask = _pattern(controller)
    rng = np.random.default_rng(3)
    nq, nv = controller.model.nq, controller.nv
    for _ in range(20):
        quaternion = rng.normal(size=4)
        q = np.concatenate((rng.normal(size=3), quaternion / np.linalg.norm(quaternion), rng.uniform(-1, 1, nq - 7)))
        controller.formulation.update(q, rng.normal(size=nv))
        assert not controller.formulation.A[~mask].any()
    H = controller.formulation.H
    assert np.array_equal(np.nonzero(H), np.nonzero(np.diag(np.diag(H))))


def test_sparsity_pattern_depends_on_the_model_alone() -> None:
    # Pinocchio's random configurations draw from the C library's generator. Patterns sampled at
    # random states came two to six entries short for some of its seeds (41, 92 here), so the 37th
    # controller of a process factorised another KKT pattern and trajectories differed in the
    # last bits from one worker to another.
    patterns = []
    for seed in (0, 41, 92):
        pin.seed(seed)
        patterns.append(_pattern(StandingQP(TALOS, gains_for(TALOS.name))))
    assert all(np.array_equal(p, patterns[0]) for p in patterns)
