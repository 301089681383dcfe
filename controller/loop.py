"""The control loop: MuJoCo plant, a controller, plugins and a fallback hook.

The controller is anything with the :class:`~controller.interface.Controller` interface (the
standing QP, for one). The plant steps at its own rate (1 kHz by default); the controller runs every
``plant_rate / controller_rate`` steps and its torques are held in between. On each controller
tick the plugins see the state; once one raises an alarm, the registered fallback commands from
the next tick on. A failed QP gives the safe command (gravity compensation plus joint damping) and
is counted; a fallen robot's failure streak backs off (:class:`~controller.backoff.FailureBackoff`).
A plugin or fallback that throws is caught, counted and reported once.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from controller.backoff import FailureBackoff
from controller.interface import Controller
from controller.plugins import ActuatorModel, Alarm, Fallback, Plugin, SensorModel, StateSource, Tick
from controller.posture_pd import PosturePD
from controller.sole_release import SoleRelease
from models.mujoco_adapter import MujocoStateReader
from models.state import RobotState
from robots.errors import InvalidConfigError, SimulationDivergedError
from robots.numbers import finite_float, is_integer
from robots.scene import Scene
from robots.spec import RobotSpec

log = logging.getLogger(__name__)

# An external wrench schedule: time [s] -> (body id, force [N] (3,)) or None.
Disturbance = Callable[[float], "tuple[int, np.ndarray] | None"]


@dataclass
class LoopCounters:
    """What went wrong, counted; ``errors`` keeps the first message of each source."""

    ticks: int = 0
    solver_failures: int = 0
    solver_skipped: int = 0  # ticks given the safe command without a solve, after a failure streak
    plugin_errors: dict[str, int] = field(default_factory=dict)
    fallback_errors: int = 0
    # Ticks whose command, after the controller and the plugins, was not nj finite torques (a
    # controller that says solved with NaN, a plugin that wrote into the command or replaced it):
    # the safe command was sent instead.
    bad_commands: int = 0
    # Ticks whose state could not be read (the state source or sensor model raised): the last
    # command held, no solve, no plugin; and ticks whose actuator model raised or gave no finite
    # torques: the command sent as it was.
    state_errors: int = 0
    actuator_errors: int = 0
    errors: dict[str, str] = field(default_factory=dict)


# The sources, in counters.errors, of the ticks counted in state_errors (a state source, a sensor
# model, the loop's own read) and actuator_errors.
STATE_SOURCE_ERROR, SENSORS_ERROR, STATE_READ_ERROR, ACTUATORS_ERROR = (
    "state source",
    "sensors",
    "state read",
    "actuators",
)
HOOK_ERRORS = (STATE_SOURCE_ERROR, SENSORS_ERROR, STATE_READ_ERROR, ACTUATORS_ERROR)


@dataclass
class LoopRecord:
    """Per-controller-tick log of a run: about 100 bytes a tick, so a loop that runs for hours
    clears it now and then (:meth:`clear`; ``benchmarks/soak.py`` does every minute).
    ``command_source``: ``controller``, ``safe``, ``held`` (no state that tick), ``fallback NAME``
    or the overriding plugin's name."""

    time_s: list[float] = field(default_factory=list)
    # MuJoCo's subtree CoM after the last plant step, which describes the pose at that step's
    # start: 1 ms before time_s (3 mm of a fall at 3 m/s; the fall rule reads it, as the data did).
    com_height_m: list[float] = field(default_factory=list)
    controller_tick_s: list[float] = field(default_factory=list)
    command_source: list[str] = field(default_factory=list)

    def clear(self) -> None:
        """Drop every tick logged so far."""
        for ticks in (self.time_s, self.com_height_m, self.controller_tick_s, self.command_source):
            ticks.clear()


@contextlib.contextmanager
def _collector_paused(period_ticks: int) -> Iterator[None]:
    """Python's cyclic garbage collector off for the run (its pauses, 0.05-5 ms at random ticks,
    were the controller tick's tail), restored after; the loop collects the young generation
    every ``period_ticks`` itself (0: the collector is left alone)."""
    paused = period_ticks > 0 and gc.isenabled()
    if paused:
        gc.disable()
    try:
        yield
    finally:
        if paused:
            gc.enable()


class ControlLoop:
    """Runs ``controller`` on ``scene``'s plant with plugins and an optional fallback.

    ``failure_backoff_ticks`` and ``backoff_below_com_fraction`` set the failed-solve back-off
    (:class:`~controller.backoff.FailureBackoff`: its period and its fallen test).

    The state the controller and plugins see: the simulator's (``sensors``: with its noise and
    latency), or a ``state_source``'s (sensors and an estimator: the whole
    :class:`~models.state.RobotState` comes from it). ``last_state`` is the state of the last tick
    when a state source gives it. The loop's own bookkeeping (the fallen test, the record) reads
    the simulator's truth.

    ``gc_period_ticks``: :meth:`run` turns Python's cyclic garbage collector off while it runs and
    collects the young generation itself every that many ticks (0: leaves the collector alone).
    """

    def __init__(
        self,
        scene: Scene,
        controller: Controller,
        plugins: Sequence[Plugin] = (),
        fallback: Fallback | None = None,
        safe_damping_nms: float = 20.0,
        sensors: SensorModel | None = None,
        actuators: ActuatorModel | None = None,
        failure_backoff_ticks: int = 50,
        backoff_below_com_fraction: float = 0.5,
        state_source: StateSource | None = None,
        gc_period_ticks: int = 5000,
    ) -> None:
        if sensors is not None and state_source is not None:
            raise InvalidConfigError("give sensors (a noisy true state) or a state source, not both", "state_source")
        _check_arguments(
            scene,
            controller,
            plugins,
            safe_damping_nms,
            failure_backoff_ticks,
            backoff_below_com_fraction,
            gc_period_ticks,
        )
        _check_hooks(fallback, sensors, actuators, state_source)
        self.scene = scene
        self.sensors = sensors
        self.state_source = state_source
        self.last_state: RobotState | None = None
        self.gc_period_ticks = gc_period_ticks
        self.actuators = actuators
        self.controller = controller
        self.plugins = list(plugins)
        built_for = getattr(getattr(fallback, "spec", None), "name", None)
        if built_for is not None and built_for != scene.spec.name:
            raise InvalidConfigError(
                f"the fallback {getattr(fallback, 'name', '?')!r} is built for {built_for!r}, the loop's robot is "
                f"{scene.spec.name!r}",
                "fallback",
            )
        source_scene = getattr(getattr(state_source, "sensors", None), "scene", None)
        source_for = getattr(getattr(source_scene, "spec", None), "name", None)
        if source_for is not None and source_for != scene.spec.name:  # it read the plant through another's addresses
            raise InvalidConfigError(
                f"the state source is built for {source_for!r}, the loop's robot is {scene.spec.name!r}", "state_source"
            )
        self.fallback = fallback
        self.reader = MujocoStateReader(scene)
        self.data = scene.make_data()
        self.counters = LoopCounters()
        self.record = LoopRecord()
        self.alarm: Alarm | None = None
        self.fallback_engaged_time_s: float | None = None
        rate_hz = controller.rate_hz
        if not (finite_float(rate_hz) is not None and rate_hz > 0):
            raise InvalidConfigError(
                f"the controller's rate_hz must be a positive number [Hz], got {rate_hz!r}", "rate_hz"
            )
        steps = 1.0 / (rate_hz * scene.model.opt.timestep)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise InvalidConfigError(
                "controller rate must divide the plant rate "
                f"({1 / scene.model.opt.timestep:.0f} Hz / {controller.rate_hz:g} Hz)",
                "rate_hz",
            )
        self.steps_per_tick = round(steps)
        # Fallen: the plant's CoM (MuJoCo's, already computed) under the fraction of its height at reset.
        self.backoff = FailureBackoff(failure_backoff_ticks, backoff_below_com_fraction)
        self._safe = PosturePD(controller.model, np.zeros(controller.model.nq), 0.0, safe_damping_nms)
        self._command = np.zeros(controller.nj)
        self._fallback_active = False
        self._pushed = False
        self._was_reset = False

    def reset(self, q0: np.ndarray) -> None:
        """Put the robot at configuration q0 (Pinocchio convention), at rest, and the controller's
        references there; a new episode for the plugins too: each that has a ``reset()`` (a fall
        monitor's latched alarm, a reflex's) is reset, what it raises counted as a tick's would be.
        ``record`` and ``counters`` run on across episodes (``record.clear()``; a new
        :class:`LoopCounters` to start counting again). Sensor and actuator models with a
        ``reset()`` are reset too (:class:`~controller.plugins.SensorModel`). A ``q0`` the
        controller refuses leaves the loop unrun until a reset succeeds (it ran on, half reset,
        with the last episode's alarm and fallback)."""
        self._was_reset = False
        self.controller.reset(q0)  # checks q0 before the plant and the hooks are touched
        mujoco.mj_resetData(self.scene.model, self.data)
        self._pushed = False
        self.reader.write_configuration(self.data, q0, np.zeros(self.controller.nv))
        mujoco.mj_forward(self.scene.model, self.data)
        if self.state_source is not None:
            self.state_source.reset(self.data, q0)
        self.last_state = None
        for model in (self.sensors, self.actuators):  # a latency buffer of the episode before
            reset = getattr(model, "reset", None)
            if callable(reset):
                reset()
        self._command = np.zeros(self.controller.nj)  # what a NaN first reading holds
        self.alarm = None
        self.fallback_engaged_time_s = None
        self._fallback_active = False
        self.backoff.reset(self._com_height_m())
        self._was_reset = True
        for plugin in self.plugins:
            reset = getattr(plugin, "reset", None)
            if callable(reset):
                try:
                    reset()
                except Exception as exc:  # never out of the loop's own reset either
                    name = getattr(plugin, "name", type(plugin).__name__)
                    self.counters.plugin_errors[name] = self.counters.plugin_errors.get(name, 0) + 1
                    self._report(f"plugin {name}", exc)

    def _check_reset(self) -> None:
        if not self._was_reset:  # it ran with zero references before
            raise InvalidConfigError(
                "reset(q0) the loop before running it (it sets the robot and the references)", "reset"
            )

    def _com_height_m(self) -> float:
        return float(self.data.subtree_com[self.scene.base_body_id][2])

    def safe_command(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Gravity compensation plus joint damping; on a state that gives no finite torques (a
        NaN reading), the last tick's command held (zero torques before any)."""
        tau = np.full(self.controller.nj, np.nan)
        model = self._safe.model
        if np.shape(q) == (model.nq,) and np.shape(v) == (model.nv,):
            try:
                tau = self._safe.torques(q, v)
            except Exception as exc:  # never a raise: the held command
                self._report("safe command", exc)
        else:  # a state of the wrong size (a v of 7 broadcast one velocity over every joint)
            self._report("safe command", ValueError(f"a state of q {np.shape(q)}, v {np.shape(v)}"))
        if tau.shape == (self.controller.nj,) and np.isfinite(tau).all():
            return tau
        return self._command.copy() if np.isfinite(self._command).all() else np.zeros(self.controller.nj)

    def _report(self, source: str, exc: BaseException) -> None:
        if source not in self.counters.errors:
            try:
                text = f"{type(exc).__name__}: {exc}"
            except Exception:  # an exception whose __str__ raises: out of the loop's handler, before
                text = f"{type(exc).__name__}: (its message raised)"
            self.counters.errors[source] = text
            log.warning("%s raised %s (counted; reported once)", source, text)

    def _measured_state(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        # q, v: this tick's (measured) state, already read; the wrenches and torques are read now.
        data, reader = self.data, self.reader
        return RobotState(float(data.time), q, v, reader.sole_wrenches(data), reader.joint_torques(data))

    def _control_tick(self) -> None:
        data = self.data
        t0 = time.perf_counter()
        estimate: RobotState | None = None
        try:
            if self.state_source is not None:
                estimate = self.state_source.read(data)
                self.last_state = estimate
                q, v = estimate.q, estimate.v
            else:
                q = self.reader.configuration(data)
                v = self.reader.velocity(data)
                if self.sensors is not None:
                    q, v = self.sensors.measure(float(data.time), q, v)
        except Exception as exc:  # a late packet, a driver error: no state this tick, never a raise
            self.counters.state_errors += 1
            if self.state_source is not None:
                origin = STATE_SOURCE_ERROR
            else:
                origin = SENSORS_ERROR if self.sensors is not None else STATE_READ_ERROR
            self._report(origin, exc)
            self._held_tick(t0)
            return
        source = "controller"
        if self._fallback_active:
            # The fallback commands: neither a QP nor a safe command is computed to be thrown away
            # (the safe command is computed below only if the fallback fails).
            solved, command = True, self._command
        elif self.backoff.skip(self._com_height_m):
            self.counters.solver_skipped += 1
            solved, command = True, self.safe_command(q, v)
            source = "safe"
        else:
            try:
                output = self.controller.compute(q, v)
                solved = output.solved
                command = output.tau if isinstance(output.tau, np.ndarray) else _as_torques(output.tau)
            except Exception as exc:  # a controller bug must not crash the loop either
                self._report("controller", exc)
                solved = False
                command = np.empty(0)
            self.backoff.record(solved)
        if not solved:
            self.counters.solver_failures += 1
            command = self.safe_command(q, v)
            source = "safe"
        commanding = self.fallback.name if self._fallback_active and self.fallback is not None else None
        if estimate is not None:
            tick = Tick(float(data.time), q, v, command, lambda: estimate, fallback=commanding)
        else:
            reader = self.reader
            tick = Tick(
                float(data.time),
                q,
                v,
                command,
                lambda: self._measured_state(q, v),
                lambda: reader.sole_normal_forces(data),
                commanding,
            )
        for plugin in self.plugins:
            before = (tick.command, tick.overridden_by, len(tick.alarms))
            try:
                plugin.on_tick(tick)
            except Exception as exc:
                # What a plugin that raised did to the tick is undone: its override, its alarms.
                tick.command, tick.overridden_by = before[0], before[1]
                del tick.alarms[before[2] :]
                name = getattr(plugin, "name", type(plugin).__name__)
                self.counters.plugin_errors[name] = self.counters.plugin_errors.get(name, 0) + 1
                self._report(f"plugin {name}", exc)
        if tick.overridden_by is not None:
            source = tick.overridden_by
        command = tick.command
        # The command about to be sent (the fallback's is checked below): a controller that said
        # solved with NaN torques, a plugin that wrote into it in place or replaced it without
        # override_command, would reach the motors (MuJoCo zeroes NaN controls: a limp robot).
        if not isinstance(command, np.ndarray):  # a plugin that put a list there
            command = _as_torques(command)
        if not _are_torques(command, self.controller.nj):
            self.counters.bad_commands += 1
            self._report(
                "command",
                ValueError(f"the command ({source}, after the plugins) is not {self.controller.nj} finite torques"),
            )
            command = self.safe_command(q, v)
            source = "safe"
        if self._fallback_active and self.fallback is not None:
            try:
                # A copy: the array the fallback keeps is not the one the next tick's plugins get.
                command = np.array(self.fallback.command(tick), dtype=float)
                if not _are_torques(command, self.controller.nj):
                    raise ValueError(f"fallback command must be {self.controller.nj} finite torques")
                source = f"fallback {self.fallback.name}"
            except Exception as exc:
                self.counters.fallback_errors += 1
                self._report(f"fallback {self.fallback.name}", exc)
                command = self.safe_command(q, v)
                source = "safe"
        if tick.alarms and self.alarm is None:
            self.alarm = tick.alarms[0]
        if self.alarm is not None and not self._fallback_active and self.fallback is not None:
            # Engage now: the fallback commands from the next tick on. One that raised (a NaN
            # reading) has not engaged: the controller goes on and it is asked again next tick.
            try:
                self.fallback.engage(tick, self.alarm)
                self._fallback_active = True
                self.fallback_engaged_time_s = tick.time_s
            except Exception as exc:
                self.counters.fallback_errors += 1
                self._report(f"fallback {self.fallback.name}", exc)
        self._command = command
        self._log_tick(tick.time_s, t0, source)

    def _held_tick(self, t0: float) -> None:
        """A tick with no state: the last command held (the fallback's too, a fallback tick still),
        nothing solved or asked of the plugins."""
        fallback = self.fallback.name if self._fallback_active and self.fallback is not None else None
        self._log_tick(float(self.data.time), t0, "held" if fallback is None else f"fallback {fallback} (held)")

    def _log_tick(self, time_s: float, t0: float, source: str) -> None:
        self.counters.ticks += 1
        record = self.record
        record.time_s.append(time_s)
        record.com_height_m.append(float(self.data.subtree_com[self.scene.base_body_id][2]))
        record.controller_tick_s.append(time.perf_counter() - t0)
        record.command_source.append(source)

    def step(
        self,
        disturbance: Disturbance | None = None,
        on_plant_step: Callable[[ControlLoop], None] | None = None,
    ) -> None:
        """One controller period: a controller tick, then ``steps_per_tick`` plant steps;
        ``on_plant_step(loop)`` is called after each plant step (recorders sample there)."""
        self._check_reset()
        self._control_tick()
        model, data = self.scene.model, self.data
        command = self._command if self.actuators is None else self._actuated(self._command)
        data.ctrl[self.scene.actuator_ids] = command
        if disturbance is None and not self._pushed and on_plant_step is None:
            mujoco.mj_step(model, data, nstep=self.steps_per_tick)
            return
        for _ in range(self.steps_per_tick):
            push = disturbance(float(data.time)) if disturbance is not None else None
            if self._pushed:
                data.xfrc_applied[:] = 0.0
                self._pushed = False
            if push is not None:
                body, force = push
                data.xfrc_applied[body, :3] = force
                self._pushed = True
            mujoco.mj_step(model, data)
            if on_plant_step is not None:
                on_plant_step(self)

    def _actuated(self, command: np.ndarray) -> np.ndarray:
        """The actuator model's torques for ``command``; one that raises or gives no finite
        torques is counted and the command goes out as it was (it raised out of run())."""
        assert self.actuators is not None
        try:
            applied = self.actuators.apply(command)
            torques = applied if isinstance(applied, np.ndarray) else _as_torques(applied)
            if not _are_torques(torques, self.controller.nj):
                raise ValueError(f"actuators.apply must give {self.controller.nj} finite torques")
            return torques
        except Exception as exc:
            self.counters.actuator_errors += 1
            self._report(ACTUATORS_ERROR, exc)
            return command

    def run(
        self,
        duration_s: float,
        disturbance: Disturbance | None = None,
        stop: Callable[[ControlLoop], bool] | None = None,
        on_plant_step: Callable[[ControlLoop], None] | None = None,
    ) -> None:
        """Run for ``duration_s`` [s] of simulated time, or until ``stop(loop)`` is true.

        A plant that blew up (MuJoCo resets a diverged state to the model's initial one, its
        clock to 0: a NaN force, one of 1e12 N) raises :class:`SimulationDivergedError` instead of
        running on from the reset, which, with a push scheduled by time, never ended."""
        if not (finite_float(duration_s) is not None and duration_s > 0):
            raise InvalidConfigError("duration_s must be a positive finite number [s]", "duration_s")
        # Counted in ticks, not against the plant's clock: its sum of 1 ms steps drifts past the
        # 1e-9 s margin in a long run (29 of a 4 h soak's 60 s chunks ran a tick more). A duration
        # between two ticks runs to the next.
        tick_s = self.steps_per_tick * float(self.scene.model.opt.timestep)
        count = math.ceil((duration_s - 1e-9) / tick_s)
        with _collector_paused(self.gc_period_ticks):
            ticks = 0
            while ticks < count:
                before_s = float(self.data.time)
                self.step(disturbance, on_plant_step)
                ticks += 1
                if stop is not None and stop(self):  # a caller's own divergence check comes first
                    break
                if not self.data.time > before_s:
                    raise SimulationDivergedError(
                        f"the simulation blew up at {before_s:.3f} s: MuJoCo reset its state (a non-finite "
                        "or far too large force or command)",
                        "plant",
                    )
                if self.gc_period_ticks and ticks % self.gc_period_ticks == 0:
                    gc.collect(0)  # the young generation only, at a known tick


def _are_torques(command: np.ndarray, nj: int) -> bool:
    """``nj`` finite torques: the sum through a list is NaN or inf for any NaN or inf, without
    NumPy's overflow warning, 0.9 us a tick against 4 for np.isfinite().all()."""
    # Real numbers only: a complex or object array's sum raises or is no float.
    return command.shape == (nj,) and command.dtype.kind in "fiub" and math.isfinite(sum(command.tolist()))


def _as_torques(command: object) -> np.ndarray:
    """A command that is no array as one (an empty one where it is no sequence of numbers)."""
    try:
        return np.asarray(command, dtype=float)
    except (TypeError, ValueError):
        return np.empty(0)


def _check_hooks(fallback: object, sensors: object, actuators: object, state_source: object) -> None:
    """The fallback, sensor, actuator and state-source arguments, refused by name where they lack
    the methods the loop calls (a fallback's name, ``"recover"``, in place of the fallback)."""
    wanted = {
        "fallback": (fallback, ("engage", "command"), "make_fallback(name, spec)"),
        "sensors": (sensors, ("measure",), "a SensorModel, measure(time_s, q, v)"),
        "actuators": (actuators, ("apply",), "an ActuatorModel, apply(tau)"),
        "state_source": (state_source, ("reset", "read"), "a StateSource, reset(data, q0) and read(data)"),
    }
    for argument, (hook, methods, what) in wanted.items():
        if hook is None:
            continue
        missing = [m for m in methods if not callable(getattr(hook, m, None))]
        if missing:
            raise InvalidConfigError(
                f"{argument} must be {what}, got {type(hook).__name__} without {', '.join(missing)}", argument
            )
    if fallback is not None and not isinstance(getattr(fallback, "name", None), str):
        raise InvalidConfigError(f"the fallback must have a name (a str), got {type(fallback).__name__}", "fallback")


def _check_arguments(
    scene: object,
    controller: object,
    plugins: object,
    safe_damping_nms: object,
    failure_backoff_ticks: object,
    backoff_below_com_fraction: object,
    gc_period_ticks: object,
) -> None:
    """The loop's arguments, refused by name: a scene, a controller of the scene's robot (its nv
    and its number of joints), plugins each with ``on_tick``, and the numbers in their ranges."""
    if not isinstance(scene, Scene):
        raise InvalidConfigError(f"scene must be a Scene (build_scene), got {type(scene).__name__}", "scene")
    for attribute in ("compute", "reset", "nv", "nj", "rate_hz", "model"):
        if not hasattr(controller, attribute):
            raise InvalidConfigError(
                f"controller must have the Controller interface (StandingQP), got {type(controller).__name__} "
                f"without {attribute}",
                "controller",
            )
    nv, nj = scene.model.nv, len(scene.actuator_ids)
    if (controller.nv, controller.nj) != (nv, nj):  # type: ignore[attr-defined]
        built_for = getattr(getattr(controller, "spec", None), "name", "another robot")
        raise InvalidConfigError(
            f"the controller is built for {built_for} (nv {controller.nv}, {controller.nj} joints), the scene is "  # type: ignore[attr-defined]
            f"{scene.spec.name}'s (nv {nv}, {nj} joints)",
            "controller",
        )
    if not isinstance(plugins, Sequence) or isinstance(plugins, str):
        raise InvalidConfigError(f"plugins must be a sequence of plugins, got {type(plugins).__name__}", "plugins")
    for plugin in plugins:
        if not callable(getattr(plugin, "on_tick", None)):
            raise InvalidConfigError(f"a plugin must have on_tick(tick), got {type(plugin).__name__}", "plugins")
        # Its errors are counted under its name: a list there raised a TypeError out of the loop.
        name = getattr(plugin, "name", type(plugin).__name__)
        if not isinstance(name, str):
            raise InvalidConfigError(
                f"a plugin's name must be a string, got {type(name).__name__} on {type(plugin).__name__}", "plugins"
            )
        # A plugin that says which robot it is for (the fall monitors, the reflex: a ``spec``)
        # would read this robot's states as another's and watch nothing, degraded every tick.
        spec = getattr(plugin, "spec", None)
        if isinstance(spec, RobotSpec) and spec.name != scene.spec.name:
            raise InvalidConfigError(
                f"the plugin {getattr(plugin, 'name', type(plugin).__name__)!r} is built for {spec.name!r}, the "
                f"loop's robot is {scene.spec.name!r}",
                "plugins",
            )
    # A sole release switches its own controller's contacts: another's (another loop's robot
    # switched by this one's loads, this one's never), or two on one controller, is a wiring slip.
    releases = [p for p in plugins if isinstance(p, SoleRelease)]
    if any(p.controller is not controller for p in releases):
        raise InvalidConfigError("a SoleRelease plugin is built on another controller than the loop's", "plugins")
    if len(releases) > 1:
        raise InvalidConfigError(
            f"{len(releases)} SoleRelease plugins on the loop's controller: give it one", "plugins"
        )
    if not ((damping := finite_float(safe_damping_nms)) is not None and damping >= 0):
        raise InvalidConfigError("safe_damping_nms must be a finite non-negative number [N m s]", "safe_damping_nms")
    fraction = backoff_below_com_fraction  # over 1: backs off even upright (a test's lever)
    if not ((fraction_value := finite_float(fraction)) is not None and fraction_value >= 0):
        raise InvalidConfigError(
            "backoff_below_com_fraction must be a finite non-negative fraction of the standing CoM height",
            "backoff_below_com_fraction",
        )
    for name, value, least in (
        ("failure_backoff_ticks", failure_backoff_ticks, 1),
        ("gc_period_ticks", gc_period_ticks, 0),
    ):
        if not is_integer(value) or value < least:
            raise InvalidConfigError(f"{name} must be an integer of at least {least}, got {value!r}", name)
