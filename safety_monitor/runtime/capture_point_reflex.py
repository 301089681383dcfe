"""A control-rate trigger for a fallback whose false alarm is cheap: the capture point outside the support polygon.

:class:`CapturePointReflex` is a loop plugin. On every control tick it computes the
instantaneous capture point (Pratt et al. 2006: the CoM plus its velocity over the pendulum's
natural frequency) and its signed distance to the support polygon of the loaded soles (the
corners of both when neither is loaded), with the same code as the monitor's
``capture_point_margin_m`` feature (:class:`models.feature_extractor.FeatureExtractor`), and
raises one alarm, latched until :meth:`reset`, on the first tick with the capture point more
than ``margin_m`` outside. It is armed by the first tick with both soles loaded (standing: the
first ticks of a simulation land on one sole before the other, the capture point outside the
first one's polygon). Beside the fall monitor (whose 40 Hz windows and calibrated threshold
need 46-200 ms after an abrupt push to alarm) it engages a stepping fallback within a tick or
two of the capture point leaving the soles. It alarms on pushes the robot would survive too
(the capture point out and back): worth it only for a fallback that costs no fall when engaged
needlessly, as ``step`` (measured: ``safety-monitor fallbacks --trigger monitor+reflex``, the
README's Fallbacks).

A state it cannot use (non-finite, the wrong size, not a unit quaternion, or one no real robot
can report: the fall monitor's plausibility gate, :class:`models.plausibility.StateBounds`) is
counted in ``degraded`` and skipped: the plugin never raises into the loop, and never alarms on a
glitch. Each look reads the full state and computes the margin
(:meth:`FeatureExtractor.support_margin`, the features' code without the torso's and the
joints'): about what the monitor's sampling tick costs, 160-170 us at the median in a 500 Hz
loop with the state's building and the monitor on this project's 2-core machine
(``benchmarks/monitor_modes.py``); ``period_s`` looks less often.

``step`` asks for it (:attr:`controller.step_fallback.StepConfig.capture_point_reflex`):
:func:`safety_monitor.scenarios.scenario.run_scenario` adds one beside the monitor then; a
:class:`controller.loop.ControlLoop` of your own takes it among its plugins.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from controller.plugins import Tick
from models.feature_extractor import FeatureExtractor
from models.plausibility import PlausibilityConfig, StateBounds, quaternion_problem, state_arrays_problem
from robots.errors import InvalidConfigError
from robots.numbers import finite_float
from robots.spec import RobotSpec
from safety_monitor.runtime.monitor import HeldStateWatch

REFLEX_REASON = "capture point outside the support polygon"
# States marked held for longer than this [s] are stale (HeldStateWatch; the monitor's max_gap_s
# default).
STALE_AFTER_S = 0.1


class CapturePointReflex:
    """Alarms when the capture point is more than ``margin_m`` [m] outside the support polygon
    (see the module doc). ``margin``: the last tick's signed distance [m], positive inside."""

    name = "capture-point-reflex"

    def __init__(
        self,
        spec: RobotSpec,
        margin_m: float = 0.0,
        period_s: float = 0.0,
        plausibility: PlausibilityConfig | None = None,
    ) -> None:
        """period_s: look at most this often [s] (0: every control tick, as measured in the
        studies); a tick costs about as much as the monitor's sampling tick. plausibility: the
        gate's bounds (the fall monitor's ``MonitorConfig.plausibility``; the defaults by default)."""
        if plausibility is not None and not isinstance(plausibility, PlausibilityConfig):
            raise InvalidConfigError("plausibility must be a PlausibilityConfig", "plausibility")
        checked = []
        for name, value in (("margin_m", margin_m), ("period_s", period_s)):
            number = finite_float(value)
            if number is None or number < 0:
                raise InvalidConfigError(f"{name} must be finite and >= 0, got {value!r:.40}", name)
            checked.append(number)
        self.margin_m, self.period_s = checked
        self.spec = spec  # the loop refuses it on another robot's scene
        self._extractor = FeatureExtractor(spec)
        self._nq, self._nv = int(self._extractor.model.nq), int(self._extractor.model.nv)
        self._bounds = StateBounds(self._extractor.model, plausibility)
        self.degraded = Counter[str]()  # unusable states, by reason (its kind, as the monitor counts)
        self.last_reason: str | None = None
        self.reset()

    def reset(self) -> None:
        """Clear the latched alarm (a new episode)."""
        self.alarm_time_s: float | None = None
        self.margin: float | None = None
        self.armed = False  # both soles loaded once
        self._next_s = -math.inf
        self.last_reason = None
        self._source_watch = HeldStateWatch(STALE_AFTER_S)

    def on_tick(self, tick: Tick) -> None:
        if self.alarm_time_s is not None:
            return
        stamp = tick.time_s
        # The loop's own float first (finite_float costs 0.3 us a tick, this 0.05).
        time_s = stamp if type(stamp) is float and math.isfinite(stamp) else finite_float(stamp)
        if time_s is None:  # NaN, infinite, no number: no look, no alarm stamped with it
            self.degraded["bad field time_s"] += 1
            self.last_reason = f"bad field time_s: {tick.time_s!r:.40}, not a finite number"
            return
        if time_s + 1e-9 < self._next_s:
            if time_s + 1e-9 >= self._next_s - self.period_s:
                return  # between two looks
            # Before the last look: the clock was set back. Counted, and looked at from here on
            # (it waited, blind, for the clock to pass the old time).
            self.degraded["clock set back"] += 1
        self._next_s = time_s + self.period_s
        try:
            state = tick.state()
            if (stale := self._source_watch.look(state, time_s)) is not None:
                # A source holding its last state (a dead IMU): no look at it, counted.
                self.degraded[stale.split(":")[0]] += 1
                self.last_reason = stale
                return
            q, v, w = state.q, state.v, state.sole_wrenches
            bad = state_arrays_problem(q, v, w, state.tau, self._nq, self._nv) or quaternion_problem(q)
            if bad is None:
                wrenches = np.reshape(w, (2, 6))  # (2, 6) or flat, the shape checked
                bad = self._bounds.reason(q, v, wrenches, state.tau)
            if bad is not None:
                self.degraded[bad.split(":")[0]] += 1
                self.last_reason = bad
                return
            margin = self._extractor.support_margin(q, v, wrenches)
        except Exception as exc:  # never into the loop
            self.degraded[f"error: {type(exc).__name__}"] += 1
            self.last_reason = f"error: {type(exc).__name__}: {exc}"
            return
        self.margin = margin
        if not self.armed:
            self.armed = bool((wrenches[:, 2] > self._extractor.config.contact_force_n).all())
        if self.armed and margin < -self.margin_m:
            self.alarm_time_s = time_s
            tick.raise_alarm(self.name, REFLEX_REASON, capture_point_margin_m=margin)
