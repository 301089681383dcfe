"""Trajectory-level fall-prediction metrics, shared by the CNN pipeline and the baselines.

An alarm is the end time of the first window (or sample) whose score crosses the threshold. A
safe trajectory with an alarm is a false positive; an unsafe one without an alarm before its
fall is a false negative. Lead time = fall time - alarm time; response time = alarm time -
fault onset (the logged onset, which for hardware-like data carries the keyboard's error).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from safety_monitor.learning.windows import Episode

# How far over the binding safe score a threshold is put. The scores are float32 and a window's
# depends on the batch it is scored in (BLAS blocks matrices by size): one safe window scored
# 0.27784291504 alone and in the calibration's batch, 0.27784289 in a batch of 2 and
# 0.27784292700 in one of 64, over a threshold one float step over the first. That step (before)
# held only for the batching it was computed with; the monitor scores one window at a time.
SCORE_MARGIN = 1e-6


def just_over(score: float) -> float:
    """The threshold that ``score``, and any rescoring of its window, stays under: ``score`` +
    SCORE_MARGIN, or one float step over it where that would reach 1 (a threshold is in (0, 1))."""
    over = score + SCORE_MARGIN
    return over if over < 1.0 else float(np.nextafter(score, np.inf))


@dataclass(frozen=True)
class Outcome:
    """What a predictor did on one trajectory."""

    episode: int
    fault_type: str
    fell: bool
    alarm_time_s: float | None
    lead_time_s: float | None  # unsafe and alarmed between the fault onset and the fall
    response_time_s: float | None
    early: bool = False  # unsafe, but alarmed before the fault onset


def first_alarms(
    scores: np.ndarray,
    end_time_s: np.ndarray,
    owner: np.ndarray,
    n_episodes: int,
    threshold: float,
    debounce: int = 1,
) -> list[float | None]:
    """Per episode, the end time of the sample completing the first run of ``debounce``
    consecutive scores >= threshold (the causal alarm time)."""
    alarms: list[float | None] = [None] * n_episodes
    above = scores >= threshold
    order = np.lexsort((end_time_s, owner))
    owner_sorted, above_sorted, time_sorted = owner[order], above[order], end_time_s[order]
    bounds = np.flatnonzero(np.diff(owner_sorted)) + 1
    for seg_owner, seg_above, seg_time in zip(
        np.split(owner_sorted, bounds),
        np.split(above_sorted, bounds),
        np.split(time_sorted, bounds),
        strict=True,
    ):
        if not len(seg_owner):
            continue
        if debounce > 1:
            run = np.convolve(seg_above.astype(int), np.ones(debounce, dtype=int), "full")[: len(seg_above)]
            hits = np.flatnonzero(run >= debounce)
        else:
            hits = np.flatnonzero(seg_above)
        if len(hits):
            alarms[int(seg_owner[0])] = float(seg_time[hits[0]])
    return alarms


def outcomes(episodes: Sequence[Episode], alarms: Sequence[float | None]) -> list[Outcome]:
    """An alarm after the fall is no alarm; one before the fault onset of an unsafe episode is an
    early (false) alarm: it counts in ``early_alarms``, not as a detection with a lead time."""
    out = []
    for k, (e, alarm) in enumerate(zip(episodes, alarms, strict=True)):
        lead = response = None
        early = False
        if alarm is not None and e.fell and e.fall_time_s is not None:
            if alarm > e.fall_time_s:
                alarm = None  # too late to count
            elif alarm < e.fault_time_s - 1e-9:
                early = True
            else:
                lead = e.fall_time_s - alarm
                response = alarm - e.recorded_fault_time_s
        out.append(Outcome(k, e.fault_type, e.fell, alarm, lead, response, early))
    return out


@dataclass(frozen=True)
class Summary:
    trajectories: int
    safe: int
    unsafe: int
    fpr: float | None  # None: no safe trajectory to count (an empty sector, link or fault type)
    fnr: float | None  # None: no unsafe one
    mean_lead_time_s: float | None
    min_lead_time_s: float | None
    mean_response_time_s: float | None
    early_alarms: int = 0  # unsafe episodes alarmed before their fault onset (not detections)
    fpr_upper_95: float | None = None  # one-sided 95 % Clopper-Pearson upper bound on the FPR

    def to_json(self) -> dict[str, float | int | None]:
        return dict(self.__dict__)


def summarise(results: Sequence[Outcome]) -> Summary:
    safe = [r for r in results if not r.fell]
    unsafe = [r for r in results if r.fell]
    false_positives = sum(r.alarm_time_s is not None for r in safe)
    missed = sum(r.lead_time_s is None and not r.early for r in unsafe)
    leads = [r.lead_time_s for r in unsafe if r.lead_time_s is not None]
    responses = [r.response_time_s for r in unsafe if r.response_time_s is not None]
    return Summary(
        trajectories=len(results),
        safe=len(safe),
        unsafe=len(unsafe),
        fpr=false_positives / len(safe) if safe else None,
        fnr=missed / len(unsafe) if unsafe else None,
        mean_lead_time_s=float(np.mean(leads)) if leads else None,
        min_lead_time_s=float(np.min(leads)) if leads else None,
        mean_response_time_s=float(np.mean(responses)) if responses else None,
        early_alarms=sum(r.early for r in unsafe),
        fpr_upper_95=clopper_pearson_upper(false_positives, len(safe)) if safe else None,
    )


def clopper_pearson_upper(failures: int, trials: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson upper bound on a rate seen as ``failures`` in ``trials``: the
    rate p at which seeing at most ``failures`` has probability 1 - ``confidence``. With no
    failure it is 1 - (1 - confidence)^(1/trials), about 3 / trials at 95 %."""
    if not 0 <= failures <= trials or trials <= 0:
        raise ValueError(f"need 0 <= failures <= trials and trials > 0, got {failures} / {trials}")
    alpha = 1.0 - confidence
    if failures == trials:
        return 1.0
    if failures == 0:
        return 1.0 - alpha ** (1.0 / trials)

    def at_most(p: float) -> float:  # P(X <= failures) for X ~ Binomial(trials, p), in logs
        terms = [
            math.lgamma(trials + 1)
            - math.lgamma(i + 1)
            - math.lgamma(trials - i + 1)
            + i * math.log(p)
            + (trials - i) * math.log1p(-p)
            for i in range(failures + 1)
        ]
        top = max(terms)
        return math.exp(top) * sum(math.exp(t - top) for t in terms)

    low, high = failures / trials, 1.0
    for _ in range(100):  # the tail probability falls with p: bisect for alpha
        middle = 0.5 * (low + high)
        if at_most(middle) > alpha:
            low = middle
        else:
            high = middle
    return high


def lowest_threshold_with_zero_fpr(
    scores: np.ndarray,
    end_time_s: np.ndarray,
    owner: np.ndarray,
    episodes: Sequence[Episode],
    debounce: int = 1,
) -> float:
    """The lowest threshold that raises no alarm on any safe episode (so the earliest alarms)."""
    safe = np.array([not e.fell for e in episodes])
    safe_scores = scores[safe[owner]]
    if debounce > 1 and len(safe_scores):
        # With debouncing, the binding value is the max over episodes of the debounced minimum.
        worst = -np.inf
        for k in np.flatnonzero(safe):
            mine = owner == k
            s = scores[mine][np.argsort(end_time_s[mine], kind="stable")]
            if len(s) >= debounce:
                worst = max(worst, float(np.lib.stride_tricks.sliding_window_view(s, debounce).min(axis=1).max()))
        top = worst
    else:
        top = float(safe_scores.max()) if len(safe_scores) else -np.inf
    return just_over(top) if np.isfinite(top) else float(np.min(scores))


def thresholds_by_false_alarm_rate(
    scores: np.ndarray, owner: np.ndarray, episodes: Sequence[Episode], rates: Sequence[float]
) -> tuple[list[float], int]:
    """For each rate, the lowest threshold under which at most that share of the safe ``episodes``
    alarms (a score at or over the threshold in any of its windows, ``owner`` naming each
    window's episode), and the number of safe episodes. A rate that allows k of n alarms puts
    the threshold just over (:func:`just_over`) the (k+1)-th highest safe peak."""
    safe = np.flatnonzero([not e.fell for e in episodes])
    if not len(safe):
        raise ValueError("no safe episode to count false alarms on")
    peaks = np.full(len(episodes), -np.inf)
    np.maximum.at(peaks, owner, scores)
    ordered = np.sort(peaks[safe])[::-1]
    n = len(ordered)
    thresholds = []
    for rate in rates:
        allowed = math.floor(rate * n + 1e-9)  # alarmed trajectories the rate allows
        top = ordered[allowed] if allowed < n else ordered[-1]
        thresholds.append(just_over(float(top)) if np.isfinite(top) else float(np.min(scores)))
    return thresholds, n
