"""The monitor in a worker process: the same alarm as in the control thread, a dead worker
degrades instead of raising, and the tick an alarm arrives on does not depend on scheduling."""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pytest

from controller.fallbacks import CrouchFallback
from controller.plugins import Tick
from robots import G1, TALOS
from robots.errors import InvalidConfigError
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push, simulate_push
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.monitor import FallMonitor, MonitorConfig, MonitorStatus
from safety_monitor.runtime.monitor_process import ProcessMonitor
from safety_monitor.runtime.predictor_files import PredictorFileError

SHIPPED = pretrained_dir("talos")
PUSH = make_push(TALOS, "abrupt", 1.5 * threshold_n("talos", "abrupt"), 1.3)


def test_same_alarm_as_the_in_thread_monitor_one_latency_later() -> None:
    in_thread = FallMonitor(SHIPPED, TALOS)
    _, loop_a = simulate_push(TALOS, PUSH, plugins=(in_thread,), fallback=CrouchFallback(TALOS))
    with ProcessMonitor(SHIPPED, TALOS, latency_s=0.005, simulation_lockstep=True) as worker:
        spy = StallWorker(worker, 10.0, 10.0)  # never stalls: only records the waits
        _, loop_b = simulate_push(TALOS, PUSH, plugins=(spy,), fallback=CrouchFallback(TALOS))
        assert worker.status is MonitorStatus.ALARM and not worker.degraded
        assert set(spy.waits_s) == {worker.timeout_s}  # lockstep waits on the due tick
    assert in_thread.alarm is not None and worker.alarm == in_thread.alarm  # same sample, same numbers
    assert loop_a.fallback_engaged_time_s is not None and loop_b.fallback_engaged_time_s is not None
    # The verdict is read on the first 2 ms tick at least 5 ms after the sample.
    assert loop_b.fallback_engaged_time_s - worker.alarm.time_s == pytest.approx(0.006, abs=1e-9)


@pytest.mark.parametrize("poll_s", [0.0005, 0.0])
def test_real_time_verdicts_are_the_in_thread_monitors_polled_or_woken(poll_s: float) -> None:
    """Real time, the worker polling for samples (the default) or sleeping in a read: the alarm is
    the in-thread monitor's on the states the worker was sent (a late verdict skips a grid slot,
    so those are the loop's own samples only when none was late), every verdict within the timeout."""
    in_thread = FallMonitor(SHIPPED, TALOS)
    simulate_push(TALOS, PUSH, plugins=(in_thread,))
    with ProcessMonitor(SHIPPED, TALOS, worker_poll_s=poll_s) as worker:
        posted: list[tuple[float, dict[str, object]]] = []
        post = worker._post

        def recording(tick: Tick) -> None:
            state = tick.state()
            sent = {"q": state.q.copy(), "v": state.v.copy(), "sole_wrenches": state.sole_wrenches.copy()}
            posted.append((tick.time_s, sent | {"tau": state.tau.copy()}))
            post(tick)

        worker._post = recording  # type: ignore[method-assign]
        simulate_push(TALOS, PUSH, plugins=(worker,))
        assert worker.alarm is not None and not worker.degraded
        assert worker.inferences == worker.samples == len(posted) and worker.max_verdict_age_s < worker.timeout_s
    replay = FallMonitor(SHIPPED, TALOS)
    for time_s, state in posted:
        replay.update(state, time_s)
    assert replay.alarm == worker.alarm  # the same samples, the same windows, the same numbers
    if worker.late_ticks == 0:
        assert worker.alarm == in_thread.alarm


@pytest.mark.parametrize("poll_s", [-0.001, 0.005, 0.01])
def test_a_worker_poll_outside_zero_to_the_latency_is_refused(poll_s: float) -> None:
    with pytest.raises(InvalidConfigError) as err:
        ProcessMonitor(SHIPPED, TALOS, latency_s=0.005, worker_poll_s=poll_s)
    assert err.value.field == "worker_poll_s"


class StallWorker:
    """Stops the worker process (SIGSTOP) from ``start_s`` to ``end_s`` of simulated time, and
    keeps how long each look for a verdict was allowed to wait (the monitor's ``_answered``)."""

    name = "stall-worker"

    def __init__(self, monitor: ProcessMonitor, start_s: float, end_s: float) -> None:
        self.monitor, self.start_s, self.end_s = monitor, start_s, end_s
        self.stopped = False
        self.waits_s: list[float] = []
        answered = monitor._answered

        def spy(seq: int, wait_s: float) -> bool:
            self.waits_s.append(wait_s)
            return answered(seq, wait_s)

        monitor._answered = spy  # type: ignore[method-assign]

    def on_tick(self, tick: Tick) -> None:
        pid = self.monitor._process.pid
        assert pid is not None
        if not self.stopped and self.start_s <= tick.time_s < self.end_s:
            os.kill(pid, signal.SIGSTOP)
            self.stopped = True
        elif self.stopped and tick.time_s >= self.end_s:
            os.kill(pid, signal.SIGCONT)
            self.stopped = False
        self.monitor.on_tick(tick)


def test_a_stalled_worker_gives_late_verdicts_never_a_held_tick() -> None:
    """Real time (the default): the control thread only looks for the verdict; a worker stopped
    for 0.15 s (under the 0.25 s timeout) gives verdicts that old, then catches up. No sample is
    posted while one is pending, so the worker sees a gap of more than ``max_gap_s`` between two
    samples and starts its window again: counted here with the worker's own reason."""
    with ProcessMonitor(SHIPPED, TALOS) as worker:
        stall = StallWorker(worker, 0.8, 0.95)
        safe = make_push(TALOS, "abrupt", 0.3 * threshold_n("talos", "abrupt"), 1.2)
        result, _ = simulate_push(TALOS, safe, duration_s=2.0, plugins=(stall,))
        assert result.plugin_errors == 0
        assert worker.late_ticks > 10 and worker.max_verdict_age_s > 0.1
        assert worker.degraded == {"stale input": 1} and worker.worker_degraded == 1
        assert (worker.last_reason or "").startswith("stale input: gap of 0.1")
        assert worker.status is MonitorStatus.OK and worker.alarm is None
        # Caught up: the last verdict far younger than the stall's.
        assert worker.verdict_age_s is not None and worker.verdict_age_s < worker.max_verdict_age_s / 2
        # Never held: every look for a verdict only looked (a wait would be the lockstep's timeout).
        assert len(stall.waits_s) > worker.late_ticks and set(stall.waits_s) == {0.0}


def test_a_worker_stalled_past_the_timeout_degrades_without_holding_the_loop() -> None:
    with ProcessMonitor(SHIPPED, TALOS, timeout_s=0.05) as worker:
        stall = StallWorker(worker, 0.8, 1.0)
        safe = make_push(TALOS, "abrupt", 0.3 * threshold_n("talos", "abrupt"), 1.2)
        simulate_push(TALOS, safe, duration_s=1.5, plugins=(stall,))
        assert worker.degraded["worker late"] >= 1 and worker.status is MonitorStatus.OK  # back once it answers
        assert stall.waits_s and set(stall.waits_s) == {0.0}  # only looked, never waited


class KillWorkerAt:
    name = "kill-worker"

    def __init__(self, monitor: ProcessMonitor, time_s: float) -> None:
        self.monitor, self.time_s = monitor, time_s

    def on_tick(self, tick: Tick) -> None:
        if tick.time_s >= self.time_s and self.monitor._process.is_alive():
            self.monitor._process.kill()
            self.monitor._process.join()


@pytest.mark.parametrize("policy", ["hold", "alarm"])
def test_a_dead_worker_degrades_the_monitor_not_the_loop(policy: str) -> None:
    with ProcessMonitor(SHIPPED, TALOS, MonitorConfig(degraded_policy=policy), timeout_s=0.05) as worker:
        safe = make_push(TALOS, "abrupt", 0.3 * threshold_n("talos", "abrupt"), 0.5)
        result, loop = simulate_push(TALOS, safe, duration_s=1.5, plugins=(KillWorkerAt(worker, 0.8), worker))
    assert result.plugin_errors == 0 and not loop.counters.errors
    assert worker.degraded["worker died"] > 0
    if policy == "hold":
        assert worker.status is MonitorStatus.DEGRADED and worker.alarm is None
    else:
        assert worker.status is MonitorStatus.ALARM and worker.alarm is not None
        assert worker.alarm.reason.startswith("degraded") and loop.alarm is not None


def test_another_robots_model_is_refused_before_any_worker_starts() -> None:
    with pytest.raises(PredictorFileError) as err:
        ProcessMonitor(SHIPPED, G1)
    assert err.value.field == "robot"


def test_a_worker_that_loads_other_model_files_than_the_parent_is_refused_when_built(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The parent checks the model and reports its threshold; the worker loads the directory again
    and must find the same bytes (their SHA-256): files replaced in between are refused by the
    constructor, naming the model, never a worker running a model nobody checked. The
    replacement is simulated by handing the worker another digest than its files have. Nothing
    is left behind: the worker stopped, the shared memory unlinked."""
    from multiprocessing import shared_memory

    import safety_monitor.runtime.monitor_process as monitor_process
    from robots.errors import WorkerStartError
    from safety_monitor.runtime.predictor_files import load_predictor_and_digest

    predictor, digest = load_predictor_and_digest(SHIPPED)
    assert load_predictor_and_digest(SHIPPED)[1] == digest  # the same files, the same digest
    monkeypatch.setattr(monitor_process, "load_predictor_and_digest", lambda *a, **k: (predictor, "0" * 64))
    created: list[str] = []
    real = shared_memory.SharedMemory

    def recording(*args: object, **kwargs: object) -> shared_memory.SharedMemory:
        block = real(*args, **kwargs)  # type: ignore[arg-type]
        created.append(block.name)
        return block

    monkeypatch.setattr(monitor_process.shared_memory, "SharedMemory", recording)
    with pytest.raises(WorkerStartError, match="changed after it loaded them") as refused:
        ProcessMonitor(SHIPPED, TALOS)
    assert refused.value.field == "model"
    assert len(created) == 1
    with pytest.raises(FileNotFoundError):
        real(name=created[0])  # unlinked


def test_reset_starts_the_worker_over_too() -> None:
    """One ProcessMonitor over two episodes: after the fall's alarm, ``reset()`` must clear the
    worker's latched alarm and clock as well as the parent's (else the next episode's first
    verdict brings the old alarm back, stamped with the old episode's time); the same loop's
    ``reset`` does it by itself (a plugin with ``reset()`` is reset with the loop)."""
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        result, _ = simulate_push(TALOS, PUSH, duration_s=3.0, plugins=(worker,))
        assert result.fell and worker.alarm is not None and worker.alarm.time_s > PUSH.start_s
        safe = make_push(TALOS, "abrupt", 0.3 * threshold_n("talos", "abrupt"), 0.5)
        quiet, loop = simulate_push(TALOS, safe, duration_s=1.5, plugins=(worker,))  # a new loop, reset
        assert not quiet.fell and loop.alarm is None
        assert worker.alarm is None and worker.status is MonitorStatus.OK and worker.inferences > 40
        assert not worker.degraded and worker.worker_degraded == 0  # no old clock in the worker
        simulate_push(TALOS, PUSH, duration_s=3.0, plugins=(worker,))
        assert worker.alarm is not None
        worker.reset()  # by hand, no loop: the standing robot's ticks from time 0 again
        for tick in _standing_ticks(0.0, 500):
            worker.on_tick(tick)
            assert not tick.alarms
        assert worker.alarm is None and worker.status is MonitorStatus.OK and worker.samples == 20
        assert not worker.degraded


def _standing_ticks(start_s: float, count: int, edit: dict[int, float] | None = None) -> list[Tick]:
    from models.state import RobotState
    from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg, standing_configuration

    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * robot_mass_kg(TALOS) * 9.81
    ticks = []
    for k in range(count):
        t = start_s + 0.001 * k
        v = np.zeros(model.nv)
        for index, value in (edit or {}).items():
            if k == index:
                v[0] = value
        state = RobotState(t, q, v, wrenches, np.zeros(model.nv - 6))
        ticks.append(Tick(t, q, v, np.zeros(model.nv - 6), lambda state=state: state))
    return ticks


def test_the_workers_reasons_reach_the_parent_and_a_clock_set_back_is_followed() -> None:
    """What the worker refuses is counted in ``degraded`` by the worker's reason, as the
    in-thread monitor would count it (before: only a count in ``worker_degraded``); a clock set
    back is taken after three ticks and the worker told, so verdicts keep coming."""
    config = MonitorConfig(degraded_policy="alarm")
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for tick in _standing_ticks(0.0, 400, edit={100: 1e6}):  # a sampling tick's base at 10^6 m/s
            worker.on_tick(tick)
        assert worker.degraded == {"implausible v": 1} and worker.worker_degraded == 1
        assert (worker.last_reason or "").startswith("implausible v: v[0] = 1e+06")
        before = worker.inferences
        for tick in _standing_ticks(0.2, 400):  # the clock set back by 0.2 s
            worker.on_tick(tick)
        assert worker.degraded["non-monotonic timestamp"] == 2 and worker.degraded["clock set back"] == 1
        assert worker.inferences - before >= 14 and worker.status is MonitorStatus.OK
    with ProcessMonitor(SHIPPED, TALOS, config, simulation_lockstep=True) as strict:
        for tick in _standing_ticks(0.0, 200, edit={100: 1e6}):
            strict.on_tick(tick)
        assert strict.alarm is not None and strict.alarm.reason.startswith("degraded: implausible v")


def test_a_reset_with_a_sample_in_flight_never_lets_the_old_episode_into_the_new() -> None:
    """The worker takes each sample for the number it was posted as, and one dropped in flight
    (a reset before its verdict) is skipped or its verdict ignored: back-to-back a sampling tick
    late in one episode, ``reset()``, and the next episode from time 0 give the new episode no
    old clock, reason or alarm, every time (lockstep, the alarm policy: any leak would alarm)."""
    with ProcessMonitor(SHIPPED, TALOS, MonitorConfig(degraded_policy="alarm"), simulation_lockstep=True) as worker:
        for _ in range(10):
            for tick in _standing_ticks(0.0, 300):
                worker.on_tick(tick)
            assert worker.alarm is None and worker.status is MonitorStatus.OK, worker.last_reason
            for tick in _standing_ticks(0.3, 1):
                worker.on_tick(tick)  # posts the sample due at 0.3 s; its verdict is due 5 ms later
            assert worker._pending is not None
            worker.reset()
        assert not worker.degraded and worker.worker_degraded == 0


def test_a_non_finite_tick_time_is_degraded_never_raised_and_never_the_clock() -> None:
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        ticks = _standing_ticks(0.0, 300)
        for k, tick in enumerate(ticks):
            if k in (0, 150):
                for stamp in (math.inf, math.nan):
                    worker.on_tick(Tick(stamp, tick.q, tick.v, tick.command, tick.state))
            worker.on_tick(tick)
        assert worker.degraded == {"bad field time_s": 4} and worker.status is MonitorStatus.OK
        assert worker.missed_samples == 0 and worker.samples == 12


def test_update_outside_a_loop_alarms_as_the_in_thread_monitor() -> None:
    """``ProcessMonitor.update``, for a loop of the user's own (the README's ``monitor.update``
    pattern): a recorded fall replayed into it and into FallMonitor gives the same alarm; a
    malformed input is degraded by name, never raised."""
    from models.state import RobotState

    class Recorder:
        name = "recorder"

        def __init__(self) -> None:
            self.states: list[RobotState] = []

        def on_tick(self, tick: Tick) -> None:
            s = tick.state()
            self.states.append(RobotState(tick.time_s, s.q.copy(), s.v.copy(), s.sole_wrenches.copy(), s.tau.copy()))

    recorder = Recorder()
    result, _ = simulate_push(TALOS, PUSH, duration_s=2.6, plugins=(recorder,))
    assert result.fell
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        assert worker.update(None) is MonitorStatus.DEGRADED  # type: ignore[arg-type]
        assert worker.update({"q": recorder.states[0].q}) is MonitorStatus.DEGRADED
        assert worker.degraded == {"malformed field": 1, "missing field": 1}
        for k, state in enumerate(recorder.states):
            thread.update(state)
            given = state if k % 2 else {"time_s": state.time_s, **{f: getattr(state, f) for f in FIELDS}}
            worker.update(given)
        assert thread.alarm is not None and worker.alarm is not None
        assert worker.alarm.time_s == thread.alarm.time_s and worker.alarm.probability == thread.alarm.probability
        assert worker.alarm.predicted_lead_time_s == thread.alarm.predicted_lead_time_s


FIELDS = ("q", "v", "sole_wrenches", "tau")
