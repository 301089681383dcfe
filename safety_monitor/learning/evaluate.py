"""Evaluate a trained model and the baselines on datasets; the paper's Tables I and II.

Everything runs through the NumPy runtime (the monitor's path). Windows are scored from the
fault onset, as in the paper; ``fpr_whole_trajectory`` also scores the windows before it (the
warm-up push included), which is what an always-on monitor sees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.features import FEATURE_SETS
from robots.errors import InvalidConfigError
from robots.numbers import is_number
from safety_monitor.data.dataset import Dataset, DatasetError, named_sets
from safety_monitor.data.protocol import sector_name
from safety_monitor.learning.baselines import RULES, describe, rule_alarms
from safety_monitor.learning.metrics import first_alarms, outcomes, summarise
from safety_monitor.learning.train import fingerprint, logistic_probability
from safety_monitor.learning.windows import Episode, Windows, episodes_from, make_windows
from safety_monitor.runtime.numpy_cnn import NumpyCnn, fault_probability
from safety_monitor.runtime.predictor import INTERVALS, FallPredictor, lead_time_class

# The paper also reports its pipeline with the fall height trimmed to 0.95 m, the lowest CoM height
# Digit reached on hardware: 0.79 of its standing height. The same fraction of Talos's is used.
TRIMMED_FALL_FRACTION = 0.79


@dataclass(frozen=True)
class EvaluationSet:
    name: str
    classifier_episodes: list[Episode]
    lead_episodes: list[Episode]


def check_set(dataset: Dataset, model: FallPredictor, name: str) -> None:
    """Refuse what is no data set, another robot's set, or one sampled at another rate."""
    if not isinstance(dataset, Dataset):
        raise InvalidConfigError(f"{name}: expected a Dataset (load_dataset), got {type(dataset).__name__}", "data")
    robot = dataset.info.get("robot")
    if robot != model.robot:
        raise DatasetError(f"{name} is a data set of {robot!r}, the model is {model.robot!r}'s", "robot")
    fps = dataset.info.get("fps")
    if fps != model.sample_rate_hz:
        raise DatasetError(
            f"{name} is sampled at {fps} Hz, the model at {model.sample_rate_hz:g} Hz: evaluate on a data set "
            "generated at the model's rate",
            "fps",
        )


def sets_from(dataset: Dataset, model: FallPredictor, name: str) -> list[EvaluationSet]:
    """The training dataset gives its held-out test split and its intermittent episodes; any other
    dataset is used whole. Another robot's set, or one sampled at another rate, is refused."""
    check_set(dataset, model, name)
    features = FEATURE_SETS[model.feature_set]
    clf = episodes_from(dataset, features.classifier)
    lead = episodes_from(dataset, features.lead_time)
    if fingerprint(dataset) == model.dataset_fingerprint:
        test = set(model.training.get("test_episode_indices", []))  # type: ignore[call-overload]
        picks = {
            "abrupt+incipient (test)": [k for k, e in enumerate(clf) if e.index in test],
            "intermittent": [k for k, e in enumerate(clf) if e.fault_type == "intermittent"],
        }
    else:
        picks = {name: list(range(len(clf)))}
    return [EvaluationSet(n, [clf[k] for k in ks], [lead[k] for k in ks]) for n, ks in picks.items() if ks]


def _summary_with_types(episodes: Sequence[Episode], alarms: Sequence[float | None]) -> dict[str, Any]:
    results = outcomes(episodes, alarms)
    out: dict[str, Any] = summarise(results).to_json()
    out["by_fault_type"] = {
        kind: summarise([r for r in results if r.fault_type == kind]).to_json()
        for kind in sorted({r.fault_type for r in results})
    }
    return out


def predict_lead_time(model: FallPredictor, x_lead_scaled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval class and predicted lead time [s]: the regressor within [0, 1] s, else the
    interval's infimum (1 or 2 s), as in the paper."""
    classes = model.lead_time_interval(NumpyCnn(model.lead_time_classifier, model.window)(x_lead_scaled))
    regressed = NumpyCnn(model.regressor, model.window)(x_lead_scaled)[:, 0]
    predicted = np.where(classes == 0, np.clip(regressed, 0.0, 1.0), np.where(classes == 1, 1.0, 2.0))
    return classes, predicted


def evaluate_set(model: FallPredictor, s: EvaluationSet) -> dict[str, Any]:
    clf, lead = s.classifier_episodes, s.lead_episodes
    windows = make_windows(
        clf, from_fault=True, subtract_initial=model.subtract_initial, frame=model.classifier_dcm_frame
    )
    x = model.classifier_scaler.transform(windows.x)
    probability = fault_probability(model.classifier, x)
    alarms = first_alarms(probability, windows.end_time_s, windows.episode, len(clf), model.threshold)
    report: dict[str, Any] = _summary_with_types(clf, alarms)
    whole = make_windows(
        clf, from_fault=False, subtract_initial=model.subtract_initial, frame=model.classifier_dcm_frame
    )
    whole_p = fault_probability(model.classifier, model.classifier_scaler.transform(whole.x))
    whole_alarms = first_alarms(whole_p, whole.end_time_s, whole.episode, len(clf), model.threshold)
    safe = [k for k, e in enumerate(clf) if not e.fell]
    early = [k for k, e in enumerate(clf) if e.fell and (a := whole_alarms[k]) is not None and a < e.fault_time_s]
    report["fpr_whole_trajectory"] = sum(whole_alarms[k] is not None for k in safe) / len(safe) if safe else None
    # How near the safe trajectory that came nearest came to the threshold (a safety case's margin).
    safe_windows = np.isin(whole.episode, safe)
    report["highest_safe_probability"] = float(whole_p[safe_windows].max()) if safe_windows.any() else None
    report["alarms_before_fault_on_unsafe"] = len(early)

    # Lead-time components on every window of the unsafe episodes between the onset and the fall.
    unsafe_lead = [e for e in lead if e.fell]
    lead_report: dict[str, Any] = {}
    regressor_report: dict[str, Any] = {}
    pipeline: dict[str, Any] = {}
    if unsafe_lead:
        lw = make_windows(
            unsafe_lead, from_fault=True, subtract_initial=model.subtract_initial, frame=model.lead_time_dcm_frame
        )
        xl = model.lead_time_scaler.transform(lw.x)
        classes, predicted = predict_lead_time(model, xl)
        truth = lead_time_class(lw.lead_time_s)
        lead_report = {
            "accuracy": {
                name: float(np.mean(classes[truth == c] == c)) if np.any(truth == c) else None
                for c, name in enumerate(INTERVALS)
            },
            "windows": {name: int(np.sum(truth == c)) for c, name in enumerate(INTERVALS)},
        }
        near = lw.lead_time_s <= 1.0
        regressor_error = np.full(len(lw.lead_time_s), np.nan)
        if near.any():
            regressed = NumpyCnn(model.regressor, model.window)(xl[near])[:, 0]
            regressor_error[near] = np.abs(regressed - lw.lead_time_s[near])
            regressor_report = _regressor_summary(regressor_error[near])
        # The same on the windows the pipeline answers: those the classifier puts at or over the
        # threshold (the monitor runs the lead-time components on no other window).
        unsafe_positions = [k for k, e in enumerate(lead) if e.fell]
        flagged = _flagged_lead_windows(probability, windows, lw, unsafe_positions) >= model.threshold
        lead_report["over_threshold"] = {
            "accuracy": {
                name: float(np.mean(classes[flagged & (truth == c)] == c)) if np.any(flagged & (truth == c)) else None
                for c, name in enumerate(INTERVALS)
            },
            "windows": {name: int(np.sum(flagged & (truth == c))) for c, name in enumerate(INTERVALS)},
        }
        if regressor_report:
            regressor_report["over_threshold"] = (
                _regressor_summary(regressor_error[near & flagged]) if np.any(near & flagged) else {}
            )
        # The whole pipeline at each alarm: predicted vs true lead time, at the real and trimmed fall.
        window_owner = np.array(unsafe_positions)[lw.episode]  # each lead window's position in clf
        owner_of = {k: n for n, k in enumerate(unsafe_positions)}
        predicted_at_alarm, true_at_alarm, paper_true, trimmed = [], [], [], []
        interval_right: list[bool] = []
        for k in unsafe_positions:
            alarm = alarms[k]
            e = lead[k]
            if alarm is None or e.fall_time_s is None or alarm > e.fall_time_s:
                continue
            owner = owner_of[k]
            rows = np.flatnonzero((lw.episode == owner) & (np.abs(lw.end_time_s - alarm) < 1e-6))
            if not len(rows):
                continue
            p = float(predicted[rows[0]])
            t = e.fall_time_s - alarm
            interval_right.append(bool(classes[rows[0]] == truth[rows[0]]))
            predicted_at_alarm.append(p)
            true_at_alarm.append(t)
            paper_true.append(t if t <= 1.0 else (1.0 if t <= 2.0 else 2.0))
            after = e.time_s >= e.fault_time_s
            below = np.flatnonzero(after & (e.com_height_m < TRIMMED_FALL_FRACTION * e.com_height_m[0]))
            # An alarm after the (trimmed) fall is no alarm: it counts toward neither trimmed mean.
            if len(below) and (trimmed_lead := float(e.time_s[below[0]] - alarm)) >= 0:
                trimmed.append((p, trimmed_lead))
        if predicted_at_alarm:
            within = [abs(p - t) for p, t in zip(predicted_at_alarm, true_at_alarm, strict=True) if t <= 1.0]
            pipeline = {
                "trajectories": len(predicted_at_alarm),
                "mean_predicted_lead_time_s": float(np.mean(predicted_at_alarm)),
                "mean_true_lead_time_s": float(np.mean(true_at_alarm)),
                "mean_true_lead_time_paper_s": float(np.mean(paper_true)),
                # None where every alarm came more than 1 s ahead (NaN reached report.json and model.json).
                "max_abs_error_within_1s_s": float(max(within)) if within else None,
                "interval_accuracy_at_alarm": float(np.mean(interval_right)),
                "trimmed_fall_fraction": TRIMMED_FALL_FRACTION,
                "trimmed_alarms_before_trimmed_fall": len(trimmed),
                "trimmed_mean_predicted_lead_time_s": float(np.mean([p for p, _ in trimmed])) if trimmed else None,
                "trimmed_mean_true_lead_time_s": float(np.mean([t for _, t in trimmed])) if trimmed else None,
            }
    report["lead_time_classifier"] = lead_report
    report["regressor"] = regressor_report
    report["pipeline"] = pipeline

    # The same per azimuth sector and per pushed link of the (last) fault, with the capture-point
    # rule beside: it is omnidirectional by construction.
    results = outcomes(clf, alarms)
    capture = outcomes(clf, rule_alarms("capture_point", model.baseline_thresholds["capture_point"], clf))
    for field, key in (("by_sector", lambda e: sector_name(e.direction_deg)), ("by_link", lambda e: e.body)):
        groups: dict[str, list[int]] = {}
        for k, e in enumerate(clf):
            groups.setdefault(key(e), []).append(k)
        table: dict[str, Any] = {}
        for group, members in sorted(groups.items(), key=lambda item: _group_order(item[0])):
            entry: dict[str, Any] = summarise([results[k] for k in members]).to_json()
            entry["capture_point"] = summarise([capture[k] for k in members]).to_json()
            if unsafe_lead:
                mine = np.isin(window_owner, members)
                entry["lead_time_accuracy"] = {
                    name: float(np.mean(classes[mine & (truth == c)] == c)) if np.any(mine & (truth == c)) else None
                    for c, name in enumerate(INTERVALS)
                }
                errors = regressor_error[mine & near]
                entry["regressor"] = _regressor_summary(errors) if len(errors) else {}
            table[group] = entry
        report[field] = table

    baselines: dict[str, Any] = {}
    for name in RULES:
        threshold = model.baseline_thresholds[name]
        entry = _summary_with_types(clf, rule_alarms(name, threshold, clf))
        entry["rule"] = describe(name, threshold)
        baselines[name] = entry
    logistic = logistic_probability(model.logistic, x)
    entry = _summary_with_types(
        clf, first_alarms(logistic, windows.end_time_s, windows.episode, len(clf), model.logistic_threshold)
    )
    entry["rule"] = f"logistic regression p >= {model.logistic_threshold:.4f}"
    baselines["logistic_regression"] = entry
    report["baselines"] = baselines
    return report


def _flagged_lead_windows(
    probability: np.ndarray, windows: Windows, lead_windows: Windows, unsafe_positions: Sequence[int]
) -> np.ndarray:
    """The classifier's probability for each lead-time window: the classifier's windows of the
    unsafe episodes are the lead-time windows, row for row (both from the onset, the same
    episodes in the same order)."""
    rows = np.isin(windows.episode, unsafe_positions)
    position = {k: n for n, k in enumerate(unsafe_positions)}  # an episode's place among the unsafe ones
    if not (
        int(rows.sum()) == len(lead_windows.end_time_s)
        and np.array_equal(windows.end_time_s[rows], lead_windows.end_time_s)
        and [position[int(k)] for k in windows.episode[rows]] == lead_windows.episode.tolist()
    ):
        raise DatasetError(
            "the classifier's and the lead-time components' windows of the unsafe episodes differ", "features"
        )
    return np.asarray(probability[rows])


def fall_windows(
    model: FallPredictor, dataset: Dataset, name: str = "data"
) -> tuple[list[Episode], Windows, np.ndarray]:
    """The falls of the whole set (``name`` for messages; with the lead-time features), their
    lead-time windows from the onset (in the model's lead-time frame, unscaled) and the critical
    fault classifier's probability on each window: what the lead-time components are scored on,
    and which of those windows the pipeline answers (probability at or over the threshold).
    Refused as :func:`sets_from` refuses, and a set with no fall."""
    check_set(dataset, model, name)
    features = FEATURE_SETS[model.feature_set]
    clf = episodes_from(dataset, features.classifier)
    lead = episodes_from(dataset, features.lead_time)
    falls = [k for k, e in enumerate(clf) if e.fell]
    if not falls:
        raise DatasetError(f"{name} holds no fall: the lead-time components have nothing to score", "data")
    windows = make_windows(
        [clf[k] for k in falls],
        from_fault=True,
        subtract_initial=model.subtract_initial,
        frame=model.classifier_dcm_frame,
    )
    probability = fault_probability(model.classifier, model.classifier_scaler.transform(windows.x))
    lead_falls = [lead[k] for k in falls]
    lw = make_windows(
        lead_falls, from_fault=True, subtract_initial=model.subtract_initial, frame=model.lead_time_dcm_frame
    )
    return lead_falls, lw, _flagged_lead_windows(probability, windows, lw, range(len(falls)))


def _regressor_summary(error: np.ndarray) -> dict[str, Any]:
    return {
        "max_abs_error_s": float(error.max()),
        "mean_abs_error_s": float(error.mean()),
        "median_abs_error_s": float(np.median(error)),
        "windows": len(error),
    }


def _group_order(name: str) -> tuple[int, float | str]:
    """Sectors in azimuth order, then links by name."""
    try:
        return (0, float(name))
    except ValueError:
        return (1, name)


def evaluate(model: FallPredictor, datasets: Sequence[tuple[str, Dataset]]) -> dict[str, dict[str, Any]]:
    """Each named set's report under its name; two sets of one name are refused (the second
    would replace the first's row)."""
    threshold = model.threshold  # set in memory (evaluate at another threshold): NaN or 1.5 would score garbage
    if not (is_number(threshold) and 0.0 < threshold < 1.0):
        raise InvalidConfigError(f"the model's threshold must be a number in (0, 1), got {threshold!r}", "threshold")
    out: dict[str, dict[str, Any]] = {}
    for name, dataset in named_sets(datasets, "data"):
        for s in sets_from(dataset, model, name):
            if s.name in out:
                raise InvalidConfigError(f"two evaluation sets are named {s.name!r}: give them different names", "data")
            out[s.name] = evaluate_set(model, s)
    return out


def _f(value: Any, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _fpr_cell(summary: dict[str, Any]) -> str:
    """The FPR and its 95 % upper bound; "n/a" for a group with no safe trajectory (no rate)."""
    if summary.get("safe") == 0:
        return "n/a"
    return f"{_f(summary['fpr'], 3)} ({_f(summary['fpr_upper_95'], 3)})"


def _rate(summary: dict[str, Any], key: str, of: str) -> str:
    """A rate, "n/a" where its denominator (the safe or unsafe trajectories) is 0."""
    return "n/a" if summary.get(of) == 0 else _f(summary[key], 3)


def _row(*cells: object) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _header(*names: str) -> list[str]:
    return [_row(*names), _row(*["---"] * len(names))]


def tables(report: dict[str, dict[str, Any]]) -> str:
    """Markdown tables shaped like the paper's Tables I and II, plus the components and baselines."""
    out = ["Table I - critical fault classifier (trajectory level, windows from the fault onset)", ""]
    out += _header(
        "data set",
        "trajectories (safe/unsafe)",
        "mean lead time [s]",
        "min lead time [s]",
        "mean response time [s]",
        "FPR (95 % upper bound)",
        "FNR",
        "FPR, whole trajectory",
    )
    for name, r in report.items():
        out.append(
            _row(
                name,
                f"{r['trajectories']} ({r['safe']}/{r['unsafe']})",
                _f(r["mean_lead_time_s"]),
                _f(r["min_lead_time_s"]),
                _f(r["mean_response_time_s"]),
                _fpr_cell(r),
                _rate(r, "fnr", "unsafe"),
                _rate(r, "fpr_whole_trajectory", "safe"),
            )
        )
    out += [
        "",
        "Table II - whole pipeline (classifier -> lead-time classifier -> regressor or interval infimum)",
        "",
    ]
    out += _header(
        "data set",
        "fall height",
        "alarmed unsafe trajectories",
        "mean predicted lead time [s]",
        "mean true lead time [s]",
        "paper-style true [s]",
    )
    for name, r in report.items():
        p = r["pipeline"]
        if not p:
            continue
        out.append(
            _row(
                name,
                "fall criterion",
                p["trajectories"],
                _f(p["mean_predicted_lead_time_s"]),
                _f(p["mean_true_lead_time_s"]),
                _f(p["mean_true_lead_time_paper_s"]),
            )
        )
        out.append(
            _row(
                name,
                f"{TRIMMED_FALL_FRACTION:.2f} x standing CoM height",
                f"{p['trimmed_alarms_before_trimmed_fall']} alarmed before it",
                _f(p["trimmed_mean_predicted_lead_time_s"]),
                _f(p["trimmed_mean_true_lead_time_s"]),
                "",
            )
        )
    out += ["", "Lead-time components (windows between the onset and the fall)", ""]
    out += _header(
        "data set",
        "accuracy [0,1]",
        "accuracy (1,2]",
        "accuracy (2,H]",
        "regressor max / mean / median abs error [s]",
    )
    for name, r in report.items():
        acc, reg = r["lead_time_classifier"].get("accuracy", {}), r["regressor"]
        if not acc:
            continue
        errors = " / ".join(_f(reg.get(k), 3) for k in ("max_abs_error_s", "mean_abs_error_s", "median_abs_error_s"))
        out.append(_row(name, _f(acc.get("[0,1]")), _f(acc.get("(1,2]")), _f(acc.get("(2,H]")), errors))
    out += [
        "",
        "Lead-time components on the windows the pipeline answers (the classifier at or over its threshold), "
        "and at each fall's alarm",
        "",
    ]
    out += _header(
        "data set",
        "windows [0,1] / (1,2] / (2,H]",
        "accuracy [0,1] / (1,2] / (2,H]",
        "regressor max / mean abs error [s]",
        "interval right at the alarm",
        "lead-time max abs error at the alarm, within 1 s [s]",
    )
    for name, r in report.items():
        over = r["lead_time_classifier"].get("over_threshold", {})
        if not over:
            continue
        acc, count, reg = over["accuracy"], over["windows"], r["regressor"].get("over_threshold", {})
        p = r["pipeline"]
        out.append(
            _row(
                name,
                " / ".join(str(count[interval]) for interval in INTERVALS),
                " / ".join(_f(acc.get(interval)) for interval in INTERVALS),
                f"{_f(reg.get('max_abs_error_s'), 3)} / {_f(reg.get('mean_abs_error_s'), 3)}",
                _f(p.get("interval_accuracy_at_alarm")),
                _f(p.get("max_abs_error_within_1s_s"), 3),
            )
        )
    out += ["", "Baselines, same trajectories and metrics (thresholds tuned on validation for FPR 0)", ""]
    out += _header("data set", "predictor", "mean lead time [s]", "mean response time [s]", "FPR", "FNR")
    for name, r in report.items():
        for label, b in [("1D CNN", r), *((b["rule"], b) for b in r["baselines"].values())]:
            out.append(
                _row(
                    name,
                    label,
                    _f(b["mean_lead_time_s"]),
                    _f(b["mean_response_time_s"]),
                    _rate(b, "fpr", "safe"),
                    _rate(b, "fnr", "unsafe"),
                )
            )
    for field, title in (("by_sector", "azimuth sector of the (last) fault [deg]"), ("by_link", "pushed link")):
        out += ["", f"By {title}: the 1D CNN, then the capture-point rule (CP) on the same trajectories", ""]
        out += _header(
            "data set",
            "group",
            "safe / unsafe",
            "FPR (95 % upper bound)",
            "FNR",
            "mean / min lead [s]",
            "accuracy [0,1] / (1,2]",
            "regressor max error [s]",
            "CP: FPR / FNR / mean lead [s]",
        )
        for name, r in report.items():
            for group, g in r.get(field, {}).items():
                acc, reg, cp = g.get("lead_time_accuracy", {}), g.get("regressor", {}), g["capture_point"]
                out.append(
                    _row(
                        name,
                        group,
                        f"{g['safe']} / {g['unsafe']}",
                        _fpr_cell(g),
                        _rate(g, "fnr", "unsafe"),
                        f"{_f(g['mean_lead_time_s'])} / {_f(g['min_lead_time_s'])}",
                        f"{_f(acc.get('[0,1]'))} / {_f(acc.get('(1,2]'))}",
                        _f(reg.get("max_abs_error_s"), 3),
                        f"{_rate(cp, 'fpr', 'safe')} / {_rate(cp, 'fnr', 'unsafe')} / {_f(cp['mean_lead_time_s'])}",
                    )
                )
    return "\n".join(out) + "\n"
