"""Helpers for testing fallback triggers in your own test suite (pytest or any other).

    from safety_monitor.testing import push_scenario, check_trigger, assert_fired_before_fall, assert_never_fired

    def test_my_fallback_fires_in_time():
        report = check_trigger(push_scenario("talos", "abrupt", severity=1.5), MyFallback())
        assert_fired_before_fall(report, margin_s=0.2)

    def test_my_fallback_stays_quiet_on_a_safe_push():
        assert_never_fired(check_trigger(push_scenario("talos", "incipient", severity=0.6), MyFallback()))

``severity`` is the push over the robot's measured push-recovery threshold: above 1 the standing
controller alone falls, below 1 it stands. :func:`check_trigger` runs the scenario twice, without
and with the fallback (the trigger is the shipped fall monitor unless you pass another model or
your own alarm-raising plugins), because a fallback that works leaves no fall to measure against.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from controller.gains import gains_for
from controller.plugins import Fallback, Plugin, Tick
from models.state import RobotState
from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_integer
from robots.spec import RobotSpec
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.scenarios.scenario import Scenario, ScenarioResult, push_scenario, run_scenario

_T = TypeVar("_T")

__all__ = [
    "Scenario",
    "TriggerReport",
    "assert_fired_before_fall",
    "assert_never_fired",
    "assert_recovered",
    "check_trigger",
    "push_scenario",
]


@dataclass(frozen=True)
class TriggerReport:
    """``without``: the run with no fallback (where and when it falls); ``with_fallback``: the
    run with yours. Times in [s] from the start of the run."""

    scenario: Scenario
    without: ScenarioResult
    with_fallback: ScenarioResult

    @property
    def fired(self) -> bool:
        return self.with_fallback.fallback_triggered

    @property
    def fired_at_s(self) -> float | None:
        return self.with_fallback.fallback_time_s

    @property
    def fall_time_s(self) -> float | None:
        """When the robot falls without the fallback (None: it does not)."""
        return self.without.fall_time_s

    @property
    def margin_s(self) -> float | None:
        """How long before that fall the fallback took over."""
        if self.fired_at_s is None or self.fall_time_s is None:
            return None
        return self.fall_time_s - self.fired_at_s


def check_trigger(
    scenario: Scenario,
    fallback: Fallback | str,
    model: FallPredictor | str | Path | None = None,
    plugins: tuple[Plugin, ...] = (),
) -> TriggerReport:
    """Run ``scenario`` without and with ``fallback``. The trigger: the fall monitor of ``model``
    (default: the robot's shipped model), or, with ``model="none"``, only your ``plugins``. Both
    runs start alike: the loop resets a plugin that has ``reset()`` before each run, and the run
    without the fallback gets a copy (``copy.deepcopy``, made before either run) of each that has
    none (a one-shot trigger with no ``reset()``, shared, fired in the first run only); the run
    with it takes the objects you pass, so yours tell of the run with your fallback."""
    if fallback is None or (isinstance(fallback, str) and fallback == "none"):
        # Two runs without one: every assert on the report would test nothing.
        raise InvalidConfigError("give the fallback to check (a Fallback or a shipped one's name)", "fallback")
    if model is None:
        model = pretrained_dir(scenario.robot)
    monitor_model = None if isinstance(model, str) and model == "none" else model
    # Only those without reset(): a plugin holding a process, a pipe or a lock is reset by the loop,
    # and a failed copy of one closed the original's pipe.
    first = tuple(p if callable(getattr(p, "reset", None)) else _fresh(p, "plugins") for p in plugins)
    without = run_scenario(scenario, model=monitor_model, plugins=first)
    with_fallback = run_scenario(scenario, model=monitor_model, fallback=fallback, plugins=plugins)
    return TriggerReport(scenario, without, with_fallback)


def _fresh(value: _T, field: str) -> _T:
    """A deep copy of a caller's object for one run; refused, naming ``field``, if it has none."""
    try:
        return copy.deepcopy(value)
    except Exception as exc:
        raise InvalidConfigError(
            f"{field}: check_trigger runs the scenario twice, the first on a copy of a plugin without reset(), "
            f"and {type(value).__name__} cannot be copied ({type(exc).__name__}: {exc}): give it a reset()",
            field,
        ) from exc


def assert_fired_before_fall(report: TriggerReport, margin_s: float = 0.2) -> None:
    """The scenario must fall without the fallback, and the fallback must take over at least
    ``margin_s`` [s] before that fall."""
    if not (finite_float(margin_s) is not None and margin_s >= 0):
        raise InvalidConfigError(f"margin_s must be a finite number of seconds >= 0, got {margin_s!r}", "margin_s")
    what = _pushed(report)
    _assert_decided(report, what, with_fallback=False)
    _assert_plugins_ran(report, what)
    if report.fall_time_s is None:
        raise AssertionError(f"the {what} does not fall without the fallback: nothing to fire for (push harder)")
    if not report.fired or report.margin_s is None:
        raise AssertionError(f"the fallback never fired on the {what}; it falls at {report.fall_time_s:.3f} s")
    _assert_commanded(report, what)
    if report.margin_s < margin_s:
        raise AssertionError(
            f"the fallback fired {report.margin_s:.3f} s before the fall on the {what} "
            f"(at {report.fired_at_s:.3f} s, fall at {report.fall_time_s:.3f} s); wanted >= {margin_s:.3f} s"
        )


def _pushed(report: TriggerReport) -> str:
    """The report's push in words, for the asserts' messages."""
    s = report.scenario
    return f"{s.fault} push of {s.force_n:.0f} N on {s.robot}"


def _assert_commanded(report: TriggerReport, what: str) -> None:
    """A fallback the loop handed over to must have commanded, without failing: one that raises
    or returns garbage leaves the robot on the loop's safe command (a limp fall)."""
    r = report.with_fallback
    if r.fallback_errors:
        raise AssertionError(
            f"the fallback failed on {r.fallback_errors} tick(s) of the {what} (the loop sent its safe command "
            f"instead); the first: {r.fallback_error}"
        )
    if r.fallback_ticks == 0:
        raise AssertionError(f"the fallback was engaged on the {what} but never commanded a tick")


def _assert_plugins_ran(report: TriggerReport, what: str) -> None:
    """No plugin (your trigger, the monitor, the reflex) raised in either run: the loop counts
    and skips a raising plugin, so a run with one did not test the trigger you meant."""
    for name, run in (("without the fallback", report.without), ("with the fallback", report.with_fallback)):
        if run.plugin_errors:
            raise AssertionError(
                f"a plugin raised on {run.plugin_errors} tick(s) of the run {name} of the {what} (the loop "
                "counted and skipped it): the trigger did not run as written"
            )


def _assert_decided(report: TriggerReport, what: str, with_fallback: bool = True) -> None:
    """The runs have an outcome: none ended at the scenario's duration_s while the robot was still
    going down (a falling robot is not a saved one, nor a survived push)."""
    runs = [("without the fallback", report.without)]
    if with_fallback:
        runs.append(("with the fallback", report.with_fallback))
    for name, run in runs:
        if run.undecided:
            duration = report.scenario.duration_s
            ended = (
                f"ended at duration_s {duration} s"
                if duration is not None
                else "ended after the runner's extension (it runs on while the robot goes down)"
            )
            advice = "lengthen duration_s, or leave it None" if duration is not None else "give a longer duration_s"
            raise AssertionError(
                f"the run {name} of the {what} {ended} with the robot still moving or going down: no outcome ({advice})"
            )


def assert_recovered(report: TriggerReport) -> None:
    """The fallback must save the robot: the scenario falls without it, and with it the robot
    ends standing with no body but its soles on the floor (``ScenarioResult.recovered``)."""
    what = _pushed(report)
    _assert_decided(report, what)
    _assert_plugins_ran(report, what)
    if report.fall_time_s is None:
        raise AssertionError(f"the {what} does not fall without the fallback: nothing to recover from (push harder)")
    if not report.fired:
        raise AssertionError(f"the fallback never fired on the {what}")
    _assert_commanded(report, what)
    r = report.with_fallback
    if not r.recovered:
        floor = ""
        if r.ground_contact_body is not None and r.ground_contact_time_s is not None:
            floor = f", {r.ground_contact_body} on the floor at {r.ground_contact_time_s:.3f} s"
        raise AssertionError(
            f"the fallback did not save the {what}: it {'fell' if r.fell else 'did not end standing'}{floor}"
        )


def assert_never_fired(report: TriggerReport) -> None:
    """The fallback must not take over (a safe push, or a nominal stand). Both runs must have an
    outcome (one cut while the robot still moves could have fired later), no plugin may have
    raised, and the fallback's ``engage()`` must not have failed (an alarm it could not take)."""
    what = _pushed(report)
    _assert_decided(report, what)
    _assert_plugins_ran(report, what)
    r = report.with_fallback
    if r.fallback_errors and not r.fallback_triggered:
        raise AssertionError(
            f"the fallback was called on the {what} and failed on {r.fallback_errors} tick(s) (so it never took "
            f"over); the first: {r.fallback_error}"
        )
    if report.fired:
        if report.without.undecided:
            without = "whose outcome without it is undecided (the run ended while the robot moved or went down)"
        else:
            without = f"which the robot {'survives' if report.fall_time_s is None else 'does not survive'} without it"
        raise AssertionError(f"the fallback fired at {report.fired_at_s:.3f} s on the {what}, {without}")


class _StateSampler:
    """Loop plugin keeping the state every ``period_s`` (the monitor's rate by default)."""

    name = "state-sampler"

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.states: list[RobotState] = []

    def on_tick(self, tick: Tick) -> None:
        if tick.time_s + 1e-9 >= self.period_s * len(self.states):
            self.states.append(tick.state())


def standing_states(spec: RobotSpec, count: int = 20, period_s: float = 0.025) -> list[RobotState]:
    """The last ``count`` states of 1.5 s of standing after a 20 N nudge at 0.5 s, one at the
    first control tick at or after each multiple of ``period_s`` (a whole number of ticks apart:
    a 25 ms period on G1's 2 ms ticks gives 24 and 26 ms, as the loop samples a monitor at 40 Hz):
    good input for a monitor, to corrupt in tests of its input handling. A period under one
    control tick is refused (every tick's state, not that period)."""
    from safety_monitor.data.simulate import make_push, simulate_push

    if not (finite_float(period_s) is not None and 0 < period_s <= 1.5):
        raise InvalidConfigError(f"period_s must be a number of seconds in (0, 1.5], got {period_s!r}", "period_s")
    if not (is_integer(count) and count >= 1):
        raise InvalidConfigError(f"count must be a positive integer, got {count!r}", "count")
    tick_s = 1.0 / gains_for(spec.name).rate_hz
    if period_s < tick_s - 1e-12:
        raise InvalidConfigError(
            f"period_s {period_s} s is under one control tick of {spec.name} ({tick_s} s)", "period_s"
        )

    sampler = _StateSampler(period_s)
    simulate_push(spec, make_push(spec, "abrupt", 20.0, 0.5), duration_s=1.5, plugins=(sampler,))
    if len(sampler.states) < count:
        raise InvalidConfigError(
            f"count {count} is more than the {len(sampler.states)} states of 1.5 s at period_s {period_s} s", "count"
        )
    return sampler.states[-int(count) :]
