"""Property-based tests of the monitor's rules on malformed input (hypothesis).

For any sequence of malformed states (NaN, inf, absurd finite values, booleans, integers,
complex numbers, strings, wrong shapes, a sole pulling the ground, a broken quaternion, bad
timestamps) fed to a monitor that has a full window of a standing robot: it never raises, never
alarms under ``hold``, reports DEGRADED with a reason for each, and is OK again on the next good
state. 8500 sequences of 1-8 inputs: about 38,000 malformed inputs per run (with the loaders' 1300
examples and 300 timestamps, over 10^4 hypothesis examples in CI).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.state import RobotState
from robots import TALOS
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.monitor import FallMonitor, MonitorStatus
from safety_monitor.testing import standing_states

WEIGHT_N = 9.81 * 90.0


@pytest.fixture(scope="module")
def standing() -> list[RobotState]:
    return standing_states(TALOS)


@pytest.fixture(scope="module")
def monitor() -> FallMonitor:
    return FallMonitor(pretrained_dir("talos"), TALOS)


FIELDS = ("q", "v", "sole_wrenches", "tau")


@st.composite
def malformed(draw: st.DrawFn, good: dict[str, np.ndarray]) -> tuple[str, object]:
    """(field, value) of one malformed input built from a good state's fields."""
    field = draw(st.sampled_from(FIELDS))
    value = np.array(good[field], dtype=float)
    flat = value.reshape(-1)
    index = draw(st.integers(0, flat.size - 1))
    kind = draw(
        st.sampled_from(
            ("nan", "inf", "huge", "bool", "int", "complex", "text", "none", "short", "long", "matrix", "pull", "quat")
        )
    )
    if kind == "nan":
        flat[index] = math.nan
    elif kind == "inf":
        flat[index] = draw(st.sampled_from((math.inf, -math.inf)))
    elif kind == "huge":  # finite, past every bound of the gate and of float32
        flat[index] = draw(st.floats(1e5, 1e308)) * draw(st.sampled_from((1.0, -1.0)))
    elif kind == "bool":
        bits = draw(st.lists(st.booleans(), min_size=flat.size, max_size=flat.size))
        return field, np.array(bits, dtype=bool).reshape(value.shape)
    elif kind == "int":
        return field, np.rint(value).astype(np.int64)
    elif kind == "complex":
        return field, value.astype(complex) + 1j
    elif kind == "text":
        return field, np.array(["x"] * flat.size, dtype=object).reshape(value.shape)
    elif kind == "none":
        return field, None
    elif kind == "short":
        return field, flat[: draw(st.integers(0, flat.size - 1))]
    elif kind == "long":
        return field, np.concatenate([flat, np.zeros(draw(st.integers(1, 5)))])
    elif kind == "matrix":
        return field, np.tile(flat, (2, 1))
    elif kind == "pull":  # a sole pulling the ground with several robots' weight
        field, value = "sole_wrenches", np.array(good["sole_wrenches"], dtype=float).reshape(2, 6)
        value[draw(st.integers(0, 1)), 2] = -draw(st.floats(3.0, 1e4)) * WEIGHT_N
    elif kind == "quat":
        field, value = "q", np.array(good["q"], dtype=float)
        value[3:7] *= draw(st.sampled_from((0.0, 0.5, 2.0, -3.0)))
    return field, value


def _as_dict(state: RobotState) -> dict[str, np.ndarray]:
    return {"q": state.q, "v": state.v, "sole_wrenches": state.sole_wrenches, "tau": state.tau}


# The time of the next sample the last malformed-input example left its monitor at (each ends on
# a good state, OK): the next example goes on from there instead of warming a window again.
_NEXT_S: dict[int, float] = {}


def _warm(monitor: FallMonitor, states: list[RobotState]) -> float:
    _NEXT_S.pop(id(monitor), None)
    monitor.reset()
    t = 0.0
    for s in states[:12]:
        monitor.update(_as_dict(s), t)
        t += 0.025
    assert monitor.status is MonitorStatus.OK and monitor.alarm is None
    return t


@settings(max_examples=8500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_malformed_states_never_raise_never_alarm_and_the_next_good_one_is_ok(
    data: st.DataObject, monitor: FallMonitor, standing: list[RobotState]
) -> None:
    t = _NEXT_S.get(id(monitor), math.nan)
    if not (monitor.status is MonitorStatus.OK and monitor.alarm is None and math.isfinite(t)):
        t = _warm(monitor, standing)
    good = _as_dict(standing[12])
    count = data.draw(st.integers(1, 8))
    first = t
    for _ in range(count):
        field, value = data.draw(malformed(good))
        before = sum(monitor.degraded.values())
        status = monitor.update(good | {field: value}, t)
        assert status is MonitorStatus.DEGRADED, (field, monitor.last_reason)
        assert field in (monitor.last_reason or ""), (field, monitor.last_reason)  # the reason names it
        assert sum(monitor.degraded.values()) == before + 1  # and is counted once
        assert monitor.alarm is None
        t += 0.025
    stale = monitor.degraded["stale input"]
    if t - first > monitor.config.max_gap_s:  # a hole in the window: it starts again (RefusedStateWatch)
        assert monitor.update(good, t) is MonitorStatus.WARMING_UP
        assert monitor.degraded["stale input"] == stale + 1 and monitor.samples == 1
    else:
        assert monitor.update(good, t) is MonitorStatus.OK
    assert monitor.alarm is None
    _NEXT_S[id(monitor)] = t + 0.025


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stamp=st.one_of(st.just(math.nan), st.just(math.inf), st.floats(-1e6, 0.29), st.text(max_size=3), st.none()))
def test_bad_timestamps_degrade_and_time_goes_on(
    stamp: object, monitor: FallMonitor, standing: list[RobotState]
) -> None:
    t = _warm(monitor, standing)  # the last sample at t - 0.025, the next one due at t
    good = _as_dict(standing[12])
    between = isinstance(stamp, float) and t - 0.025 < stamp < t  # a valid time, not yet due: the clock only
    expected = MonitorStatus.OK if between else MonitorStatus.DEGRADED
    assert monitor.update(good | {"time_s": stamp}) is expected, (stamp, monitor.last_reason)
    assert monitor.alarm is None
    missed = monitor.degraded["missed sample"]
    if between:  # a good input, then none at the grid point t: the next sample is one point late
        assert monitor.update(good, t + 0.025) is MonitorStatus.DEGRADED
        assert monitor.degraded["missed sample"] == missed + 1
        assert monitor.update(good, t + 0.05) is MonitorStatus.OK
    else:  # the bad input stood for the grid point t: counted under its own reason, not again
        assert monitor.update(good, t + 0.025) is MonitorStatus.OK
        assert monitor.degraded["missed sample"] == missed
