"""Run one push under the standing QP in MuJoCo and report whether and when the robot fell."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.plugins import Fallback, Plugin
from controller.standing_qp import StandingQP
from robots.errors import InvalidConfigError
from robots.pinocchio_model import robot_mass_kg, standing_configuration
from robots.scene import build_scene
from robots.spec import RobotSpec
from safety_monitor.faults import INCIPIENT_SLOPE_NPS_PER_KG, Push

SETTLE_S = 3.0  # a safe run lasts this long after the push ends
AFTER_FALL_S = 0.2


@dataclass(frozen=True)
class PushResult:
    """Outcome of one push; times in [s] from the start of the run."""

    robot: str
    fault: str
    force_n: float
    direction_deg: float
    fell: bool
    fault_time_s: float
    fault_end_s: float
    fall_time_s: float | None
    controller_tick_us_p50: float
    controller_tick_us_p99: float
    solver_failures: int
    plugin_errors: int
    simulated_s: float


def incipient_slope_nps(spec: RobotSpec) -> float:
    """The incipient ramp slope [N/s] for ``spec``: the paper's, scaled by mass."""
    return INCIPIENT_SLOPE_NPS_PER_KG * robot_mass_kg(spec)


def make_push(spec: RobotSpec, fault: str, force_n: float, start_s: float, direction_deg: float = 0.0) -> Push:
    return Push(fault, start_s, force_n, direction_deg, slope_nps=incipient_slope_nps(spec))


def fault_start_s(seed: int) -> float:
    """The push onset of a seeded run: uniform in [1.0, 2.0] s after the start."""
    return float(np.random.default_rng(seed).uniform(1.0, 2.0))


def simulate_push(
    spec: RobotSpec,
    push: Push,
    duration_s: float | None = None,
    solver: str = "osqp",
    plugins: tuple[Plugin, ...] = (),
    fallback: Fallback | None = None,
) -> tuple[PushResult, ControlLoop]:
    """Stand ``spec`` under the QP, apply ``push`` to its torso, run until 3 s after the push
    ends (or ``duration_s``), stopping shortly after a fall."""
    if duration_s is not None and not duration_s > 0:
        raise InvalidConfigError("duration must be positive [s]", "duration")
    scene = build_scene(spec)
    controller = StandingQP(spec, gains_for(spec.name), solver=solver)
    loop = ControlLoop(scene, controller, plugins=plugins, fallback=fallback)
    loop.reset(standing_configuration(spec, controller.model))
    torso = scene.torso_body_id
    end = push.end_s + SETTLE_S if duration_s is None else duration_s
    fall_time: list[float] = []

    def disturbance(t: float) -> tuple[int, np.ndarray] | None:
        return (torso, push.force(t)) if push.start_s <= t < push.end_s else None

    def stop(lp: ControlLoop) -> bool:
        height = lp.record.com_height_m[-1]
        if not fall_time and height < spec.fall_height_m:
            fall_time.append(lp.record.time_s[-1])
        return bool(fall_time) and lp.data.time > fall_time[0] + AFTER_FALL_S

    loop.run(end, disturbance, stop)
    ticks_us = np.array(loop.record.controller_tick_s) * 1e6
    result = PushResult(
        robot=spec.name,
        fault=push.kind,
        force_n=push.force_n,
        direction_deg=push.direction_deg,
        fell=bool(fall_time),
        fault_time_s=push.start_s,
        fault_end_s=push.end_s,
        fall_time_s=fall_time[0] if fall_time else None,
        controller_tick_us_p50=float(np.percentile(ticks_us, 50)),
        controller_tick_us_p99=float(np.percentile(ticks_us, 99)),
        solver_failures=loop.counters.solver_failures,
        plugin_errors=sum(loop.counters.plugin_errors.values()),
        simulated_s=float(loop.data.time),
    )
    return result, loop
