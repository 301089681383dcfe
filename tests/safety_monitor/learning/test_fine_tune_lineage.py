"""A fine-tune starts from weights its parent trained on the parent's set: that set, like a kept
classifier's, is refused as a test or calibration set, and split only as the parent split it."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from models.features import FEATURE_SETS
from robots.errors import InvalidConfigError, SafetyMonitorError
from safety_monitor.cli import _refuse_kept_classifiers_sets, _refuse_what_calibrated_it, main
from safety_monitor.data.dataset import file_sha256, load_dataset
from safety_monitor.learning.calibrate import recalibrate
from safety_monitor.learning.train import check_kept_sets, classifier_record, fingerprint, train
from safety_monitor.learning.windows import episodes_from
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.runtime.predictor_files import load_predictor
from tests.safety_monitor.conftest import SMALL


def _same_episodes_other_bytes(source: Path, out: Path) -> Path:
    """A copy of the data set ``source`` whose shards are compressed otherwise: the same episodes
    under another fingerprint (another data set, as far as any check can tell)."""
    shutil.copytree(source, out)
    info_path = out / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    for shard in info["shards"]:
        path = out / "data" / shard
        pq.write_table(pq.read_table(path), path, compression="gzip")
        info["shard_sha256"][shard] = file_sha256(path)
    info_path.write_text(json.dumps(info, indent=1))
    return out


def _fine_tuned_from(parent: FallPredictor, record: object) -> FallPredictor:
    """A model trained on another set (nothing held out, no calibration), fine-tuned from ``record``."""
    training = {**parent.training, "fine_tuned_from": record, "classifier_from": None}
    training.update(test_episode_indices=[], calibration=[])
    return dataclasses.replace(parent, dataset_fingerprint="b" * 64, training=training)


def test_a_fine_tune_is_not_tested_on_its_parents_training_set(
    trained: Path,
    small_dataset: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """train --fine-tune on one set with --test the parent's training set was accepted, and the
    report counted every episode of it, most of which the starting weights were trained on."""
    import safety_monitor.learning.train as train_module

    def no_training(*args: object, **kwargs: object) -> None:
        raise AssertionError("trained before refusing")

    other = _same_episodes_other_bytes(small_dataset, tmp_path / "other")
    assert fingerprint(load_dataset(other)) != fingerprint(load_dataset(small_dataset))
    monkeypatch.setattr(train_module, "train", no_training)
    out = tmp_path / "m"
    command = ["train", "--data", str(other), "--fine-tune", str(trained), "--test", str(small_dataset)]
    assert main([*command, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"test set {small_dataset.name} is one the model to fine-tune" in err and not out.exists()


def test_a_fine_tuned_models_lineage_holds_its_parents_set(trained: Path, small_dataset: Path) -> None:
    """classifier_lineage followed training.classifier_from only: a model fine-tuned from one
    trained on small could be tested, calibrated, or split otherwise, on small."""
    parent, dataset = load_predictor(trained), load_dataset(small_dataset)
    small = fingerprint(dataset)
    assert parent.dataset_fingerprint == small
    recorded = parent.training["test_episode_indices"]
    assert isinstance(recorded, list)
    held_out = set(recorded)
    seen = [e for e in episodes_from(dataset, FEATURE_SETS[parent.feature_set].classifier) if e.index not in held_out]
    # A record as train writes it now, and one written before (the parent's fingerprint alone).
    for record in (classifier_record(parent), parent.dataset_fingerprint):
        child = _fine_tuned_from(parent, record)
        with pytest.raises(InvalidConfigError) as refused:
            check_kept_sets(child, small, seen[:3], [])
        assert refused.value.field == "seed"
        with pytest.raises(InvalidConfigError) as refused:
            check_kept_sets(child, "c" * 64, [], [("small", small)])
        assert refused.value.field == "calibration"
        with pytest.raises(SafetyMonitorError) as as_test:
            _refuse_kept_classifiers_sets(child, [("small", dataset)])
        assert as_test.value.field == "test" and "small" in str(as_test.value)
        with pytest.raises(SafetyMonitorError) as as_test:  # calibrate --test, evaluate --rewrite-report
            _refuse_what_calibrated_it(child, [("small", dataset)], "--test", "test")
        assert as_test.value.field == "test"
        with pytest.raises(InvalidConfigError, match="the model it was fine-tuned from was trained on"):
            recalibrate(child, [("small", dataset)])
    # Its parent's held-out split stays a test of the child (the parent never trained on it).
    test = [e for e in episodes_from(dataset, FEATURE_SETS[parent.feature_set].classifier) if e.index in held_out]
    check_kept_sets(_fine_tuned_from(parent, classifier_record(parent)), small, test, [])


def test_a_fine_tune_records_its_parent_and_splits_the_parents_set_as_the_parent(
    trained: Path, small_dataset: Path
) -> None:
    """On the parent's own set another seed would hold out episodes the parent trained on."""
    parent, dataset = load_predictor(trained), load_dataset(small_dataset)
    with pytest.raises(InvalidConfigError) as refused:
        train(dataset, dataclasses.replace(SMALL, seed=1), log=None, init=parent)
    assert refused.value.field == "seed" and "the model to fine-tune" in str(refused.value)
    quick = dataclasses.replace(SMALL, classifier_epochs=1, lead_time_epochs=1, regressor_epochs=1)
    tuned, _ = train(dataset, quick, log=None, init=parent)
    record = tuned.training["fine_tuned_from"]
    assert record == classifier_record(parent)
    assert (
        isinstance(record, dict) and record["training_test_episode_indices"] == tuned.training["test_episode_indices"]
    )


def test_no_classifier_of_the_lineage_is_kept_on_a_set_that_calibrated_it(trained: Path) -> None:
    """Training on the set that raised a kept classifier's threshold was accepted: its held-out
    split's safe trajectories had set that threshold (an FPR of 0 by construction)."""
    parent = load_predictor(trained)
    training = {**parent.training, "calibration": [{"name": "cal", "fingerprint": "c" * 64}]}
    calibrated = dataclasses.replace(parent, training=training)
    for what in ("its kept classifier", "the model to fine-tune"):
        with pytest.raises(InvalidConfigError, match="threshold raised on this data set") as refused:
            check_kept_sets(calibrated, "c" * 64, [], [], what)
        assert refused.value.field == "data"
    check_kept_sets(calibrated, "d" * 64, [], [])  # another set: fine
