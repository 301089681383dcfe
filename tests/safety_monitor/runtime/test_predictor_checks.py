"""Model directories are checked whole on load: every corruption a refusal that names the field."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from robots import TALOS
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.monitor import FallMonitor
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.runtime.predictor_checks import PredictorCheckError
from safety_monitor.runtime.predictor_files import PredictorFileError, load_predictor
from safety_monitor.runtime.scaler import MinMaxScaler

SHIPPED = pretrained_dir("talos")


def _copy(tmp_path: Path) -> Path:
    target = tmp_path / "model"
    shutil.copytree(SHIPPED, target, dirs_exist_ok=True)
    return target


def _edit_json(directory: Path, change: Callable[[dict[str, Any]], None]) -> None:
    """An edit behind the content's checksum (dropped, as a user who edits the file on purpose
    would): the field checks' own refusals. The checksum's: test_an_edited_model_json_is_refused."""
    meta = json.loads((directory / "model.json").read_text())
    meta.pop("meta_sha256", None)
    change(meta)
    (directory / "model.json").write_text(json.dumps(meta))


def _edit_weights(directory: Path, change: Callable[[dict[str, np.ndarray]], None]) -> None:
    with np.load(directory / "weights.npz") as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez(directory / "weights.npz", **arrays)
    # As whoever wrote the file would: the checksum made anew, so the content checks are reached.
    _edit_json(directory, _set("weights_sha256", _digest(directory)))


def _digest(directory: Path) -> str:
    return hashlib.sha256((directory / "weights.npz").read_bytes()).hexdigest()


def _set(path: str, value: object) -> Callable[[dict[str, Any]], None]:
    def change(meta: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = meta
        for part in parents:
            node = node[part]
        node[last] = value

    return change


def _first(path: str, value: object) -> Callable[[dict[str, Any]], None]:
    """The list at ``path`` with its first element set to ``value``."""

    def change(meta: dict[str, Any]) -> None:
        node = meta
        for part in path.split("."):
            node = node[part]
        node[0] = value  # type: ignore[index]

    return change


def _both_first(scaler: str, low: float, high: float) -> Callable[[dict[str, Any]], None]:
    """The scaler at ``scaler`` with its first feature's min and max set to ``low``, ``high``."""

    def change(meta: dict[str, Any]) -> None:
        node = meta
        for part in scaler.split("."):
            node = node[part]
        node["min"][0], node["max"][0] = low, high

    return change


def _drop(path: str) -> Callable[[dict[str, Any]], None]:
    def change(meta: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = meta
        for part in parents:
            node = node[part]
        del node[last]

    return change


def _equal_scaler(path: str) -> Callable[[dict[str, Any]], None]:
    def change(meta: dict[str, Any]) -> None:
        node = meta
        for part in path.split("."):
            node = node[part]
        node["max"] = list(node["min"])

    return change


JSON_CASES = [
    (_set("classifier.threshold", 2.0), "classifier.threshold"),  # would never alarm
    (_set("classifier.threshold", 0.0), "classifier.threshold"),  # would alarm before any push
    (_set("classifier.threshold", float("nan")), "classifier.threshold"),
    (_set("classifier.threshold", "0.5"), "classifier.threshold"),
    (_drop("classifier.threshold"), "classifier.threshold"),
    (_set("sample_rate_hz", -40.0), "sample_rate_hz"),
    (_set("sample_rate_hz", 1e9), "sample_rate_hz"),
    (_set("window", 9), "classifier.architecture.window"),  # the networks were built for 10
    (_set("window", 10.5), "window"),
    (_drop("robot"), "robot"),
    (_set("lead_time.horizon_s", float("inf")), "lead_time.horizon_s"),
    (_set("lead_time.interval_offsets", [0.0, float("nan"), 0.0]), "lead_time.interval_offsets"),
    (_set("lead_time.interval_offsets", [0.0, 1.0]), "interval_offsets"),
    (_set("lead_time.interval_offsets", [0.0, True, 0.0]), "interval_offsets"),  # true read as 1
    (_set("classifier.threshold", True), "classifier.threshold"),
    (_set("sample_rate_hz", True), "sample_rate_hz"),
    (_set("lead_time.features", ["com_x_m"] * 43), "features"),  # not the library's lead-time features
    (_set("baselines.logistic_threshold", 7.0), "baselines.logistic_threshold"),
    (_set("baselines.com_height", None), "baselines.com_height"),
    (_set("classifier.scaler.min", [0.0] * 3), "classifier.scaler.min"),
    (_set("lead_time.scaler.max", ["x"] * 42), "lead_time.scaler.max"),
    (_set("classifier.architecture.filters", 17), "classifier/conv.weight"),
    (_set("lead_time.classifier_architecture.outputs", 2), "lead_time.classifier_architecture.outputs"),
    (_set("lead_time.regressor_architecture.kernel", "3"), "lead_time.regressor_architecture"),
    (_set("lead_time.regressor_architecture.surprise", 3), "lead_time.regressor_architecture"),
    (_equal_scaler("classifier.scaler"), "classifier.scaler.max"),  # every input scaled by 1: garbage out
    (_set("lead_time.intervals_s", "x"), "lead_time.intervals_s"),
    (_set("lead_time.intervals_s", [[0.0, 2.0], [1.0, 2.0], [2.0, 3.0]]), "lead_time.intervals_s"),
    # JSON holds integers past a float's range: an OverflowError naming nothing, before.
    (_set("classifier.threshold", 10**400), "classifier.threshold"),
    (_set("sample_rate_hz", 10**400), "sample_rate_hz"),
    (_set("sample_rate_hz", 1e-300), "sample_rate_hz"),  # a monitor that warms up for ever
    (_set("sample_rate_hz", 0.5), "sample_rate_hz"),
    # A field the format does not have: a typo would load and run on the saved value.
    (_set("classifier.thresold", 0.5), "classifier.thresold"),
    (_set("lead_time.horizon", 3.0), "lead_time.horizon"),
    (_set("threshold", 0.5), "threshold"),
    (_set("lead_time.interval_offsets", [0.0, 10**400, 0.0]), "interval_offsets"),
    (_first("classifier.scaler.min", 10**400), "classifier.scaler.min"),
    # Bounds finite as float32 whose span is not: -3e38 to 3e38 overflows (every input scaled to
    # 0), 0 to 1e-44 is subnormal (every probability NaN); both loaded.
    (_both_first("classifier.scaler", -3e38, 3e38), "classifier.scaler.max"),
    (_both_first("lead_time.scaler", 0.0, 1e-44), "lead_time.scaler.max"),
    # The checksums switched off: a null meta_sha256 as if deleted, weights_sha256 null or absent
    # in the format this library writes (altered weights loaded unchecked).
    (_set("meta_sha256", None), "meta_sha256"),
    (_set("weights_sha256", None), "weights_sha256"),
    (_drop("weights_sha256"), "weights_sha256"),
]


@pytest.mark.parametrize(("change", "field"), JSON_CASES, ids=[f for _, f in JSON_CASES])
def test_a_corrupt_model_json_is_refused_naming_the_field(
    tmp_path: Path, change: Callable[[dict[str, Any]], None], field: str
) -> None:
    directory = _copy(tmp_path)
    _edit_json(directory, change)
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == field, str(refused.value)
    assert str(directory) in str(refused.value) or "model.json" in str(refused.value)


def _cut_channel(arrays: dict[str, np.ndarray]) -> None:
    arrays["classifier/conv.weight"] = arrays["classifier/conv.weight"][:, :-1]


def _nan(key: str) -> Callable[[dict[str, np.ndarray]], None]:
    def change(arrays: dict[str, np.ndarray]) -> None:
        arrays[key] = arrays[key].copy()
        arrays[key].flat[0] = np.nan

    return change


def _past_float32(key: str) -> Callable[[dict[str, np.ndarray]], None]:
    """A float64 weight finite as stored and infinite in the float32 the network runs in."""

    def change(arrays: dict[str, np.ndarray]) -> None:
        arrays[key] = arrays[key].astype(np.float64)
        arrays[key].flat[0] = 1e39

    return change


def _as(key: str, dtype: str) -> Callable[[dict[str, np.ndarray]], None]:
    def change(arrays: dict[str, np.ndarray]) -> None:
        arrays[key] = arrays[key].astype(dtype)

    return change


WEIGHT_CASES = [
    (_cut_channel, "classifier/conv.weight"),  # 30 -> 29 input channels
    (_nan("classifier/fc2.bias"), "classifier/fc2.bias"),
    (_nan("lead_time_classifier/fc1.weight"), "lead_time_classifier/fc1.weight"),
    (_as("regressor/conv.weight", "int32"), "regressor/conv.weight"),
    (_past_float32("classifier/fc2.bias"), "classifier/fc2.bias"),
    (_past_float32("regressor/fc2.bias"), "regressor/fc2.bias"),
    (_as("classifier/fc1.bias", "bool"), "classifier/fc1.bias"),
    (_as("classifier/fc2.bias", "float16"), "classifier/fc2.bias"),  # half precision, rounded silently
    (lambda a: a.pop("lead_time_classifier/fc2.weight"), "lead_time_classifier/fc2.weight"),
    (lambda a: a.update({"classifier/extra": np.zeros(3, np.float32)}), "classifier/extra"),
    (lambda a: a.update({"backdoor": np.zeros(3, np.float32)}), "backdoor"),
    (lambda a: a.update({"logistic/weight": np.zeros((1, 299), np.float32)}), "logistic/weight"),
]


@pytest.mark.parametrize(("change", "field"), WEIGHT_CASES, ids=[f for _, f in WEIGHT_CASES])
def test_corrupt_weights_are_refused_naming_the_array(
    tmp_path: Path, change: Callable[[dict[str, np.ndarray]], None], field: str
) -> None:
    directory = _copy(tmp_path)
    _edit_weights(directory, change)
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == field, str(refused.value)


def test_a_weights_file_changed_after_saving_is_refused_by_its_checksum(tmp_path: Path) -> None:
    directory = _copy(tmp_path)
    with np.load(directory / "weights.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["classifier/fc2.bias"] = arrays["classifier/fc2.bias"] + np.float32(0.5)  # finite, right shape
    np.savez(directory / "weights.npz", **arrays)
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == "weights_sha256"


def test_a_truncated_or_foreign_weights_file_is_refused(tmp_path: Path) -> None:
    directory = _copy(tmp_path)
    payload = (directory / "weights.npz").read_bytes()
    (directory / "weights.npz").write_bytes(payload[: len(payload) // 2])
    _edit_json(directory, _set("weights_sha256", _digest(directory)))  # the parser's own refusal, behind the checksum
    with pytest.raises(PredictorFileError, match="not a readable") as refused:
        load_predictor(directory)
    assert refused.value.field == "weights"
    (directory / "weights.npz").write_text("not a zip")
    _edit_json(directory, _set("weights_sha256", _digest(directory)))
    with pytest.raises(PredictorFileError, match="not a readable") as refused:
        load_predictor(directory)
    assert refused.value.field == "weights"
    (directory / "model.json").write_text("[1, 2]")
    with pytest.raises(PredictorFileError, match="JSON object") as refused:
        load_predictor(directory)
    assert refused.value.field == "model"


def test_a_broken_predictor_in_memory_is_refused_at_construction() -> None:
    model = load_predictor(SHIPPED)
    model.threshold = 1.5
    with pytest.raises(PredictorCheckError) as refused:
        FallMonitor(model, TALOS)
    assert refused.value.field == "classifier.threshold"
    model = load_predictor(SHIPPED)
    model.regressor = {**model.regressor, "fc1.bias": np.zeros(5, np.float32)}
    with pytest.raises(PredictorCheckError) as refused:
        FallMonitor(model, TALOS)
    assert refused.value.field == "regressor/fc1.bias"


def test_the_shipped_models_pass() -> None:
    for name in ("talos", "g1", "talos-sagittal"):
        load_predictor(pretrained_dir(name))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    key=st.sampled_from(sorted(np.load(SHIPPED / "weights.npz").files)),
    index=st.integers(min_value=0),
    value=st.one_of(st.just(float("nan")), st.just(float("inf")), st.just(-float("inf"))),
    reshape=st.booleans(),
)
def test_any_non_finite_or_reshaped_weight_is_refused(
    tmp_path_factory: pytest.TempPathFactory, key: str, index: int, value: float, reshape: bool
) -> None:
    directory = _copy(tmp_path_factory.mktemp("model"))

    def change(arrays: dict[str, np.ndarray]) -> None:
        a = arrays[key].copy()
        if reshape:
            a = a.reshape(-1)[: max(a.size - 1, 0)]
        else:
            a.flat[index % a.size] = value
        arrays[key] = a

    _edit_weights(directory, change)
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == key


# What a corrupted model.json may change and still load: records that decide nothing.
_RECORDS = ("dataset_fingerprint", "training", "metrics")


def _same_decisions(directory: Path, shipped: FallPredictor) -> None:
    """Every field of the model in ``directory`` that the monitor's verdicts read is the shipped
    model's; a changed robot name is refused where the model is loaded for its robot."""
    model = load_predictor(directory)
    for f in dataclasses.fields(FallPredictor):
        ours, theirs = getattr(model, f.name), getattr(shipped, f.name)
        if f.name in _RECORDS:
            continue
        if f.name == "robot" and ours != theirs:
            with pytest.raises(PredictorFileError) as refused:
                load_predictor(directory, robot=theirs)
            assert refused.value.field == "robot"
        elif f.name == "false_alarm_curve" and ours is not None and theirs is not None:
            # Its source is a label; the rates, thresholds and count decide.
            assert (ours.fpr, ours.threshold, ours.safe_trajectories) == (
                theirs.fpr,
                theirs.threshold,
                theirs.safe_trajectories,
            )
        elif isinstance(theirs, dict) and theirs and isinstance(next(iter(theirs.values())), np.ndarray):
            assert ours.keys() == theirs.keys(), f.name
            for key in theirs:
                np.testing.assert_array_equal(ours[key], theirs[key], err_msg=f"{f.name}.{key}")
        elif isinstance(theirs, MinMaxScaler):
            np.testing.assert_array_equal(ours.minimum, theirs.minimum, err_msg=f.name)
            np.testing.assert_array_equal(ours.span, theirs.span, err_msg=f.name)
        else:
            assert ours == theirs, f.name


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _copy(tmp_path_factory.mktemp("scratch"))


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    name=st.sampled_from(("weights.npz", "model.json")),
    offset=st.floats(0.0, 1.0, exclude_max=True),
    how=st.sampled_from(("flip", "truncate", "append", "zero")),
)
def test_any_corrupted_model_file_is_refused_whole(scratch: Path, name: str, offset: float, how: str) -> None:
    path = scratch / name
    original = (SHIPPED / name).read_bytes()
    k = int(offset * len(original))
    corrupted = {
        "flip": original[:k] + bytes([original[k] ^ 0x5A]) + original[k + 1 :],
        "truncate": original[:k],
        "append": original + b"\x00garbage",
        "zero": original[:k] + bytes(min(64, len(original) - k)) + original[k + 64 :],
    }[how]
    assume(corrupted != original)  # zeros written over zeros change nothing
    path.write_bytes(corrupted)
    try:
        if name == "model.json":
            # JSON edits can land in free text (a metric's name): refused or loaded, never garbage.
            try:
                load_predictor(scratch)
            except PredictorFileError:
                return
            _same_decisions(scratch, load_predictor(SHIPPED))
        else:
            with pytest.raises(PredictorFileError):  # the checksum sees every byte
                load_predictor(scratch)
    finally:
        path.write_bytes(original)


def _curve(change: Callable[[dict[str, Any]], None]) -> Callable[[dict[str, Any]], None]:
    def edit(meta: dict[str, Any]) -> None:
        change(meta["classifier"]["false_alarm_curve"])

    return edit


def _above_threshold(curve: dict[str, Any]) -> None:
    curve["threshold"][0] = 0.99999


CURVE = "classifier.false_alarm_curve"
CURVE_CASES = [
    (_curve(lambda c: c["threshold"].reverse()), f"{CURVE}.threshold", "must not rise"),
    (_curve(_above_threshold), f"{CURVE}.threshold", "above the classifier's threshold"),
    (_curve(lambda c: c["threshold"].__setitem__(-1, 0.0)), f"{CURVE}.threshold", "outside"),
    (_curve(lambda c: c["fpr"].__setitem__(0, 0.0)), f"{CURVE}.fpr", "outside"),
    (_curve(lambda c: c["fpr"].__setitem__(-1, 1.0)), f"{CURVE}.fpr", "outside"),
    (_curve(lambda c: c["fpr"].reverse()), f"{CURVE}.fpr", "must increase"),
    (_curve(lambda c: c["fpr"].pop()), CURVE, "as many thresholds as rates"),
    (_curve(lambda c: c.pop("source")), CURVE, "must hold source"),
    (_curve(lambda c: c.__setitem__("surprise", 1)), CURVE, "must hold source"),
    (_curve(lambda c: c.__setitem__("safe_trajectories", 0)), f"{CURVE}.safe_trajectories", "positive"),
    (_curve(lambda c: c.__setitem__("safe_trajectories", 12.5)), f"{CURVE}.safe_trajectories", "must be a int"),
    (_curve(lambda c: c["threshold"].__setitem__(3, "0.5")), f"{CURVE}.threshold", "list of numbers"),
    (_curve(lambda c: c["threshold"].__setitem__(3, float("nan"))), f"{CURVE}.threshold", "finite"),
    (_curve(lambda c: c["fpr"].__setitem__(3, 10**400)), f"{CURVE}.fpr", "too large"),
    (_set(CURVE, [0.1, 0.5]), CURVE, "must be a dict"),
]


@pytest.mark.parametrize(
    ("change", "field", "message"), CURVE_CASES, ids=[f"{f}-{k}" for k, (_, f, _) in enumerate(CURVE_CASES)]
)
def test_a_corrupt_false_alarm_curve_is_refused_naming_the_field(
    tmp_path: Path, change: Callable[[dict[str, Any]], None], field: str, message: str
) -> None:
    """A curve that would hand a fallback a threshold meaning another rate is refused whole."""
    directory = tmp_path / "g1"
    shutil.copytree(pretrained_dir("g1"), directory)
    _edit_json(directory, change)
    with pytest.raises(PredictorFileError, match=message) as refused:
        load_predictor(directory)
    assert refused.value.field == field, str(refused.value)


def test_a_format_4_file_reads_without_a_curve_and_a_5_file_must_hold_a_well_formed_one(tmp_path: Path) -> None:
    directory = tmp_path / "g1"
    shutil.copytree(pretrained_dir("g1"), directory)
    assert load_predictor(directory).false_alarm_curve is not None
    _edit_json(directory, _drop(CURVE))
    assert load_predictor(directory).false_alarm_curve is None  # optional: a model made without one
    _edit_json(directory, _set("format", "safety-monitor-model/4"))  # format 4 had none
    assert load_predictor(directory).false_alarm_curve is None


@pytest.mark.parametrize(
    "change",
    [
        _set("classifier.threshold", 0.99),  # a valid threshold, not the model's
        _set("lead_time.interval_offsets", [0.0, 0.5, 0.0]),
        _set("robot", "g1"),
        _set("metrics", {}),
    ],
)
def test_an_edited_model_json_is_refused(tmp_path: Path, change: Callable[[dict[str, Any]], None]) -> None:
    """Any value changed after saving, even one every field check accepts (a scaler's bound, a
    threshold in range), no longer matches meta_sha256; whitespace and key order do not matter;
    without the key (an edit on purpose, or a file saved before it) the field checks decide."""
    directory = _copy(tmp_path)
    meta = json.loads((directory / "model.json").read_text())
    (directory / "model.json").write_text(json.dumps(meta, indent=4, sort_keys=True))  # reformatted only
    load_predictor(directory)
    change(meta)
    (directory / "model.json").write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == "meta_sha256"
    meta.pop("meta_sha256")
    (directory / "model.json").write_text(json.dumps(meta))
    if meta["robot"] == "talos":
        load_predictor(directory)  # accepted on its fields


def test_a_scaler_bound_edited_in_range_is_refused_by_the_checksum(tmp_path: Path) -> None:
    directory = _copy(tmp_path)
    meta = json.loads((directory / "model.json").read_text())
    meta["classifier"]["scaler"]["max"][3] = meta["classifier"]["scaler"]["min"][3]  # one feature constant
    (directory / "model.json").write_text(json.dumps(meta))
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == "meta_sha256"


def test_a_predictor_is_not_saved_onto_a_file(tmp_path: Path) -> None:
    """A path that names a file: refused naming the directory (a bare FileExistsError before)."""
    from safety_monitor.runtime.predictor_files import save_predictor

    target = tmp_path / "model"
    target.write_text("not a directory")
    with pytest.raises(PredictorFileError) as refused:
        save_predictor(load_predictor(SHIPPED), target)
    assert refused.value.field == "directory"
    assert target.read_text() == "not a directory"


@pytest.mark.parametrize(
    ("shipped", "change", "field"),
    [
        # Format 3 is read as midsole: a frame written into one was ignored without a word.
        ("talos-sagittal", _set("classifier.frame", "dcm"), "classifier.frame"),
        ("talos-sagittal", _set("lead_time.frame", "dcm"), "lead_time.frame"),
        ("talos-sagittal", _set("classifier.thresold", 0.5), "classifier.thresold"),  # a typo
        # A current file relabelled 4: its curve is no field of 4 (read without one before).
        ("talos", _set("format", "safety-monitor-model/4"), "classifier.false_alarm_curve"),
    ],
    ids=["3-classifier-frame", "3-lead-frame", "3-typo", "5-as-4"],
)
def test_an_older_format_holding_a_field_it_did_not_have_is_refused(
    tmp_path: Path, shipped: str, change: Callable[[dict[str, Any]], None], field: str
) -> None:
    directory = tmp_path / "model"
    shutil.copytree(pretrained_dir(shipped), directory)
    load_predictor(directory)  # as shipped
    _edit_json(directory, change)
    with pytest.raises(PredictorFileError) as refused:
        load_predictor(directory)
    assert refused.value.field == field, str(refused.value)
    assert "is no field of safety-monitor-model/" in str(refused.value)
