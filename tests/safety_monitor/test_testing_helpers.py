"""The fallback-trigger test helpers refuse what would let a test pass without testing anything:
runs with no outcome, a plugin that raised, a fallback whose engage() failed, a margin that is
no number, "none" as the fallback, a one-shot trigger shared by the two runs."""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
import pytest

from controller.plugins import Tick
from robots import G1
from robots.errors import InvalidConfigError
from safety_monitor.scenarios.scenario import Scenario
from safety_monitor.testing import (
    TriggerReport,
    assert_fired_before_fall,
    assert_never_fired,
    assert_recovered,
    check_trigger,
    push_scenario,
    standing_states,
)
from tests.safety_monitor.scenario_results import scenario_result as result

SCENARIO = Scenario("g1", "abrupt", 100.0, duration_s=3.0)


def test_a_quiet_decided_report_passes_assert_never_fired() -> None:
    assert_never_fired(TriggerReport(SCENARIO, result(), result()))


def test_assert_never_fired_refuses_runs_with_no_outcome() -> None:
    cut = result(undecided=True, recovered=False)
    for report in (TriggerReport(SCENARIO, cut, cut), TriggerReport(SCENARIO, result(), cut)):
        with pytest.raises(AssertionError, match="no outcome"):
            assert_never_fired(report)
    # Undecided after the runner's extension (no duration_s): "lengthen duration_s, or leave it
    # None" was no advice for a run that had left it None.
    extended = TriggerReport(replace(SCENARIO, duration_s=None), cut, cut)
    with pytest.raises(AssertionError, match=r"after the runner's extension.*give a longer duration_s"):
        assert_never_fired(extended)


def test_every_assert_refuses_a_run_whose_plugin_raised() -> None:
    broken = result(plugin_errors=3000)
    with pytest.raises(AssertionError, match="a plugin raised on 3000 tick"):
        assert_never_fired(TriggerReport(SCENARIO, broken, broken))
    fell = result(fell=True, recovered=False, fall_time_s=2.0, fallback="none")
    fired = result(fallback_triggered=True, fallback_time_s=1.0, fallback_ticks=10, plugin_errors=2)
    for check in (assert_fired_before_fall, assert_recovered):
        with pytest.raises(AssertionError, match="a plugin raised on 2 tick"):
            check(TriggerReport(SCENARIO, fell, fired))
    assert_recovered(TriggerReport(SCENARIO, fell, replace(fired, plugin_errors=0)))  # the same, healthy


def test_assert_never_fired_refuses_a_fallback_whose_engage_failed() -> None:
    failed = result(fallback_errors=1, fallback_error="RuntimeError: engage failed", alarm_time_s=1.6)
    with pytest.raises(AssertionError, match=r"failed on 1 tick.*engage failed"):
        assert_never_fired(TriggerReport(SCENARIO, result(), failed))


@pytest.mark.parametrize("margin", [float("nan"), float("inf"), -0.1, "0.2", True])
def test_a_margin_that_is_no_number_of_seconds_is_refused(margin: object) -> None:
    fell = result(fell=True, recovered=False, fall_time_s=2.0, fallback="none")
    fired = result(fallback_triggered=True, fallback_time_s=1.99, fallback_ticks=10, fell=True, fall_time_s=2.0)
    with pytest.raises(InvalidConfigError) as err:
        assert_fired_before_fall(TriggerReport(SCENARIO, fell, fired), margin_s=margin)  # type: ignore[arg-type]
    assert err.value.field == "margin_s"
    with pytest.raises(AssertionError, match=r"wanted >= 0\.200 s"):  # 0.01 s before the fall
        assert_fired_before_fall(TriggerReport(SCENARIO, fell, fired), margin_s=0.2)


def test_check_trigger_refuses_no_fallback_by_name_too() -> None:
    for fallback in (None, "none"):
        with pytest.raises(InvalidConfigError) as err:
            check_trigger(SCENARIO, fallback)  # type: ignore[arg-type]
        assert err.value.field == "fallback"


class AlarmOnce:
    """A one-shot trigger with no reset(): one alarm at 0.5 s."""

    name = "once"

    def __init__(self) -> None:
        self.done = False

    def on_tick(self, tick: Tick) -> None:
        if not self.done and tick.time_s >= 0.5:
            self.done = True
            tick.raise_alarm(self.name, "test")


class Uncopyable(AlarmOnce):
    def __deepcopy__(self, memo: dict[int, object]) -> Uncopyable:
        raise TypeError("holds a socket")


def test_both_runs_of_check_trigger_start_from_the_plugins_as_given() -> None:
    """A one-shot trigger shared by the two runs fired in the first and stayed quiet in the second,
    and assert_never_fired passed a trigger that fires; the run without the fallback now runs on
    a copy of a plugin without reset(), the run with it on the caller's object."""
    scenario = push_scenario("g1", "abrupt", severity=0.5, seed=2)
    once = AlarmOnce()
    report = check_trigger(scenario, "recover", model="none", plugins=(once,))
    assert report.without.alarm_time_s == pytest.approx(0.5, abs=0.003)
    assert report.fired and report.fired_at_s == pytest.approx(0.5, abs=0.003)
    assert once.done  # the caller's plugin ran the run with the fallback
    with pytest.raises(AssertionError, match=r"the fallback fired at 0\.50"):
        assert_never_fired(report)
    with pytest.raises(InvalidConfigError, match="cannot be copied") as err:
        check_trigger(scenario, "recover", model="none", plugins=(Uncopyable(),))
    assert err.value.field == "plugins"
    # One with reset() is not copied (the loop resets it before each run): a plugin holding a lock,
    # a pipe or a worker process was refused, and a failed copy closed the original's pipe.
    resettable = Resettable()
    report = check_trigger(scenario, "recover", model="none", plugins=(resettable,))
    assert report.without.alarm_time_s is not None and report.fired and resettable.resets == 2


class Resettable(AlarmOnce):
    def __init__(self) -> None:
        super().__init__()
        self.lock = threading.Lock()  # no copy of it
        self.resets = 0

    def reset(self) -> None:
        self.done = False
        self.resets += 1


@pytest.mark.parametrize(("change", "field"), [({"count": 0}, "count"), ({"count": -2}, "count"),
                                               ({"count": 2.0}, "count"), ({"count": 61}, "count"),
                                               ({"period_s": 0.0}, "period_s"),
                                               ({"period_s": float("nan")}, "period_s"),
                                               ({"period_s": 0.0003}, "period_s")])  # fmt: skip
def test_standing_states_refuses_counts_it_cannot_give(change: dict[str, object], field: str) -> None:
    with pytest.raises(InvalidConfigError) as err:
        standing_states(G1, **change)  # type: ignore[arg-type]
    assert err.value.field == field


def test_standing_states_are_the_first_ticks_at_or_after_each_multiple_of_the_period() -> None:
    """A whole number of ticks apart (G1's controller ticks every 2 ms): 24 ms exactly; 25 ms
    alternates 24 and 26 (as the loop samples a 40 Hz monitor)."""
    times = [s.time_s for s in standing_states(G1, count=6, period_s=0.024)]
    assert np.diff(times) == pytest.approx([0.024] * 5, abs=1e-9)
    times = [s.time_s for s in standing_states(G1, count=6, period_s=0.025)]
    assert sorted({round(d, 6) for d in np.diff(times)}) == [0.024, 0.026]
