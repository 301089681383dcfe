"""One push (or a few) under the standing QP in MuJoCo: whether and when the robot fell.

A thin summary over :func:`safety_monitor.data.runner.run_pushes`, the one runner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controller.loop import ControlLoop
from controller.plugins import Fallback, Plugin
from controller.state_source import EstimatedState
from models.simulated_sensors import HARDWARE_LIKE_SENSORS
from robots.pinocchio_model import robot_mass_kg
from robots.scene import Scene, build_scene
from robots.spec import RobotSpec
from safety_monitor.data.faults import INCIPIENT_SLOPE_NPS_PER_KG, Push
from safety_monitor.data.runner import run_pushes
from safety_monitor.data.states import check_state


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
    extended: bool = False  # run on past its settling time because the robot was going down


def incipient_slope_nps(spec: RobotSpec) -> float:
    """The incipient ramp slope [N/s] for ``spec``: the paper's, scaled by mass."""
    return INCIPIENT_SLOPE_NPS_PER_KG * robot_mass_kg(spec)


def make_push(
    spec: RobotSpec, fault: str, force_n: float, start_s: float, direction_deg: float = 0.0, body: str | None = None
) -> Push:
    return Push(fault, start_s, force_n, direction_deg, slope_nps=incipient_slope_nps(spec), body=body)


def estimated_state(scene: Scene, seed: int) -> EstimatedState:
    """Hardware-like sensors (``models.simulated_sensors.HARDWARE_LIKE_SENSORS``, their noise
    drawn from ``seed``) and the state estimator, tracking its errors: the state a run on
    ``state="estimated"`` gives the controller and the monitor."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 14]))
    return EstimatedState(scene, HARDWARE_LIKE_SENSORS, rng)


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
    state: str = "true",
    seed: int = 0,
    sole_release: bool = True,
) -> tuple[PushResult, ControlLoop]:
    """Stand ``spec`` under the QP, apply ``push`` (one, or several in time order) to its own
    ``body``, else to ``body`` (default: the torso), by the runner's rules
    (:class:`~safety_monitor.data.runner.RunRules`), or for exactly ``duration_s``.
    ``on_plant_step(loop)`` runs after every plant step. ``state``: what the controller and the
    plugins see, the simulator's state ("true") or the estimator's ("estimated", from sensors
    whose noise ``seed`` draws; ``loop.state_source.errors`` then holds its errors).
    ``sole_release``: the standing QP releases a sole the robot lifts (see
    :func:`~safety_monitor.data.runner.run_pushes`)."""
    pushes = tuple(push) if isinstance(push, tuple | list) else (push,)
    check_state(state)
    scene = build_scene(spec)
    run = run_pushes(
        spec,
        pushes,
        default_body=body,
        duration_s=duration_s,
        plugins=plugins,
        fallback=fallback,
        solver=solver,
        on_plant_step=on_plant_step,
        sole_release=sole_release,
        scene=scene,
        state_source=estimated_state(scene, seed) if state == "estimated" else None,
    )
    loop = run.loop
    ticks_us = np.array(loop.record.controller_tick_s) * 1e6
    result = PushResult(
        robot=spec.name,
        fault=pushes[-1].kind if len(pushes) == 1 else "intermittent",
        force_n=pushes[-1].force_n,
        direction_deg=pushes[-1].direction_deg,
        fell=run.fell,
        fault_time_s=pushes[0].start_s,
        fault_end_s=pushes[-1].end_s,
        fall_time_s=run.fall_time_s,
        controller_tick_us_p50=float(np.percentile(ticks_us, 50)),
        controller_tick_us_p99=float(np.percentile(ticks_us, 99)),
        solver_failures=loop.counters.solver_failures,
        plugin_errors=sum(loop.counters.plugin_errors.values()),
        simulated_s=float(loop.data.time),
        extended=run.extended,
    )
    return result, loop
