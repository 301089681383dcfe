"""Calibrate a trained model on safe trajectories, without training it again.

A model's alarm threshold is chosen on validation for FPR 0 and raised by ``train --calibrate``
until no safe trajectory of the calibration sets alarms. :func:`recalibrate` does the second
step alone on a model already made: the shipped one on safe pushes recorded on another robot, or
with fault types its calibration did not cover. The threshold is only ever raised (the
validation's FPR 0 is kept), over each safe trajectory's whole length (a deployment log has no
known onset); the networks, scalers and lead-time components are left as they are. The sets it
was calibrated on are appended to ``training["calibration"]``, and the evaluation the model
carried, made at the old threshold, is dropped: evaluate it again.

:func:`add_false_alarm_curve` gives a model trained before false-alarm curves the one ``train``
stores now, from its own training set, without touching its weights or thresholds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from models.features import FEATURE_SETS
from robots.errors import InvalidConfigError
from safety_monitor.data.dataset import Dataset, named_sets
from safety_monitor.learning.metrics import SCORE_MARGIN
from safety_monitor.learning.train import (
    calibration_safe_episodes,
    calibration_threshold,
    checkpoint_threshold,
    classifier_lineage,
    false_alarm_curve,
    fingerprint,
    split_simulated,
)
from safety_monitor.learning.windows import Episode, Windows, episodes_from, make_windows
from safety_monitor.runtime.numpy_cnn import fault_probability
from safety_monitor.runtime.predictor import FallPredictor


def recalibrate(
    model: FallPredictor, calibration: Sequence[tuple[str, Dataset]]
) -> tuple[FallPredictor, list[dict[str, object]]]:
    """``model`` with its threshold raised until none of the safe trajectories of the named
    ``calibration`` sets alarms (see the module doc), and each set's record (name, fingerprint,
    safe trajectories, the threshold it needs). Each set must be of the model's robot and
    sample rate, not its training set, and hold a safe trajectory; one whose safe trajectory
    reaches probability 1 is refused (no threshold keeps it quiet)."""
    if not isinstance(model, FallPredictor):
        raise InvalidConfigError(f"model must be a FallPredictor (load_predictor), got {type(model).__name__}", "model")
    pairs = named_sets(calibration, "calibration")
    if not pairs:
        raise InvalidConfigError("give at least one calibration set", "calibration")
    entries: list[dict[str, object]] = []
    came_from = {source.dataset_fingerprint: source.via for source in classifier_lineage(model)[1:]}
    for name, data in pairs:
        via = came_from.get(fingerprint(data))
        if via is not None:  # train refuses it too (check_kept_sets)
            raise InvalidConfigError(f"calibration set {name} is a data set {via} was trained on", "calibration")
        safe = calibration_safe_episodes(
            data,
            name,
            model.robot,
            model.sample_rate_hz,
            model.dataset_fingerprint,
            model.feature_set,
            "the model",
        )
        needed = calibration_threshold(
            model.classifier, model.classifier_scaler, safe, model.classifier_dcm_frame, model.subtract_initial
        )
        if not needed < 1.0:
            raise InvalidConfigError(
                f"calibration set {name}: a safe trajectory reaches probability 1; no threshold keeps it quiet",
                "calibration",
            )
        entries.append(
            {
                "name": name,
                "fingerprint": fingerprint(data),
                "safe_trajectories": len(safe),
                "threshold": needed,
                "added_after_training": True,
            }
        )
    threshold = max(model.threshold, *(float(e["threshold"]) for e in entries))  # type: ignore[arg-type]
    training = dict(model.training)
    before = training.get("calibration", [])
    training["calibration"] = [*(before if isinstance(before, list) else []), *entries]
    training["threshold_before_recalibration"] = model.threshold
    curve = model.false_alarm_curve
    if curve is not None and threshold > model.threshold:
        # A rate's threshold was capped at the old one (its validation value was higher): held at
        # the old one, it alarmed on more safe runs than the rate allows (and on the very ones
        # calibration found). Now capped at the new one; the value itself is not in the file.
        raised = tuple(threshold if t >= model.threshold else t for t in curve.threshold)
        curve = dataclasses.replace(curve, threshold=raised)
    return (
        dataclasses.replace(model, threshold=threshold, training=training, metrics={}, false_alarm_curve=curve),
        entries,
    )


def add_false_alarm_curve(model: FallPredictor, training_set: Dataset) -> FallPredictor:
    """``model`` with the false-alarm curve ``train`` would have stored, for a model trained before
    curves (model.json format 3 or 4): its validation split rebuilt from ``training_set`` (the set
    it was trained on, by fingerprint) and the split settings of its training record, and checked
    before use: the test split must hold the recorded episodes and the validation split must give
    the recorded validation threshold, to the bit (another split, or weights changed since,
    would not). Everything else is left as it is; ``training["false_alarm_curve_added"]`` says so."""
    if model.training.get("classifier_from") is not None:
        raise InvalidConfigError(
            "this model's classifier was kept from another model (training.classifier_from): give that model "
            "its curve, then train with it again",
            "training",
        )
    if fingerprint(training_set) != model.dataset_fingerprint:
        raise InvalidConfigError(
            f"this data set is not the one the model was trained on (fingerprint {model.dataset_fingerprint[:12]}...)",
            "data",
        )
    config, recorded = model.training.get("config"), model.training.get("test_episode_indices")
    wanted = model.training.get("validation_threshold")
    if not isinstance(config, dict) or not isinstance(recorded, list) or not isinstance(wanted, float):
        raise InvalidConfigError(
            "the model's training record lacks its config, test episodes or validation threshold", "training"
        )
    try:
        test_count, val_fraction, seed = int(config["test_count"]), float(config["val_fraction"]), int(config["seed"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidConfigError(f"the model's training config lacks its split settings: {exc}", "training") from exc
    episodes = episodes_from(training_set, FEATURE_SETS[model.feature_set].classifier)
    train_e, val_e, test_e = split_simulated(episodes, test_count, val_fraction, seed)
    if sorted(e.index for e in test_e) != recorded:
        raise InvalidConfigError("the rebuilt test split is not the one recorded: not this model's split", "training")
    frame, subtract = model.classifier_dcm_frame, model.subtract_initial

    def scored(part: list[Episode]) -> tuple[np.ndarray, Windows, list[Episode]]:
        w = make_windows(part, from_fault=True, subtract_initial=subtract, frame=frame)
        return fault_probability(model.classifier, model.classifier_scaler.transform(w.x)), w, part

    rebuilt = checkpoint_threshold([scored(val_e), *([scored(train_e)] if config.get("threshold_on_training") else [])])
    # A model made before SCORE_MARGIN recorded one float step over the binding safe score, the
    # rebuild puts the threshold SCORE_MARGIN over it: the two agree to within the margin.
    if not (rebuilt == wanted or 0.0 < rebuilt - wanted <= SCORE_MARGIN):
        raise InvalidConfigError(
            f"the rebuilt validation split gives threshold {rebuilt!r}, the record {wanted!r}: "
            "the weights or the split differ from the training's",
            "training",
        )
    if not any(not e.fell for e in val_e):
        raise InvalidConfigError("the validation split holds no safe trajectory to count false alarms on", "training")
    curve = false_alarm_curve(model.classifier, model.classifier_scaler, val_e, frame, subtract, model.threshold)
    training = {**model.training, "false_alarm_curve_added": True}
    return dataclasses.replace(model, false_alarm_curve=curve, training=training)
