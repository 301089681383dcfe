"""Figures with nothing to count, alarms before the push, kept classifiers kept again, and test
sets refused before a training rather than after it."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

from models.features import FEATURE_SETS
from robots import load_spec
from robots.errors import InvalidConfigError, SafetyMonitorError
from safety_monitor.cli import main
from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.evaluate import EvaluationSet, evaluate_set, tables
from safety_monitor.learning.metrics import Outcome, summarise
from safety_monitor.learning.train import check_kept_sets, classifier_record, fingerprint
from safety_monitor.learning.windows import episodes_from
from safety_monitor.runtime.predictor_files import load_predictor


def test_a_pipeline_whose_alarms_all_come_over_a_second_ahead_has_no_error_within_1s(
    trained: Path, small_dataset: Path
) -> None:
    """It was NaN, written into report.json and model.json (strict JSON refuses NaN) and shown
    as "nan" in the tables."""
    model = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    late = 5.0  # every fall moved 5 s later: every alarm more than 1 s ahead of it
    sets = []
    features = FEATURE_SETS[model.feature_set]
    for names in (features.classifier, features.lead_time):
        episodes = episodes_from(dataset, names)
        sets.append([dataclasses.replace(e, fall_time_s=e.fall_time_s + late) if e.fell else e for e in episodes])
    report = evaluate_set(model, EvaluationSet("late", sets[0], sets[1]))
    assert report["pipeline"] is not None and report["pipeline"]["trajectories"] >= 1
    assert report["pipeline"]["max_abs_error_within_1s_s"] is None
    json.dumps(report, allow_nan=False)
    markdown = tables({"late": report})
    answered = markdown[markdown.index("Lead-time components on the windows the pipeline answers") :]
    row = next(line for line in answered.splitlines() if line.startswith("| late"))
    assert row.rstrip().endswith("| n/a |") and "nan" not in markdown


def _outcome(fell: bool, alarm_s: float | None) -> Outcome:
    lead = 1.0 if fell and alarm_s is not None else None
    return Outcome(0, "abrupt", fell, alarm_s, lead, 0.2 if lead else None)


@pytest.mark.parametrize(
    ("outcomes", "fpr", "fnr"),
    [([], None, None), ([_outcome(True, 2.0)], None, 0.0), ([_outcome(False, None)], 0.0, None)],
    ids=["nothing", "falls only", "safe only"],
)
def test_a_rate_with_nothing_to_count_is_none_not_zero(outcomes: list[Outcome], fpr: object, fnr: object) -> None:
    """An empty sector's FPR read 0.0 in report.json beside an upper bound of None."""
    summary = summarise(outcomes)
    assert (summary.fpr, summary.fnr) == (fpr, fnr)
    if fpr is None:
        assert summary.fpr_upper_95 is None


def test_an_alarm_before_the_push_is_no_alarm_before_the_fall_in_the_study() -> None:
    """A false alarm on the standing robot, before the onset, counted as a prediction."""
    from safety_monitor.scenarios.fallback_study import StudyRun, summarise_study
    from safety_monitor.scenarios.scenario import Scenario

    scenario = Scenario("talos", "abrupt", 500.0, seed=1)
    onset = scenario.pushes(load_spec("talos"))[0].start_s

    def run(alarm_s: float) -> StudyRun:
        result = SimpleNamespace(
            fell=True,
            fall_time_s=onset + 1.0,
            alarm_time_s=alarm_s,
            fault_time_s=onset,
            recovered=False,
            undecided=False,
            fallback_time_s=None,
            alarm_threshold=0.9,
            impact_torso_speed_mps=2.0,
            joint_limit_excess_rad=0.0,
        )
        return StudyRun(scenario, "none", result)  # type: ignore[arg-type]

    assert summarise_study([run(onset - 0.5)])["all"]["alarmed_before_fall"] == 0  # type: ignore[index]
    assert summarise_study([run(onset + 0.2)])["all"]["alarmed_before_fall"] == 1  # type: ignore[index]


def test_a_push_undecided_without_a_fallback_is_no_safe_push_and_no_false_trigger() -> None:
    """An undecided baseline (the run ended while the robot still moved or went down) was counted
    safe: its alarm a false trigger, its fallback's run a safe push fallen."""
    from safety_monitor.cli import fallback_table
    from safety_monitor.scenarios.fallback_study import StudyRun, summarise_study
    from safety_monitor.scenarios.scenario import Scenario
    from tests.safety_monitor.scenario_results import scenario_result

    going = Scenario("g1", "abrupt", 100.0)
    quiet = Scenario("g1", "abrupt", 60.0, seed=1)
    plain = scenario_result(fallback="none", recovered=False, undecided=True, alarm_time_s=1.7)
    saved = scenario_result(fallback="recover", fallback_time_s=1.7, fallback_triggered=True)
    runs = [
        StudyRun(going, "none", plain),
        StudyRun(going, "recover", saved),
        StudyRun(quiet, "none", scenario_result(fallback="none")),
        StudyRun(quiet, "recover", scenario_result(fallback="recover")),
    ]
    summary = summarise_study(runs)
    every = summary["all"]
    assert isinstance(every, dict)
    assert (every["would_fall"], every["safe"], every["undecided"]) == (0, 1, 1)
    assert (every["false_triggers"], every["false_trigger_rate"]) == (0, 0.0)
    assert every["none"]["undecided"] == 1 and every["none"]["safe_pushes_fallen"] == 0
    assert every["recover"]["engaged_on_safe"] == 0 and every["recover"]["undecided"] == 0
    assert "| all (1 undecided) | 0 |" in fallback_table(summary, ("recover",))
    decided = summarise_study([*runs[2:]])
    assert "| all | 0 |" in fallback_table(decided, ("recover",))


def test_a_classifier_kept_twice_is_checked_against_the_set_it_was_trained_on(
    trained: Path, small_dataset: Path
) -> None:
    """A kept by B: training C with B's classifier was checked against B's set only, so a split of
    A's set holding out other episodes (ones A was trained on), A's set as a test or as a
    calibration set, all passed."""
    from safety_monitor.cli import _refuse_kept_classifiers_sets
    from safety_monitor.learning.calibrate import recalibrate

    dataset = load_dataset(small_dataset)
    a = load_predictor(trained)
    assert a.dataset_fingerprint == fingerprint(dataset)
    b = dataclasses.replace(
        a,
        dataset_fingerprint="b" * 64,
        training={**a.training, "classifier_from": classifier_record(a), "test_episode_indices": [], "calibration": []},
    )
    held_out = set(a.training["test_episode_indices"])  # type: ignore[arg-type]
    others = [e for e in episodes_from(dataset, FEATURE_SETS[a.feature_set].classifier) if e.index not in held_out][:3]
    with pytest.raises(InvalidConfigError) as refused:
        check_kept_sets(b, fingerprint(dataset), others, [])
    assert refused.value.field == "seed"
    with pytest.raises(InvalidConfigError) as refused:
        check_kept_sets(b, "c" * 64, [], [("small", fingerprint(dataset))])
    assert refused.value.field == "calibration"
    with pytest.raises(SafetyMonitorError) as refused:
        _refuse_kept_classifiers_sets(b, [("small", dataset)])
    assert refused.value.field == "test"
    with pytest.raises(InvalidConfigError) as refused:
        recalibrate(b, [("small", dataset)])
    assert "the kept classifier was trained on" in str(refused.value)


def test_a_copy_of_the_training_set_as_a_test_set_is_refused_before_training(
    small_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """It trained, then evaluate refused two rows of the training set, and nothing was saved."""
    import safety_monitor.learning.train as train_module

    def no_training(*args: object, **kwargs: object) -> None:
        raise AssertionError("trained before refusing")

    monkeypatch.setattr(train_module, "train", no_training)
    copy = tmp_path / "copy"
    shutil.copytree(small_dataset, copy)
    assert main(["train", "--data", str(small_dataset), "--test", str(copy), "--out", str(tmp_path / "m")]) == 2
    assert "test set copy is the training set" in capsys.readouterr().err
    assert not (tmp_path / "m").exists()


def test_the_trimmed_fall_means_count_only_alarms_before_the_trimmed_fall(trained: Path, small_dataset: Path) -> None:
    """An alarm after the trimmed fall is no alarm there: Table II's trimmed means averaged its
    negative lead in (2 alarmed before it, means over 3)."""
    import numpy as np

    from safety_monitor.learning.evaluate import TRIMMED_FALL_FRACTION
    from safety_monitor.learning.metrics import first_alarms
    from safety_monitor.learning.windows import Episode, make_windows
    from safety_monitor.runtime.numpy_cnn import fault_probability

    model = load_predictor(trained)
    model = dataclasses.replace(model, threshold=min(model.threshold, 0.6))  # alarms on more falls
    dataset = load_dataset(small_dataset)
    features = FEATURE_SETS[model.feature_set]
    clf, lead = episodes_from(dataset, features.classifier), episodes_from(dataset, features.lead_time)
    w = make_windows(clf, from_fault=True, frame=model.classifier_dcm_frame)
    p = fault_probability(model.classifier, model.classifier_scaler.transform(w.x))
    alarm_s = first_alarms(p, w.end_time_s, w.episode, len(clf), model.threshold)
    alarms = {
        k: a
        for k, (e, a) in enumerate(zip(clf, alarm_s, strict=True))
        if e.fell and a is not None and e.fall_time_s is not None and a <= e.fall_time_s
    }
    late = [k for k, a in alarms.items() if a - clf[k].fault_time_s > 0.1][::2]
    assert late and len(late) < len(alarms)
    # The CoM under the trimmed height from one sample before the alarm (late) or 0.3 s after it.
    drop_s = {k: a + (-0.025 if k in late else 0.3) for k, a in alarms.items()}

    def moved(e: Episode, k: int) -> Episode:
        if k not in drop_s:
            return e
        height = np.where(e.time_s >= drop_s[k] - 1e-9, 0.5, 1.0) * e.com_height_m[0]
        return dataclasses.replace(e, com_height_m=height)

    clf, lead = ([moved(e, k) for k, e in enumerate(episodes)] for episodes in (clf, lead))
    pipeline = evaluate_set(model, EvaluationSet("trimmed", clf, lead))["pipeline"]
    leads = []
    for k, a in alarms.items():
        e = lead[k]
        below = (e.time_s >= e.fault_time_s) & (e.com_height_m < TRIMMED_FALL_FRACTION * e.com_height_m[0])
        leads.append(float(e.time_s[np.flatnonzero(below)[0]] - a))
    assert min(leads) < 0  # alarms after the trimmed fall are there to be left out
    before = [t for t in leads if t >= 0]
    assert pipeline["trajectories"] == len(alarms)
    assert pipeline["trimmed_alarms_before_trimmed_fall"] == len(before) == len(alarms) - len(late)
    assert pipeline["trimmed_mean_true_lead_time_s"] == pytest.approx(np.mean(before))
    assert pipeline["trimmed_mean_true_lead_time_s"] > 0.25
