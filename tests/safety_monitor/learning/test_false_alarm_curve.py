"""The false-alarm curve: thresholds by rate, how a trained model carries it, and how step asks it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.fallbacks import asked_threshold, fallback_alarm_threshold
from models.features import FEATURE_SETS
from robots import G1, TALOS
from robots.errors import InvalidConfigError
from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.metrics import SCORE_MARGIN, thresholds_by_false_alarm_rate
from safety_monitor.learning.train import false_alarm_curve, train
from safety_monitor.learning.windows import Episode, make_windows
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.numpy_cnn import fault_probability
from safety_monitor.runtime.predictor import FALSE_ALARM_LEVELS, FalseAlarmCurve
from safety_monitor.runtime.predictor_files import load_predictor, save_predictor
from tests.safety_monitor.conftest import SMALL


def _episode(index: int, fell: bool) -> Episode:
    empty = np.zeros(0)
    return Episode(index, "abrupt", "sim", empty, np.zeros((0, 1)), empty, 0.0, 0.0, fell, None, {})


@settings(max_examples=200, deadline=None)
@given(
    peaks=st.lists(
        st.tuples(st.floats(0.0, 1.0, allow_nan=False), st.booleans(), st.integers(1, 4)), min_size=1, max_size=40
    ),
    rate=st.sampled_from(FALSE_ALARM_LEVELS),
)
def test_each_rate_gets_the_lowest_threshold_that_alarms_on_at_most_that_share(
    peaks: list[tuple[float, bool, int]], rate: float
) -> None:
    """Invariants on any scores: at the threshold at most floor(rate n) safe trajectories alarm
    (a score at or over it anywhere), and one float step lower, one more would; falls never count."""
    episodes = [_episode(k, fell) for k, (_, fell, _) in enumerate(peaks)]
    if all(e.fell for e in episodes):
        with pytest.raises(ValueError, match="no safe episode"):
            thresholds_by_false_alarm_rate(np.zeros(1), np.zeros(1, int), episodes, [rate])
        return
    # Each episode's windows: its peak and some lower scores.
    scores = np.concatenate([np.r_[p, np.linspace(0.0, p, windows)] for p, _, windows in peaks])
    owner = np.concatenate([np.full(windows + 1, k) for k, (_, _, windows) in enumerate(peaks)])
    (threshold,), n = thresholds_by_false_alarm_rate(scores, owner, episodes, [rate])
    safe_peaks = np.array([p for p, fell, _ in peaks if not fell])
    assert n == len(safe_peaks)
    allowed = math.floor(rate * n + 1e-9)
    assert int((safe_peaks >= threshold).sum()) <= allowed
    assert int((safe_peaks >= threshold - 2 * SCORE_MARGIN).sum()) > allowed


def test_a_trained_model_carries_its_curve_and_it_holds_on_validation(small_dataset: Path, tmp_path: Path) -> None:
    """train's curve: the classifier's thresholds at every level on the validation split's safe
    trajectories, whole length; saved and loaded as written; never over the model's threshold."""
    config = dataclasses.replace(SMALL, test_count=4, val_fraction=0.4)
    model, split = train(load_dataset(small_dataset), config, log=None)
    curve = model.false_alarm_curve
    assert curve is not None and curve.fpr == FALSE_ALARM_LEVELS and curve.source == "validation"
    val = split["val"]
    safe = [k for k, e in enumerate(val) if not e.fell]
    assert curve.safe_trajectories == len(safe) > 0
    w = make_windows(val, from_fault=False, subtract_initial=model.subtract_initial, frame=model.classifier_dcm_frame)
    p = fault_probability(model.classifier, model.classifier_scaler.transform(w.x))
    peaks = np.array([p[w.episode == k].max() for k in safe])
    for rate, threshold in zip(curve.fpr, curve.threshold, strict=True):
        assert 0 < threshold <= model.threshold
        allowed = math.floor(rate * len(safe) + 1e-9)
        assert (peaks >= threshold).sum() <= allowed
        if threshold < model.threshold:  # the lowest such threshold, but for the margin: lower alarms more
            assert (peaks >= threshold - 2 * SCORE_MARGIN).sum() > allowed
    frame, subtract = model.classifier_dcm_frame, model.subtract_initial
    assert false_alarm_curve(model.classifier, model.classifier_scaler, val, frame, subtract, model.threshold) == curve
    # A model threshold under the whole-trajectory one caps the curve, and says so.
    said: list[str] = []
    low = min(curve.threshold) / 2
    capped = false_alarm_curve(model.classifier, model.classifier_scaler, val, frame, subtract, low, log=said.append)
    assert all(t == low for t in capped.threshold) and said and "more safe trajectories may alarm" in said[0]
    loaded = load_predictor(save_predictor(model, tmp_path / "model"))
    assert loaded.false_alarm_curve == curve


def test_a_rate_picks_the_curves_threshold_and_a_model_without_one_the_fixed_threshold() -> None:
    model = load_predictor(pretrained_dir("g1"))
    curve = FalseAlarmCurve(fpr=(0.05, 0.1, 0.2), threshold=(0.9, 0.7, 0.4), safe_trajectories=100)
    model = dataclasses.replace(model, threshold=0.95, false_alarm_curve=curve)
    assert model.threshold_at_fpr(0.1) == 0.7
    assert model.threshold_at_fpr(0.15) == 0.7  # between levels: the stricter one, at most the rate asked
    assert model.threshold_at_fpr(0.2) == 0.4
    with pytest.raises(InvalidConfigError, match="past the model's curve"):
        model.threshold_at_fpr(0.5)  # past the curve's last rate: refused (it read as the last)
    assert model.threshold_at_fpr(0.01) == 0.95  # under the curve: the model's own
    for wrong in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(InvalidConfigError) as refused:
            model.threshold_at_fpr(wrong)
        assert refused.value.field == "fpr"
    assert asked_threshold(0.1, 0.3, model) == 0.7
    assert asked_threshold(None, 0.3, model) == 0.3  # no rate asked: the fixed one
    assert asked_threshold(0.1, None, None) is None  # no model, no fixed one: the model's own
    old = dataclasses.replace(model, false_alarm_curve=None)
    assert old.threshold_at_fpr(0.1) is None and asked_threshold(0.1, 0.3, old) == 0.3


def test_step_asks_each_shipped_model_for_its_robots_rate() -> None:
    """Both shipped models carry a curve (since 2026-12-24 both from training): step's threshold
    on each is the curve's at its robot's rate, not the fixed one of a model without a curve."""
    from controller.step_fallback import STEP_CONFIGS

    g1 = load_predictor(pretrained_dir("g1"))
    assert g1.false_alarm_curve is not None
    rate = STEP_CONFIGS["g1"].alarm_fpr
    assert rate is not None
    assert fallback_alarm_threshold("step", G1, g1) == g1.threshold_at_fpr(rate) < g1.threshold
    talos = load_predictor(pretrained_dir("talos"))
    assert talos.false_alarm_curve is not None
    talos_rate = STEP_CONFIGS["talos"].alarm_fpr
    assert talos_rate is not None
    assert fallback_alarm_threshold("step", TALOS, talos) == talos.threshold_at_fpr(talos_rate) < talos.threshold
    old = dataclasses.replace(talos, false_alarm_curve=None)
    assert fallback_alarm_threshold("step", TALOS, old) == STEP_CONFIGS["talos"].alarm_threshold
    assert fallback_alarm_threshold("recover", G1, g1) is None


@pytest.mark.parametrize(("field", "value"), [("alarm_fpr", 0.0), ("alarm_fpr", 1.0), ("alarm_threshold", 1.5)])
def test_a_step_config_refuses_a_rate_or_threshold_outside_0_1(field: str, value: float) -> None:
    from controller.step_fallback import StepConfig

    with pytest.raises(InvalidConfigError) as refused:
        StepConfig(**{field: value})
    assert refused.value.field == field


def test_a_model_made_before_curves_gets_the_one_train_would_have_stored(
    trained: Path, small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`safety-monitor curve`: a format-4 model (no curve) given its training set gets exactly the
    curve train stores, weights and thresholds untouched; another set, or a training record the
    rebuilt split does not reproduce, is refused by name and nothing is written."""
    import json

    from safety_monitor.cli import main
    from safety_monitor.learning.calibrate import add_false_alarm_curve

    model = load_predictor(trained)
    if model.false_alarm_curve is None:
        pytest.skip("the small model's validation split holds no safe trajectory")
    old = tmp_path / "old"
    save_predictor(dataclasses.replace(model, false_alarm_curve=None), old)
    meta = json.loads((old / "model.json").read_text())
    meta.pop("meta_sha256")  # a format-4 file has none
    (old / "model.json").write_text(json.dumps({**meta, "format": "safety-monitor-model/4"}))
    assert load_predictor(old).false_alarm_curve is None
    assert main(["curve", "--model", str(old), "--data", str(small_dataset), "--out", str(tmp_path / "new")]) == 0
    assert "Threshold by false-alarm rate" in capsys.readouterr().out
    new = load_predictor(tmp_path / "new")
    assert new.false_alarm_curve == model.false_alarm_curve and new.threshold == model.threshold
    for net in ("classifier", "lead_time_classifier", "regressor"):
        for name, value in getattr(model, net).items():
            np.testing.assert_array_equal(getattr(new, net)[name], value)
    assert new.training["false_alarm_curve_added"] is True
    # A model made before the score margin recorded one float step over the safe peak; its
    # rebuild, SCORE_MARGIN over it, agrees within the margin (it was refused for every model).
    wanted = model.training["validation_threshold"]
    if wanted > 0.5:  # not the floor
        legacy = float(np.nextafter(wanted - SCORE_MARGIN, np.inf))
        before = dataclasses.replace(
            model, false_alarm_curve=None, training={**model.training, "validation_threshold": legacy}
        )
        assert add_false_alarm_curve(before, load_dataset(small_dataset)).false_alarm_curve is not None
    # Into a folder holding another model: that model's report goes with it (old has none).
    other = tmp_path / "other"
    save_predictor(model, other)
    (other / "report.md").write_text("# the model that was here\n")
    assert main(["curve", "--model", str(old), "--data", str(small_dataset), "--out", str(other)]) == 0
    assert not (other / "report.md").exists()
    # A record the rebuilt split does not reproduce: refused, nothing written.
    for field, value in (("validation_threshold", model.training["validation_threshold"] + 1e-9),):
        broken = dataclasses.replace(model, false_alarm_curve=None, training={**model.training, field: value})
        with pytest.raises(InvalidConfigError) as refused:
            add_false_alarm_curve(broken, load_dataset(small_dataset))
        assert refused.value.field == "training"
    moved = dataclasses.replace(model, false_alarm_curve=None, dataset_fingerprint="0" * 64)
    with pytest.raises(InvalidConfigError) as refused:
        add_false_alarm_curve(moved, load_dataset(small_dataset))
    assert refused.value.field == "data"
    shifted = {**model.training, "test_episode_indices": [i + 1 for i in model.training["test_episode_indices"]]}  # type: ignore[union-attr]
    with pytest.raises(InvalidConfigError, match="test split"):
        add_false_alarm_curve(dataclasses.replace(model, training=shifted), load_dataset(small_dataset))
    capsys.readouterr()
    assert main(["curve", "--model", str(old), "--data", str(trained), "--out", str(tmp_path / "none")]) == 2
    assert "not a dataset" in capsys.readouterr().err  # a model directory given as --data
    assert not (tmp_path / "none").exists()


def test_a_monitor_asked_for_a_rate_alarms_at_the_curves_threshold(tmp_path: Path) -> None:
    """`MonitorConfig(alarm_fpr=r)`: the monitor's threshold is the model's at rate r, in the
    thread and for a worker; a model without a curve is refused when the monitor is built, naming
    the field, and a rate with a threshold is refused as ambiguous."""
    from safety_monitor.runtime.monitor import FallMonitor, MonitorConfig
    from safety_monitor.runtime.monitor_process import ProcessMonitor

    model = load_predictor(pretrained_dir("g1"))
    monitor = FallMonitor(model, G1, MonitorConfig(alarm_fpr=0.12))
    assert monitor.threshold == model.threshold_at_fpr(0.12) < model.threshold
    assert FallMonitor(model, G1).threshold == model.threshold
    with ProcessMonitor(pretrained_dir("g1"), G1, MonitorConfig(alarm_fpr=0.12)) as worker:
        assert worker.threshold == monitor.threshold  # what the worker's monitor alarms at, reported
    old = tmp_path / "old"
    save_predictor(dataclasses.replace(model, false_alarm_curve=None), old)
    for build in (
        lambda: FallMonitor(load_predictor(old), G1, MonitorConfig(alarm_fpr=0.12)),
        lambda: ProcessMonitor(old, G1, MonitorConfig(alarm_fpr=0.12)),  # refused before a worker starts
    ):
        with pytest.raises(InvalidConfigError, match="no false-alarm curve") as refused:
            build()
        assert refused.value.field == "alarm_fpr"
    for wrong in ({"alarm_fpr": 0.0}, {"alarm_fpr": 1.0}, {"alarm_fpr": 0.1, "threshold": 0.5}):
        with pytest.raises(InvalidConfigError) as refused:
            MonitorConfig(**wrong)  # type: ignore[arg-type]
        assert refused.value.field == "alarm_fpr"


def test_a_rate_of_the_callers_wins_over_steps_own() -> None:
    """run_scenario with `step` (the monitor alone as its trigger) and a monitor config asking for
    a rate: the caller's rate, not step's, sets the threshold, and the two never clash into an
    ambiguous config; step's own rate alarms no later."""
    from safety_monitor.runtime.monitor import MonitorConfig
    from safety_monitor.scenarios.scenario import push_scenario, run_scenario

    model = load_predictor(pretrained_dir("g1"))
    scenario = push_scenario("g1", "abrupt", 1.5, seed=3, duration_s=2.5)
    strict = model.threshold_at_fpr(0.02)
    eager = fallback_alarm_threshold("step", G1, model)
    assert strict is not None and eager is not None and eager < strict
    config = MonitorConfig(alarm_fpr=0.02)
    mine = run_scenario(scenario, model=model, fallback="step", reflex=False, monitor_config=config)
    own = run_scenario(scenario, model=model, fallback="step", reflex=False)
    assert (mine.alarm_threshold, own.alarm_threshold) == (strict, eager)
    assert mine.alarm_probability is not None and mine.alarm_probability >= strict
    assert own.alarm_probability is not None and eager <= own.alarm_probability
    assert mine.alarm_time_s is not None and own.alarm_time_s is not None and own.alarm_time_s <= mine.alarm_time_s


def test_the_cli_takes_a_rate_where_it_takes_a_threshold(
    trained: Path, small_dataset: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """`evaluate --alarm-fpr r` is `evaluate --threshold` at the curve's threshold for r; with both,
    or with a model without a curve, it is refused (exit 2)."""
    import json

    from safety_monitor.cli import main

    model = load_predictor(trained)
    if model.false_alarm_curve is None:
        pytest.skip("the small model's validation split holds no safe trajectory")
    threshold = model.threshold_at_fpr(0.3)
    assert threshold is not None

    def report(*extra: str) -> dict[str, object]:
        assert main(["evaluate", "--model", str(trained), "--data", str(small_dataset), "--json", *extra]) == 0
        return dict(json.loads(capsys.readouterr().out)["abrupt+incipient (test)"])

    assert report("--alarm-fpr", "0.3") == report("--threshold", repr(threshold))
    both = ["evaluate", "--model", str(trained), "--data", str(small_dataset), "--alarm-fpr", "0.3"]
    assert main([*both, "--threshold", "0.5"]) == 2
    assert "not both" in capsys.readouterr().err
    curveless = tmp_path / "curveless"
    save_predictor(dataclasses.replace(model, false_alarm_curve=None), curveless)
    assert main(["evaluate", "--model", str(curveless), "--data", str(small_dataset), "--alarm-fpr", "0.3"]) == 2
    err = capsys.readouterr().err
    assert "alarm-fpr" in err.replace("_", "-") and "no false-alarm curve" in err


def test_a_zero_fpr_threshold_holds_however_the_windows_are_batched(trained: Path, small_dataset: Path) -> None:
    """A float32 window's score moves with the batch it is scored in (by ~1e-8 on the shipped
    Talos model's calibration set): one float step over the safe peak held only for the batching
    it was computed with; the threshold is SCORE_MARGIN over it, and every safe window scored
    alone or in batches of other sizes stays under it."""
    from safety_monitor.learning.metrics import just_over, lowest_threshold_with_zero_fpr
    from safety_monitor.learning.windows import episodes_from

    model = load_predictor(trained)
    episodes = episodes_from(load_dataset(small_dataset), FEATURE_SETS[model.feature_set].classifier)
    w = make_windows(
        episodes, from_fault=False, subtract_initial=model.subtract_initial, frame=model.classifier_dcm_frame
    )
    x = model.classifier_scaler.transform(w.x)
    p = fault_probability(model.classifier, x)
    threshold = lowest_threshold_with_zero_fpr(p, w.end_time_s, w.episode, episodes)
    safe = np.array([not episodes[k].fell for k in w.episode])
    peak = float(p[safe].max())
    assert threshold == just_over(peak) == peak + SCORE_MARGIN
    for size in (1, 2, 7, 64):
        rescored = np.concatenate(
            [fault_probability(model.classifier, x[i : i + size]) for i in range(0, len(x), size)]
        )
        assert np.abs(rescored - p).max() < SCORE_MARGIN / 10
        assert (rescored[safe] < threshold).all(), size


def test_a_rate_past_the_curve_is_refused_not_read_as_its_last() -> None:
    """0.9 got the 0.50 rate's threshold (0.155 on G1), and nothing said so."""
    from safety_monitor.runtime.monitor import FallMonitor, MonitorConfig

    model = load_predictor(pretrained_dir("talos"))
    assert model.false_alarm_curve is not None and model.false_alarm_curve.fpr[-1] == 0.5
    assert model.threshold_at_fpr(0.5) is not None
    with pytest.raises(InvalidConfigError, match=r"past the model's curve, which ends at 0\.5") as refused:
        model.threshold_at_fpr(0.9)
    assert refused.value.field == "fpr"
    with pytest.raises(InvalidConfigError) as refused:
        FallMonitor(model, TALOS, MonitorConfig(alarm_fpr=0.9))
    assert refused.value.field == "alarm_fpr"


def test_evaluate_at_another_threshold_says_which(capsys: pytest.CaptureFixture[str], small_dataset: Path) -> None:
    import json

    from safety_monitor.cli import main

    model = str(pretrained_dir("talos"))
    assert main(["evaluate", "--model", model, "--data", str(small_dataset), "--threshold", "0.5"]) == 0
    said = "Evaluated at the alarm threshold 0.5000 (--threshold 0.5; the model's own 0.9549)"
    assert said in capsys.readouterr().out
    assert main(["evaluate", "--model", model, "--data", str(small_dataset), "--threshold", "0.5", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert all(metrics["alarm_threshold"] == 0.5 for metrics in report.values())
