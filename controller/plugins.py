"""The control loop's plugin and fallback interfaces.

A plugin is called every control tick with a :class:`Tick`. Observer-style plugins read the state
and may annotate the tick or raise an alarm; controller-style plugins may also override the
command. A fallback is a registered behaviour that takes over the command from the tick after an
alarm. The loop catches whatever a plugin or fallback throws, counts it, reports it once and
goes on: a monitor never crashes the robot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from models.state import RobotState


@dataclass(frozen=True)
class Alarm:
    """A plugin's alarm: raised at ``time_s`` [s] by ``source``, with free-form details."""

    time_s: float
    source: str
    reason: str
    details: dict[str, float] = field(default_factory=dict)


class Tick:
    """What one control tick hands the plugins.

    ``q``, ``v``: the measured state (Pinocchio convention); ``command``: the joint torques the
    controller computed [N m]; ``state()``: the full :class:`RobotState`, sole wrenches included,
    built only when a plugin asks for it; ``sole_normal_forces()``: the soles' normal forces [N]
    (left, right), the state's if it is built or ``loads_fn`` is not given, else read alone (a
    plugin that needs the loads every tick need not build the state every tick); ``fallback``:
    the name of the fallback that commands this tick (engaged on an earlier tick: ``command`` is
    then its last one, and the loop's controller computed nothing), None while the controller does.
    """

    def __init__(
        self,
        time_s: float,
        q: np.ndarray,
        v: np.ndarray,
        command: np.ndarray,
        state_fn: Callable[[], RobotState],
        loads_fn: Callable[[], np.ndarray] | None = None,
        fallback: str | None = None,
    ) -> None:
        self.time_s = time_s
        self.q = q
        self.v = v
        self.command = command
        self.annotations: dict[str, object] = {}
        self.alarms: list[Alarm] = []
        self.overridden_by: str | None = None
        self._state_fn = state_fn
        self._loads_fn = loads_fn
        self._state: RobotState | None = None
        self.fallback = fallback

    def state(self) -> RobotState:
        if self._state is None:
            self._state = self._state_fn()
        return self._state

    def sole_normal_forces(self) -> np.ndarray:
        if self._state is not None or self._loads_fn is None:
            return np.asarray(self.state().sole_wrenches[:, 2])
        return self._loads_fn()

    def finite(self) -> bool:
        """Whether ``q`` and ``v`` are all finite (a fallback engages on nothing else)."""
        return bool(np.isfinite(self.q).all() and np.isfinite(self.v).all())

    def annotate(self, key: str, value: object) -> None:
        self.annotations[key] = value

    def raise_alarm(self, source: str, reason: str, **details: float) -> Alarm:
        alarm = Alarm(self.time_s, source, reason, dict(details))
        self.alarms.append(alarm)
        return alarm

    def override_command(self, source: str, tau: np.ndarray) -> None:
        """Replace the command (controller-style plugins only)."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != self.command.shape or not np.isfinite(tau).all():
            raise ValueError(f"override from {source}: torques must be {self.command.shape} finite values")
        self.command = tau
        self.overridden_by = source


class Plugin(Protocol):
    """Anything with a ``name`` and an ``on_tick(tick)`` method; one that also has ``reset()``
    (no arguments) is reset by :meth:`controller.loop.ControlLoop.reset`, a new episode."""

    name: str

    def on_tick(self, tick: Tick) -> None: ...


class Fallback(Protocol):
    """A behaviour that takes over once an alarm is raised.

    ``engage`` is called on the tick that raised the alarm, once its command is chosen;
    ``command`` then gives the torques of every later tick. An ``engage`` that raises leaves
    the loop's controller commanding, and is called again the next tick (a fallback engaged on
    a NaN reading would command from garbage). One that carries ``spec`` (the robot it is built
    for, as this package's do) is refused by a loop of another robot. A fallback may also carry
    ``alarm_fpr`` (a share of survived pushes) and ``alarm_threshold`` (a probability): the
    monitor threshold it asks for when the caller sets none, the model's threshold at that
    false-alarm rate where the model carries a curve, else the probability (the ``step``
    fallback, whose false alarm costs a step, asks for an eager one;
    :func:`controller.fallbacks.asked_threshold`).
    """

    name: str

    def engage(self, tick: Tick, alarm: Alarm) -> None: ...

    def command(self, tick: Tick) -> np.ndarray: ...


class SensorModel(Protocol):
    """What the controller and plugins see of the true state: noise, latency, bias. One that
    also has ``reset()`` (no arguments: a new run, its latency buffer emptied) is reset by
    :meth:`controller.loop.ControlLoop.reset`."""

    def measure(self, time_s: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class StateSource(Protocol):
    """Where the controller and plugins get the state instead of the simulator: sensors plus an
    estimator (:class:`~controller.state_source.EstimatedState`). ``reset(data, q0)`` starts a
    run at configuration ``q0``; ``read(data)`` gives this tick's state."""

    def reset(self, data: mujoco.MjData, q0: np.ndarray) -> None: ...

    def read(self, data: mujoco.MjData) -> RobotState: ...


class ActuatorModel(Protocol):
    """What the joints receive of the commanded torques: noise, saturation, delay; a
    ``reset()`` is called as a sensor model's is."""

    def apply(self, tau: np.ndarray) -> np.ndarray: ...
