"""Training, artifacts, NumPy runtime and evaluation on a small generated dataset."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from models.features import CLASSIFIER_FEATURES, FEATURE_SETS, OMNI_CLASSIFIER_FEATURES
from robots.errors import SafetyMonitorError
from safety_monitor.cli import main
from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.cnn import Cnn1d, CnnConfig
from safety_monitor.learning.metrics import first_alarms, just_over, outcomes, summarise
from safety_monitor.learning.train import TrainConfig, train, tune_interval_offsets
from safety_monitor.learning.windows import WINDOW, episodes_from, make_windows, split_episodes
from safety_monitor.runtime.numpy_cnn import NumpyCnn
from safety_monitor.runtime.predictor_files import PredictorFileError, load_predictor, save_predictor
from tests.safety_monitor.conftest import SMALL


def test_numpy_runtime_equals_torch() -> None:
    """Kernel 3 (8 conv steps in a window of 10) and kernel 2 (9: an odd count, whose last step
    the max-pool drops)."""
    torch.manual_seed(1)
    for outputs, kernel in ((1, 3), (3, 3), (1, 2)):
        net = Cnn1d(CnnConfig(features=len(CLASSIFIER_FEATURES), outputs=outputs, kernel=kernel)).eval()
        x = np.random.default_rng(0).random((50, WINDOW, len(CLASSIFIER_FEATURES)), dtype=np.float32)
        expected = net(torch.from_numpy(x)).detach().numpy()
        runtime = NumpyCnn(net.parameters_numpy(), WINDOW)
        np.testing.assert_allclose(runtime(x), expected, atol=1e-5)
        np.testing.assert_allclose(runtime.one(x[7]), expected[7], atol=1e-5)


def test_windows_and_labels_follow_the_paper(small_dataset: Path) -> None:
    episodes = episodes_from(load_dataset(small_dataset), CLASSIFIER_FEATURES)
    windows = make_windows(episodes, from_fault=False)
    assert windows.x.shape[1:] == (WINDOW, len(CLASSIFIER_FEATURES))
    for k, e in enumerate(episodes):
        mine = windows.episode == k
        ends = windows.end_time_s[mine]
        np.testing.assert_allclose(ends[0], e.time_s[WINDOW - 1])
        expected = (ends >= e.fault_time_s - 1e-9) & e.fell
        np.testing.assert_array_equal(windows.label[mine], expected.astype(int))
        if e.fell:
            assert ends.max() <= e.fall_time_s + 1e-9  # type: ignore[operator]
            np.testing.assert_allclose(windows.lead_time_s[mine], e.fall_time_s - ends)  # type: ignore[operator]
    from_fault = make_windows(episodes, from_fault=True)
    assert (from_fault.end_time_s >= np.array([episodes[k].fault_time_s for k in from_fault.episode]) - 1e-9).all()


def test_split_is_stratified_and_disjoint(small_dataset: Path) -> None:
    episodes = [
        e for e in episodes_from(load_dataset(small_dataset), CLASSIFIER_FEATURES) if e.fault_type != "intermittent"
    ]
    train_e, val_e, test_e = split_episodes(episodes, 6, 0.2, seed=0)
    ids = [e.index for e in train_e + val_e + test_e]
    assert sorted(ids) == sorted(e.index for e in episodes)
    assert {e.fault_type for e in test_e} == {"abrupt", "incipient"}
    # Each (fault type, outcome) stratum gives the test split its share of the 6, rounded.
    strata = {(e.fault_type, e.fell) for e in episodes}
    for key in strata:
        members = [e for e in episodes if (e.fault_type, e.fell) == key]
        in_test = [e for e in test_e if (e.fault_type, e.fell) == key]
        assert len(in_test) == round(6 * len(members) / len(episodes)), key
    assert abs(len(test_e) - 6) <= len(strata) / 2  # the roundings' drift at most


def test_metrics_on_hand_made_alarms(small_dataset: Path) -> None:
    episodes = episodes_from(load_dataset(small_dataset), CLASSIFIER_FEATURES)
    alarms = [e.fault_time_s + 0.1 if e.fell else None for e in episodes]
    alarms[next(k for k, e in enumerate(episodes) if not e.fell)] = 1.0  # one false alarm
    summary = summarise(outcomes(episodes, alarms))
    safe = sum(not e.fell for e in episodes)
    assert summary.fpr == pytest.approx(1 / safe)
    assert summary.fnr == 0.0
    assert summary.mean_response_time_s == pytest.approx(0.1)
    leads = [e.fall_time_s - e.fault_time_s - 0.1 for e in episodes if e.fell]  # type: ignore[operator]
    assert summary.mean_lead_time_s == pytest.approx(np.mean(leads))
    # An alarm before the fault onset of a falling episode is early, not a detection.
    k = next(k for k, e in enumerate(episodes) if e.fell)
    early = list(alarms)
    early[k] = episodes[k].fault_time_s - 0.5
    with_early = summarise(outcomes(episodes, early))
    assert with_early.early_alarms == 1
    assert with_early.fnr == 0.0 and with_early.unsafe == summary.unsafe
    # first_alarms with debouncing needs consecutive hits.
    scores = np.array([0.0, 1.0, 0.0, 1.0, 1.0])
    times = np.arange(5.0)
    assert first_alarms(scores, times, np.zeros(5, dtype=int), 1, 0.5, debounce=2) == [4.0]  # 2nd in a row
    assert first_alarms(scores, times, np.zeros(5, dtype=int), 1, 0.5) == [1.0]


def test_model_round_trip_and_checks(trained: Path, tmp_path: Path) -> None:
    model = load_predictor(trained, robot="talos")
    meta = json.loads((trained / "model.json").read_text())
    meta.pop("meta_sha256")  # the edits below test the field checks behind the content's checksum
    assert model.feature_set == meta["feature_set"] == "omni"
    assert meta["classifier"]["features"] == list(OMNI_CLASSIFIER_FEATURES)
    assert meta["lead_time"]["features"] == list(FEATURE_SETS["omni"].lead_time)
    assert model.classifier_config.features == len(OMNI_CLASSIFIER_FEATURES)
    assert 0.5 <= model.threshold < 1.0
    assert len(model.dataset_fingerprint) == 64
    # The weights are plain arrays: loadable without pickle.
    with np.load(trained / "weights.npz", allow_pickle=False) as weights:
        assert "classifier/conv.weight" in weights.files
    with pytest.raises(PredictorFileError) as err:
        load_predictor(trained, robot="g1")
    assert err.value.field == "robot"
    broken = tmp_path / "broken"
    shutil.copytree(trained, broken)
    meta["classifier"]["features"] = meta["classifier"]["features"][::-1]
    (broken / "model.json").write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError) as err:
        load_predictor(broken)
    assert err.value.field == "features"
    with pytest.raises(PredictorFileError) as err:
        load_predictor(tmp_path / "nothing")
    assert err.value.field == "model" and "not a model directory" in str(err.value)
    # The tuned interval offsets travel with the model; a malformed entry is refused by name.
    assert load_predictor(trained).interval_offsets == tuple(meta["lead_time"]["interval_offsets"])
    meta["classifier"]["features"] = list(OMNI_CLASSIFIER_FEATURES)
    meta["lead_time"]["interval_offsets"] = [0.0, "high"]
    (broken / "model.json").write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError) as err:
        load_predictor(broken)
    assert err.value.field == "interval_offsets"
    # An unknown feature set, or the other set's names under this one, is refused by name.
    meta["lead_time"]["interval_offsets"] = [0.0, 0.0, 0.0]
    for feature_set, field in (("frontal", "feature_set"), ("sagittal", "features")):
        (broken / "model.json").write_text(json.dumps({**meta, "feature_set": feature_set}))
        with pytest.raises(PredictorFileError) as err:
            load_predictor(broken)
        assert err.value.field == field
    # A frame this library does not know is refused by name; a format-3 file (no frames) reads as
    # "midsole", what it meant.
    meta["lead_time"]["frame"] = "heading"
    (broken / "model.json").write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError) as err:
        load_predictor(broken)
    assert err.value.field == "lead_time.frame"
    del meta["lead_time"]["frame"]
    (broken / "model.json").write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError) as err:
        load_predictor(broken)
    assert err.value.field == "lead_time.frame"
    meta["format"] = "safety-monitor-model/3"
    del meta["classifier"]["frame"]
    meta["classifier"].pop("false_alarm_curve", None)  # no field of format 3 either
    (broken / "model.json").write_text(json.dumps(meta))
    old = load_predictor(broken)
    assert (old.classifier_frame, old.lead_time_frame) == ("midsole", "midsole")
    assert model.lead_time_frame == "dcm" and model.classifier_frame == "midsole"  # the training defaults
    # A model of an older format (sagittal features unnamed) is refused with what to do.
    meta["format"] = "safety-monitor-model/2"
    (broken / "model.json").write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError, match=r"expected 'safety-monitor-model/5'.*regenerate") as err:
        load_predictor(broken)
    assert err.value.field == "format"


def test_a_dataset_of_an_older_format_is_refused(small_dataset: Path, tmp_path: Path) -> None:
    from safety_monitor.data.dataset import DatasetError

    old = tmp_path / "old"
    shutil.copytree(small_dataset, old)
    info = json.loads((old / "meta" / "info.json").read_text())
    (old / "meta" / "info.json").write_text(json.dumps({**info, "format_version": "1.1"}))
    with pytest.raises(DatasetError, match=r"expected 2\.0 or 2\.1.*regenerate") as err:
        load_dataset(old)
    assert err.value.field == "format_version"


def test_a_format_2_0_dataset_is_read_as_one_on_the_true_state(small_dataset: Path, tmp_path: Path) -> None:
    old = tmp_path / "old"
    shutil.copytree(small_dataset, old)
    info = json.loads((old / "meta" / "info.json").read_text())
    assert info["state"] == "true"
    del info["state"]
    (old / "meta" / "info.json").write_text(json.dumps({**info, "format_version": "2.0"}))
    assert load_dataset(old).state == "true"


def test_interval_offsets_undo_a_biased_argmax() -> None:
    rng = np.random.default_rng(0)
    classes = rng.integers(0, 3, 3000)
    logits = rng.normal(0.0, 0.3, (3000, 3))
    logits[np.arange(3000), classes] += 1.0  # informative...
    logits[:, 0] += 1.2  # ...but biased toward [0,1], as rare classes leave cross-entropy
    plain = np.argmax(logits, axis=1)
    assert np.mean(plain[classes == 1] == 1) < 0.5
    offsets = tune_interval_offsets(logits, classes)
    assert offsets[0] == 0.0 and offsets[1] > 0.5 and offsets[2] > 0.5
    tuned = np.argmax(logits + np.array(offsets), axis=1)
    for c in range(3):
        assert np.mean(tuned[classes == c] == c) > 0.9


def test_evaluate_json_has_the_documented_fields(
    trained: Path, small_dataset: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["evaluate", "--model", str(trained), "--data", str(small_dataset), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"abrupt+incipient (test)", "intermittent"}
    for entry in report.values():
        for key in ("trajectories", "fpr", "fnr", "mean_lead_time_s", "mean_response_time_s"):
            assert key in entry
        for name in ("com_height", "capture_point", "zmp_margin", "logistic_regression"):
            assert {"fpr", "fnr", "mean_lead_time_s", "mean_response_time_s"} <= set(entry["baselines"][name])
    test = report["abrupt+incipient (test)"]
    assert test["unsafe"] > 0, "the small test split must hold a fall for the lead-time checks"
    # The lead-time figures are there and mean something: never skipped when a fall exists.
    accuracy, windows = test["lead_time_classifier"]["accuracy"], test["lead_time_classifier"]["windows"]
    assert set(accuracy) == set(windows) == {"[0,1]", "(1,2]", "(2,H]"}
    assert windows["[0,1]"] > 0  # every fall has windows within 1 s of it
    for interval, value in accuracy.items():
        assert (value is None) == (windows[interval] == 0), interval
        assert value is None or 0.0 <= value <= 1.0
    regressor = test["regressor"]
    assert regressor["windows"] == windows["[0,1]"]
    assert 0.0 <= regressor["median_abs_error_s"] <= regressor["max_abs_error_s"]
    assert 0.0 <= regressor["mean_abs_error_s"] <= regressor["max_abs_error_s"] < 10.0
    if test["fnr"] < 1.0:
        assert 0.0 < test["mean_lead_time_s"] < 10.0 and 0.0 <= test["mean_response_time_s"] < 10.0
    from safety_monitor.learning.metrics import clopper_pearson_upper

    false_alarms = round(test["fpr"] * test["safe"])
    assert test["fpr_upper_95"] == pytest.approx(clopper_pearson_upper(false_alarms, test["safe"]))
    # Per azimuth sector and per pushed link: the groups partition the trajectories.
    meta = {int(e["episode_index"]): e for e in load_dataset(small_dataset).episodes}
    for field in ("by_sector", "by_link"):
        groups = test[field]
        assert sum(g["trajectories"] for g in groups.values()) == test["trajectories"]
        for g in groups.values():
            assert {"fpr", "fnr", "fpr_upper_95", "mean_lead_time_s", "capture_point"} <= set(g)
    assert set(test["by_link"]) <= {str(e["body"]) for e in meta.values()}
    assert set(test["by_sector"]) <= {str(a) for a in range(0, 360, 45)}


def test_the_lead_time_figures_over_the_threshold_are_those_of_the_windows_it_flags(
    trained: Path, small_dataset: Path
) -> None:
    """The lead-time components scored on the windows the classifier flags: at a threshold under
    every probability they are the figures of all windows; a higher threshold only drops windows;
    the alarm's interval is scored once per alarmed fall."""
    import dataclasses

    from safety_monitor.learning.evaluate import evaluate, predict_lead_time, sets_from
    from safety_monitor.runtime.numpy_cnn import fault_probability
    from safety_monitor.runtime.predictor import lead_time_class

    model, dataset = load_predictor(trained), load_dataset(small_dataset)
    every = evaluate(dataclasses.replace(model, threshold=1e-300), [("d", dataset)])
    shipped = evaluate(model, [("d", dataset)])
    strict = evaluate(dataclasses.replace(model, threshold=just_over(model.threshold)), [("d", dataset)])
    biased = evaluate(dataclasses.replace(model, interval_offsets=(0.0, 0.0, 1e3)), [("d", dataset)])
    scored = [name for name, test in every.items() if test["unsafe"]]  # a set with no fall has no lead times
    assert scored
    for name in scored:
        lead, regressor = every[name]["lead_time_classifier"], every[name]["regressor"]
        assert lead["over_threshold"] == {"accuracy": lead["accuracy"], "windows": lead["windows"]}, name
        assert regressor["over_threshold"] == {k: v for k, v in regressor.items() if k != "over_threshold"}, name
        for looser, tighter in ((every, shipped), (shipped, strict)):
            wide, narrow = looser[name]["lead_time_classifier"], tighter[name]["lead_time_classifier"]
            assert narrow["accuracy"] == wide["accuracy"], "the all-window figures do not depend on the threshold"
            for interval, count in narrow["over_threshold"]["windows"].items():
                assert count <= wide["over_threshold"]["windows"][interval], (name, interval)
        # Counted apart: the classifier's own windows of the falls, their probabilities and lead times.
        (falls,) = [s for s in sets_from(dataset, model, "d") if s.name == name]
        windows = make_windows(
            [e for e in falls.classifier_episodes if e.fell],
            from_fault=True,
            subtract_initial=model.subtract_initial,
            frame=model.classifier_dcm_frame,
        )
        flagged = fault_probability(model.classifier, model.classifier_scaler.transform(windows.x)) >= model.threshold
        truth = lead_time_class(windows.lead_time_s)
        over = shipped[name]["lead_time_classifier"]["over_threshold"]
        assert list(over["windows"].values()) == [int(np.sum(flagged & (truth == c))) for c in range(3)], name
        assert 0 < int(flagged.sum()) < len(flagged), "the shipped threshold flags some windows, not all"
        # ...and the lead-time components on those windows, scored apart.
        lead_windows = make_windows(
            [e for e in falls.lead_episodes if e.fell],
            from_fault=True,
            subtract_initial=model.subtract_initial,
            frame=model.lead_time_dcm_frame,
        )
        assert np.array_equal(lead_windows.lead_time_s, windows.lead_time_s)
        x = model.lead_time_scaler.transform(lead_windows.x)
        classes, _ = predict_lead_time(model, x)
        for c, interval in enumerate(("[0,1]", "(1,2]", "(2,H]")):
            mine = flagged & (truth == c)
            expected = float(np.mean(classes[mine] == c)) if mine.any() else None
            assert over["accuracy"][interval] == pytest.approx(expected), (name, interval)
        near = flagged & (windows.lead_time_s <= 1.0)
        error = np.abs(NumpyCnn(model.regressor, model.window)(x[near])[:, 0] - windows.lead_time_s[near])
        regressed = shipped[name]["regressor"]["over_threshold"]
        assert (regressed["max_abs_error_s"], regressed["mean_abs_error_s"], regressed["windows"]) == (
            pytest.approx(float(error.max())),
            pytest.approx(float(error.mean())),
            int(near.sum()),
        )
        # The interval at each fall's alarm: its first flagged window before the fall.
        first = [
            np.flatnonzero(flagged & (windows.episode == k) & (windows.lead_time_s >= 0))
            for k in range(len(falls.lead_episodes))
        ]
        right = [classes[rows[0]] == truth[rows[0]] for rows in first if len(rows)]
        pipeline = shipped[name]["pipeline"]
        assert pipeline["trajectories"] == len(right)
        assert pipeline["interval_accuracy_at_alarm"] == pytest.approx(float(np.mean(right))), name
        # Offsets that class every window (2,H]: right at the alarm exactly where a fall is over 2 s away.
        at_alarm = np.array([truth[rows[0]] for rows in first if len(rows)])
        assert np.any(at_alarm < 2), "a fall alarmed within 2 s of it, which the biased classifier gets wrong"
        assert biased[name]["pipeline"]["interval_accuracy_at_alarm"] == pytest.approx(float(np.mean(at_alarm == 2))), (
            name
        )


def test_evaluate_rewrites_a_models_report_and_keeps_the_model(
    trained: Path, small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--rewrite-report puts the printed tables into the model's report (report.md, report.json,
    model.json's metrics): the header kept with one line naming the command however often it
    runs (an older such line dropped), model.json's other content, the weights and the figure
    byte for byte."""
    import shlex

    model_dir = tmp_path / "m"
    shutil.copytree(trained, model_dir)
    stale = load_predictor(model_dir)
    stale.metrics = {}
    save_predictor(stale, model_dir)  # metrics the rewrite must replace
    meta_before = json.loads((model_dir / "model.json").read_text())
    header = "# talos fall predictor\n\nMade by `safety-monitor train ...`; training 1 s."
    older = "Tables made again on a day by `another command`."
    (model_dir / "report.md").write_text(f"{header}\n\n{older}\n\nTable I - the tables of another day\n")
    (model_dir / "figure.png").write_bytes(b"a figure")
    before = {name: (model_dir / name).read_bytes() for name in ("weights.npz", "figure.png")}
    command = ["evaluate", "--model", str(model_dir), "--data", str(small_dataset), "--rewrite-report"]
    for _ in range(2):
        assert main(command) == 0
        printed = capsys.readouterr().out
    text = (model_dir / "report.md").read_text()
    named = shlex.join(["safety-monitor", *command])
    assert text.startswith(f"{header}\n\nTables made again by `{named}` (the model unchanged).\n")
    assert text.count("Tables made again") == 1 and "another day" not in text
    assert text.endswith(printed.rstrip("\n") + "\n")  # the tables as printed
    report = json.loads((model_dir / "report.json").read_text())
    assert "over_threshold" in report["abrupt+incipient (test)"]["lead_time_classifier"]
    meta = json.loads((model_dir / "model.json").read_text())
    assert meta["metrics"] == report and meta_before["metrics"] == {}
    assert {k: v for k, v in meta.items() if k not in ("metrics", "meta_sha256")} == {
        k: v for k, v in meta_before.items() if k not in ("metrics", "meta_sha256")
    }
    assert load_predictor(model_dir).metrics == report  # its digest made again
    assert {name: (model_dir / name).read_bytes() for name in before} == before


@pytest.mark.parametrize(
    "old_report",
    [
        None,
        "# talos fall predictor\n\nCalibrated from x: threshold 0.9 -> 0.95.\n\nNot evaluated at the new threshold.\n",
    ],
    ids=["no report", "calibrated, not evaluated"],
)
def test_a_report_is_written_where_there_was_none_or_none_with_tables(
    trained: Path, small_dataset: Path, tmp_path: Path, old_report: str | None, capsys: pytest.CaptureFixture[str]
) -> None:
    model_dir = tmp_path / "m"
    shutil.copytree(trained, model_dir)
    (model_dir / "report.md").unlink(missing_ok=True)
    if old_report is not None:
        (model_dir / "report.md").write_text(old_report)
    assert main(["evaluate", "--model", str(model_dir), "--data", str(small_dataset), "--rewrite-report"]) == 0
    capsys.readouterr()
    text = (model_dir / "report.md").read_text()
    assert text.startswith("# talos fall predictor\n") and "Not evaluated" not in text
    assert ("Calibrated from x" in text) == (old_report is not None) and "Table I - " in text


@pytest.mark.parametrize("how", ["calibration", "kept classifier"])
def test_a_report_is_not_rewritten_on_a_set_that_calibrated_the_model(
    trained: Path, small_dataset: Path, tmp_path: Path, how: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Its false-alarm rate would be 0 by construction: refused by field, nothing written."""
    import dataclasses

    from safety_monitor.learning.train import fingerprint

    model = load_predictor(trained)
    seen = fingerprint(load_dataset(small_dataset))
    if how == "calibration":
        training = {**model.training, "calibration": [{"name": "cal", "fingerprint": seen}]}
    else:
        training = {**model.training, "classifier_from": {"dataset_fingerprint": "0" * len(seen)}}
        training["classifier_from"]["training_classifier_from"] = {"dataset_fingerprint": seen}
    other = dataclasses.replace(model, dataset_fingerprint="f" * len(seen), training=training)
    model_dir = save_predictor(other, tmp_path / "m")
    before = {p.name: p.read_bytes() for p in model_dir.iterdir()}
    assert main(["evaluate", "--model", str(model_dir), "--data", str(small_dataset), "--rewrite-report"]) == 2
    assert "--rewrite-report" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in model_dir.iterdir()} == before


def test_rewriting_a_report_at_another_threshold_is_refused_before_any_data_is_read(
    trained: Path, small_dataset: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import safety_monitor.data.dataset as dataset_module

    def no_work(*_: object) -> None:
        raise AssertionError("a data set was read before the refusal")

    monkeypatch.setattr(dataset_module, "load_dataset", no_work)
    for extra in (["--threshold", "0.5"], ["--alarm-fpr", "0.1"]):
        command = ["evaluate", "--model", str(trained), "--data", str(small_dataset), "--rewrite-report", *extra]
        assert main(command) == 2
        err = capsys.readouterr().err
        assert "rewrite-report" in err and extra[0] in err


def test_fall_windows_refuses_another_robots_set_and_a_set_with_no_fall(trained: Path, small_dataset: Path) -> None:
    """The benchmarks' helper refuses as evaluate does, by field, and a set it could score nothing on."""
    import dataclasses

    from safety_monitor.data.dataset import DatasetError
    from safety_monitor.learning.evaluate import fall_windows

    model, dataset = load_predictor(trained), load_dataset(small_dataset)
    falls, windows, probability = fall_windows(model, dataset)
    assert falls and all(e.fell for e in falls) and len(probability) == len(windows.end_time_s) > 0
    with pytest.raises(DatasetError, match="'g1'") as refused:
        fall_windows(model, dataclasses.replace(dataset, info={**dataset.info, "robot": "g1"}), "theirs")
    assert refused.value.field == "robot"
    with pytest.raises(DatasetError, match="Hz") as refused:
        fall_windows(model, dataclasses.replace(dataset, info={**dataset.info, "fps": 50.0}))
    assert refused.value.field == "fps"
    safe_only = dataclasses.replace(dataset, episodes=[{**e, "fell": False} for e in dataset.episodes])
    with pytest.raises(DatasetError, match="no fall") as refused:
        fall_windows(model, safe_only, "safe-only")
    assert refused.value.field == "data"


def test_evaluate_refuses_another_robots_data(
    trained: Path,
    small_dataset: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A Talos set relabelled as G1's is refused by its own checks (its arrays are Talos's); a
    valid set of another robot than the model's is refused by evaluate, naming both robots."""
    import dataclasses

    import safety_monitor.data.dataset as dataset_module

    other = tmp_path / "g1-data"
    shutil.copytree(small_dataset, other)
    info = json.loads((other / "meta" / "info.json").read_text())
    info["robot"] = "g1"
    (other / "meta" / "info.json").write_text(json.dumps(info))
    assert main(["evaluate", "--model", str(trained), "--data", str(other)]) == 2
    assert "features.q is {'dtype': 'float64', 'shape': [39]}, this library's g1 sets have" in capsys.readouterr().err
    real = dataset_module.load_dataset

    def as_g1(path: str | Path) -> object:
        loaded = real(small_dataset)
        return dataclasses.replace(loaded, info={**loaded.info, "robot": "g1"})

    monkeypatch.setattr(dataset_module, "load_dataset", as_g1)
    assert main(["evaluate", "--model", str(trained), "--data", str(small_dataset)]) == 2
    err = capsys.readouterr().err
    assert "is of 'g1', the model of 'talos'" in err


def test_calibration_raises_the_threshold_until_no_safe_trajectory_alarms(
    small_dataset: Path, tmp_path_factory: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str]
) -> None:
    import dataclasses

    from robots.errors import InvalidConfigError
    from safety_monitor.data.generate import GenerationRequest, generate
    from safety_monitor.learning.train import check_calibration_set, train
    from safety_monitor.runtime.numpy_cnn import fault_probability
    from tests.safety_monitor.conftest import FAST, SMALL

    out = tmp_path_factory.mktemp("calibration")
    request = GenerationRequest(
        "talos", {"abrupt": 4}, out, seed=9, domain="hardware-like", shard_size=4, protocol_overrides=FAST
    )
    generate(request, workers=2, progress=False)
    dataset, calibration = load_dataset(small_dataset), load_dataset(out)
    plain, _ = train(dataset, SMALL, log=None)
    model, _ = train(dataset, SMALL, log=None, calibration=[("cal", calibration)])
    assert model.training["validation_threshold"] == plain.threshold  # same seed, same classifier
    (record,) = model.training["calibration"]  # type: ignore[misc]
    assert record["name"] == "cal" and record["safe_trajectories"] >= 1
    assert model.threshold == max(plain.threshold, record["threshold"])
    # The calibration threshold is tight: just over (the scores' margin) the highest safe
    # probability over whole trajectories (warm-up included).
    safe = [e for e in episodes_from(calibration, OMNI_CLASSIFIER_FEATURES) if not e.fell]
    w = make_windows(safe, from_fault=False)
    p = fault_probability(model.classifier, model.classifier_scaler.transform(w.x))
    assert record["threshold"] == just_over(float(p.max()))
    assert set(model.training["after_calibration"]) == {"val_fpr", "val_fnr", "val_lead_time_s"}  # type: ignore[arg-type]
    # Not its own training data, not another robot's or another rate's, not one without safe runs.
    for bad, words in (
        (dataset, "training data set"),
        (dataclasses.replace(calibration, info={**calibration.info, "robot": "g1"}), "'g1'"),
        (dataclasses.replace(calibration, info={**calibration.info, "fps": 100.0}), "fps"),
    ):
        with pytest.raises(InvalidConfigError, match=words) as err:
            check_calibration_set(bad, dataset, "bad")
        assert err.value.field == "calibration"
    falls_only = dataclasses.replace(calibration, episodes=[{**e, "fell": True} for e in calibration.episodes])
    with pytest.raises(InvalidConfigError, match="no safe trajectory"):
        check_calibration_set(falls_only, dataset, "falls")
    # The CLI refuses to calibrate on a test set (its FPR would be 0 by construction).
    args = ["train", "--data", str(small_dataset), "--test", str(out), "--calibrate", str(out)]
    assert main([*args, "--out", str(tmp_path_factory.mktemp("refused") / "m")]) == 2
    _calibrating_afterwards_is_calibrating_in_training(
        plain, model, dataset, out, small_dataset, tmp_path_factory, capsys
    )


def _calibrating_afterwards_is_calibrating_in_training(
    plain: Any,
    model: Any,
    dataset: Any,
    out: Path,
    small_dataset: Path,
    tmp_path_factory: pytest.TempPathFactory,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``recalibrate`` (and ``safety-monitor calibrate``) on the model trained without the set
    gives the threshold that training with it gave, the networks untouched; it never lowers a
    threshold; it refuses the training set, its own directory as output, and a test set."""
    import dataclasses

    from robots.errors import InvalidConfigError
    from safety_monitor.learning.calibrate import recalibrate

    calibration = load_dataset(out)
    again, (entry,) = recalibrate(plain, [("cal", calibration)])
    (record,) = model.training["calibration"]
    assert again.threshold == model.threshold and entry["threshold"] == record["threshold"]
    assert again.classifier is plain.classifier and again.regressor is plain.regressor
    assert again.metrics == {} and again.training["threshold_before_recalibration"] == plain.threshold
    high = dataclasses.replace(plain, threshold=float(np.nextafter(1.0, 0.0)))
    assert recalibrate(high, [("cal", calibration)])[0].threshold == high.threshold  # raised, never lowered
    # A curve's rate capped at the threshold is capped at the raised one (held at the old one, it
    # alarmed on more safe runs than the rate allows); a rate under it keeps its threshold.
    from safety_monitor.runtime.predictor import FalseAlarmCurve

    low = dataclasses.replace(plain, threshold=1e-3, false_alarm_curve=FalseAlarmCurve((0.01, 0.02), (1e-3, 5e-4), 10))
    raised, _ = recalibrate(low, [("cal", calibration)])
    assert raised.threshold > 1e-3 and raised.false_alarm_curve is not None
    assert raised.false_alarm_curve.threshold == (raised.threshold, 5e-4)
    assert raised.threshold_at_fpr(0.01) == raised.threshold
    with pytest.raises(InvalidConfigError, match="training data set"):
        recalibrate(plain, [("train", dataset)])
    source = save_predictor(plain, tmp_path_factory.mktemp("plain") / "m")
    target = tmp_path_factory.mktemp("calibrated") / "m"
    assert main(["calibrate", "--model", str(source), "--data", str(out), "--out", str(target)]) == 0
    saved = load_predictor(target)
    assert saved.threshold == model.threshold
    assert saved.training["calibration"][-1]["name"] == out.name  # type: ignore[index]
    assert "Not evaluated" in (target / "report.md").read_text()
    assert load_predictor(source).threshold == plain.threshold  # the source is left as it is
    assert main(["calibrate", "--model", str(source), "--data", str(out), "--out", str(source)]) == 2
    refused = ["calibrate", "--model", str(source), "--data", str(out), "--test", str(out)]
    assert main([*refused, "--out", str(tmp_path_factory.mktemp("r") / "m")]) == 2
    tested = ["calibrate", "--model", str(source), "--data", str(out), "--test", str(small_dataset)]
    evaluated = tmp_path_factory.mktemp("evaluated") / "m"
    assert main([*tested, "--out", str(evaluated)]) == 0
    assert load_predictor(evaluated).metrics  # evaluated at the new threshold
    # A set that calibrated the model before is no test of it either (its FPR 0 by construction
    # went into the new model's report).
    again = ["calibrate", "--model", str(target), "--data", str(small_dataset), "--test", str(out)]
    capsys.readouterr()
    assert main([*again, "--out", str(tmp_path_factory.mktemp("again") / "m")]) == 2
    assert f"--test: {out.name} calibrated the model's threshold" in capsys.readouterr().err


def test_an_ensemble_merges_into_one_cnn_that_averages_its_members() -> None:
    from safety_monitor.runtime.numpy_cnn import merge_members

    torch.manual_seed(3)
    member = CnnConfig(features=len(CLASSIFIER_FEATURES), filters=4, hidden=8, outputs=3)
    nets = [Cnn1d(member).eval() for _ in range(3)]
    x = np.random.default_rng(1).random((40, WINDOW, len(CLASSIFIER_FEATURES)), dtype=np.float32)
    outputs = [net(torch.from_numpy(x)).detach().numpy() for net in nets]
    merged = merge_members([net.parameters_numpy() for net in nets])
    np.testing.assert_allclose(NumpyCnn(merged, WINDOW)(x), np.mean(outputs, axis=0), atol=1e-5)
    # The same parameters load into a plain Cnn1d three times as wide: still the paper's layers.
    wide = Cnn1d(CnnConfig(features=member.features, filters=12, hidden=24, outputs=3)).eval()
    wide.load_state_dict({k: torch.from_numpy(v) for k, v in merged.items()})
    np.testing.assert_allclose(wide(torch.from_numpy(x)).detach().numpy(), np.mean(outputs, axis=0), atol=1e-5)
    with pytest.raises(ValueError, match="architecture"):
        merge_members([nets[0].parameters_numpy(), Cnn1d(CnnConfig(features=member.features)).parameters_numpy()])


def test_clopper_pearson_bound_matches_the_beta_quantile() -> None:
    from scipy.stats import beta

    from safety_monitor.learning.metrics import clopper_pearson_upper

    for failures, trials in ((0, 59), (0, 400), (1, 100), (7, 50), (3, 3)):
        expected = 1.0 if failures == trials else beta.ppf(0.95, failures + 1, trials - failures)
        assert clopper_pearson_upper(failures, trials) == pytest.approx(expected, rel=1e-9)
    assert clopper_pearson_upper(0, 100) == pytest.approx(0.0295, abs=1e-4)  # about 3 / n


def test_fine_tuning_starts_from_the_models_weights(small_dataset: Path, trained: Path) -> None:
    import dataclasses

    from robots.errors import InvalidConfigError
    from safety_monitor.learning.train import train
    from tests.safety_monitor.conftest import SMALL

    base = load_predictor(trained)
    dataset = load_dataset(small_dataset)
    # One epoch at a rate of 1e-12: the fine-tuned weights are the starting model's to 1e-6 (a
    # fine-tuning that started from fresh weights would be off by their whole size).
    frozen = dataclasses.replace(
        SMALL, classifier_epochs=1, lead_time_epochs=1, regressor_epochs=1, learning_rate=1e-12
    )
    tuned, _ = train(dataset, frozen, log=None, init=base)
    assert tuned.classifier_config == base.classifier_config and tuned.lead_time_config == base.lead_time_config
    for name in ("classifier", "lead_time_classifier", "regressor"):
        for key, value in getattr(base, name).items():
            np.testing.assert_allclose(getattr(tuned, name)[key], value, atol=1e-6, err_msg=f"{name} {key}")
    np.testing.assert_array_equal(tuned.classifier_scaler.minimum, base.classifier_scaler.minimum)
    np.testing.assert_array_equal(tuned.lead_time_scaler.span, base.lead_time_scaler.span)
    # The model file records the architecture that trained (the starting model's, each component
    # one network), not the config's, which asked for other widths.
    wide = dataclasses.replace(frozen, filters=11, lead_filters=13, regressor_hidden=17, regressor_members=5)
    recorded = train(dataset, wide, log=None, init=base)[0].training["config"]
    for cnn, filters, hidden in (
        (base.classifier_config, "filters", "hidden"),
        (base.lead_time_config, "lead_filters", "lead_hidden"),
        (base.regressor_config, "regressor_filters", "regressor_hidden"),
    ):
        assert (recorded[filters], recorded[hidden]) == (cnn.filters, cnn.hidden)
    assert recorded["lead_members"] == recorded["regressor_members"] == 1
    for change, field in (
        ({"feature_set": "sagittal", "lead_time_frame": "midsole"}, "feature_set"),
        ({"subtract_initial": True, "lead_time_frame": "midsole"}, "subtract_initial"),  # (not with dcm)
        ({"lead_time_frame": "midsole"}, "lead_time_frame"),
        ({"classifier_frame": "dcm"}, "classifier_frame"),
    ):
        with pytest.raises(InvalidConfigError) as err:
            train(dataset, dataclasses.replace(SMALL, **change), log=None, init=base)  # type: ignore[arg-type]
        assert err.value.field == field


def test_evaluate_at_another_threshold(trained: Path, small_dataset: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--threshold evaluates the classifier there: a lower one alarms no less often, and earlier."""

    def report(*extra: str) -> dict[str, Any]:
        assert main(["evaluate", "--model", str(trained), "--data", str(small_dataset), "--json", *extra]) == 0
        return json.loads(capsys.readouterr().out)["abrupt+incipient (test)"]

    calibrated, eager = report(), report("--threshold", "0.02")
    assert eager["fpr"] >= calibrated["fpr"] and eager["fnr"] <= calibrated["fnr"]
    # The nearest safe trajectory's peak decides the whole-trajectory FPR at any threshold.
    peak = calibrated["highest_safe_probability"]
    assert peak == eager["highest_safe_probability"] and 0.0 <= peak <= 1.0
    for threshold in (peak, float(np.nextafter(peak, 2.0))):
        whole = report("--threshold", repr(threshold))["fpr_whole_trajectory"]
        assert (whole > 0) == (threshold <= peak), threshold
    if calibrated["fnr"] < 1.0 and eager["fnr"] < 1.0:
        assert eager["mean_response_time_s"] <= calibrated["mean_response_time_s"] + 1e-9
    assert main(["evaluate", "--model", str(trained), "--data", str(small_dataset), "--threshold", "1.5"]) == 2


@pytest.mark.parametrize("threads", [1, 2])
def test_the_same_data_and_seed_train_the_same_networks(
    small_dataset: Path, trained: Path, tmp_path: Path, threads: int
) -> None:
    """Training is reproducible: a retrain on the same data with the same seed and thread count gives the
    same weights, bit for bit, and the same threshold (a model's figures can be made again from its command;
    the shipped models train on 2 threads, the default)."""
    import dataclasses

    from tests.safety_monitor.conftest import SMALL

    config = dataclasses.replace(SMALL, threads=threads)
    dataset = load_dataset(small_dataset)
    runs = (
        [trained]
        if threads == SMALL.threads
        else [save_predictor(train(dataset, config, log=None)[0], tmp_path / "a" / "talos")]
    )
    runs.append(save_predictor(train(dataset, config, log=None)[0], tmp_path / "b" / "talos"))
    first, second = (json.loads((d / "model.json").read_text()) for d in runs)
    assert second["weights_sha256"] == first["weights_sha256"]
    assert second["classifier"]["threshold"] == first["classifier"]["threshold"]
    with np.load(runs[0] / "weights.npz") as a, np.load(runs[1] / "weights.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for name in a.files:
            assert np.array_equal(a[name], b[name]), name


def test_the_training_record_names_its_host(trained: Path) -> None:
    """model.json says where the model was trained (weights are reproducible bit for bit on one host only)."""
    host = json.loads((trained / "model.json").read_text())["training"]["host"]
    assert host["torch"] == torch.__version__
    assert host["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert host["numpy"] == np.__version__
    assert isinstance(host["cpu"], str) and host["cpu"]


def test_a_threshold_on_training_keeps_every_known_safe_trajectory_quiet(small_dataset: Path) -> None:
    """With ``threshold_on_training`` each epoch's threshold is the lowest that keeps the
    validation and the training set's safe trajectories quiet: no false alarm on either at the
    kept threshold, one float step above the higher of the two sets' safe peaks."""
    import dataclasses

    from safety_monitor.runtime.numpy_cnn import fault_probability
    from tests.safety_monitor.conftest import SMALL

    config = dataclasses.replace(SMALL, classifier_epochs=4, lead_time_epochs=1, regressor_epochs=1)
    strict = dataclasses.replace(config, threshold_on_training=True)
    model, split = train(load_dataset(small_dataset), strict, log=None)
    plain, _ = train(load_dataset(small_dataset), config, log=None)
    history = model.training["history"]
    assert isinstance(history, list) and len(history) == 4  # one record per classifier epoch
    assert all(h["train_fpr"] == 0.0 and h["val_fpr"] == 0.0 for h in history)
    peaks = []
    for part in ("train", "val"):
        w = make_windows(split[part], from_fault=True)
        p = fault_probability(model.classifier, model.classifier_scaler.transform(w.x))
        alarms = first_alarms(p, w.end_time_s, w.episode, len(split[part]), model.threshold)
        safe = [k for k, e in enumerate(split[part]) if not e.fell]
        assert safe and all(alarms[k] is None for k in safe), part
        peaks.append(max(float(p[w.episode == k].max()) for k in safe))
    assert model.threshold == max(0.5, just_over(max(peaks)))
    # Epoch by epoch the threshold is never below the validation-only one (same seed, same networks).
    for a, b in zip(model.training["history"], plain.training["history"], strict=True):  # type: ignore[arg-type]
        assert a["threshold"] >= b["threshold"]


def test_an_empty_validation_split_is_refused_by_its_name(small_dataset: Path) -> None:
    """A split that leaves no validation episode (each stratum rounds its share to 0) is refused
    naming val_fraction, before any training (not, later, as windows that are too short)."""
    import dataclasses

    from robots.errors import InvalidConfigError
    from tests.safety_monitor.conftest import SMALL

    with pytest.raises(InvalidConfigError) as refused:
        train(load_dataset(small_dataset), dataclasses.replace(SMALL, val_fraction=0.01), log=None)
    assert refused.value.field == "val_fraction" and "validation split is empty" in str(refused.value)


def test_the_library_evaluate_refuses_another_robots_set_and_unnamed_sets(trained: Path, small_dataset: Path) -> None:
    """evaluate() itself refuses, not only the CLI: a G1 set scored by a Talos model gave a report."""
    import dataclasses

    from safety_monitor.data.dataset import DatasetError
    from safety_monitor.learning.evaluate import evaluate

    model, dataset = load_predictor(trained), load_dataset(small_dataset)
    as_g1 = dataclasses.replace(dataset, info={**dataset.info, "robot": "g1"})
    with pytest.raises(DatasetError, match="'g1'") as refused:
        evaluate(model, [("g1-set", as_g1)])
    assert refused.value.field == "robot"
    for wrong in (dataset, ("test", dataset), [dataset], [("test", str(small_dataset))]):
        with pytest.raises(DatasetError, match=r"\(name, Dataset\)|not a Dataset") as refused:
            evaluate(model, wrong)  # type: ignore[arg-type]
        assert refused.value.field == "data"
    with pytest.raises(SafetyMonitorError) as refused:
        evaluate(dataclasses.replace(model, threshold=float("nan")), [("test", dataset)])
    assert "threshold" in str(refused.value.field)


def test_saving_over_a_model_removes_the_report_of_the_model_before(trained: Path, tmp_path: Path) -> None:
    import dataclasses

    target = tmp_path / "m"
    shutil.copytree(trained, target)
    (target / "report.md").write_text("# this model\n")
    save_predictor(load_predictor(target), target)  # the same model saved back: its report stays
    assert (target / "report.md").read_text() == "# this model\n"
    other = load_predictor(trained)
    save_predictor(dataclasses.replace(other, threshold=other.threshold + 0.001), target)
    assert not (target / "report.md").exists()  # another model's now
    (target / "report.md").write_text("# this model, its curve added\n")
    save_predictor(dataclasses.replace(other, threshold=other.threshold + 0.002), target, keep_report=True)
    assert (target / "report.md").exists()


def test_a_model_is_saved_over_a_damaged_one_and_a_bad_record_writes_nothing(trained: Path, tmp_path: Path) -> None:
    """A truncated or empty weights.npz raised BadZipFile / EOFError from the report check, and
    a NumPy integer in the training record failed model.json after the weights were replaced."""
    import dataclasses

    model = load_predictor(trained)
    for damage in (lambda b: b[: len(b) // 2], lambda b: b"", lambda b: b"\x93NUMPY\x01\x00"):
        target = tmp_path / f"m{len(list(tmp_path.iterdir()))}"
        shutil.copytree(trained, target)
        weights = target / "weights.npz"
        weights.write_bytes(damage(weights.read_bytes()))
        save_predictor(model, target)
        assert load_predictor(target).threshold == model.threshold
    before = {p.name: p.read_bytes() for p in target.iterdir() if p.is_file()}
    record = {**model.training, "seed": np.int64(3)}
    with pytest.raises(PredictorFileError) as refused:
        save_predictor(dataclasses.replace(model, threshold=model.threshold + 0.001, training=record), target)
    assert refused.value.field == "training"
    assert {p.name: p.read_bytes() for p in target.iterdir() if p.is_file()} == before


def test_a_train_config_takes_numpy_numbers_as_python_ones() -> None:
    config = TrainConfig(
        seed=np.int64(1), batch_size=np.int64(64), learning_rate=np.float32(1e-3), subtract_initial=np.bool_(False)
    )
    assert type(config.seed) is int and type(config.batch_size) is int
    assert type(config.learning_rate) is float and config.subtract_initial is False


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"threads": 0}, "threads"),
        ({"seed": -1}, "seed"),
        ({"classifier_epochs": 1.5}, "classifier_epochs"),
        ({"classifier_epochs": "2"}, "classifier_epochs"),
        ({"test_count": 2.5}, "test_count"),
        ({"test_count": -1}, "test_count"),
        ({"val_fraction": 1.5}, "val_fraction"),
        ({"val_fraction": float("nan")}, "val_fraction"),
        ({"lead_filters": 0}, "lead_filters"),
        ({"regressor_filters": 0}, "regressor_filters"),
        ({"regressor_hidden": 2.0}, "regressor_hidden"),
        ({"regressor_members": 0}, "regressor_members"),
        ({"regressor_schedule": "linear"}, "regressor_schedule"),
        ({"lead_schedule": "step"}, "lead_schedule"),
        ({"learning_rate": float("inf")}, "learning_rate"),
        ({"checkpoint_max_fpr": -1.0}, "checkpoint_max_fpr"),
        ({"batch_size": True}, "batch_size"),
        ({"subtract_initial": "no"}, "subtract_initial"),
        # The DCM frame's natural frequency from a CoM height taken to 0: omega 99 1/s for 3.3.
        ({"subtract_initial": True}, "lead_time_frame"),
        ({"subtract_initial": True, "lead_time_frame": "midsole", "classifier_frame": "dcm"}, "classifier_frame"),
    ],
)
def test_a_train_config_refuses_bad_values_by_name(change: dict[str, object], field: str) -> None:
    from robots.errors import InvalidConfigError

    with pytest.raises(InvalidConfigError) as refused:
        TrainConfig(**change)  # type: ignore[arg-type]
    assert refused.value.field == field, str(refused.value)


def test_the_lead_time_frame_defaults_to_what_the_feature_set_allows() -> None:

    assert TrainConfig(feature_set="sagittal").lead_time_frame == "midsole"
    assert TrainConfig().lead_time_frame == "dcm"


def test_a_training_set_without_falls_is_refused_for_what_it_lacks(small_dataset: Path) -> None:
    import dataclasses

    import pyarrow as pa

    from robots.errors import InvalidConfigError
    from tests.safety_monitor.conftest import SMALL

    dataset = load_dataset(small_dataset)
    safe = {int(e["episode_index"]) for e in dataset.episodes if not e["fell"]}
    rows = np.isin(dataset.table.column("episode_index").to_numpy(), sorted(safe))
    only_safe = dataclasses.replace(
        dataset,
        episodes=[e for e in dataset.episodes if int(e["episode_index"]) in safe],
        table=dataset.table.filter(pa.array(rows)),
    )
    with pytest.raises(InvalidConfigError, match="no falling") as refused:
        train(only_safe, dataclasses.replace(SMALL, test_count=2), log=None)
    assert refused.value.field == "data"


def test_the_regressor_has_its_own_architecture_members_and_schedule(
    small_dataset: Path, trained: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The regressor is built and trained as configured, apart from the lead-time classifier: its
    members merged into one network as wide as all of them (one member saved as trained), its own
    epochs and learning-rate schedule; the lead-time classifier's schedule its own (constant by
    default)."""
    import dataclasses

    import safety_monitor.learning.train as train_module
    from tests.safety_monitor.conftest import SMALL

    shipped = load_predictor(trained).regressor_config
    k = SMALL.regressor_members
    assert (shipped.filters, shipped.hidden) == (k * SMALL.regressor_filters, k * SMALL.regressor_hidden)
    calls: list[tuple[int, int, str]] = []
    fit = train_module._fit

    def recording_fit(
        net: Cnn1d, x: np.ndarray, y: np.ndarray, loss_fn: Any, epochs: int, *args: Any, **kw: Any
    ) -> None:
        outputs = net.fc2.out_features if isinstance(net, Cnn1d) else 0  # the logistic baseline: a Linear
        calls.append((outputs, epochs, kw.get("schedule", "constant")))
        fit(net, x, y, loss_fn, epochs, *args, **kw)

    monkeypatch.setattr(train_module, "_fit", recording_fit)
    for members, width, lead_schedule in ((2, (10, 14), "constant"), (1, (5, 7), "cosine")):
        calls.clear()
        config = dataclasses.replace(
            SMALL,
            regressor_filters=5,
            regressor_hidden=7,
            regressor_members=members,
            regressor_epochs=2,
            lead_members=2,
            lead_schedule=lead_schedule,
        )
        model, _ = train(load_dataset(small_dataset), config, log=None)
        assert (model.regressor_config.filters, model.regressor_config.hidden) == width
        assert model.regressor["conv.weight"].shape[0] == width[0]
        lead = model.lead_time_config
        assert (lead.filters, lead.hidden) == (2 * SMALL.lead_filters, 2 * SMALL.lead_hidden)
        # Outputs and epochs tell the networks apart: 3 intervals; 1 lead time (2 epochs) or fault logit (3)
        assert [c for c in calls if c[0] == 3] == [(3, SMALL.lead_time_epochs, lead_schedule)] * 2
        assert [c for c in calls if c[0] == 1 and c[1] == 2] == [(1, 2, "cosine")] * members


def test_the_cli_offers_the_schedules_that_training_knows() -> None:
    import argparse

    from safety_monitor.cli import build_parser
    from safety_monitor.learning.train import SCHEDULES

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for field in ("lead_schedule", "regressor_schedule"):
        action = next(a for a in sub.choices["train"]._actions if a.dest == field)
        assert tuple(action.choices) == SCHEDULES and action.default == getattr(TrainConfig(), field)  # type: ignore[arg-type]


def test_the_clis_architecture_defaults_are_trainings() -> None:
    from safety_monitor.cli import ARCHITECTURE_FLAGS, VAL_FRACTION

    defaults = TrainConfig()
    for flag, usual, _ in ARCHITECTURE_FLAGS:
        assert getattr(defaults, flag[2:].replace("-", "_")) == usual, flag
    assert defaults.val_fraction == VAL_FRACTION


def test_the_cosine_schedule_anneals_the_learning_rate_to_nothing() -> None:
    """Cosine: the first epoch at the configured rate (the same steps as constant), the last at
    almost none (the weights barely move), where constant keeps moving them."""
    from safety_monitor.learning.train import _fit

    rng = np.random.default_rng(0)
    x = rng.random((64, WINDOW, 3), dtype=np.float32)
    y = rng.random((64, 1), dtype=np.float32)
    config = TrainConfig(batch_size=16, learning_rate=1e-2, threads=1)
    moved: dict[str, list[float]] = {}
    first: dict[str, dict[str, torch.Tensor]] = {}
    for schedule in ("constant", "cosine"):
        torch.manual_seed(0)
        net = Cnn1d(CnnConfig(features=3, filters=4, hidden=8, outputs=1))
        before = [p.detach().clone() for p in net.parameters()]
        steps: list[float] = []

        def on_epoch(
            epoch: int,
            net: Cnn1d = net,
            steps: list[float] = steps,
            schedule: str = schedule,
            before: list[torch.Tensor] = before,
        ) -> None:
            now = [p.detach().clone() for p in net.parameters()]
            steps.append(float(sum((a - b).abs().sum() for a, b in zip(now, before, strict=True))))
            before[:] = now
            if epoch == 0:
                first[schedule] = {k: v.clone() for k, v in net.state_dict().items()}

        _fit(net, x, y, torch.nn.MSELoss(), 20, config, np.random.default_rng(1), on_epoch=on_epoch, schedule=schedule)
        moved[schedule] = steps
    for name, value in first["constant"].items():
        assert torch.equal(value, first["cosine"][name]), name
    assert moved["cosine"][-1] < 0.05 * moved["cosine"][0]
    assert moved["constant"][-1] > 0.2 * moved["constant"][0]


def test_classifier_members_are_merged_and_judged_as_one(small_dataset: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """classifier_members CNNs train for the classifier's epochs each; every epoch's checkpoint
    judges their merged network (the logit averaged), so the kept classifier is as wide as all of
    them and its threshold is the merged one's."""
    import dataclasses

    import safety_monitor.learning.train as train_module
    from safety_monitor.runtime.numpy_cnn import NumpyCnn
    from tests.safety_monitor.conftest import SMALL

    fits: list[int] = []
    fit, merge = train_module._fit, train_module.merge_members
    merged: list[int] = []

    def recording_fit(net: Any, x: np.ndarray, y: np.ndarray, loss_fn: Any, epochs: int, *a: Any, **kw: Any) -> None:
        if isinstance(net, Cnn1d) and net.fc2.out_features == 1 and epochs == SMALL.classifier_epochs:
            fits.append(net.conv.out_channels)
        fit(net, x, y, loss_fn, epochs, *a, **kw)

    def recording_merge(members: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        merged.append(len(members))
        return merge(members)

    monkeypatch.setattr(train_module, "_fit", recording_fit)
    monkeypatch.setattr(train_module, "merge_members", recording_merge)
    config = dataclasses.replace(SMALL, classifier_members=2, lead_members=1, regressor_members=1, regressor_epochs=2)
    model, _ = train(load_dataset(small_dataset), config, log=None)
    assert fits == [SMALL.filters] * 2  # two members of the configured width
    assert merged.count(2) >= SMALL.classifier_epochs  # each epoch's two members, merged
    assert (model.classifier_config.filters, model.classifier_config.hidden) == (2 * SMALL.filters, 2 * SMALL.hidden)
    assert model.training["config"]["classifier_members"] == 2  # type: ignore[index]
    # The kept threshold is the merged network's own: the validation rule holds for it.
    x = np.zeros((1, model.window, model.classifier_config.features), dtype=np.float32)
    assert np.isfinite(NumpyCnn(model.classifier, model.window)(x)).all()


def test_a_kept_classifier_is_the_models_and_its_threshold_only_rises(small_dataset: Path, trained: Path) -> None:
    """``classifier_from`` keeps the model's classifier and scaler bit for bit and trains the
    lead-time components anew; its threshold is the model's, raised until no safe trajectory of
    the training and validation splits alarms over its whole length, never lowered."""
    import dataclasses

    from robots.errors import InvalidConfigError
    from safety_monitor.learning.calibrate import add_false_alarm_curve
    from safety_monitor.learning.train import calibration_threshold, check_kept_sets
    from safety_monitor.runtime.numpy_cnn import fault_probability
    from safety_monitor.runtime.scaler import MinMaxScaler
    from tests.safety_monitor.conftest import SMALL

    trained_model = load_predictor(trained)
    # A scaler that training on this set would not give: kept, not fitted again.
    scaler = trained_model.classifier_scaler
    wider = MinMaxScaler(scaler.minimum - 0.1 * scaler.span, scaler.maximum + 0.1 * scaler.span)
    base = dataclasses.replace(trained_model, classifier_scaler=wider)
    dataset = load_dataset(small_dataset)
    quick = dataclasses.replace(SMALL, classifier_epochs=1, lead_time_epochs=1, regressor_epochs=1)
    config = dataclasses.replace(quick, filters=3, hidden=5, classifier_members=2)  # overridden: the model's
    low, high = dataclasses.replace(base, threshold=0.5), dataclasses.replace(base, threshold=0.999999)
    kept, split = train(dataset, config, log=None, classifier_from=low)
    for key, value in base.classifier.items():
        np.testing.assert_array_equal(kept.classifier[key], value, err_msg=key)
    assert kept.classifier_config == base.classifier_config
    np.testing.assert_array_equal(kept.classifier_scaler.minimum, wider.minimum)
    np.testing.assert_array_equal(kept.classifier_scaler.maximum, wider.maximum)
    assert any(not np.array_equal(kept.regressor[k], base.regressor[k]) for k in base.regressor)  # trained anew
    seen = [e for e in (*split["train"], *split["val"]) if not e.fell]
    needed = calibration_threshold(base.classifier, wider, seen, None, False)
    assert needed > 0.5 and kept.threshold == needed  # raised to what the safe trajectories need
    assert kept.training["validation_threshold"] == needed
    w = make_windows(seen, from_fault=False)
    p = fault_probability(kept.classifier, kept.classifier_scaler.transform(w.x))
    assert all(a is None for a in first_alarms(p, w.end_time_s, w.episode, len(seen), kept.threshold))
    assert train(dataset, config, log=None, classifier_from=high)[0].threshold == 0.999999  # never lowered
    record, used = kept.training["classifier_from"], kept.training["config"]
    assert isinstance(record, dict) and isinstance(used, dict)
    assert record["dataset_fingerprint"] == base.dataset_fingerprint and record["threshold"] == 0.5
    assert (used["filters"], used["hidden"], used["classifier_members"]) == (
        base.classifier_config.filters,
        base.classifier_config.hidden,
        1,
    )
    assert kept.training["kept_epoch"] is None and kept.training["history"] == []
    assert kept.false_alarm_curve is not None and max(kept.false_alarm_curve.threshold) <= kept.threshold
    # Its lead-time frame may change (those components are new); what the classifier reads may not.
    other = train(dataset, dataclasses.replace(quick, lead_time_frame="midsole"), log=None, classifier_from=base)[0]
    assert other.lead_time_frame == "midsole" and other.classifier_frame == base.classifier_frame
    for change, field in (
        ({"feature_set": "sagittal", "lead_time_frame": "midsole"}, "feature_set"),
        ({"subtract_initial": True, "lead_time_frame": "midsole"}, "subtract_initial"),  # (not with dcm)
        ({"classifier_frame": "dcm"}, "classifier_frame"),
    ):
        with pytest.raises(InvalidConfigError) as err:
            train(dataset, dataclasses.replace(SMALL, **change), log=None, classifier_from=base)  # type: ignore[arg-type]
        assert err.value.field == field
    with pytest.raises(InvalidConfigError) as err:
        train(dataset, SMALL, log=None, init=base, classifier_from=base)
    assert err.value.field == "classifier_from"
    # Its own training set held out otherwise would test it on episodes it trained on.
    for change, field in (({"seed": 1}, "seed"), ({"threshold_on_training": True}, "threshold_on_training")):
        with pytest.raises(InvalidConfigError) as err:
            train(dataset, dataclasses.replace(quick, **change), log=None, classifier_from=base)  # type: ignore[arg-type]
        assert err.value.field == field
    with pytest.raises(InvalidConfigError) as err:
        check_kept_sets(base, "another set", [], [("cal", base.dataset_fingerprint)])
    assert err.value.field == "calibration"
    with pytest.raises(InvalidConfigError, match="kept from another model"):
        add_false_alarm_curve(kept, dataset)


def test_train_refuses_what_is_not_a_data_set_model_or_config_before_it_reads_them(
    small_dataset: Path, trained: Path
) -> None:
    """A path for the data set or the model, or a dict for the config, raised AttributeErrors
    naming no field ({} even trained on the defaults)."""
    from robots.errors import InvalidConfigError
    from safety_monitor.runtime.predictor_files import load_predictor

    model, dataset = load_predictor(trained), load_dataset(small_dataset)
    for kwargs, field in (
        ({"dataset": str(small_dataset), "init": model}, "data"),
        ({"dataset": str(small_dataset), "classifier_from": model}, "data"),
        ({"dataset": dataset, "init": str(trained)}, "init"),
        ({"dataset": dataset, "classifier_from": str(trained)}, "classifier_from"),
        ({"dataset": dataset, "config": {}}, "config"),
        ({"dataset": dataset, "config": {"seed": 1}}, "config"),
    ):
        with pytest.raises(InvalidConfigError) as refused:
            train(log=None, progress=False, **kwargs)  # type: ignore[arg-type]
        assert refused.value.field == field, kwargs
    with pytest.raises(InvalidConfigError) as refused:
        TrainConfig(feature_set=["omni"])  # type: ignore[arg-type]
    assert refused.value.field == "feature_set"


def test_calibration_sets_may_come_from_a_generator(small_dataset: Path, tmp_path: Path) -> None:
    """A one-shot iterable was read up by its check and found empty after the classifier's
    epochs: a bare ValueError from a zip."""
    import pyarrow.parquet as pq

    from safety_monitor.data.dataset import file_sha256

    other = tmp_path / "other"  # the same episodes under another fingerprint
    shutil.copytree(small_dataset, other)
    info = json.loads((other / "meta" / "info.json").read_text())
    for shard in info["shards"]:
        pq.write_table(pq.read_table(other / "data" / shard), other / "data" / shard, compression="gzip")
        info["shard_sha256"][shard] = file_sha256(other / "data" / shard)
    (other / "meta" / "info.json").write_text(json.dumps(info))
    sets = (pair for pair in [("other", load_dataset(other))])
    model, _ = train(load_dataset(small_dataset), SMALL, log=None, progress=False, calibration=sets)
    assert [c["name"] for c in model.training["calibration"]] == ["other"]  # type: ignore[union-attr,index]


def test_a_threshold_no_safe_trajectory_stays_under_is_refused_before_the_lead_time_networks(
    small_dataset: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A safe validation window at probability 1 gave every epoch a threshold over 1: the model
    trained on, could never alarm, and saving refused it after all the training and evaluation."""
    import safety_monitor.learning.train as train_module
    from robots.errors import InvalidConfigError

    monkeypatch.setattr(train_module, "checkpoint_threshold", lambda parts: float(np.nextafter(1.0, 2.0)))
    with pytest.raises(InvalidConfigError, match="probability 1") as refused:
        train(load_dataset(small_dataset), SMALL, log=None, progress=False)
    assert refused.value.field == "data"
