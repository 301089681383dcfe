"""A model directory's files written as a set (a failed save leaves the model before, and its
report), and its baselines' thresholds refused by name where they are not exactly the rules'."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import shutil
from pathlib import Path

import pytest

from safety_monitor.learning.baselines import RULES
from safety_monitor.learning.report import rewrite_report
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.predictor_files import PredictorFileError, load_predictor, save_predictor


def _copy(trained: Path, tmp_path: Path) -> Path:
    """A model directory of its own, with a report that describes its model."""
    directory = shutil.copytree(trained, tmp_path / "m")
    (directory / "report.md").write_text("the report of the model saved first\n")
    (directory / "report.json").write_text("{}")
    return directory


def _contents(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def _fill_the_disk_at_model_json(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every write of a file named like model.json fails as on a full disk."""
    write_bytes = Path.write_bytes

    def full_disk(path: Path, payload: bytes) -> int:
        if "model.json" in path.name:
            raise OSError(errno.ENOSPC, "No space left on device")
        return write_bytes(path, payload)

    monkeypatch.setattr(Path, "write_bytes", full_disk)


def test_a_save_that_cannot_write_model_json_leaves_the_model_before(
    trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """weights.npz was replaced, then model.json's write failed (a full disk): the folder held
    the new weights beside the old model.json, no model at all, and the error was a raw OSError."""
    directory = _copy(trained, tmp_path)
    before = _contents(directory)
    model = load_predictor(directory)
    other = dataclasses.replace(model, threshold=(model.threshold + 1.0) / 2)  # its report would go
    _fill_the_disk_at_model_json(monkeypatch)
    with pytest.raises(PredictorFileError) as refused:
        save_predictor(other, directory)
    monkeypatch.undo()
    assert refused.value.field == "directory" and "No space left" in str(refused.value)
    assert _contents(directory) == before  # no temporary left, the report kept
    assert load_predictor(directory).threshold == model.threshold


def test_a_save_whose_last_rename_fails_puts_the_model_before_back(
    trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    directory = _copy(trained, tmp_path)
    before = _contents(directory)
    model = load_predictor(directory)
    replace, failed = os.replace, list[object]()

    def refuse_model_json_once(src: object, dst: object) -> None:
        if Path(str(dst)).name == "model.json" and not failed:
            failed.append(dst)
            raise OSError(errno.EIO, "Input/output error")
        replace(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "replace", refuse_model_json_once)
    with pytest.raises(PredictorFileError):
        save_predictor(dataclasses.replace(model, threshold=(model.threshold + 1.0) / 2), directory)
    monkeypatch.undo()
    assert failed and _contents(directory) == before
    assert load_predictor(directory).threshold == model.threshold


def test_a_saved_model_takes_the_report_of_the_model_before_with_it(trained: Path, tmp_path: Path) -> None:
    directory = _copy(trained, tmp_path)
    model = load_predictor(directory)
    save_predictor(model, directory)  # the same model: its report still describes it
    assert (directory / "report.md").exists()
    save_predictor(dataclasses.replace(model, threshold=(model.threshold + 1.0) / 2), directory)
    assert sorted(p.name for p in directory.iterdir()) == ["model.json", "weights.npz"]


def test_a_rewritten_report_is_written_whole_or_not_at_all(
    trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """report.md and report.json were replaced, then model.json's metrics failed to follow."""
    directory = _copy(trained, tmp_path)
    before = _contents(directory)
    _fill_the_disk_at_model_json(monkeypatch)
    with pytest.raises(PredictorFileError) as refused:
        rewrite_report(directory, {}, "Table I - none\n", "safety-monitor evaluate ...", "# talos\n")
    monkeypatch.undo()
    assert refused.value.field == "report" and _contents(directory) == before


@pytest.mark.parametrize("format_", ["safety-monitor-model/5", "safety-monitor-model/4"])
@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda b: b.update(capture_pont=b.pop("capture_point")), "baselines.capture_pont"),
        (lambda b: b.pop("zmp_margin"), "baselines.zmp_margin"),
        (lambda b: b.update(step_rule=0.1), "baselines.step_rule"),
    ],
    ids=["renamed", "missing", "unknown"],
)
def test_a_model_json_whose_baselines_are_not_the_rules_is_refused_by_name(
    trained: Path, tmp_path: Path, format_: str, edit: object, field: str
) -> None:
    """A renamed baselines.capture_point loaded, and evaluate then died on a KeyError."""
    directory = shutil.copytree(trained, tmp_path / "m")
    path = directory / "model.json"
    meta = json.loads(path.read_text())
    edit(meta["baselines"])  # type: ignore[operator]
    meta["format"] = format_
    if format_ == "safety-monitor-model/4":
        meta["classifier"].pop("false_alarm_curve", None)  # no field of format 4
    del meta["meta_sha256"]  # an edited file, loaded on purpose
    path.write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == field and field in str(refused.value)


@pytest.mark.parametrize(
    ("baselines", "field"),
    [
        (lambda b: {"capture_pont" if k == "capture_point" else k: v for k, v in b.items()}, "baselines.capture_pont"),
        (lambda b: {k: v for k, v in b.items() if k != "com_height"}, "baselines.com_height"),
    ],
    ids=["renamed", "missing"],
)
def test_a_model_whose_baselines_are_not_the_rules_is_not_saved(
    trained: Path, tmp_path: Path, baselines: object, field: str
) -> None:
    model = load_predictor(trained)
    bad = dataclasses.replace(model, baseline_thresholds=baselines(model.baseline_thresholds))  # type: ignore[operator]
    with pytest.raises(PredictorFileError) as refused:
        save_predictor(bad, tmp_path / "m")
    assert refused.value.field == field and not (tmp_path / "m").exists()


def test_the_runtimes_baseline_rules_are_learnings_and_every_shipped_model_has_them() -> None:
    from safety_monitor.runtime.predictor_checks import BASELINE_RULES

    assert tuple(RULES) == BASELINE_RULES
    for robot in ("talos", "talos-sagittal", "g1"):
        assert set(load_predictor(pretrained_dir(robot)).baseline_thresholds) == set(RULES)


def test_a_save_into_a_new_folder_that_fails_leaves_no_half_model(
    trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The rollback put back the old files and removed the temporaries, but a new file renamed in
    with no old one to put back (weights.npz, into an empty folder) stayed: half a model."""
    model = load_predictor(trained)
    directory = tmp_path / "new"
    replace = os.replace

    def refuse_model_json(src: object, dst: object) -> None:
        if Path(str(dst)).name == "model.json":
            raise OSError(errno.ENOSPC, "No space left on device")
        replace(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "replace", refuse_model_json)
    with pytest.raises(PredictorFileError):
        save_predictor(model, directory)
    monkeypatch.undo()
    assert list(directory.iterdir()) == []
