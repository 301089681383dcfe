"""Stand a robot under the standing QP, give it a small push, and summarise its balance figures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.plugins import Tick
from models.whole_body import BalanceState, WholeBodyModel
from robots.errors import InvalidConfigError, SafetyMonitorError
from robots.numbers import finite_float
from robots.spec import RobotSpec
from safety_monitor.data.simulate import make_push, simulate_push


class BalanceRecorder:
    """Observer plugin: the whole-body model's balance state every ``period_s`` [s]."""

    name = "balance-recorder"

    def __init__(self, spec: RobotSpec, period_s: float = 0.025) -> None:
        self.body = WholeBodyModel(spec)
        self.period_s = period_s
        self.samples: list[BalanceState] = []
        self._next_s = 0.0

    def on_tick(self, tick: Tick) -> None:
        if tick.time_s + 1e-9 >= self._next_s:
            self._next_s = tick.time_s + self.period_s
            self.samples.append(self.body.update(tick.state(), validate=False))


@dataclass(frozen=True)
class StandSummary:
    """Balance figures of a standing run with one abrupt push."""

    robot: str
    mass_kg: float
    duration_s: float
    push_force_n: float
    push_time_s: float
    fell: bool
    com_height_m: float  # final, over the mid-sole point
    com_drift_m: float  # horizontal distance between the final and the initial CoM
    zmp_com_distance_max_m: float  # before the push
    zmp_margin_min_m: float  # over the whole run
    capture_point_margin_min_m: float
    support_area_m2: float
    sole_normal_forces_n: tuple[float, float]  # final, left and right
    controller_tick_us_p50: float
    controller_tick_us_p99: float
    solver_failures: int


STAND_PUSH_FRACTION = 0.3  # of the robot's forward abrupt threshold: a push any robot stands


def stand_push_n(spec: RobotSpec) -> float:
    """``stand``'s default push [N]: 0.3x the robot's measured forward abrupt threshold, 100 N for
    a spec whose thresholds are not measured (a robot of one's own)."""
    from safety_monitor.data.calibration import threshold_n

    try:
        return round(STAND_PUSH_FRACTION * threshold_n(spec.name, "abrupt"), 1)
    except SafetyMonitorError:
        return 100.0


def stand(
    spec: RobotSpec, duration_s: float = 4.0, push_force_n: float | None = None, push_time_s: float = 1.5
) -> StandSummary:
    """Stand for ``duration_s`` [s] with a 0.075 s forward torso push of ``push_force_n`` [N]
    (default: 0.3x the robot's measured forward abrupt threshold, 89 N for Talos, 32 N for G1; a
    fixed 100 N was 0.34x Talos's but 0.95x G1's, which took G1's ZMP to its soles' edge; 100 N
    for a robot whose thresholds are not measured)."""
    for name, value in (("duration_s", duration_s), ("push_force_n", push_force_n), ("push_time_s", push_time_s)):
        if value is None and name == "push_force_n":
            continue
        if finite_float(value) is None:
            raise InvalidConfigError(f"{name} must be a finite number, got {value!r}", name)
    if not duration_s > 0:
        raise InvalidConfigError("duration_s must be positive", "duration_s")
    if push_force_n is None:
        push_force_n = stand_push_n(spec)
    elif push_force_n < 0:
        raise InvalidConfigError(f"push_force_n must be a non-negative force [N], got {push_force_n!r}", "push_force_n")
    push = make_push(spec, "abrupt", push_force_n, push_time_s) if push_time_s >= 0 else None
    if push is None or not push.end_s < duration_s:
        # A run that ends inside the push reported the whole push's force for 20 ms of it.
        ends = "" if push is None else f", which ends at {push.end_s:g} s: give a duration over that"
        raise InvalidConfigError(
            f"the push at {push_time_s:g} s must fall inside the run{ends}",
            "duration_s" if push is not None else "push_time_s",
        )
    recorder = BalanceRecorder(spec)
    result, _ = simulate_push(spec, push, duration_s=duration_s, plugins=(recorder,))
    samples = recorder.samples
    before = [s for s in samples if s.time_s < push_time_s] or samples[:1]
    end = samples[-1]
    return StandSummary(
        robot=spec.name,
        mass_kg=recorder.body.mass_kg,
        # The runner ends a run after_fall_s after a fall (the summed 1 ms steps of a full run
        # are the duration asked for, to rounding: that is printed then).
        duration_s=result.simulated_s if result.fell else duration_s,
        push_force_n=push_force_n,
        push_time_s=push_time_s,
        fell=result.fell,
        com_height_m=float(end.com_in_midsole[2]),
        com_drift_m=float(np.linalg.norm(end.com[:2] - samples[0].com[:2])),
        zmp_com_distance_max_m=max(float(np.linalg.norm(s.zmp[:2] - s.com[:2])) for s in before[1:] or before),
        zmp_margin_min_m=min(s.zmp_margin_m for s in samples[1:]),
        capture_point_margin_min_m=min(s.capture_point_margin_m for s in samples[1:]),
        support_area_m2=end.support_polygon.area_m2,
        sole_normal_forces_n=(float(end.sole_normal_forces_n[0]), float(end.sole_normal_forces_n[1])),
        controller_tick_us_p50=result.controller_tick_us_p50,
        controller_tick_us_p99=result.controller_tick_us_p99,
        solver_failures=result.solver_failures,
    )
