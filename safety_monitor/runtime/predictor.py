"""The trained fall predictor as plain data: what a model directory holds, torch-free.

Training (:mod:`safety_monitor.learning.train`) fills it; :mod:`safety_monitor.runtime.predictor_files` saves and loads
it; the run-time monitor uses it with the NumPy CNN and never imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models.dcm_frame import DcmFrame, frame_of
from models.features import FEATURE_SETS
from robots.errors import InvalidConfigError
from safety_monitor.runtime.cnn_config import CnnConfig
from safety_monitor.runtime.scaler import MinMaxScaler

INTERVALS = ("[0,1]", "(1,2]", "(2,H]")
# The false-alarm rates a trained model's curve holds a threshold for: 0.01 to 0.50.
FALSE_ALARM_LEVELS = tuple(round(0.01 * k, 2) for k in range(1, 51))


@dataclass(frozen=True)
class FalseAlarmCurve:
    """A model's alarm threshold as a function of the false-alarm rate it accepts: for each rate in
    ``fpr`` (increasing), the lowest threshold under which at most that share of the
    ``safe_trajectories`` safe trajectories of ``source`` alarms anywhere on their whole length,
    or the model's own threshold where that is lower (it is chosen on windows from the push's
    onset, the curve on whole trajectories: a safe run that peaks before its push can make the
    two differ; ``train`` says when it does).
    A probability is a point on one model's scale; a rate means the same on every model, so a
    fallback whose false alarm costs little (a step) asks for a rate and each model answers
    with its own threshold (:meth:`FallPredictor.threshold_at_fpr`)."""

    fpr: tuple[float, ...]
    threshold: tuple[float, ...]
    safe_trajectories: int
    source: str = "validation"

    def to_json(self) -> dict[str, object]:
        return {
            "source": self.source,
            "safe_trajectories": self.safe_trajectories,
            "fpr": list(self.fpr),
            "threshold": list(self.threshold),
        }


@dataclass
class FallPredictor:
    """Everything a model directory holds (see :mod:`safety_monitor.runtime.predictor_files`)."""

    robot: str
    sample_rate_hz: float
    window: int
    subtract_initial: bool
    classifier: dict[str, np.ndarray]
    classifier_config: CnnConfig
    classifier_scaler: MinMaxScaler
    threshold: float
    lead_time_classifier: dict[str, np.ndarray]
    lead_time_config: CnnConfig
    lead_time_scaler: MinMaxScaler
    regressor: dict[str, np.ndarray]
    regressor_config: CnnConfig
    horizon_s: float
    logistic: dict[str, np.ndarray]
    logistic_threshold: float
    baseline_thresholds: dict[str, float]
    dataset_fingerprint: str
    training: dict[str, object] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    # Added to the lead-time classifier's logits before the argmax (see tune_interval_offsets).
    interval_offsets: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # The features' names (models.features.FEATURE_SETS): "omni" or the paper's "sagittal".
    feature_set: str = "sagittal"
    # Each component's windows as recorded ("midsole") or in the DCM's frame ("dcm", models.dcm_frame).
    classifier_frame: str = "midsole"
    lead_time_frame: str = "midsole"
    # Thresholds by false-alarm rate (None: a model trained before the library made them).
    false_alarm_curve: FalseAlarmCurve | None = None

    def threshold_at_fpr(self, fpr: float) -> float | None:
        """The curve's threshold at the highest of its rates that is at most ``fpr`` (a rate under
        the curve's first: the model's own threshold; one past its last is refused); None when
        the model has no curve. Never above the model's threshold (one lowered in memory, say by
        ``dataclasses.replace``, wins)."""
        if not 0.0 < fpr < 1.0:
            raise InvalidConfigError(f"a false-alarm rate is in (0, 1), got {fpr!r}", "fpr")
        curve = self.false_alarm_curve
        if curve is None:
            return None
        if curve.fpr and fpr > curve.fpr[-1] + 1e-12:  # 0.9 got 0.50's threshold, and said nothing
            raise InvalidConfigError(
                f"a false-alarm rate of {fpr:g} is past the model's curve, which ends at {curve.fpr[-1]:g}", "fpr"
            )
        allowed = [t for f, t in zip(curve.fpr, curve.threshold, strict=True) if f <= fpr + 1e-12]
        return min([self.threshold, *allowed])

    @property
    def classifier_dcm_frame(self) -> DcmFrame | None:
        """The classifier's :class:`DcmFrame`, None when its windows are taken as recorded."""
        return frame_of(self.classifier_frame, FEATURE_SETS[self.feature_set].classifier)

    @property
    def lead_time_dcm_frame(self) -> DcmFrame | None:
        """The lead-time components' :class:`DcmFrame`, None when their windows are taken as recorded."""
        return frame_of(self.lead_time_frame, FEATURE_SETS[self.feature_set].lead_time)

    def lead_time_interval(self, logits: np.ndarray) -> np.ndarray:
        """Interval index (0: [0,1], 1: (1,2], 2: (2,H]) of each row of lead-time logits."""
        return np.asarray(np.argmax(np.asarray(logits) + np.asarray(self.interval_offsets), axis=-1))


def lead_time_class(lead_time_s: np.ndarray) -> np.ndarray:
    return np.where(lead_time_s <= 1.0, 0, np.where(lead_time_s <= 2.0, 1, 2)).astype(np.int64)
