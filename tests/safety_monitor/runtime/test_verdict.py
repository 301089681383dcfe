"""The verdict that crosses from the worker to the loop, and the shared front end's degradation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from robots.errors import InvalidConfigError
from safety_monitor.runtime.verdict import (
    CAPTURE_POINT_REASON,
    FallAlarm,
    MonitorConfig,
    MonitorFrontEnd,
    MonitorStatus,
    Verdict,
)


@pytest.mark.parametrize(
    "alarm",
    [
        None,
        FallAlarm(2.125, 0.97, 0.61, "[0,1]"),
        FallAlarm(3.5, 0.9, 1.0, "(1,2]"),
        FallAlarm(1.0, 0.99, 2.0, "(2,H]"),
        FallAlarm(2.2, 0.41, 0.8, "[0,1]", CAPTURE_POINT_REASON),
    ],
)
@pytest.mark.parametrize("status", list(MonitorStatus))
@pytest.mark.parametrize("settled", [None, *MonitorStatus])
def test_a_verdict_survives_its_float_block(
    status: MonitorStatus, alarm: FallAlarm | None, settled: MonitorStatus | None
) -> None:
    block = np.full(Verdict.SIZE, np.nan)
    sent = Verdict(417, status, alarm, 3, settled)
    sent.write(block)
    back = Verdict.read(block)
    assert back.between_samples is (status if settled is None else settled)
    assert back == replace(sent, settled=back.between_samples)


def test_a_degraded_alarm_crosses_as_degraded() -> None:
    block = np.zeros(Verdict.SIZE)
    Verdict(5, MonitorStatus.ALARM, FallAlarm(1.5, math.nan, 0.0, "[0,1]", "degraded: stale input"), 1).write(block)
    back = Verdict.read(block)
    assert back.alarm is not None and back.alarm.degraded and back.alarm.time_s == 1.5


@pytest.mark.parametrize(("policy", "alarms"), [("hold", False), ("alarm", True)])
def test_degrading_counts_and_follows_the_policy(policy: str, alarms: bool) -> None:
    front = MonitorFrontEnd(MonitorConfig(degraded_policy=policy))
    assert front._degrade("stale input: gap of 0.2 s", 1.0) is (
        MonitorStatus.ALARM if alarms else MonitorStatus.DEGRADED
    )
    front._degrade("stale input: gap of 0.3 s", 2.0)
    assert front.degraded == {"stale input": 2}
    assert front.last_reason == "stale input: gap of 0.3 s"
    assert (front.alarm is not None) is alarms
    if alarms:
        assert front.alarm is not None and front.alarm.time_s == 1.0 and front.alarm.degraded  # the first one latches


@pytest.mark.parametrize("field", ["spread_sample", "capture_point_rule"])
def test_a_switch_that_is_not_a_bool_is_refused_by_name(field: str) -> None:
    with pytest.raises(InvalidConfigError) as caught:
        MonitorConfig(**{field: "yes"})  # type: ignore[arg-type]
    assert caught.value.field == field


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"threshold": 0.0}, "threshold"),  # every window alarms
        ({"threshold": 1.0}, "threshold"),
        ({"alarm_fpr": 1.0}, "alarm_fpr"),
        ({"alarm_fpr": 0.0}, "alarm_fpr"),
        ({"threshold": 0.5, "alarm_fpr": 0.1}, "alarm_fpr"),  # one silently ignored
        ({"max_gap_s": 0.0}, "max_gap_s"),  # every input a gap: stale for good
    ],
)
def test_monitor_configs_at_their_edges_are_refused_by_name(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(InvalidConfigError) as refused:
        MonitorConfig(**kwargs)  # type: ignore[arg-type]
    assert refused.value.field == field


class _RecordedBlock(np.ndarray):
    """A float block that records its stores in order: (index, what the block held after)."""

    stores: list[tuple[object, float]]

    def __setitem__(self, key: object, value: object) -> None:
        super().__setitem__(key, value)  # type: ignore[index]
        self.stores.append((key, float(self[0])))


def test_a_verdict_is_written_sequence_last_behind_a_minus_one() -> None:
    """The reader trusts a block whose sequence number is the same before and after its copy:
    the writer marks it -1 first and writes the new number last. A writer that wrote the number
    first (or never marked it) let a reader take a half-written verdict for a whole one."""
    block = np.full(Verdict.SIZE, 7.0).view(_RecordedBlock)
    block.stores = []
    Verdict(8, MonitorStatus.ALARM, FallAlarm(2.125, 0.97, 0.61, "[0,1]"), 3).write(block)
    assert [key for key, _ in block.stores] == [0, slice(1, None, None), 0]
    assert [seq for _, seq in block.stores] == [-1.0, -1.0, 8.0]  # -1 while the fields change
    assert Verdict.read(np.asarray(block)).seq == 8
