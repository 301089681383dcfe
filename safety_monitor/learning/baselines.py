"""Classical fall predictors, scored by the same trajectory-level metrics as the CNN pipeline.

- CoM height: alarm once the CoM is lower than a height.
- Capture point (Pratt 2006), debounced as the Atlas and IHMC detectors do: alarm once the
  capture point has been outside the support polygon by more than a distance for n samples.
- ZMP margin: alarm once the ZMP has been within a distance of the support edge for n samples.
- Logistic regression on the CNN's own (scaled, flattened) windows.

Each threshold is tuned on the validation trajectories: the most sensitive value with no false
positive there, i.e. the same rule that picks the CNN's probability threshold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from safety_monitor.learning.metrics import first_alarms, lowest_threshold_with_zero_fpr
from safety_monitor.learning.windows import Episode
from safety_monitor.runtime.verdict import RULE_DEBOUNCE

DEBOUNCE = RULE_DEBOUNCE  # samples in a row (50 ms at 40 Hz), as the monitor's capture-point rule


@dataclass(frozen=True)
class SampleScores:
    """A per-sample score (higher = more alarming) of every episode, from the fault onset on."""

    scores: np.ndarray
    time_s: np.ndarray
    owner: np.ndarray


def sample_scores(episodes: Sequence[Episode], column: str | None, sign: float) -> SampleScores:
    """``sign * column`` (or ``-com_height_m``) for every sample at or after the fault onset."""
    scores, times, owners = [], [], []
    for k, e in enumerate(episodes):
        keep = e.time_s >= e.fault_time_s - 1e-9
        if e.fell and e.fall_time_s is not None:
            keep &= e.time_s <= e.fall_time_s + 1e-9
        values = e.com_height_m if column is None else e.extras[column]
        scores.append(sign * values[keep])
        times.append(e.time_s[keep])
        owners.append(np.full(int(keep.sum()), k))
    return SampleScores(np.concatenate(scores), np.concatenate(times), np.concatenate(owners))


# name -> (column, sign, debounce): the score is sign * column, alarms when score >= threshold.
RULES: dict[str, tuple[str | None, float, int]] = {
    "com_height": (None, -1.0, 1),
    "capture_point": ("capture_point_margin_m", -1.0, DEBOUNCE),
    "zmp_margin": ("zmp_margin_m", -1.0, DEBOUNCE),
}


def tune_rule(name: str, episodes: Sequence[Episode]) -> float:
    column, sign, debounce = RULES[name]
    s = sample_scores(episodes, column, sign)
    return lowest_threshold_with_zero_fpr(s.scores, s.time_s, s.owner, episodes, debounce)


def rule_alarms(name: str, threshold: float, episodes: Sequence[Episode]) -> list[float | None]:
    column, sign, debounce = RULES[name]
    s = sample_scores(episodes, column, sign)
    return first_alarms(s.scores, s.time_s, s.owner, len(episodes), threshold, debounce)


def describe(name: str, threshold: float) -> str:
    """The tuned rule in physical terms."""
    if name == "com_height":
        return f"CoM height < {-threshold:.3f} m"
    if name == "capture_point":
        return f"capture point > {threshold:.3f} m outside the support polygon for {DEBOUNCE} samples"
    if name == "zmp_margin":
        return f"ZMP margin < {-threshold:.3f} m for {DEBOUNCE} samples"
    return f"p >= {threshold:.4f}"
