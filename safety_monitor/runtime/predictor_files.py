"""The model directory: weights in ``weights.npz`` (plain arrays, no code), the rest in JSON.

``model.json`` holds the feature schema (names and order), window, sample rate, scalers,
thresholds, architecture, robot, dataset fingerprint, training record, metrics and library
version. Loading checks the format, the robot and the feature schema, and refuses a mismatch.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from models.features import FEATURE_SETS
from robots.errors import SafetyMonitorError
from safety_monitor.runtime.cnn_config import CnnConfig
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.runtime.scaler import MinMaxScaler

# 3: the feature set is named ("omni" sees the frontal plane; "sagittal" is the paper's).
# 2: features in the base-heading mid-sole frame, lead times to the 0.45 m (Talos) fall level.
MODEL_FORMAT = "safety-monitor-model/3"
_REGENERATE = (
    "regenerate the data set with this library (safety-monitor generate) and train the model again "
    "(safety-monitor train)"
)
_NETS = ("classifier", "lead_time_classifier", "regressor", "logistic")


class PredictorFileError(SafetyMonitorError):
    """A model directory that is missing, malformed, or made for another robot or schema."""


def _atomic(path: Path, payload: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_bytes(payload)
    os.replace(tmp, path)


def save_predictor(model: FallPredictor, directory: str | Path) -> Path:
    from safety_monitor import __version__

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    arrays = {f"{net}/{name}": value for net in _NETS for name, value in getattr(model, net).items()}
    tmp = directory / f".weights.npz.tmp-{os.getpid()}.npz"
    np.savez(tmp, **arrays)
    os.replace(tmp, directory / "weights.npz")
    meta = {
        "format": MODEL_FORMAT,
        "library_version": __version__,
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
        },
        "lead_time": {
            "features": list(FEATURE_SETS[model.feature_set].lead_time),
            "classifier_architecture": model.lead_time_config.to_json(),
            "regressor_architecture": model.regressor_config.to_json(),
            "scaler": model.lead_time_scaler.to_json(),
            "intervals_s": [[0.0, 1.0], [1.0, 2.0], [2.0, model.horizon_s]],
            "horizon_s": model.horizon_s,
            "interval_offsets": list(model.interval_offsets),
        },
        "baselines": {"logistic_threshold": model.logistic_threshold, **model.baseline_thresholds},
        "dataset_fingerprint": model.dataset_fingerprint,
        "training": model.training,
        "metrics": model.metrics,
    }
    _atomic(directory / "model.json", json.dumps(meta, indent=1).encode())
    return directory


def load_predictor(directory: str | Path, robot: str | None = None) -> FallPredictor:
    """Load a model directory; ``robot`` (if given) must be the robot it was trained for."""
    directory = Path(directory)
    meta_path, weights_path = directory / "model.json", directory / "weights.npz"
    if not meta_path.is_file() or not weights_path.is_file():
        raise PredictorFileError(f"{directory} is not a model directory (model.json and weights.npz)", "model")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise PredictorFileError(f"{meta_path} is not valid JSON: {exc}", "model") from exc
    if meta.get("format") != MODEL_FORMAT:
        raise PredictorFileError(
            f"{meta_path}: format {meta.get('format')!r}, expected {MODEL_FORMAT!r}: {_REGENERATE}", "format"
        )
    if robot is not None and meta["robot"] != robot:
        raise PredictorFileError(f"model {directory} was trained for {meta['robot']!r}, not {robot!r}", "robot")
    features = FEATURE_SETS.get(str(meta.get("feature_set")))
    if features is None:
        raise PredictorFileError(f"{meta_path}: unknown feature_set {meta.get('feature_set')!r}", "feature_set")
    if meta["classifier"]["features"] != list(features.classifier) or meta["lead_time"]["features"] != list(
        features.lead_time
    ):
        raise PredictorFileError(
            f"model {directory} lists other {features.name} features than this library: {_REGENERATE}", "features"
        )
    with np.load(weights_path, allow_pickle=False) as data:
        weights = {key: data[key] for key in data.files}
    nets = {net: {k.split("/", 1)[1]: v for k, v in weights.items() if k.startswith(net + "/")} for net in _NETS}
    lead = meta["lead_time"]
    baselines = dict(meta["baselines"])
    logistic_threshold = float(baselines.pop("logistic_threshold"))
    return FallPredictor(
        robot=meta["robot"],
        sample_rate_hz=float(meta["sample_rate_hz"]),
        window=int(meta["window"]),
        subtract_initial=bool(meta["subtract_initial"]),
        classifier=nets["classifier"],
        classifier_config=CnnConfig(**meta["classifier"]["architecture"]),
        classifier_scaler=MinMaxScaler.from_json(meta["classifier"]["scaler"]),
        threshold=float(meta["classifier"]["threshold"]),
        lead_time_classifier=nets["lead_time_classifier"],
        lead_time_config=CnnConfig(**lead["classifier_architecture"]),
        lead_time_scaler=MinMaxScaler.from_json(lead["scaler"]),
        regressor=nets["regressor"],
        regressor_config=CnnConfig(**lead["regressor_architecture"]),
        horizon_s=float(lead["horizon_s"]),
        logistic=nets["logistic"],
        logistic_threshold=logistic_threshold,
        baseline_thresholds={k: float(v) for k, v in baselines.items()},
        dataset_fingerprint=str(meta["dataset_fingerprint"]),
        training=meta.get("training", {}),
        metrics=meta.get("metrics", {}),
        interval_offsets=_offsets(lead.get("interval_offsets", [0.0, 0.0, 0.0]), meta_path),
        feature_set=features.name,
    )


def _offsets(value: object, path: Path) -> tuple[float, float, float]:
    if not (isinstance(value, list) and len(value) == 3 and all(isinstance(v, int | float) for v in value)):
        raise PredictorFileError(f"{path}: lead_time.interval_offsets must be three numbers", "interval_offsets")
    a, b, c = (float(v) for v in value)
    return (a, b, c)
