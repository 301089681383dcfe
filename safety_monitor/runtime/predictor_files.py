"""The model directory: weights in ``weights.npz`` (plain arrays, no code), the rest in JSON.

``model.json`` holds the feature schema (names and order), window, sample rate, scalers,
thresholds, architecture, robot, dataset fingerprint, training record, metrics and library
version. Loading checks the format, the robot and the feature schema, and refuses a mismatch.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from models.features import FEATURE_SETS
from robots.errors import InvalidConfigError, SafetyMonitorError
from robots.numbers import is_number
from safety_monitor.atomic_write import fsync_path, is_temporary_name, temporary_path
from safety_monitor.runtime.cnn_config import CnnConfig
from safety_monitor.runtime.predictor import FallPredictor, FalseAlarmCurve
from safety_monitor.runtime.predictor_checks import BASELINE_RULES, PredictorCheckError, check_predictor
from safety_monitor.runtime.scaler import MinMaxScaler

# 5: the classifier's false-alarm curve (thresholds by rate, for a fallback that asks for a rate);
#    a 4 file is read without one, while a library that knows only 4 refuses a 5 file: it would
#    hand ``step`` its robot's fixed threshold, a point on another model's scale.
# 4: each network's frame ("midsole" or "dcm", models.dcm_frame); a 3 file is read as midsole
#    (what it means), while a library that knows only 3 refuses a 4 file instead of ignoring the frame.
# 3: the feature set is named ("omni" sees the frontal plane; "sagittal" is the paper's).
# 2: features in the base-heading mid-sole frame, lead times to the 0.45 m (Talos) fall level.
MODEL_FORMAT = "safety-monitor-model/5"
# What each older format this library wrote did not hold yet: a format-3 file given a
# "classifier.frame": "dcm" was read as midsole, as format 3 means, without a word.
_LATER_FIELDS: dict[str, dict[str, frozenset[str]]] = {
    MODEL_FORMAT: {},
    "safety-monitor-model/4": {"classifier": frozenset(("false_alarm_curve",))},
    "safety-monitor-model/3": {
        "classifier": frozenset(("false_alarm_curve", "frame")),
        "lead_time": frozenset(("frame",)),
    },
}
_READABLE = tuple(_LATER_FIELDS)
_REGENERATE = (
    "regenerate the data set with this library (safety-monitor generate) and train the model again "
    "(safety-monitor train)"
)
_NETS = ("classifier", "lead_time_classifier", "regressor", "logistic")


class PredictorFileError(SafetyMonitorError):
    """A model directory that is missing, malformed, or made for another robot or schema."""


# What a model directory holds: the model, and the report train, calibrate and curve write beside it.
REPORT_FILES = ("report.md", "report.json", "figure.png")
MODEL_DIRECTORY_FILES = frozenset({"model.json", "weights.npz", *REPORT_FILES})


def check_model_directory(directory: str | Path, field: str = "out") -> None:
    """Refuse, before anything is written, a path that cannot become a model directory: a file,
    or a folder holding anything but a model's files (a data set, a home folder), which a saved
    model would be mixed into. A new folder or an existing model's is fine."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise PredictorFileError(f"{directory} is a file, not a model directory", field)
    # The folder a new one would be made in: a file there, or a folder not writable, failed
    # only at the save, after the whole training.
    ancestor = directory.absolute()
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise PredictorFileError(f"{directory}: {ancestor} is a file, no folder can be made in it", field)
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise PredictorFileError(f"{directory}: {ancestor} is not writable", field)
    if directory.is_dir():
        foreign = sorted(
            p.name for p in directory.iterdir() if p.name not in MODEL_DIRECTORY_FILES and not is_temporary_name(p.name)
        )
        if foreign:
            shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
            raise PredictorFileError(
                f"{directory} holds other things than a model ({shown}): give a new or a model's directory", field
            )


def replace_files(
    directory: Path, files: dict[str, bytes], remove: Sequence[str] = (), field: str = "directory"
) -> None:
    """Put ``files`` (name: content, renamed in in this order) into ``directory`` and take the
    files named in ``remove`` away, all of it or none of it: every content is written and synced
    under a temporary name first (a full disk fails there, every file as it was), then the old
    files are moved aside and the new ones renamed in; a rename that fails moves the old ones
    back. Give model.json last: its weights_sha256 must describe the weights.npz beside it. An
    OSError is raised as a :class:`PredictorFileError` naming ``field``."""
    temporaries = {name: temporary_path(directory / name) for name in files}
    aside: dict[Path, Path] = {}  # an old file's place: where it waits until the new ones are in
    placed: list[Path] = []  # the new files renamed in so far
    try:
        for name, payload in files.items():
            temporaries[name].write_bytes(payload)
            fsync_path(temporaries[name])  # on the disk before a name points at it (a power cut: old or new)
        for name in (*remove, *files):
            target = directory / name
            if target.exists():
                aside[target] = temporary_path(directory / f"{name}.old")
                os.replace(target, aside[target])
        for name in files:
            os.replace(temporaries[name], directory / name)
            placed.append(directory / name)
    except OSError as exc:
        for tmp in temporaries.values():
            tmp.unlink(missing_ok=True)
        for target in placed:  # a new file with no old one to put back: taken out again
            if target not in aside:
                target.unlink(missing_ok=True)
        lost = []
        for target, old in aside.items():
            try:
                os.replace(old, target)
            except OSError:
                lost.append(f"{target.name} (left as {old.name})")
        kept = f"could not put back {', '.join(lost)}" if lost else "the files there before are left as they were"
        raise PredictorFileError(f"{directory}: not written ({exc.strerror or exc}); {kept}", field) from exc
    for old in aside.values():
        with contextlib.suppress(OSError):  # a hidden temporary left behind is harmless (check_model_directory)
            old.unlink(missing_ok=True)
    fsync_path(directory)  # the renames themselves


def save_predictor(model: FallPredictor, directory: str | Path, keep_report: bool = False) -> Path:
    """Write ``model`` into ``directory`` (model.json and weights.npz, as a pair: see
    :func:`replace_files`). A report found there (report.md, report.json, figure.png) describes
    the model saved before: it is removed with the new model's writing if the model differs
    (other weights or metadata), unless ``keep_report``: the caller saves the same model with
    something added (its false-alarm curve) and the report still describes it. A save that fails
    leaves the model before and its report, and raises :class:`PredictorFileError`."""
    from safety_monitor import __version__

    try:  # a model with NaN weights or a threshold of 1 is refused before anything is written
        check_predictor(model, str(directory))
    except PredictorCheckError as exc:
        raise PredictorFileError(f"not saved: {exc}", exc.field) from exc
    _check_baseline_names(model.baseline_thresholds, f"not saved: {directory}")
    check_model_directory(directory, "directory")
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PredictorFileError(
            f"{directory}: cannot make the model directory ({exc.strerror or exc})", "directory"
        ) from exc
    before = _saved_model(directory)
    arrays = {f"{net}/{name}": value for net in _NETS for name, value in getattr(model, net).items()}
    # Both files made in memory first: a record that is no JSON (a NumPy integer in training)
    # fails here, before the weights of a model already in the folder are replaced.
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    weights = buffer.getvalue()
    weights_sha256 = hashlib.sha256(weights).hexdigest()
    meta = {
        "format": MODEL_FORMAT,
        "library_version": __version__,
        # A flipped bit in a weight is still a finite float of the right shape: only this sees it.
        "weights_sha256": weights_sha256,
        "robot": model.robot,
        "sample_rate_hz": model.sample_rate_hz,
        "window": model.window,
        "subtract_initial": model.subtract_initial,
        "feature_set": model.feature_set,
        "classifier": {
            "features": list(FEATURE_SETS[model.feature_set].classifier),
            "architecture": model.classifier_config.to_json(),
            "scaler": model.classifier_scaler.to_json(),
            "threshold": model.threshold,
            "frame": model.classifier_frame,
            **({} if model.false_alarm_curve is None else {"false_alarm_curve": model.false_alarm_curve.to_json()}),
        },
        "lead_time": {
            "features": list(FEATURE_SETS[model.feature_set].lead_time),
            "classifier_architecture": model.lead_time_config.to_json(),
            "regressor_architecture": model.regressor_config.to_json(),
            "scaler": model.lead_time_scaler.to_json(),
            "intervals_s": [[0.0, 1.0], [1.0, 2.0], [2.0, model.horizon_s]],
            "horizon_s": model.horizon_s,
            "interval_offsets": list(model.interval_offsets),
            "frame": model.lead_time_frame,
        },
        "baselines": {"logistic_threshold": model.logistic_threshold, **model.baseline_thresholds},
        "dataset_fingerprint": model.dataset_fingerprint,
        "training": model.training,
        "metrics": model.metrics,
    }
    try:
        meta["meta_sha256"] = meta_digest(meta)
        text = json.dumps(meta, indent=1).encode()
    except (TypeError, ValueError) as exc:
        raise PredictorFileError(f"not saved: model.json cannot hold the model's record ({exc})", "training") from exc
    # Weights and model.json as a pair: either one alone is no model (the digest would not match).
    stale = () if keep_report or _same_model(before, meta, arrays) else REPORT_FILES
    replace_files(directory, {"weights.npz": weights, "model.json": text}, remove=stale)
    return directory


_NOT_COMPARED = ("meta_sha256", "weights_sha256", "library_version")  # the npz's bytes carry a time stamp


def _saved_model(directory: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]] | None:
    """The model.json and weights already in ``directory``; None where they cannot be read."""
    try:
        meta = json.loads((directory / "model.json").read_text())
        with np.load(directory / "weights.npz", allow_pickle=False) as weights:
            arrays = {name: weights[name] for name in weights.files}
    except Exception:
        return None
    return (meta, arrays) if isinstance(meta, dict) else None


def _compared(meta: dict[str, Any]) -> str:
    return json.dumps({k: v for k, v in meta.items() if k not in _NOT_COMPARED}, sort_keys=True)


def _same_model(
    before: tuple[dict[str, Any], dict[str, np.ndarray]] | None, meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> bool:
    if before is None:
        return False
    old_meta, old_arrays = before
    if _compared(old_meta) != _compared(meta):
        return False
    return old_arrays.keys() == arrays.keys() and all(np.array_equal(old_arrays[k], arrays[k]) for k in arrays)


def meta_digest(meta: dict[str, Any]) -> str:
    """SHA-256 of model.json's content but ``meta_sha256`` itself, in a canonical form (sorted keys,
    no spaces; floats as Python writes them, which read back to the same bits): a value edited
    after saving, a scaler's bound or a threshold that still parses, changes it."""
    content = {k: v for k, v in meta.items() if k != "meta_sha256"}
    return hashlib.sha256(json.dumps(content, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def with_metrics(directory: str | Path, metrics: dict[str, Any]) -> bytes:
    """The bytes of ``directory``'s model.json with its ``metrics`` replaced and its digest made
    again, every other field as it is (its format and record too: a model saved by an older
    library stays readable by it); the model is loaded, so checked, first. Nothing is written."""
    load_predictor(directory)
    path = Path(directory) / "model.json"
    meta = json.loads(path.read_text())
    meta["metrics"] = metrics
    meta["meta_sha256"] = meta_digest(meta)
    try:
        return json.dumps(meta, indent=1).encode()
    except (TypeError, ValueError) as exc:
        raise PredictorFileError(f"model.json cannot hold these metrics ({exc})", "metrics") from exc


def load_predictor(directory: str | Path, robot: str | None = None) -> FallPredictor:
    """Load a model directory; ``robot`` (if given) must be the robot it was trained for.

    Everything is checked before a predictor is returned (:func:`check_predictor`): the
    format, the feature schema, every array's name, dtype, shape and finiteness against the
    architecture, thresholds, offsets and scaler ranges. A refusal names the file and the field.
    """
    return load_predictor_and_digest(directory, robot)[0]


def load_predictor_and_digest(directory: str | Path, robot: str | None = None) -> tuple[FallPredictor, str]:
    """:func:`load_predictor`, and the SHA-256 of the bytes it read (model.json's, then
    weights.npz's): a second reader of the same directory compares it to know that it loaded the
    same model (a worker process: :class:`~safety_monitor.runtime.monitor_process.ProcessMonitor`).
    Each file is read once; the weights' hash is checked on the bytes that are then parsed."""
    directory = Path(directory)
    meta_path, weights_path = directory / "model.json", directory / "weights.npz"
    if not meta_path.is_file() or not weights_path.is_file():
        raise PredictorFileError(f"{directory} is not a model directory (model.json and weights.npz)", "model")
    try:
        meta_bytes, weights_bytes = meta_path.read_bytes(), weights_path.read_bytes()
    except OSError as exc:
        raise PredictorFileError(f"{directory}: cannot read the model: {exc}", "model") from exc
    digest = hashlib.sha256(meta_bytes + b"\0" + weights_bytes).hexdigest()
    try:
        meta = json.loads(meta_bytes.decode())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PredictorFileError(f"{meta_path} is not valid JSON: {exc}", "model") from exc
    if not isinstance(meta, dict):
        raise PredictorFileError(f"{meta_path} must hold a JSON object", "model")
    if meta.get("format") not in _READABLE:
        raise PredictorFileError(
            f"{meta_path}: format {meta.get('format')!r}, expected {MODEL_FORMAT!r}: {_REGENERATE}", "format"
        )
    recorded = meta.get("meta_sha256")
    # Present, it must match: a null turned the check off as a deleted field does, without a word.
    if "meta_sha256" in meta and recorded != meta_digest(meta):
        raise PredictorFileError(
            f"{meta_path} does not match its meta_sha256: modified or corrupted after saving "
            "(to use an edited file anyway, delete its meta_sha256)",
            "meta_sha256",
        )
    _refuse_unknown_fields(meta, meta_path)
    field = _Fields(meta, meta_path)
    modern = meta["format"] != "safety-monitor-model/3"
    model_robot = field.get("robot", str)
    if robot is not None and model_robot != robot:
        raise PredictorFileError(f"model {directory} was trained for {model_robot!r}, not {robot!r}", "robot")
    features = FEATURE_SETS.get(str(meta.get("feature_set")))
    if features is None:
        raise PredictorFileError(f"{meta_path}: unknown feature_set {meta.get('feature_set')!r}", "feature_set")
    if field.get("classifier.features", list) != list(features.classifier) or field.get(
        "lead_time.features", list
    ) != list(features.lead_time):
        raise PredictorFileError(
            f"model {directory} lists other {features.name} features than this library: {_REGENERATE}", "features"
        )
    expected = meta.get("weights_sha256")
    if meta["format"] == MODEL_FORMAT and not (isinstance(expected, str) and len(expected) == 64):
        # This library always writes it (editing model.json leaves it as it was): a null or a
        # missing one loaded altered weights unchecked.
        raise PredictorFileError(
            f"{meta_path}: weights_sha256 must be the weights' sha256, got {expected!r:.70}", "weights_sha256"
        )
    if expected is not None and hashlib.sha256(weights_bytes).hexdigest() != expected:
        raise PredictorFileError(
            f"{weights_path} does not match weights_sha256 in {meta_path}: modified or corrupted after saving",
            "weights_sha256",
        )
    nets = _load_weights(weights_bytes, weights_path)
    baselines = dict(field.get("baselines", dict))
    if "logistic_threshold" not in baselines:
        raise PredictorFileError(
            f"{meta_path}: baselines.logistic_threshold is missing", "baselines.logistic_threshold"
        )
    logistic_threshold = baselines.pop("logistic_threshold")
    _check_baseline_names(baselines, meta_path)
    model = FallPredictor(
        robot=model_robot,
        sample_rate_hz=field.get("sample_rate_hz", float),
        window=field.get("window", int),
        subtract_initial=field.get("subtract_initial", bool),
        classifier=nets["classifier"],
        classifier_config=field.cnn("classifier.architecture"),
        classifier_scaler=field.scaler("classifier.scaler"),
        threshold=field.get("classifier.threshold", float),
        lead_time_classifier=nets["lead_time_classifier"],
        lead_time_config=field.cnn("lead_time.classifier_architecture"),
        lead_time_scaler=field.scaler("lead_time.scaler"),
        regressor=nets["regressor"],
        regressor_config=field.cnn("lead_time.regressor_architecture"),
        horizon_s=_horizon(field, meta_path),
        logistic=nets["logistic"],
        logistic_threshold=logistic_threshold,
        baseline_thresholds=baselines,
        dataset_fingerprint=str(meta.get("dataset_fingerprint", "")),
        training=meta.get("training", {}) if isinstance(meta.get("training", {}), dict) else {},
        metrics=meta.get("metrics", {}) if isinstance(meta.get("metrics", {}), dict) else {},
        interval_offsets=_offsets(field.get("lead_time.interval_offsets", list), meta_path),
        feature_set=features.name,
        classifier_frame=field.get("classifier.frame", str) if modern else "midsole",
        lead_time_frame=field.get("lead_time.frame", str) if modern else "midsole",
        false_alarm_curve=field.curve("classifier.false_alarm_curve") if meta["format"] == MODEL_FORMAT else None,
    )
    try:
        check_predictor(model, str(directory))
    except PredictorCheckError as exc:
        raise PredictorFileError(str(exc), exc.field) from exc
    return model, digest


class _Fields:
    """Typed access to model.json's dotted fields; a missing or mistyped one is refused by name."""

    def __init__(self, meta: dict[str, Any], path: Path) -> None:
        self.meta, self.path = meta, path

    def get(self, dotted: str, kind: type) -> Any:
        value: Any = self.meta
        for part in dotted.split("."):
            if not isinstance(value, dict) or part not in value:
                raise PredictorFileError(f"{self.path}: {dotted} is missing", dotted)
            value = value[part]
        if kind is float:
            ok = isinstance(value, int | float) and not isinstance(value, bool)
        elif kind is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, kind)
        if not ok:
            raise PredictorFileError(f"{self.path}: {dotted} must be a {kind.__name__}, got {value!r:.40}", dotted)
        return _float(value, self.path, dotted) if kind is float else value

    def cnn(self, dotted: str) -> CnnConfig:
        data = self.get(dotted, dict)
        names = set(CnnConfig.__dataclass_fields__)
        if set(data) - names or "features" not in data:
            raise PredictorFileError(f"{self.path}: {dotted} must hold {sorted(names)}, got {sorted(data)}", dotted)
        for key, value in data.items():
            if isinstance(value, bool) or not isinstance(value, int):
                raise PredictorFileError(f"{self.path}: {dotted}.{key} must be an integer, got {value!r}", dotted)
        try:
            return CnnConfig(**data)
        except InvalidConfigError as exc:
            raise PredictorFileError(f"{self.path}: {dotted}: {exc}", f"{dotted}.{exc.field}") from exc

    def curve(self, dotted: str) -> FalseAlarmCurve | None:
        """The curve at ``dotted``, None where the file has none; its values checked by check_predictor."""
        parent, _, name = dotted.rpartition(".")
        if name not in self.get(parent, dict):
            return None
        data = self.get(dotted, dict)
        if set(data) != {"source", "safe_trajectories", "fpr", "threshold"}:
            raise PredictorFileError(
                f"{self.path}: {dotted} must hold source, safe_trajectories, fpr and threshold, got {sorted(data)}",
                dotted,
            )
        lists = {}
        for part in ("fpr", "threshold"):
            values = data[part]
            if not isinstance(values, list) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in values
            ):
                raise PredictorFileError(f"{self.path}: {dotted}.{part} must be a list of numbers", f"{dotted}.{part}")
            try:
                lists[part] = tuple(float(v) for v in values)
            except OverflowError as exc:  # an integer literal too large for a float
                raise PredictorFileError(f"{self.path}: {dotted}.{part}: {exc}", f"{dotted}.{part}") from exc
        return FalseAlarmCurve(
            fpr=lists["fpr"],
            threshold=lists["threshold"],
            safe_trajectories=self.get(f"{dotted}.safe_trajectories", int),
            source=self.get(f"{dotted}.source", str),
        )

    def scaler(self, dotted: str) -> MinMaxScaler:
        data = self.get(dotted, dict)
        for part in ("min", "max"):
            values = data.get(part)
            if not isinstance(values, list) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in values
            ):
                raise PredictorFileError(f"{self.path}: {dotted}.{part} must be a list of numbers", f"{dotted}.{part}")
            for v in values:
                _float(v, self.path, f"{dotted}.{part}")
        return MinMaxScaler.from_json(data)


def _load_weights(content: bytes, path: Path) -> dict[str, dict[str, np.ndarray]]:
    """weights.npz's ``content`` (read from ``path``) as {network: {parameter: array}}; names
    outside the networks are refused."""
    try:
        with np.load(io.BytesIO(content), allow_pickle=False) as data:
            weights = {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise PredictorFileError(f"{path} is not a readable .npz of plain arrays: {exc}", "weights") from exc
    nets: dict[str, dict[str, np.ndarray]] = {net: {} for net in _NETS}
    for key, value in weights.items():
        net, _, name = key.partition("/")
        if net not in nets or not name:
            raise PredictorFileError(f"{path}: {key} is not a parameter of any of {list(_NETS)}", key)
        nets[net][name] = value
    return nets


def _horizon(field: _Fields, path: Path) -> float:
    """lead_time.horizon_s, and the intervals written beside it: this library's, ending there (they
    are not read otherwise: a file that says other intervals describes another pipeline)."""
    horizon = field.get("lead_time.horizon_s", float)
    intervals = field.get("lead_time.intervals_s", list)
    if math.isfinite(horizon) and intervals != [[0.0, 1.0], [1.0, 2.0], [2.0, horizon]]:  # else horizon_s refused
        raise PredictorFileError(
            f"{path}: lead_time.intervals_s must be [[0, 1], [1, 2], [2, horizon_s]] s, got {intervals!r}",
            "lead_time.intervals_s",
        )
    return horizon


# The fields of a current-format model.json (save_predictor's), by the object that holds them:
# one not among them is a typo or another tool's (a "classifier.thresold" loaded, and the
# monitor ran on the saved threshold).
_KNOWN_FIELDS: dict[str, frozenset[str]] = {
    "": frozenset(
        (
            "format",
            "library_version",
            "weights_sha256",
            "meta_sha256",
            "robot",
            "sample_rate_hz",
            "window",
            "subtract_initial",
            "feature_set",
            "classifier",
            "lead_time",
            "baselines",
            "dataset_fingerprint",
            "training",
            "metrics",
        )
    ),
    "classifier": frozenset(("features", "architecture", "scaler", "threshold", "frame", "false_alarm_curve")),
    "baselines": frozenset(("logistic_threshold", *BASELINE_RULES)),
    "lead_time": frozenset(
        (
            "features",
            "classifier_architecture",
            "regressor_architecture",
            "scaler",
            "intervals_s",
            "horizon_s",
            "interval_offsets",
            "frame",
        )
    ),
}


def _refuse_unknown_fields(meta: dict[str, object], path: Path) -> None:
    """Refuse a field the file's format does not have, by its dotted name."""
    form = str(meta["format"])
    later = _LATER_FIELDS[form]
    for holder, every in _KNOWN_FIELDS.items():
        known = every - later.get(holder, frozenset())
        node = meta if not holder else meta.get(holder)
        if not isinstance(node, dict):
            continue  # missing or not an object: the field checks name it
        unknown = sorted(set(node) - known)
        if unknown:
            dotted = f"{holder}.{unknown[0]}" if holder else unknown[0]
            raise PredictorFileError(
                f"{path}: {dotted} is no field of {form} (a typo? {holder or 'the file'} holds "
                f"{', '.join(sorted(known))})",
                dotted,
            )


def _check_baseline_names(names: Iterable[str], where: object) -> None:
    """A threshold for every baseline rule and for nothing else (``where``: for the message): a
    renamed one (``capture_pont``) loaded, and evaluate failed on the rule it then lacked."""
    unknown, missing = sorted(set(names) - set(BASELINE_RULES)), sorted(set(BASELINE_RULES) - set(names))
    if unknown:
        raise PredictorFileError(
            f"{where}: baselines.{unknown[0]} is no baseline rule (baselines holds logistic_threshold, "
            f"{', '.join(BASELINE_RULES)})",
            f"baselines.{unknown[0]}",
        )
    if missing:
        raise PredictorFileError(f"{where}: baselines.{missing[0]} is missing", f"baselines.{missing[0]}")


def _offsets(value: object, path: Path) -> tuple[float, float, float]:
    if not (isinstance(value, list) and len(value) == 3 and all(is_number(v) for v in value)):  # true is no offset
        raise PredictorFileError(f"{path}: lead_time.interval_offsets must be three numbers", "interval_offsets")
    a, b, c = (_float(v, path, "interval_offsets") for v in value)
    return (a, b, c)


def _float(value: int | float, path: Path, field: str) -> float:
    """``value`` as a float; an integer past float's range (JSON holds any) refused by ``field``."""
    try:
        return float(value)
    except OverflowError:
        raise PredictorFileError(f"{path}: {field} holds an integer past a float's range", field) from None
