"""Run one push under the standing QP in MuJoCo and report whether and when the robot fell."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.plugins import Fallback, Plugin
from controller.standing_qp import StandingQP
from robots.errors import InvalidConfigError
from robots.pinocchio_model import robot_mass_kg, standing_configuration
from robots.scene import Scene, build_scene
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


def body_id(scene: Scene, name: str) -> int:
    """The MuJoCo id of body ``name``; a clear error naming the field when it does not exist."""
    index = int(mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, name))
    if index < 0:
        raise InvalidConfigError(f"robot has no body {name!r}", "body")
    return index


def incipient_slope_nps(spec: RobotSpec) -> float:
    """The incipient ramp slope [N/s] for ``spec``: the paper's, scaled by mass."""
    return INCIPIENT_SLOPE_NPS_PER_KG * robot_mass_kg(spec)


def make_push(
    spec: RobotSpec, fault: str, force_n: float, start_s: float, direction_deg: float = 0.0, body: str | None = None
) -> Push:
    return Push(fault, start_s, force_n, direction_deg, slope_nps=incipient_slope_nps(spec), body=body)


def fault_start_s(seed: int) -> float:
    """The push onset of a seeded run: uniform in [1.0, 2.0] s after the start."""
    return float(np.random.default_rng(seed).uniform(1.0, 2.0))


def simulate_push(
    spec: RobotSpec,
    push: Push | tuple[Push, ...],
    duration_s: float | None = None,
    solver: str = "osqp",
    plugins: tuple[Plugin, ...] = (),
    fallback: Fallback | None = None,
    body: str | None = None,
    on_plant_step: Callable[[ControlLoop], None] | None = None,
) -> tuple[PushResult, ControlLoop]:
    """Stand ``spec`` under the QP, apply ``push`` (one, or several in time order) to its own
    ``body``, else to ``body`` (default: the torso), run until 3 s after the last push ends (or
    ``duration_s``), stopping shortly after a fall. ``on_plant_step(loop)`` runs after every plant step."""
    if duration_s is not None and not duration_s > 0:
        raise InvalidConfigError("duration must be positive [s]", "duration")
    pushes = push if isinstance(push, tuple) else (push,)
    if not pushes:
        raise InvalidConfigError("at least one push is needed", "push")
    scene = build_scene(spec)
    controller = StandingQP(spec, gains_for(spec.name), solver=solver)
    loop = ControlLoop(scene, controller, plugins=plugins, fallback=fallback)
    loop.reset(standing_configuration(spec, controller.model))
    default = scene.torso_body_id if body is None else body_id(scene, body)
    targets = [default if p.body is None else body_id(scene, p.body) for p in pushes]
    end = pushes[-1].end_s + SETTLE_S if duration_s is None else duration_s
    fall_time: list[float] = []

    def disturbance(t: float) -> tuple[int, np.ndarray] | None:
        for p, target in zip(pushes, targets, strict=True):
            if p.start_s <= t < p.end_s:
                return target, p.force(t)
        return None

    def stop(lp: ControlLoop) -> bool:
        height = lp.record.com_height_m[-1]
        if not fall_time and height < spec.fall_height_m:
            fall_time.append(lp.record.time_s[-1])
        return bool(fall_time) and lp.data.time > fall_time[0] + AFTER_FALL_S

    loop.run(end, disturbance, stop, on_plant_step)
    ticks_us = np.array(loop.record.controller_tick_s) * 1e6
    result = PushResult(
        robot=spec.name,
        fault=pushes[-1].kind if len(pushes) == 1 else "intermittent",
        force_n=pushes[-1].force_n,
        direction_deg=pushes[-1].direction_deg,
        fell=bool(fall_time),
        fault_time_s=pushes[0].start_s,
        fault_end_s=pushes[-1].end_s,
        fall_time_s=fall_time[0] if fall_time else None,
        controller_tick_us_p50=float(np.percentile(ticks_us, 50)),
        controller_tick_us_p99=float(np.percentile(ticks_us, 99)),
        solver_failures=loop.counters.solver_failures,
        plugin_errors=sum(loop.counters.plugin_errors.values()),
        simulated_s=float(loop.data.time),
    )
    return result, loop
