"""Calibrate a trained model on safe trajectories, without training it again.

A model's alarm threshold is chosen on validation for FPR 0 and raised by ``train --calibrate``
until no safe trajectory of the calibration sets alarms. :func:`recalibrate` does the second
step alone on a model already made: the shipped one on safe pushes recorded on another robot, or
with fault types its calibration did not cover. The threshold is only ever raised (the
validation's FPR 0 is kept), over each safe trajectory's whole length (a deployment log has no
known onset); the networks, scalers and lead-time components are left as they are. The sets it
was calibrated on are appended to ``training["calibration"]``, and the evaluation the model
carried, made at the old threshold, is dropped: evaluate it again.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from robots.errors import InvalidConfigError
from safety_monitor.data.dataset import Dataset
from safety_monitor.learning.train import calibration_safe_episodes, calibration_threshold, fingerprint
from safety_monitor.runtime.predictor import FallPredictor


def recalibrate(
    model: FallPredictor, calibration: Sequence[tuple[str, Dataset]]
) -> tuple[FallPredictor, list[dict[str, object]]]:
    """``model`` with its threshold raised until none of the safe trajectories of the named
    ``calibration`` sets alarms (see the module doc), and each set's record (name, fingerprint,
    safe trajectories, the threshold it needs). Each set must be of the model's robot and
    sample rate, not its training set, and hold a safe trajectory; one whose safe trajectory
    reaches probability 1 is refused (no threshold keeps it quiet)."""
    if not calibration:
        raise InvalidConfigError("give at least one calibration set", "calibration")
    entries: list[dict[str, object]] = []
    for name, data in calibration:
        safe = calibration_safe_episodes(
            data,
            name,
            model.robot,
            model.sample_rate_hz,
            model.dataset_fingerprint,
            model.feature_set,
            f"the model (trained for {model.robot!r} at {model.sample_rate_hz:g} Hz)",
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
    return dataclasses.replace(model, threshold=threshold, training=training, metrics={}), entries
