"""The monitor in a worker process: the same alarm as in the control thread, a dead worker
degrades instead of raising, and the tick an alarm arrives on does not depend on scheduling."""

from __future__ import annotations

import math
import os
import signal
from collections.abc import Callable

import numpy as np
import pytest

from controller.fallbacks import CrouchFallback
from controller.plugins import Tick
from models.state import RobotState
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
    the in-thread monitor's, on the same samples (posted on the grid whether or not a verdict was
    late), every verdict within the timeout."""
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
        # One verdict answers every sample the worker has read by then: on a loaded host (a CI
        # run beside two simulations) it read 58 samples in 54 verdicts. All are posted.
        assert worker.samples == len(posted) and 0 < worker.inferences <= worker.samples
        assert worker.max_verdict_age_s < worker.timeout_s
    replay = FallMonitor(SHIPPED, TALOS)
    for time_s, state in posted:
        replay.update(state, time_s)
    assert replay.alarm == worker.alarm  # the same samples, the same windows, the same numbers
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
    for 0.15 s (under the 0.25 s timeout) gives verdicts that old, then catches up. Samples keep
    being posted on their grid meanwhile, so the worker's windows have no hole and nothing is
    degraded (before: no sample was posted while one was pending, the worker saw a gap of more
    than ``max_gap_s`` between two samples, restarted its window and reported stale input)."""
    with ProcessMonitor(SHIPPED, TALOS) as worker:
        stall = StallWorker(worker, 0.8, 0.95)
        safe = make_push(TALOS, "abrupt", 0.3 * threshold_n("talos", "abrupt"), 1.2)
        result, _ = simulate_push(TALOS, safe, duration_s=2.0, plugins=(stall,))
        assert result.plugin_errors == 0
        assert worker.late_ticks > 10 and worker.max_verdict_age_s > 0.1
        assert not worker.degraded and worker.worker_degraded == 0 and worker.missed_samples == 0
        assert worker.samples == 80 and worker.inferences < worker.samples  # one verdict answered several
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
    back is taken after three ticks and the worker told, so verdicts keep coming. (An implausible
    state is refused before it is posted, as in the thread: the worker's count stays 0.)"""
    from models.plausibility import PlausibilityConfig

    config = MonitorConfig(degraded_policy="alarm")
    loose = MonitorConfig(plausibility=PlausibilityConfig(base_speed_mps=1e300))
    with ProcessMonitor(SHIPPED, TALOS, loose, simulation_lockstep=True) as worker:
        # A sampling tick's base at 10^39 m/s: through the gate (10^300), past float32 in the worker.
        for tick in _standing_ticks(0.0, 400, edit={100: 1e39}):
            worker.on_tick(tick)
        assert worker.degraded == {"bad features": 1} and worker.worker_degraded == 1
        assert (worker.last_reason or "").startswith("bad features: not finite in float32")
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for tick in _standing_ticks(0.0, 400, edit={100: 1e6}):  # 10^6 m/s: refused in the control thread
            worker.on_tick(tick)
        assert worker.degraded == {"implausible v": 1} and worker.worker_degraded == 0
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
            assert worker._in_flight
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


def test_update_outside_a_loop_alarms_as_the_in_thread_monitor(recorded_fall: list[RobotState]) -> None:
    """``ProcessMonitor.update``, for a loop of the user's own (the README's ``monitor.update``
    pattern): a recorded fall replayed into it and into FallMonitor gives the same alarm; a
    malformed input is degraded by name, never raised."""
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        assert worker.update(None) is MonitorStatus.DEGRADED  # type: ignore[arg-type]
        assert worker.update({"q": recorded_fall[0].q}) is MonitorStatus.DEGRADED
        assert worker.degraded == {"malformed field": 1, "missing field": 1}
        for k, state in enumerate(recorded_fall):
            thread.update(state)
            given = state if k % 2 else {"time_s": state.time_s, **{f: getattr(state, f) for f in FIELDS}}
            worker.update(given)
        assert thread.alarm is not None and worker.alarm is not None
        assert worker.alarm.time_s == thread.alarm.time_s and worker.alarm.probability == thread.alarm.probability
        assert worker.alarm.predicted_lead_time_s == thread.alarm.predicted_lead_time_s


FIELDS = ("q", "v", "sole_wrenches", "tau")


@pytest.fixture(scope="module")
def recorded_fall() -> list[RobotState]:
    """Every control tick's state (500 Hz) of a falling push (1.5x the abrupt threshold), 2.6 s."""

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
    return recorder.states


def _replay(monitor: FallMonitor | ProcessMonitor, inputs: list[tuple[float, object]]) -> list[MonitorStatus]:
    return [monitor.update(state, time_s) for time_s, state in inputs]  # type: ignore[arg-type]


def _both(
    inputs: list[tuple[float, object]], config: MonitorConfig | None = None
) -> tuple[FallMonitor, ProcessMonitor, list[MonitorStatus], list[MonitorStatus]]:
    thread = FallMonitor(SHIPPED, TALOS, config)
    in_thread = _replay(thread, inputs)
    with ProcessMonitor(SHIPPED, TALOS, config, simulation_lockstep=True) as worker:
        in_worker = _replay(worker, inputs)
    return thread, worker, in_thread, in_worker


def test_max_gap_is_judged_between_inputs_not_between_samples(recorded_fall: list[RobotState]) -> None:
    """A ``max_gap_s`` under the sample period (0.02 s at 40 Hz) is a valid setting for a 500 Hz
    stream: the gaps between inputs are 2 ms. The worker sees only the samples, 25 ms apart, and
    used to judge those: every sample stale, the window never full, the fall never alarmed."""
    inputs = [(s.time_s, s) for s in recorded_fall]
    thread, worker, _, _ = _both(inputs, MonitorConfig(max_gap_s=0.02))
    assert thread.alarm is not None and worker.alarm == thread.alarm
    assert not worker.degraded and not thread.degraded


def test_a_stream_slower_than_the_model_is_degraded_in_both_monitors(recorded_fall: list[RobotState]) -> None:
    """A fall stream fed at 20 Hz (every 25th of the loop's 2 ms states), half the model's 40 Hz:
    every sample after the first came a grid point late, and each is DEGRADED in both monitors,
    counted as a missed sample, none OK (it was classified OK, the window's samples 50 ms apart where the
    model was trained on 25). At 100 Hz (every 5th) none is."""
    slow = [(s.time_s, s) for k, s in enumerate(recorded_fall) if k % 25 == 0]
    thread, worker, in_thread, in_worker = _both(slow)
    sampled = thread.samples  # until the alarm (sampling stops once it is latched)
    assert sampled > 20 and worker.samples == sampled
    assert thread.missed_samples == worker.missed_samples == sampled - 1
    assert thread.degraded["missed sample"] == worker.degraded["missed sample"] == sampled - 1
    assert MonitorStatus.OK not in in_thread and MonitorStatus.OK not in in_worker
    fast = [(s.time_s, s) for k, s in enumerate(recorded_fall) if k % 5 == 0]
    thread, worker, in_thread, _ = _both(fast)
    assert thread.missed_samples == worker.missed_samples == 0
    assert not thread.degraded and not worker.degraded and MonitorStatus.OK in in_thread
    assert thread.alarm is not None and worker.alarm == thread.alarm


def test_a_clock_set_back_right_after_the_alarms_sample_keeps_the_alarm(recorded_fall: list[RobotState]) -> None:
    """The clock set back by 0.5 s on the input after the one the in-thread monitor alarms on:
    both alarm on that sample. The worker is stopped from that sample until the resync, so that
    it reads the sample after the control thread has taken the new clock: the sample was dropped
    in flight then (lockstep or not, the alarm came or not as the worker's scheduling went)."""
    thread = FallMonitor(SHIPPED, TALOS)
    alarm_input = next(k for k, s in enumerate(recorded_fall) if thread.update(s) is MonitorStatus.ALARM)
    expected = thread.alarm
    inputs = [(s.time_s - (0.5 if k > alarm_input else 0.0), s) for k, s in enumerate(recorded_fall)]
    thread = FallMonitor(SHIPPED, TALOS)
    _replay(thread, inputs)
    assert thread.alarm == expected and thread.degraded["clock set back"] == 1
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for k, (time_s, state) in enumerate(inputs):
            if k == alarm_input:
                os.kill(worker._process.pid, signal.SIGSTOP)  # type: ignore[arg-type]
            worker.update(state, time_s)
            if worker.degraded["clock set back"] and k < alarm_input + 10:
                os.kill(worker._process.pid, signal.SIGCONT)  # type: ignore[arg-type]
        assert worker.alarm == expected and worker.degraded == thread.degraded


def test_a_pause_under_max_gap_keeps_the_window_and_a_gap_over_it_restarts_it_as_in_thread(
    recorded_fall: list[RobotState],
) -> None:
    """An 80 ms pause in the stream (under the 0.1 s ``max_gap_s``) keeps the window in both
    monitors, the sample after it degraded once as a missed sample in both; a 150 ms one
    restarts it in both, counted once as stale input in both."""
    for pause in (80, 150):  # [ms]; the loop ticks every 2 ms
        inputs = [(s.time_s, s) for k, s in enumerate(recorded_fall) if not 700 <= k < 700 + pause // 2]
        thread, worker, _, _ = _both(inputs)
        assert thread.alarm is not None and worker.alarm == thread.alarm, pause
        assert worker.degraded == thread.degraded == ({"stale input": 1} if pause > 100 else {"missed sample": 1}), (
            pause
        )
        assert worker.missed_samples == thread.missed_samples, pause


def test_a_non_finite_state_is_refused_before_it_takes_a_sample_slot(recorded_fall: list[RobotState]) -> None:
    """NaNs in q for 5 ticks, then in v for 30 (10 and 60 ms, across a sampling tick each): refused tick by tick
    as the in-thread monitor refuses them, the next good tick sampled in both (before: the
    control thread posted the bad state, the worker refused it, and the whole 25 ms slot was
    lost), so the same alarm, the same counts and the same DEGRADED ticks."""
    inputs: list[tuple[float, object]] = []
    for k, s in enumerate(recorded_fall):
        q, v = s.q.copy(), s.v.copy()
        if 600 <= k < 605:
            q[10] = math.nan
        if 640 <= k < 670:
            v[3] = math.nan
        inputs.append((s.time_s, {"q": q, "v": v, "sole_wrenches": s.sole_wrenches, "tau": s.tau}))
    thread, worker, statuses_thread, statuses_worker = _both(inputs)
    assert thread.alarm is not None and worker.alarm == thread.alarm
    assert worker.degraded == thread.degraded and sum(thread.degraded.values()) >= 20
    assert worker.missed_samples == thread.missed_samples
    degraded = MonitorStatus.DEGRADED
    assert [x is degraded for x in statuses_worker] == [x is degraded for x in statuses_thread]


def test_a_good_input_after_a_bad_stamp_settles_the_status_as_in_thread(recorded_fall: list[RobotState]) -> None:
    """One stamp out of order: DEGRADED on that input only, in both monitors (the worker's status
    used to stay DEGRADED until its next verdict, up to a sample period later)."""
    inputs = [(s.time_s, s) for s in recorded_fall[:400]]
    inputs.insert(300, (inputs[298][0], recorded_fall[298]))
    _, _, statuses_thread, statuses_worker = _both(inputs)
    assert statuses_worker.count(MonitorStatus.DEGRADED) == statuses_thread.count(MonitorStatus.DEGRADED) == 1
    assert statuses_worker[-1] is statuses_thread[-1] is MonitorStatus.OK


def test_lists_of_floats_are_taken_as_in_thread(recorded_fall: list[RobotState]) -> None:
    """Lists count as float arrays (``floating_point_field``): a dict of lists is the same input
    to both monitors (the control thread used to raise an AttributeError on a list of wrenches)."""
    inputs = [
        (s.time_s, {"q": list(s.q), "v": list(s.v), "sole_wrenches": s.sole_wrenches.tolist(), "tau": list(s.tau)})
        for s in recorded_fall
    ]
    thread, worker, _, _ = _both(inputs)
    assert thread.alarm is not None and worker.alarm == thread.alarm and not worker.degraded


def test_a_worker_stalled_before_the_alarm_gives_the_in_thread_alarm_late() -> None:
    """Real time: the worker stopped for 0.15 s as the fall begins; the samples posted meanwhile
    wait in their slots, and the alarm is the in-thread monitor's (same sample, same numbers),
    only read later. Before, the samples not posted left a hole that restarted the worker's
    window: a later alarm, or with ``degraded_policy="alarm"`` a false one."""
    in_thread = FallMonitor(SHIPPED, TALOS)
    simulate_push(TALOS, PUSH, duration_s=2.6, plugins=(in_thread,))
    assert in_thread.alarm is not None
    with ProcessMonitor(SHIPPED, TALOS, MonitorConfig(degraded_policy="alarm")) as worker:
        stall = StallWorker(worker, PUSH.start_s, PUSH.start_s + 0.15)
        simulate_push(TALOS, PUSH, duration_s=2.6, plugins=(stall,))
        assert worker.max_verdict_age_s > 0.1 and not worker.degraded
        assert worker.alarm == in_thread.alarm


def test_reset_clears_the_last_reason() -> None:
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        worker.update(None)  # type: ignore[arg-type]
        assert worker.last_reason is not None
        worker.reset()
        assert worker.last_reason is None


@pytest.mark.parametrize(
    ("arguments", "field"),
    [
        ({"simulation_lockstep": "no"}, "simulation_lockstep"),  # truthy: blocking waits on a robot
        ({"simulation_lockstep": 1}, "simulation_lockstep"),
        ({"start_timeout_s": math.nan}, "start_timeout_s"),
        ({"start_timeout_s": -1.0}, "start_timeout_s"),
        ({"latency_s": "0.005"}, "latency_s"),
        ({"timeout_s": "1"}, "timeout_s"),
        ({"timeout_s": 0.001}, "timeout_s"),  # under the latency: every verdict late
        ({"timeout_s": 61.0}, "timeout_s"),
        ({"worker_poll_s": math.inf}, "worker_poll_s"),
        pytest.param({"latency_s": 10**400}, "latency_s", id="latency-huge"),  # an OverflowError before
    ],
)
def test_the_process_monitors_own_arguments_are_refused_by_name_before_a_worker_starts(
    arguments: dict[str, object], field: str
) -> None:
    import multiprocessing

    before = len(multiprocessing.active_children())
    with pytest.raises(InvalidConfigError) as err:
        ProcessMonitor(SHIPPED, TALOS, **arguments)  # type: ignore[arg-type]
    assert err.value.field == field
    assert len(multiprocessing.active_children()) == before


def test_a_monitor_dropped_unclosed_stops_its_worker_and_frees_its_memory() -> None:
    """A ProcessMonitor nobody closed (a script that forgot, an exception before close) used to
    leave its worker process and its shared memory until the interpreter exited."""
    import gc
    from multiprocessing import shared_memory

    monitor = ProcessMonitor(SHIPPED, TALOS)
    process, name = monitor._process, monitor._shm.name
    assert process.is_alive()
    del monitor
    gc.collect()
    assert not process.is_alive()
    with pytest.raises(FileNotFoundError):
        shared_memory.SharedMemory(name=name)  # unlinked


def _standing_input(k: int, edits: dict[int, tuple[str, int, float]]) -> dict[str, object]:
    state = _standing_ticks(0.0, 1)[0].state()
    fields = {"q": state.q, "v": state.v.copy(), "sole_wrenches": state.sole_wrenches, "tau": state.tau.copy()}
    if k in edits:
        name, index, value = edits[k]
        fields[name][index] = value  # type: ignore[index]
    return fields


def test_a_verdict_that_answers_several_samples_brings_each_ones_reason() -> None:
    """Real time, the worker stopped while two samples are refused for different reasons; one
    verdict then answers both: each counted under its own reason, as in the thread (both were
    counted under the one reason written last)."""
    import time

    edits = {100: ("v", 0, 1e6), 125: ("tau", 0, 1e9)}
    thread = FallMonitor(SHIPPED, TALOS)
    for k in range(300):
        thread.update(_standing_input(k, edits), k * 0.001)
    with ProcessMonitor(SHIPPED, TALOS) as worker:
        for k in range(300):
            if k == 95:
                os.kill(worker._process.pid, signal.SIGSTOP)  # type: ignore[arg-type]
            if k == 160:
                os.kill(worker._process.pid, signal.SIGCONT)  # type: ignore[arg-type]
                time.sleep(0.2)
            worker.update(_standing_input(k, edits), k * 0.001)
            if k < 95:
                time.sleep(0.001)
        time.sleep(0.1)
        worker.update(_standing_input(300, edits), 0.3)
        assert worker.degraded == thread.degraded == {"implausible v": 1, "implausible tau": 1}


def test_an_implausible_sample_is_degraded_on_its_tick_as_in_thread() -> None:
    """Lockstep, a base speed of 10^6 m/s on a sampling tick: DEGRADED on that one tick in both
    (refused in the control thread, as in the thread's monitor; the worker refused it one
    latency later, and before that it stayed DEGRADED until the next verdict)."""
    edits = {400: ("v", 0, 1e6)}
    thread = FallMonitor(SHIPPED, TALOS)
    in_thread = [thread.update(_standing_input(k, edits), k * 0.001) for k in range(600)]
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        in_worker = [worker.update(_standing_input(k, edits), k * 0.001) for k in range(600)]
    degraded = MonitorStatus.DEGRADED
    assert [k for k, s in enumerate(in_thread) if s is degraded] == [400]
    assert [k for k, s in enumerate(in_worker) if s is degraded] == [400]
    assert worker.degraded == thread.degraded == {"implausible v": 1}
    assert worker.worker_degraded == 0


def test_a_sample_whose_features_fail_keeps_the_status_degraded_until_the_next_sample_as_in_thread() -> None:
    """A base speed of 10^39 m/s that the plausibility gate lets through (bound 10^300) but
    float32 cannot hold: in the thread DEGRADED until the next sample (25 ticks); the worker's
    verdict brought DEGRADED for its own tick only, and OK on the 24 after."""
    from models.plausibility import PlausibilityConfig

    config = MonitorConfig(plausibility=PlausibilityConfig(base_speed_mps=1e300))
    edits = {400: ("v", 0, 1e39)}
    thread = FallMonitor(SHIPPED, TALOS, config)
    in_thread = [thread.update(_standing_input(k, edits), k * 0.001) for k in range(450)]
    with ProcessMonitor(SHIPPED, TALOS, config, simulation_lockstep=True) as worker:
        in_worker = [worker.update(_standing_input(k, edits), k * 0.001) for k in range(450)]
    degraded = MonitorStatus.DEGRADED
    assert [k for k, s in enumerate(in_thread) if s is degraded] == list(range(400, 425))
    assert [k for k, s in enumerate(in_worker) if s is degraded] == list(range(405, 430))  # one latency later
    assert worker.degraded == thread.degraded == {"bad features": 1}


def test_an_internal_error_keeps_the_status_between_samples_degraded() -> None:
    """What a worker's verdict carries as the status between samples: DEGRADED once the
    monitor's pipeline has raised (latched until reset), not the window's OK."""
    monitor = FallMonitor(SHIPPED, TALOS)
    for k in range(300):
        monitor.update(_standing_input(k, {}), k * 0.001)
    assert monitor.status_between_samples() is MonitorStatus.OK

    def broken(*args: object) -> None:
        raise RuntimeError("a bug in the pipeline")

    monitor.features.extract = broken  # type: ignore[method-assign]
    monitor.update(_standing_input(300, {}), 0.3)
    assert monitor.status_between_samples() is MonitorStatus.DEGRADED
    monitor.reset()
    assert monitor.status_between_samples() is MonitorStatus.WARMING_UP


@pytest.mark.parametrize("stamp", [None, "0.5", 10**400], ids=["none", "text", "huge"])
def test_a_tick_stamped_with_no_number_is_degraded_never_raised_in_either_monitor(stamp: object) -> None:
    """on_tick with a time that is None, a string or an integer past a float's range: both
    monitors raised into the loop (update() already degraded them)."""
    ticks = _standing_ticks(0.0, 10)
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            for tick in ticks:
                monitor.on_tick(tick)
            glitch = Tick(stamp, ticks[0].q, ticks[0].v, ticks[0].command, ticks[0].state)  # type: ignore[arg-type]
            monitor.on_tick(glitch)
            assert monitor.degraded == {"bad field time_s": 1} and monitor.status is MonitorStatus.DEGRADED
            assert glitch.annotations["fall_monitor_status"] == "degraded"


def test_ragged_lists_are_degraded_never_raised() -> None:
    state = _standing_ticks(0.0, 1)[0].state()
    ragged = {"q": [[0.0, 1.0], [2.0]], "v": state.v, "sole_wrenches": state.sole_wrenches, "tau": state.tau}
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        assert worker.update(ragged, 0.0) is thread.update(ragged, 0.0) is MonitorStatus.DEGRADED
        assert worker.degraded == thread.degraded == {"malformed field": 1}


def test_a_hung_worker_whose_request_pipe_fills_never_holds_the_control_thread() -> None:
    """A worker alive but reading nothing (stopped): the requests fill its pipe (64 KiB, about 7000
    of them: minutes of samples and restarts). The control thread's writes never wait: the worker
    is marked hung, the monitor degrades, and close() stops it (a stopped process keeps SIGTERM
    pending: it is killed). Before, the 7000th write blocked the loop for good."""
    previous = signal.signal(signal.SIGALRM, lambda *_: pytest.fail("the control thread was held"))
    signal.alarm(20)
    try:
        worker = ProcessMonitor(SHIPPED, TALOS)
        process = worker._process
        os.kill(process.pid, signal.SIGSTOP)  # type: ignore[arg-type]
        for _ in range(20000):
            worker._send(1, 0)
            if worker._dead is not None:
                break
        assert worker._dead == "worker not reading: its request pipe is full"
        for tick in _standing_ticks(0.0, 5):
            worker.on_tick(tick)
        assert worker.status is MonitorStatus.DEGRADED and worker.degraded["worker not reading"] == 5
        worker.close()
        assert not process.is_alive()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def test_a_monitor_finalized_at_exit_but_still_used_degrades_and_touches_no_memory() -> None:
    """The finalizer runs at the interpreter's exit even for a monitor still referenced (a loop in
    a daemon thread): it unmaps the block, so a later reset or tick must not write to it (a
    segfault) nor to the closed pipe's reused descriptor. Simulated by calling the finalizer."""
    worker = ProcessMonitor(SHIPPED, TALOS)
    ticks = _standing_ticks(0.0, 60)
    for tick in ticks[:26]:
        worker.on_tick(tick)
    assert worker._in_flight
    worker._shutdown()
    worker.reset()
    for tick in ticks[26:]:
        worker.on_tick(tick)
    assert worker.status is MonitorStatus.DEGRADED and worker.degraded["closed"] == len(ticks) - 26
    worker.close()  # and close still works


def test_a_spec_under_the_models_name_that_reads_other_features_is_refused_by_both_monitors(
    recorded_fall: list[RobotState],
) -> None:
    """A caller's spec named talos with 1.5x wider soles was monitored with the shipped Talos
    model (the worker once even with the registry's soles): the model read features of another
    robot. Both monitors refuse it, naming the field; a spec that differs only where the features
    do not read (the posture holder's gains) is taken, and the worker monitors as the thread does."""
    from dataclasses import replace

    wider = replace(TALOS, soles=tuple(replace(s, width_m=1.5 * s.width_m) for s in TALOS.soles))
    swapped = replace(TALOS, legs=(TALOS.legs[1], TALOS.legs[0]))
    torso = replace(TALOS, torso_link="torso_1_link")
    urdf = replace(TALOS, urdf="talos_data/robots/talos_full_v2.urdf")
    for spec, field in ((wider, "soles"), (swapped, "legs"), (torso, "torso_link"), (urdf, "urdf")):
        for build in (FallMonitor, lambda m, s: ProcessMonitor(m, s, simulation_lockstep=True)):
            with pytest.raises(InvalidConfigError, match="train a model for this spec") as err:
                build(SHIPPED, spec)
            assert err.value.field == field
    # A sole put on its own fixed link (the same frame, the same features) and a list offset: taken.
    own_links = replace(TALOS, soles=tuple(replace(s, parent_link=s.frame) for s in TALOS.soles))
    FallMonitor(SHIPPED, own_links)
    hash(replace(TALOS.soles[0], offset_m=[0.0, 0.0, 0.0]))  # kept as a tuple: hashable
    stiffer = replace(TALOS, pd_kp=2 * TALOS.pd_kp)
    inputs = [(state.time_s, state) for state in recorded_fall]
    thread = FallMonitor(SHIPPED, stiffer)
    _replay(thread, inputs)
    assert thread.alarm is not None
    with ProcessMonitor(SHIPPED, stiffer, simulation_lockstep=True) as worker:
        _replay(worker, inputs)
        assert worker.alarm == thread.alarm


def test_an_integer_timestamp_past_a_floats_range_is_degraded_never_raised(recorded_fall: list[RobotState]) -> None:
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        state = recorded_fall[0]
        given = {"time_s": 10**400, **{f: getattr(state, f) for f in FIELDS}}
        assert worker.update(given) is MonitorStatus.DEGRADED
        assert worker.degraded["bad field time_s"] == 1


def test_a_held_state_older_than_its_tick_is_stale_in_both_monitors() -> None:
    """The state estimator hands back its last estimate, marked held, while it refuses readings
    (a dead IMU): both monitors sampled it as new, OK to the fall. Held for more than max_gap_s
    (0.1 s) it is "stale state": DEGRADED between samples too, until a new state starts the
    window again. A state of another clock, or one object refilled in place, is none (below)."""
    import dataclasses

    ticks = _standing_ticks(0.0, 2000)
    held = dataclasses.replace(ticks[1500].state(), held=True)  # the last estimate fused, handed back
    frozen = [
        tick if k < 1500 else Tick(tick.time_s, held.q, held.v, tick.command, lambda: held)
        for k, tick in enumerate(ticks[:1900])
    ]
    fresh = _standing_ticks(1.9, 400)
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            statuses = []
            for tick in frozen:
                monitor.on_tick(tick)
                statuses.append(monitor.status)
            assert statuses[1599] is MonitorStatus.OK  # under 0.1 s behind: the tick takes it
            assert all(s is MonitorStatus.DEGRADED for s in statuses[1625:]), type(monitor).__name__
            # Counted once a sample (12 or 13 from 1.6 to 1.9 s), not once a tick (300 ticks).
            assert 10 <= monitor.degraded["stale state"] <= 14 and monitor.alarm is None
            after = []
            for tick in fresh:
                monitor.on_tick(tick)
                after.append(monitor.status)
            # The window starts again: warming up for its 10 fresh samples (0.25 s), then a fresh
            # window classified (one that kept the samples from before the hold read OK at once).
            assert MonitorStatus.WARMING_UP in after[:10], type(monitor).__name__
            assert MonitorStatus.OK not in after[:200] and after[-1] is MonitorStatus.OK, type(monitor).__name__
    strict = FallMonitor(SHIPPED, TALOS, MonitorConfig(degraded_policy="alarm"))
    for tick in frozen:
        strict.on_tick(tick)
    assert strict.alarm is not None and strict.alarm.reason.startswith("degraded: stale state")


def test_a_state_stamped_in_another_clock_or_refilled_in_place_is_not_stale() -> None:
    """update(state, time_s) overrides the state's own stamp: a state with a dummy stamp (0.0),
    one object refilled in place each tick (a driver's buffer), is new each time, classified as
    ever (a first version, by stamps or by identity, refused them)."""
    from models.state import RobotState

    monitor = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for m in (monitor, worker):
            s = _standing_ticks(0.0, 1)[0].state()
            reused = RobotState(0.0, s.q.copy(), s.v.copy(), s.sole_wrenches.copy(), s.tau.copy())
            for k in range(600):
                reused.v[:] = s.v  # refilled in place
                m.update(reused, time_s=1000.0 + 0.001 * k)
            assert m.status is MonitorStatus.OK and not m.degraded, m.degraded


def test_held_states_stay_stale_across_a_clock_set_back_and_numpy_marks_count() -> None:
    """The watch timed held states from the first one; a clock set back made their age negative
    and a dead IMU read as fresh again (OK, 60 samples on the held state). NumPy's True marks."""
    import dataclasses

    from safety_monitor.runtime.monitor import HeldStateWatch

    watch = HeldStateWatch(0.1)
    base = _standing_ticks(0.0, 1)[0].state()
    held = dataclasses.replace(base, held=np.True_)  # type: ignore[arg-type]
    assert watch.look(held, 100.0) is None and watch.look(held, 100.2) is not None
    assert watch.look(held, 0.002) is not None and watch.look(held, 50.0) is not None  # set back: still stale
    assert watch.look(base, 50.1) is None and not watch.held  # a new state clears it
    assert watch.look({"held": np.True_}, 51.0) is None and watch.look({"held": np.True_}, 51.2) is not None


def _statuses(monitor: FallMonitor | ProcessMonitor, ticks: list[Tick]) -> list[tuple[int, str]]:
    """(tick, status) where the annotated status changes."""
    changes: list[tuple[int, str]] = []
    for k, tick in enumerate(ticks):
        monitor.on_tick(tick)
        status = str(tick.annotations["fall_monitor_status"])
        if not changes or changes[-1][1] != status:
            changes.append((k, status))
    return changes


def _unreadable(tick: Tick) -> Tick:
    def fails() -> RobotState:
        raise RuntimeError("estimator down")

    return Tick(tick.time_s, tick.q, tick.v, tick.command, fails)


def _without_tau(tick: Tick) -> Tick:
    state = tick.state()
    given = {"q": state.q, "v": state.v, "sole_wrenches": state.sole_wrenches}
    return Tick(tick.time_s, tick.q, tick.v, tick.command, lambda: given)  # type: ignore[arg-type,return-value]


@pytest.mark.parametrize(("edit", "reason"), [(_unreadable, "state unavailable"), (_without_tau, "missing field")])
def test_unusable_states_for_longer_than_max_gap_restart_the_window_in_both_monitors(
    edit: Callable[[Tick], Tick], reason: str
) -> None:
    """150 ms of states that could not be read, or that lacked tau: the in-thread monitor started
    its window again after the one, the process monitor after the other, and the other classified
    windows with a 150 ms hole as OK at once."""
    ticks = _standing_ticks(0.0, 700)
    ticks = [edit(t) if 300 <= k < 450 else t for k, t in enumerate(ticks)]
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            changes = _statuses(monitor, ticks)
            name = type(monitor).__name__
            assert [s for _, s in changes] == ["warming_up", "ok", "degraded", "warming_up", "ok"], (name, changes)
            assert changes[3][0] == 450 and changes[4][0] > 650, (name, changes)  # ten fresh samples first
            assert dict(monitor.degraded) == {reason: 150, "stale input": 1}, name


@pytest.mark.parametrize("count", [99, 100, 101])
def test_both_monitors_measure_a_run_of_unreadable_states_alike_at_max_gap(count: int) -> None:
    """The thread measured the hole from the last good tick (its clock stood still while the
    source failed), the process monitor from the first failed one: one tick apart at the edge."""
    ticks = [_unreadable(t) if 300 <= k < 300 + count else t for k, t in enumerate(_standing_ticks(0.0, 700))]
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        seen = [[s for _, s in _statuses(monitor, ticks)] for monitor in (thread, worker)]
        assert seen[0] == seen[1] and thread.degraded == worker.degraded, count


def test_implausible_states_for_longer_than_max_gap_restart_the_workers_window_too() -> None:
    """The worker checks the bounds, and its monitor judged no gaps (max_gap_s inf): 150 ms of
    implausible states restarted the thread's window and left the worker's as it was."""

    def implausible(tick: Tick) -> Tick:
        state = tick.state()
        v = state.v.copy()
        v[6] = 1e4  # a joint at 10^4 rad/s
        wild = RobotState(tick.time_s, state.q, v, state.sole_wrenches, state.tau)
        return Tick(tick.time_s, tick.q, v, tick.command, lambda: wild)

    ticks = [implausible(t) if 300 <= k < 450 else t for k, t in enumerate(_standing_ticks(0.0, 700))]
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            changes = _statuses(monitor, ticks)
            name = type(monitor).__name__
            assert monitor.degraded["stale input"] == 1, (name, dict(monitor.degraded))
            assert changes[-2][1] == "warming_up" and changes[-2][0] in (450, 455), (name, changes)
            assert changes[-1][1] == "ok" and changes[-1][0] > 650, (name, changes)


def test_a_short_run_of_unusable_states_keeps_the_window() -> None:
    ticks = _standing_ticks(0.0, 700)
    ticks = [_unreadable(t) if 300 <= k < 350 else t for k, t in enumerate(ticks)]  # 50 ms, under max_gap_s
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            assert [s for _, s in _statuses(monitor, ticks)] == ["warming_up", "ok", "degraded", "ok"]
            assert "stale input" not in monitor.degraded


def test_the_tick_after_held_states_warms_up_in_both_monitors() -> None:
    """The process monitor said DEGRADED one tick longer than the thread after a held run."""
    import dataclasses

    def held(tick: Tick) -> Tick:
        state = dataclasses.replace(tick.state(), held=True)
        return Tick(tick.time_s, tick.q, tick.v, tick.command, lambda: state)

    ticks = [held(t) if 300 <= k < 500 else t for k, t in enumerate(_standing_ticks(0.0, 560))]
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            changes = _statuses(monitor, ticks)
            assert changes[-1] == (501, "warming_up"), (type(monitor).__name__, changes)


def test_states_off_the_contract_are_degraded_by_the_process_monitor_as_in_thread() -> None:
    """A dict whose held is an array, a tick whose state is None or a dict: the process monitor
    raised a ValueError or an AttributeError into the loop; the thread degrades or takes them."""
    tick = _standing_ticks(0.0, 1)[0]
    state = tick.state()
    given = {"q": state.q, "v": state.v, "sole_wrenches": state.sole_wrenches, "tau": state.tau}
    thread = FallMonitor(SHIPPED, TALOS)
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            name = type(monitor).__name__
            assert monitor.update({**given, "held": np.ones(3)}, 0.0) is MonitorStatus.WARMING_UP, name
            monitor.on_tick(Tick(0.025, tick.q, tick.v, tick.command, lambda: None))  # type: ignore[arg-type,return-value]
            assert monitor.status is MonitorStatus.DEGRADED and "NoneType" in str(monitor.last_reason), name
            monitor.on_tick(Tick(0.05, tick.q, tick.v, tick.command, lambda: given))  # type: ignore[arg-type,return-value]
            assert monitor.status is MonitorStatus.WARMING_UP, name
            monitor.update(RobotState(None, state.q, state.v, state.sole_wrenches, state.tau))  # type: ignore[arg-type]
            assert monitor.degraded["missing field"] == 1, name  # the process counted "bad field time_s"


def test_a_gap_that_ends_between_samples_is_no_missing_state() -> None:
    """max_gap_s under the sampling period: a gap that restarted the grid on a tick the loop had
    already judged needs no state made the in-thread monitor count a "missing field"."""
    config = MonitorConfig(max_gap_s=0.01)
    ticks = _standing_ticks(0.0, 400)
    ticks = ticks[:277] + ticks[290:]  # a 14 ms gap, ending between grid points
    thread = FallMonitor(SHIPPED, TALOS, config)
    with ProcessMonitor(SHIPPED, TALOS, config, simulation_lockstep=True) as worker:
        for monitor in (thread, worker):
            for tick in ticks:
                monitor.on_tick(tick)
            assert dict(monitor.degraded) == {"stale input": 1}, type(monitor).__name__


def _fed(monitor: FallMonitor, stamps: list[float]) -> None:
    state = _standing_ticks(0.0, 1)[0].state()
    for t in stamps:
        monitor.update(state, t)


def test_a_run_of_stamps_behind_the_clock_ends_at_a_good_input_or_a_gap() -> None:
    """One stamp behind, a good one (or a gap), one behind again: two runs of one, not a run of
    two (which, with clock_resync_inputs 2, took one glitch for a clock set back)."""
    config = MonitorConfig(clock_resync_inputs=2)
    for stamps in ([10.0, 9.0, 10.025, 9.5], [10.0, 9.0, 10.5, 9.6]):  # a good input; a gap past max_gap_s
        monitor = FallMonitor(SHIPPED, TALOS, config)
        _fed(monitor, stamps)
        assert monitor.degraded["non-monotonic timestamp"] == 2 and "clock set back" not in monitor.degraded, stamps


def test_a_gap_of_exactly_max_gap_keeps_the_window_and_a_late_sample_moves_the_grid_on() -> None:
    from safety_monitor.runtime.monitor import SampleGrid

    monitor = FallMonitor(SHIPPED, TALOS, MonitorConfig(max_gap_s=0.125))
    _fed(monitor, [0.5, 0.625])
    assert "stale input" not in monitor.degraded and monitor.samples == 2
    grid = SampleGrid(0.25)
    grid.take(0.0)
    grid.take(0.5)  # exactly one period late: that slot missed, not a second sample at 0.5
    assert grid.missed == 1 and grid.next_s == 0.75 and not grid.due(0.5)


def test_nan_features_are_kept_out_of_the_window() -> None:
    """The float32 guard read `largest >= float32 max`, false for NaN: NaN features went into the
    window (a blinded classifier reporting OK). Only a finite 1e39 was tested."""
    monitor = FallMonitor(SHIPPED, TALOS)
    state = _standing_ticks(0.0, 1)[0].state()
    real = monitor.features.extract
    monitor.features.extract = lambda *a, **k: np.full(real(*a, **k).shape, np.nan)  # type: ignore[method-assign]
    monitor.update(state, 0.0)
    assert monitor.degraded["bad features"] == 1 and monitor.samples == 0


def test_a_stamp_exactly_max_gap_behind_is_out_of_order_not_a_clock_set_back() -> None:
    monitor = FallMonitor(SHIPPED, TALOS, MonitorConfig(max_gap_s=0.125, clock_resync_inputs=1))
    _fed(monitor, [1.0, 0.875])
    assert monitor.degraded["non-monotonic timestamp"] == 1 and "clock set back" not in monitor.degraded


def test_a_window_started_again_forgets_that_the_last_sample_failed() -> None:
    """A sample whose features failed, then a gap past max_gap_s: the new window is judged on its
    own. Once it is full (the classifier deferred to the next tick) the monitor is OK between
    samples, not DEGRADED for a failure in the window the gap dropped."""
    monitor = FallMonitor(SHIPPED, TALOS)
    state = _standing_ticks(0.0, 1)[0].state()
    real = monitor.features.extract
    monitor.features.extract = lambda *a, **k: np.full(real(*a, **k).shape, np.nan)  # type: ignore[method-assign]
    monitor.update(state, 0.0)
    assert monitor.degraded["bad features"] == 1
    monitor.features.extract = real  # type: ignore[method-assign]
    period = 1.0 / monitor.model.sample_rate_hz
    start = 1.0  # past max_gap_s: the window starts again
    for k in range(monitor.model.window):
        monitor.update(state, start + k * period, defer=True)
    assert monitor.samples == monitor.model.window and "stale input" in str(monitor.last_reason)
    assert monitor.status_between_samples() is MonitorStatus.OK


def test_implausible_samples_in_a_fall_give_the_threads_alarm_in_lockstep(recorded_fall: list[RobotState]) -> None:
    """A joint at 10^4 rad/s on five ticks about sampling ticks of a recorded fall: the alarm is
    the in-thread monitor's, at the same sample (refused in the worker, their grid slots were
    lost and the alarm came 24-72 ms later, in lockstep too)."""

    def wild(state: RobotState) -> RobotState:
        v = state.v.copy()
        v[6] = 1e4
        return RobotState(state.time_s, state.q, v, state.sole_wrenches, state.tau)

    edited = {287, 288, 300, 312, 313}
    inputs = [(s.time_s, wild(s) if k in edited else s) for k, s in enumerate(recorded_fall)]
    thread, worker, _, _ = _both(inputs)
    assert thread.alarm is not None and worker.alarm == thread.alarm
    assert worker.degraded == thread.degraded and thread.degraded["implausible v"] >= 2  # the due ones
    assert worker.worker_degraded == 0


def test_a_forked_child_gets_a_degraded_monitor_and_leaves_the_parents_worker_alone(
    recorded_fall: list[RobotState],
) -> None:
    """A monitor used in a fork's child: DEGRADED, naming it, never a raise (the child's first
    late verdict raised multiprocessing's AssertionError into its loop), and neither its use nor
    its close touches the parent's worker, which goes on to the in-thread monitor's alarm."""
    thread = FallMonitor(SHIPPED, TALOS)
    _replay(thread, [(s.time_s, s) for s in recorded_fall])
    with ProcessMonitor(SHIPPED, TALOS, simulation_lockstep=True) as worker:
        for state in recorded_fall[:100]:
            worker.update(state)
        pid = os.fork()
        if pid == 0:  # the child: report through the exit code only
            code = 1
            try:
                statuses = {worker.update(state) for state in recorded_fall[100:200]}
                reason = worker.last_reason or ""
                worker.reset()
                worker.close()
                if statuses == {MonitorStatus.DEGRADED} and reason.startswith("used in a forked child"):
                    code = 0
            finally:
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
        for state in recorded_fall[100:]:
            worker.update(state)
        assert worker.alarm == thread.alarm and worker.alarm is not None
        assert not worker.degraded


def test_pending_age_shows_a_stopped_worker_on_every_tick() -> None:
    """With the worker stopped, ``pending_age_s`` grows tick by tick with the oldest unanswered
    sample's wait (``verdict_age_s`` keeps the last verdict's until one comes), and is 0 again
    once the worker has answered."""
    import time

    with ProcessMonitor(SHIPPED, TALOS) as worker:
        for k in range(100):
            worker.update(_standing_input(k, {}), k * 0.001)
            time.sleep(0.001)
        assert worker.pending_age_s < 0.03
        os.kill(worker._process.pid, signal.SIGSTOP)  # type: ignore[arg-type]
        try:
            ages = []
            for k in range(100, 200):
                worker.update(_standing_input(k, {}), k * 0.001)
                ages.append(worker.pending_age_s)
        finally:
            os.kill(worker._process.pid, signal.SIGCONT)  # type: ignore[arg-type]
        assert ages == sorted(ages) and ages[-1] >= 0.07  # the oldest posted by 0.125 s, still waiting at 0.199
        assert worker.verdict_age_s is not None and worker.verdict_age_s < 0.03
        time.sleep(0.2)
        worker.update(_standing_input(200, {}), 0.2)
        worker.update(_standing_input(201, {}), 0.201)
        assert worker.pending_age_s < 0.03
