"""The online monitor: same alarms as the offline evaluation, and bad input never raises."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.plugins import Tick
from models.features import FEATURE_SETS
from models.state import RobotState
from robots import G1, TALOS
from robots.errors import InvalidConfigError
from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.metrics import first_alarms
from safety_monitor.learning.windows import episodes_from, make_windows
from safety_monitor.runtime.monitor import FallMonitor, MonitorConfig, MonitorStatus
from safety_monitor.runtime.numpy_cnn import fault_probability
from safety_monitor.runtime.predictor_files import load_predictor


def _replay(monitor: FallMonitor, episode: dict[str, np.ndarray]) -> float | None:
    monitor.reset()
    for k in range(len(episode["time_s"])):
        monitor.update(
            {
                "time_s": float(episode["time_s"][k]),
                "q": episode["q"][k],
                "v": episode["v"][k],
                "sole_wrenches": episode["sole_wrenches"][k],
                "tau": episode["tau"][k],
            }
        )
    return None if monitor.alarm is None else monitor.alarm.time_s


def _alarming_model(trained: Path, small_dataset: Path):  # type: ignore[no-untyped-def]
    """The small model with a threshold that some windows of some episodes cross (the
    comparisons then have content), its data set, episodes, windows and probabilities."""
    model = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    episodes = episodes_from(dataset, FEATURE_SETS[model.feature_set].classifier)
    windows = make_windows(episodes, from_fault=False, frame=model.classifier_dcm_frame)
    probability = fault_probability(model.classifier, model.classifier_scaler.transform(windows.x))
    model.threshold = float(np.quantile(probability, 0.9))
    return model, dataset, episodes, windows, probability


@pytest.mark.parametrize(
    "model_fixture",
    ["trained", "trained_sagittal", "trained_omni_cp", "trained_dcm"],
    ids=["omni", "sagittal", "omni-cp", "dcm"],
)
def test_online_alarms_equal_offline(model_fixture: str, small_dataset: Path, request: pytest.FixtureRequest) -> None:
    trained = request.getfixturevalue(model_fixture)
    model, dataset, episodes, windows, probability = _alarming_model(trained, small_dataset)
    expected = {
        "trained": "omni",
        "trained_sagittal": "sagittal",
        "trained_omni_cp": "omni-cp",
        "trained_dcm": "omni-cp",
    }[model_fixture]
    assert model.feature_set == expected
    offline = first_alarms(probability, windows.end_time_s, windows.episode, len(episodes), model.threshold)
    monitor = FallMonitor(model, TALOS)
    alarmed = 0
    for k, e in enumerate(episodes):
        online = _replay(monitor, dataset.episode(e.index))
        if online is not None and e.fall_time_s is not None and online > e.fall_time_s + 1e-9:
            online = None  # offline has no window after the fall: an alarm then is no alarm
        assert online == offline[k], f"episode {e.index}: online {online}, offline {offline[k]}"
        alarmed += online is not None
    assert alarmed > 0


@pytest.mark.parametrize("model_fixture", ["trained", "trained_dcm", "trained_sagittal"])
def test_online_lead_time_equals_offline(
    model_fixture: str, small_dataset: Path, request: pytest.FixtureRequest
) -> None:
    """At each alarm the monitor's lead time and interval are the offline pipeline's on the same
    window (the DCM frame turned online as offline, about the run's first sample)."""
    from safety_monitor.learning.evaluate import predict_lead_time

    model, dataset, episodes, _, _ = _alarming_model(request.getfixturevalue(model_fixture), small_dataset)
    lead = episodes_from(dataset, FEATURE_SETS[model.feature_set].lead_time)
    monitor = FallMonitor(model, TALOS)
    compared = 0
    for e, le in zip(episodes, lead, strict=True):
        online = _replay(monitor, dataset.episode(e.index))
        if online is None or (e.fall_time_s is not None and online > e.fall_time_s):
            continue
        windows = make_windows([le], from_fault=False, frame=model.lead_time_dcm_frame)
        row = np.flatnonzero(np.abs(windows.end_time_s - online) < 1e-9)
        assert len(row) == 1
        classes, predicted = predict_lead_time(model, model.lead_time_scaler.transform(windows.x[row]))
        assert monitor.alarm is not None
        assert monitor.alarm.interval == ("[0,1]", "(1,2]", "(2,H]")[int(classes[0])]
        assert monitor.alarm.predicted_lead_time_s == pytest.approx(float(predicted[0]), abs=1e-5)
        compared += 1
    assert compared > 0


def test_the_capture_point_rule_alarms_as_offline(trained_omni_cp: Path, small_dataset: Path) -> None:
    """With ``capture_point_rule`` the monitor alarms at the first of the classifier's alarm and
    the rule's (the capture point's margin over the threshold for 2 samples in a row), both
    computed offline over whole trajectories; the alarm says which fired."""
    from safety_monitor.runtime.verdict import CAPTURE_POINT_REASON, FAULT_REASON

    model, dataset, episodes, windows, probability = _alarming_model(trained_omni_cp, small_dataset)
    model.threshold = float(np.quantile(probability, 0.98))  # the classifier alarms on fewer episodes
    scores = [-e.extras["capture_point_margin_m"] for e in episodes]
    model.baseline_thresholds["capture_point"] = float(np.quantile(np.concatenate(scores), 0.9))
    cnn = first_alarms(probability, windows.end_time_s, windows.episode, len(episodes), model.threshold)
    rule = first_alarms(
        np.concatenate(scores),
        np.concatenate([e.time_s for e in episodes]),
        np.concatenate([np.full(len(e.time_s), k) for k, e in enumerate(episodes)]),
        len(episodes),
        model.baseline_thresholds["capture_point"],
        debounce=2,
    )
    monitor = FallMonitor(model, TALOS, MonitorConfig(capture_point_rule=True))
    reasons = []
    for k, e in enumerate(episodes):
        online = _replay(monitor, dataset.episode(e.index))
        if online is not None and e.fall_time_s is not None and online > e.fall_time_s + 1e-9:
            online = None  # past the fall: no window offline
        first = [t for t in (cnn[k], rule[k]) if t is not None]
        assert online == (min(first) if first else None), f"episode {e.index}"
        if online is not None:
            assert monitor.alarm is not None
            by_classifier = cnn[k] is not None and cnn[k] == online
            assert monitor.alarm.reason == (FAULT_REASON if by_classifier else CAPTURE_POINT_REASON)
            reasons.append((k, monitor.alarm.reason))
    by_rule = [k for k, reason in reasons if reason == CAPTURE_POINT_REASON]
    assert by_rule  # the rule came first somewhere
    plain = FallMonitor(model, TALOS)  # off by default: the classifier's alarm alone
    for k in by_rule:
        online = _replay(plain, dataset.episode(episodes[k].index))
        fall = episodes[k].fall_time_s
        assert (None if online is not None and fall is not None and online > fall + 1e-9 else online) == cnn[k]


def test_a_window_at_exactly_the_threshold_is_the_classifiers_alarm_though_the_rule_fires_too(
    trained_omni_cp: Path, small_dataset: Path
) -> None:
    """The alarm's reason is the classifier's whenever its probability reaches the threshold
    (>=, as the alarm itself): a window at exactly the threshold on a sample where the rule also
    fires is a fault alarm, not the rule's."""
    from safety_monitor.runtime.verdict import CAPTURE_POINT_REASON, FAULT_REASON

    model, dataset, episodes, _, _ = _alarming_model(trained_omni_cp, small_dataset)
    scores = np.concatenate([-e.extras["capture_point_margin_m"] for e in episodes])
    model.baseline_thresholds["capture_point"] = float(np.quantile(scores, 0.9))
    # A threshold over every window: only the rule alarms.
    rule_only = FallMonitor(model, TALOS, MonitorConfig(capture_point_rule=True, threshold=0.999999))
    tied = 0
    for e in episodes:
        _replay(rule_only, dataset.episode(e.index))
        if rule_only.alarm is None:
            continue
        assert rule_only.alarm.reason == CAPTURE_POINT_REASON
        at = rule_only.alarm
        # The threshold at the classifier's probability on the rule's sample.
        monitor = FallMonitor(model, TALOS, MonitorConfig(capture_point_rule=True, threshold=at.probability))
        _replay(monitor, dataset.episode(e.index))
        assert monitor.alarm is not None
        if monitor.alarm.time_s == at.time_s:  # no earlier window over that probability
            assert monitor.alarm.probability == monitor.threshold
            assert monitor.alarm.reason == FAULT_REASON
            tied += 1
    assert tied > 0


def test_the_capture_point_rule_needs_its_threshold(trained: Path) -> None:
    model = load_predictor(trained)
    del model.baseline_thresholds["capture_point"]
    with pytest.raises(InvalidConfigError, match=r"baselines\.capture_point") as refused:
        FallMonitor(model, TALOS, MonitorConfig(capture_point_rule=True))
    assert refused.value.field == "capture_point_rule"
    assert FallMonitor(model, TALOS).status is MonitorStatus.WARMING_UP  # the rule off: the model is fine


def test_the_plugin_path_alarms_at_the_same_sample(trained: Path, small_dataset: Path) -> None:
    """In the loop the classifier runs on the tick after the sample; the alarm keeps the sample's
    time, so it equals the synchronous path (and with it the offline evaluation)."""
    model, dataset, episodes, _, _ = _alarming_model(trained, small_dataset)
    synchronous, deferred = FallMonitor(model, TALOS), FallMonitor(model, TALOS)
    alarmed = 0
    for e in episodes:
        episode = dataset.episode(e.index)
        expected = _replay(synchronous, episode)
        deferred.reset()
        for k in range(len(episode["time_s"])):
            t = float(episode["time_s"][k])
            state = {name: episode[name][k] for name in ("q", "v", "sole_wrenches", "tau")}
            deferred.update(state, t, defer=True)
            deferred.advance(t + 0.002)  # the next control tick
        got = None if deferred.alarm is None else deferred.alarm.time_s
        assert got == expected, f"episode {e.index}: deferred {got}, synchronous {expected}"
        alarmed += got is not None
    assert alarmed > 0
    assert not deferred.degraded  # the in-between ticks are not taken for missing samples


@pytest.mark.parametrize("spread", [False, True], ids=["two-ticks", "spread"])
def test_the_loop_plugin_keeps_the_features_and_the_alarm(
    trained_omni_cp: Path, small_dataset: Path, spread: bool
) -> None:
    """As a plugin at 1 kHz, with its sample's work on two ticks or spread over five: the same
    window (bit for bit), probabilities and alarm as the synchronous path, the alarm raised one or
    four ticks after its sample. The caller's arrays are reused and scribbled over between
    ticks: a spread sample works on its own copy."""
    model, dataset, episodes, _, _ = _alarming_model(trained_omni_cp, small_dataset)
    synchronous = FallMonitor(model, TALOS)
    plugin = FallMonitor(model, TALOS, MonitorConfig(spread_sample=spread))
    fields = ("q", "v", "sole_wrenches", "tau")
    alarmed = 0
    for e in episodes:
        episode = dataset.episode(e.index)
        synchronous.reset()
        plugin.reset()
        buffers = {name: np.array(episode[name][0], dtype=float) for name in fields}
        raised_tick: int | None = None
        for k in range(len(episode["time_s"])):
            t = float(episode["time_s"][k])
            for name in fields:
                buffers[name][...] = episode[name][k]
            state = RobotState(t, buffers["q"], buffers["v"], buffers["sole_wrenches"].reshape(2, 6), buffers["tau"])
            synchronous.update(state)
            for j in range(5):  # the sampling tick and four more, 1 ms apart
                tick = Tick(t + 0.001 * j, state.q, state.v, np.zeros(0), lambda state=state: state)
                plugin.on_tick(tick)
                if tick.alarms and raised_tick is None:
                    raised_tick = j
                for name in fields:
                    buffers[name][...] = 1e3  # the caller's arrays reused for something else
            assert plugin.last_probability == synchronous.last_probability, f"episode {e.index}, sample {k}"
        assert np.array_equal(plugin._buffer, synchronous._buffer)
        got = None if plugin.alarm is None else plugin.alarm.time_s
        expected = None if synchronous.alarm is None else synchronous.alarm.time_s
        assert got == expected, f"episode {e.index}: plugin {got}, synchronous {expected}"
        if got is not None:
            alarmed += 1
            assert raised_tick == (4 if spread else 1)
    assert alarmed > 0
    assert not plugin.degraded


def _good_state(trained: Path, small_dataset: Path) -> dict[str, np.ndarray]:
    episode = load_dataset(small_dataset).episode(0)
    return {k: episode[k][0] for k in ("q", "v", "sole_wrenches", "tau")}


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda s: s | {"q": np.full_like(s["q"], np.nan)}, "bad field q"),
        (lambda s: s | {"v": np.full_like(s["v"], np.inf)}, "bad field v"),
        (lambda s: {k: v for k, v in s.items() if k != "tau"}, "missing field"),
        (lambda s: s | {"q": s["q"][:5]}, "bad field q"),
        (lambda s: s | {"sole_wrenches": s["sole_wrenches"].reshape(2, 6).T}, "bad field sole_wrenches"),
        (lambda s: s | {"tau": np.array(["a"] * len(s["tau"]), dtype=object)}, "bad field tau"),
        (lambda s: s | {"tau": [1 + 2j] * len(s["tau"])}, "bad field tau"),
        (lambda s: s | {"q": "not an array"}, "bad field q"),
        # Booleans and integers would be read as 0/1 states: refused for their dtype.
        (lambda s: s | {"v": np.zeros(len(s["v"]), dtype=bool)}, "bad field v"),
        (lambda s: s | {"sole_wrenches": np.ones((2, 6), dtype=np.int64)}, "bad field sole_wrenches"),
        # Finite but no real robot's: past float32 (it would blind the classifier), a joint far
        # past its stop, a sole pulling the ground, the soles carrying 100 robots.
        (lambda s: s | {"v": np.full_like(s["v"], 1e39)}, "implausible v"),
        (lambda s: s | {"q": np.concatenate([s["q"][:7], s["q"][7:] + 3.0])}, "implausible q"),
        (lambda s: s | {"sole_wrenches": np.tile([0.0, 0, -1e4, 0, 0, 0], (2, 1))}, "implausible sole_wrenches"),
        (lambda s: s | {"sole_wrenches": np.tile([0.0, 0, 5e5, 0, 0, 0], (2, 1))}, "implausible sole_wrenches"),
        (lambda s: s | {"tau": np.full_like(s["tau"], 1e4)}, "implausible tau"),
    ],
)
def test_bad_input_degrades_and_counts(trained: Path, small_dataset: Path, change, reason: str) -> None:  # type: ignore[no-untyped-def]
    monitor = FallMonitor(load_predictor(trained), TALOS)
    good = _good_state(trained, small_dataset)
    assert monitor.update(good, 0.0) is MonitorStatus.WARMING_UP
    assert monitor.update(change(good), 0.025) is MonitorStatus.DEGRADED
    assert monitor.degraded[reason] == 1
    assert reason in (monitor.last_reason or "")
    # Good input again: it recovers.
    assert monitor.update(good, 0.05) is MonitorStatus.WARMING_UP


def test_a_robot_state_with_odd_types_never_raises(trained: Path, small_dataset: Path) -> None:
    from models.state import RobotState

    monitor = FallMonitor(load_predictor(trained), TALOS)
    good = _good_state(trained, small_dataset)
    lists = RobotState(0.0, list(good["q"]), list(good["v"]), good["sole_wrenches"], list(good["tau"]))  # type: ignore[arg-type]
    assert monitor.update(lists) is MonitorStatus.WARMING_UP  # converted, like the dict path
    strings = RobotState(0.025, good["q"], good["v"], good["sole_wrenches"], np.array(["x"] * 32, dtype=object))
    assert monitor.update(strings) is MonitorStatus.DEGRADED
    assert monitor.degraded["bad field tau"] == 1


def test_timestamps_that_go_back_or_stall(trained: Path, small_dataset: Path) -> None:
    monitor = FallMonitor(load_predictor(trained), TALOS)
    good = _good_state(trained, small_dataset)
    for k in range(12):
        monitor.update(good, 0.025 * k)
    assert monitor.status is MonitorStatus.OK and monitor.samples == 12
    assert monitor.update(good, 0.1) is MonitorStatus.DEGRADED
    assert monitor.degraded["non-monotonic timestamp"] == 1
    assert monitor.update(good, 0.3) is MonitorStatus.OK  # one stamp out of order costs one input
    monitor.update(good, 5.0)  # a 4.7 s gap: the window starts again
    assert monitor.degraded["stale input"] == 1
    assert monitor.samples == 1 and monitor.status is MonitorStatus.WARMING_UP
    assert monitor.update(good, float("nan")) is MonitorStatus.DEGRADED


def test_a_repeated_stamp_is_skipped_and_a_clock_set_back_is_taken_after_three_inputs(
    trained: Path, small_dataset: Path
) -> None:
    """A reading published twice is no bad input (under the ``alarm`` policy it would be an
    alarm); a clock set back (or one stamp glitched into the future, which then leaves every
    real stamp behind it) must not blind the monitor until the real clock catches up: after
    ``clock_resync_inputs`` stamps in a row behind the last accepted one, each later than the one
    before, the monitor takes their clock and starts its window again."""
    good = _good_state(trained, small_dataset)
    strict = FallMonitor(load_predictor(trained), TALOS, MonitorConfig(degraded_policy="alarm"))
    for t in (0.0, 0.0, 0.001, 0.001, 0.025):
        strict.update(good, t)
    assert strict.alarm is None and strict.repeated == 2 and not strict.degraded and strict.samples == 2

    monitor = FallMonitor(load_predictor(trained), TALOS)
    for k in range(12):
        monitor.update(good, 0.025 * k)
    monitor.update(good, 1000.3)  # a glitch into the future: a stale gap, the window restarts
    statuses = [monitor.update(good, 0.3 + 0.025 * k) for k in range(1, 4)]
    assert statuses[:2] == [MonitorStatus.DEGRADED] * 2 and monitor.degraded["non-monotonic timestamp"] == 2
    assert monitor.degraded["clock set back"] == 1 and monitor.samples == 0  # the third is the clock
    assert "999.925 s behind" in (monitor.last_reason or "")
    for k in range(4, 14):
        monitor.update(good, 0.3 + 0.025 * k)
    assert monitor.status is MonitorStatus.OK and monitor.samples == 10
    # Stamps behind that go back among themselves are no clock: never taken.
    for t in (0.1, 0.05, 0.1, 0.05, 0.1, 0.05):
        assert monitor.update(good, t) is MonitorStatus.DEGRADED
    # Late readings (less than max_gap_s behind) are no clock either: degraded, the window kept.
    for k in range(5):
        assert monitor.update(good, 0.6 + 0.001 * k) is MonitorStatus.DEGRADED
    assert monitor.degraded["clock set back"] == 1 and monitor.samples == 10
    assert monitor.update(good, 0.65) is MonitorStatus.OK
    # A clock set back whose every reading comes twice is still taken after three readings.
    repeated = monitor.repeated
    for t in (0.2, 0.2, 0.201, 0.201, 0.202):
        monitor.update(good, t)
    assert monitor.degraded["clock set back"] == 2 and monitor.repeated == repeated + 2
    eager = FallMonitor(load_predictor(trained), TALOS, MonitorConfig(clock_resync_inputs=1))
    eager.update(good, 1.0)
    assert eager.update(good, 0.5) is MonitorStatus.DEGRADED and eager.degraded == {"clock set back": 1}
    assert eager.update(good, 0.525) is MonitorStatus.WARMING_UP and eager.samples == 1


def test_a_stream_at_about_the_models_rate_counts_the_grid_points_it_misses(trained: Path, small_dataset: Path) -> None:
    """40 Hz inputs whose stamps jitter by 0.5 ms miss grid points (one a little early waits
    for the next, a period late): the window has a hole, which ``missed_samples`` counts; at
    1 kHz none is missed."""
    good = _good_state(trained, small_dataset)
    rng = np.random.default_rng(0)
    jittered = FallMonitor(load_predictor(trained), TALOS)
    for k in range(160):
        jittered.update(good, 0.025 * k + rng.normal(0.0, 0.0005))
    assert jittered.missed_samples > 0
    assert jittered.samples + jittered.missed_samples == pytest.approx(160, abs=1)
    steady = FallMonitor(load_predictor(trained), TALOS)
    for k in range(4000):
        steady.update(good, 0.001 * k)
    assert steady.missed_samples == 0 and steady.samples == 160
    # A gap under max_gap_s (0.1 s) that skips two grid points counts two, not one per late input.
    gapped = FallMonitor(load_predictor(trained), TALOS)
    gapped.update(good, 0.0)
    gapped.update(good, 0.095)
    assert gapped.missed_samples == 2 and gapped.samples == 2


def test_a_tick_with_no_state_at_a_sample_due_is_degraded(trained: Path, small_dataset: Path) -> None:
    """``advance`` at a time a sample is due (the caller had no state for it) is DEGRADED, counted
    as a missing field; between samples it only keeps the clock."""
    good = _good_state(trained, small_dataset)
    monitor = FallMonitor(load_predictor(trained), TALOS)
    for k in range(12):
        monitor.update(good, 0.025 * k)
    assert monitor.status is MonitorStatus.OK
    assert monitor.advance(0.285) is MonitorStatus.OK  # between samples
    assert monitor.advance(0.3) is MonitorStatus.DEGRADED
    assert monitor.degraded["missing field"] == 1 and "state due at this time" in str(monitor.last_reason)


def test_a_model_for_another_robot_or_a_wrong_argument_is_refused_when_built(trained: Path) -> None:
    """Outside the loop the constructor refuses, naming the field, what would leave a monitor
    DEGRADED on every input (and never alarming under ``hold``): the other robot's model, in
    memory or as a directory (as ProcessMonitor does), or arguments of the wrong type."""
    from safety_monitor.runtime.predictor_files import PredictorFileError

    for model in (load_predictor(trained), trained):
        with pytest.raises(PredictorFileError, match="trained for 'talos', not 'g1'") as refused:
            FallMonitor(model, G1)
        assert refused.value.field == "robot"
    for args, field in (
        ((trained, "talos"), "spec"),
        ((trained, TALOS, {"threshold": 0.5}), "config"),
        ((123, TALOS), "model"),
    ):
        with pytest.raises(InvalidConfigError) as wrong:
            FallMonitor(*args)  # type: ignore[arg-type]
        assert wrong.value.field == field
    for kwargs, field in (
        ({"threshold": "0.5"}, "threshold"),
        ({"alarm_fpr": "0.1"}, "alarm_fpr"),
        ({"max_gap_s": None}, "max_gap_s"),
        ({"plausibility": {"typo": 2.0}}, "plausibility"),
        ({"clock_resync_inputs": 0}, "clock_resync_inputs"),
        ({"clock_resync_inputs": True}, "clock_resync_inputs"),
    ):
        with pytest.raises(InvalidConfigError) as bad:
            MonitorConfig(**kwargs)  # type: ignore[arg-type]
        assert bad.value.field == field


def test_alarm_policy_on_bad_input(trained: Path, small_dataset: Path) -> None:
    monitor = FallMonitor(load_predictor(trained), TALOS, MonitorConfig(degraded_policy="alarm"))
    good = _good_state(trained, small_dataset)
    monitor.update(good, 0.0)
    assert monitor.update(good | {"q": np.full_like(good["q"], np.nan)}, 0.025) is MonitorStatus.ALARM
    assert monitor.alarm is not None and monitor.alarm.reason.startswith("degraded")
    monitor.update(good, 0.05)
    assert monitor.status is MonitorStatus.ALARM  # latched until reset
    monitor.reset()
    assert monitor.status is MonitorStatus.WARMING_UP and monitor.alarm is None


def test_samples_stay_on_the_40_hz_grid_after_a_late_input(trained: Path, small_dataset: Path) -> None:
    monitor = FallMonitor(load_predictor(trained), TALOS)
    good = _good_state(trained, small_dataset)
    sampled = []
    # Ticks of 0.7 ms (off the 25 ms grid), then a 60 ms gap that skips two grid points.
    first = [k * 0.0007 for k in range(300)]
    second = [0.27 + k * 0.0007 for k in range(200)]
    for t in first + second:
        before = monitor.samples
        monitor.update(good, t)
        if monitor.samples > before:
            sampled.append(t)

    def on_grid(ticks: list[float], start_s: float, end_s: float) -> list[float]:
        """The first tick at or after each 25 ms grid point from start_s."""
        points = np.arange(start_s, end_s - 1e-12, 0.025)
        return [min(t for t in ticks if t >= p - 1e-9) for p in points if p <= ticks[-1] + 1e-9]

    # Jitter keeps the grid (0.0252, 0.0504, 0.0756, 0.1001 s ...: no drift by the late ticks), and
    # after the gap the late sample restarts it (no burst of close samples to catch up).
    assert sampled[:5] == pytest.approx([0.0, 0.0252, 0.0504, 0.0756, 0.1001], abs=1e-12)
    assert sampled == pytest.approx(on_grid(first, 0.0, 0.21) + on_grid(second, 0.27, 0.41), abs=1e-12)
    assert monitor.degraded["stale input"] == 0  # 60 ms is under max_gap_s


def test_the_runtime_wing_runs_alone() -> None:
    """What a control stack embeds imports no torch and no offline wing: load the shipped
    predictor, monitor 20 samples in a clean interpreter, then list what was loaded."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from safety_monitor.pretrained import pretrained_dir\n"
        "from robots import load_spec\n"
        "from safety_monitor.runtime.monitor import FallMonitor\n"
        "import safety_monitor.runtime.monitor_process\n"
        "from robots.pinocchio_model import standing_configuration\n"
        "spec = load_spec('talos')\n"
        "m = FallMonitor(pretrained_dir('talos'), spec)\n"
        "q = standing_configuration(spec, m.features.model)\n"
        "w = np.zeros((2, 6)); w[:, 2] = 443.0\n"
        "for k in range(20):\n"
        "    m.update({'q': q, 'v': np.zeros(m.nv), 'sole_wrenches': w, 'tau': np.zeros(m.nv - 6)}, k * 0.025)\n"
        "assert m.status.value == 'ok', m.status\n"
        "print(' '.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = out.stdout.split()
    assert "safety_monitor.runtime.monitor" in loaded  # the listing is real
    forbidden = ("torch", "safety_monitor.data", "safety_monitor.learning", "safety_monitor.scenarios")
    offending = [m for m in loaded if any(m == f or m.startswith(f + ".") for f in forbidden)]
    assert offending == []


def test_a_lower_threshold_alarms_no_later(trained: Path, small_dataset: Path) -> None:
    model = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    strict = FallMonitor(model, TALOS)
    eager = FallMonitor(model, TALOS, MonitorConfig(threshold=0.05))
    assert eager.threshold == 0.05 and strict.threshold == model.threshold
    earlier = 0
    for e in episodes_from(dataset, FEATURE_SETS[model.feature_set].classifier):
        episode = dataset.episode(e.index)
        a, b = _replay(strict, episode), _replay(eager, episode)
        assert a is None or (b is not None and b <= a)
        earlier += b is not None and (a is None or b < a)
    assert earlier > 0
    with pytest.raises(InvalidConfigError) as err:
        MonitorConfig(threshold=1.5)
    assert err.value.field == "threshold"


def test_an_internal_error_latches_degraded_until_reset(trained: Path, small_dataset: Path) -> None:
    monitor = FallMonitor(load_predictor(trained), TALOS)
    good = _good_state(trained, small_dataset)
    for k in range(10):
        monitor.update(good, 0.025 * k)
    assert monitor.status is MonitorStatus.OK

    def broken(window: np.ndarray) -> np.ndarray:
        raise FloatingPointError("a broken network")

    working, monitor._classifier.one = monitor._classifier.one, broken  # type: ignore[method-assign]
    assert monitor.update(good, 0.25) is MonitorStatus.DEGRADED
    monitor._classifier.one = working  # type: ignore[method-assign]
    for k in range(11, 20):  # good input and a working network again: still not OK
        assert monitor.update(good, 0.025 * k) is MonitorStatus.DEGRADED
    assert "internal error: FloatingPointError" in (monitor.last_reason or "")
    monitor.reset()
    for k in range(10):
        monitor.update(good, 1.0 + 0.025 * k)
    assert monitor.status is MonitorStatus.OK


def test_a_state_of_no_state_type_or_a_failing_state_source_is_degraded_by_what_it_is(trained: Path) -> None:
    """None, a list or a tuple is reported as what it is (before: "missing field: time_s"); a
    loop tick whose state cannot be built (the state source raised) turns the status DEGRADED
    with the reason instead of leaving an OK that no state backs, and never raises."""
    monitor = FallMonitor(load_predictor(trained), TALOS)
    for state in (None, [0.0, 1.0], (0.0,)):
        assert monitor.update(state, 0.0) is MonitorStatus.DEGRADED  # type: ignore[arg-type]
        assert (monitor.last_reason or "").startswith(f"malformed field: state is a {type(state).__name__}")

    def broken() -> RobotState:
        raise RuntimeError("sensor thread died")

    nv = monitor.nv
    tick = Tick(0.0, np.zeros(monitor.nq), np.zeros(nv), np.zeros(nv - 6), broken)
    monitor.on_tick(tick)
    assert monitor.status is MonitorStatus.DEGRADED and not tick.alarms
    assert monitor.last_reason == "state unavailable: RuntimeError: sensor thread died"


def test_a_probability_equal_to_the_threshold_alarms_as_offline(trained: Path, small_dataset: Path) -> None:
    """Offline, a window alarms at a score >= the threshold (metrics.first_alarms); the monitor
    must too, or the two disagree at the very threshold calibration puts one step over a score."""
    model = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    quiet = FallMonitor(model, TALOS, MonitorConfig(threshold=float(np.nextafter(1.0, 0.0))))
    samples: list[tuple[float, float]] = []
    for e in episodes_from(dataset, FEATURE_SETS[model.feature_set].classifier):
        episode = dataset.episode(e.index)
        quiet.reset()
        for k in range(len(episode["time_s"])):
            inferences = quiet.inferences
            quiet.update(
                {name: episode[name][k] for name in ("q", "v", "sole_wrenches", "tau")}
                | {"time_s": float(episode["time_s"][k])}
            )
            if quiet.inferences > inferences and 0.0 < quiet.last_probability < 1.0:
                samples.append((float(episode["time_s"][k]), quiet.last_probability))
        if samples:
            time_s, probability = max(samples, key=lambda s: s[1])
            monitor = FallMonitor(model, TALOS, MonitorConfig(threshold=probability))
            alarm = _replay(monitor, episode)
            assert alarm is not None and alarm <= time_s
            return
    pytest.skip("no probability strictly inside (0, 1) in the small set")


class _Stub:
    def __init__(self, output: list[float]) -> None:
        self.output = np.array(output, dtype=np.float32)

    def one(self, x: np.ndarray) -> np.ndarray:
        return self.output


def test_a_negative_regressor_output_is_a_lead_of_zero(trained: Path, small_dataset: Path) -> None:
    """A fallback told the fall is 0.3 s past would get a negative lead: clamped to [0, 1] s."""
    model = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    monitor = FallMonitor(model, TALOS, MonitorConfig(threshold=1e-9))  # the first window alarms
    monitor._regressor = _Stub([-0.3])  # type: ignore[assignment]
    monitor._lead_classifier = _Stub([1e3, -1e3, -1e3])  # type: ignore[assignment]  # interval [0, 1]
    assert _replay(monitor, dataset.episode(0)) is not None and monitor.alarm is not None
    assert monitor.alarm.predicted_lead_time_s == 0.0 and monitor.alarm.interval == "[0,1]"
    # And over the interval's top: 1 s, not the 1.7 s the regressor said.
    over = FallMonitor(model, TALOS, MonitorConfig(threshold=1e-9))
    over._regressor = _Stub([1.7])  # type: ignore[assignment]
    over._lead_classifier = _Stub([1e3, -1e3, -1e3])  # type: ignore[assignment]
    assert _replay(over, dataset.episode(0)) is not None and over.alarm is not None
    assert over.alarm.predicted_lead_time_s == 1.0 and over.alarm.interval == "[0,1]"


def test_the_capture_point_rule_alarms_at_a_margin_equal_to_its_threshold(
    trained_omni_cp: Path, small_dataset: Path
) -> None:
    """The rule's threshold set to the highest two-sample minimum of the recorded scores: offline
    (first_alarms, >=) it alarms on exactly that pair, and the monitor must too (with > it never
    alarms there, and online and offline disagree at the tuned threshold)."""
    model, dataset, episodes, _, _ = _alarming_model(trained_omni_cp, small_dataset)
    model.threshold = float(np.nextafter(1.0, 0.0))  # the classifier out of the way
    scores = [-e.extras["capture_point_margin_m"] for e in episodes]
    pair_minima = [np.minimum(s[:-1], s[1:]) for s in scores]
    k = int(np.argmax([m.max() for m in pair_minima]))
    threshold = float(pair_minima[k].max())
    model.baseline_thresholds["capture_point"] = threshold
    (offline,) = first_alarms(scores[k], episodes[k].time_s, np.zeros(len(scores[k]), int), 1, threshold, debounce=2)
    assert offline is not None
    online = _replay(
        FallMonitor(model, TALOS, MonitorConfig(capture_point_rule=True)), dataset.episode(episodes[k].index)
    )
    assert online == offline


@pytest.mark.parametrize("spread", [False, True])
def test_a_window_that_cannot_be_classified_is_not_reported_ok(
    trained: Path, small_dataset: Path, spread: bool
) -> None:
    """A classifier whose output is not finite (weights past float32's range) classed no window,
    yet the ticks after each failed sample reported OK: between samples the status settled back
    to OK, with no verdict since (seen: 1000 ticks 'ok', inferences 0)."""
    monitor = FallMonitor(load_predictor(trained), TALOS, MonitorConfig(spread_sample=spread))
    good = _good_state(trained, small_dataset)
    stamps = iter(0.001 * k for k in range(10_000))
    statuses: list[MonitorStatus] = []

    def tick(state: dict[str, np.ndarray]) -> None:
        t = next(stamps)
        statuses.append(monitor.update(state, t) if monitor.sample_due(t) else monitor.advance(t))

    for _ in range(400):  # the window full and classified
        tick(good)
    assert monitor.status is MonitorStatus.OK and monitor.inferences > 0
    monitor._classifier = _Stub([np.inf])  # type: ignore[assignment]
    done = monitor.inferences
    statuses.clear()
    for _ in range(400):
        tick(good)
    assert monitor.inferences == done  # nothing classified
    assert set(statuses) == {MonitorStatus.DEGRADED}, sorted({s.value for s in statuses})
    assert monitor.degraded["bad features"] > 0
    monitor._classifier = FallMonitor(load_predictor(trained), TALOS)._classifier  # a working network again
    for _ in range(100):
        tick(good)
    assert monitor.status is MonitorStatus.OK and monitor.inferences > done


def test_lead_time_outputs_not_finite_give_the_soonest_lead_and_are_counted(trained: Path, small_dataset: Path) -> None:
    """A lead-time network's NaN or overflow made the alarm's interval and lead: the fall is still
    called, its lead is the soonest (0 s, [0,1]) and the failure counted."""
    model = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    cases = [
        ([np.nan], [1e3, -1e3, -1e3]),  # the regressor's NaN on [0, 1]
        ([np.inf], [1e3, -1e3, -1e3]),  # an overflow, which clamping would have read as 1 s
        ([0.5], [np.nan, 1e3, -1e3]),  # the lead-time classifier's NaN
    ]
    for regressor, lead_classifier in cases:
        monitor = FallMonitor(model, TALOS, MonitorConfig(threshold=1e-9))  # the first window alarms
        monitor._regressor = _Stub(regressor)  # type: ignore[assignment]
        monitor._lead_classifier = _Stub(lead_classifier)  # type: ignore[assignment]
        assert _replay(monitor, dataset.episode(0)) is not None and monitor.alarm is not None
        assert monitor.alarm.predicted_lead_time_s == 0.0 and monitor.alarm.interval == "[0,1]"
        assert monitor.degraded["lead-time outputs not finite"] == 1
    # A regressor not used (the interval past 1 s) does not count.
    monitor = FallMonitor(model, TALOS, MonitorConfig(threshold=1e-9))
    monitor._regressor = _Stub([np.nan])  # type: ignore[assignment]
    monitor._lead_classifier = _Stub([-1e3, 1e3, -1e3])  # type: ignore[assignment]
    assert _replay(monitor, dataset.episode(0)) is not None and monitor.alarm is not None
    assert monitor.alarm.predicted_lead_time_s == 1.0 and monitor.alarm.interval == "(1,2]"
    assert monitor.degraded["lead-time outputs not finite"] == 0


def test_an_integer_timestamp_past_a_floats_range_is_degraded_never_raised(trained: Path, small_dataset: Path) -> None:
    """``float(10**400)`` raised OverflowError out of update()."""
    monitor = FallMonitor(load_predictor(trained), TALOS)
    good = _good_state(trained, small_dataset)
    assert monitor.update(good, 0.0) is MonitorStatus.WARMING_UP
    assert monitor.update(good, 10**400) is MonitorStatus.DEGRADED  # type: ignore[arg-type]
    assert monitor.degraded["bad field time_s"] == 1
