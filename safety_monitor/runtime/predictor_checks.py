"""What a fall predictor must satisfy before a monitor may use it: the checks behind every load.

A model directory that passes its format check can still hold garbage that the monitor would run
on silently: a threshold of 2.0 never alarms, 0 alarms before any push, NaN or integer weights
never alarm, a convolution cut by one input channel shifts every feature. :func:`check_predictor`
refuses all of these, naming the field, both on load and when a monitor is built from a
:class:`FallPredictor` in memory.
"""

from __future__ import annotations

import math

import numpy as np

from models.dcm_frame import FRAMES
from models.features import FEATURE_SETS
from robots.errors import SafetyMonitorError
from safety_monitor.runtime.cnn_config import CnnConfig
from safety_monitor.runtime.predictor import FallPredictor, FalseAlarmCurve
from safety_monitor.runtime.scaler import MinMaxScaler

# Sample rates the networks can be run at [Hz]: above 1 kHz is faster than any control loop here;
# under 1 Hz a window of samples spans more time than a standing fall takes (a rate of 1e-300
# loaded, and its monitor warmed up for ever).
MIN_SAMPLE_RATE_HZ = 1.0
MAX_SAMPLE_RATE_HZ = 1000.0
# The longest lead time seen in training [s]; past a minute it is no standing fall.
MAX_HORIZON_S = 60.0


# The baseline rules a model stores a threshold for (safety_monitor.learning.baselines.RULES, which
# this wing may not import; a test pins the two): evaluate scores every one, the monitor's
# capture-point rule reads its own.
BASELINE_RULES = ("com_height", "capture_point", "zmp_margin")


class PredictorCheckError(SafetyMonitorError):
    """A predictor (or model directory) whose contents a monitor must not run on."""


def _fail(where: str, field: str, message: str) -> PredictorCheckError:
    return PredictorCheckError(f"{where}: {field} {message}", field)


def cnn_shapes(config: CnnConfig) -> dict[str, tuple[int, ...]]:
    """The parameter shapes (torch's layout) of a 1D CNN of this architecture."""
    f, h = config.filters, config.hidden
    return {
        "conv.weight": (f, config.features, config.kernel),
        "conv.bias": (f,),
        "fc1.weight": (h, f * config.pooled),
        "fc1.bias": (h,),
        "fc2.weight": (config.outputs, h),
        "fc2.bias": (config.outputs,),
    }


def check_arrays(arrays: dict[str, np.ndarray], shapes: dict[str, tuple[int, ...]], where: str, prefix: str) -> None:
    """Exactly these arrays, of these shapes, floating point and finite."""
    unknown = sorted(set(arrays) - set(shapes))
    missing = sorted(set(shapes) - set(arrays))
    if unknown:
        raise _fail(where, f"{prefix}/{unknown[0]}", "is not a parameter of this architecture")
    if missing:
        raise _fail(where, f"{prefix}/{missing[0]}", "is missing")
    for name, shape in shapes.items():
        value, field = arrays[name], f"{prefix}/{name}"
        if not isinstance(value, np.ndarray) or value.dtype.kind != "f" or value.dtype.itemsize < 4:
            # float16 too: this library writes float32, and half precision was rounded silently.
            kind = value.dtype if isinstance(value, np.ndarray) else type(value).__name__
            raise _fail(where, field, f"has dtype {kind}, expected floating point of 32 bits or more")
        if value.shape != shape:
            raise _fail(where, field, f"has shape {value.shape}, the architecture needs {shape}")
        if not np.isfinite(value).all():
            raise _fail(where, field, "holds non-finite values")
        with np.errstate(over="ignore"):
            single = value.astype(np.float32)  # what the NumPy CNN runs on
        if not np.isfinite(single).all():
            raise _fail(where, field, "holds values past float32's range (the network runs in float32)")


def _check_scaler(scaler: MinMaxScaler, features: int, where: str, field: str) -> None:
    for part, values in (("min", scaler.minimum), ("max", scaler.maximum)):
        values = np.asarray(values)
        if values.dtype.kind != "f" or values.shape != (features,):
            raise _fail(where, f"{field}.{part}", f"must be {features} numbers, got shape {values.shape}")
        if not np.isfinite(values).all():
            raise _fail(where, f"{field}.{part}", "holds non-finite values")
    if (np.asarray(scaler.maximum) < np.asarray(scaler.minimum)).any():
        raise _fail(where, f"{field}.max", "is below its min")
    with np.errstate(over="ignore"):
        span = np.asarray(scaler.span)  # what the inputs are divided by, in float32
    if not np.isfinite(span).all() or (span < np.finfo(np.float32).tiny).any():
        # Finite bounds whose float32 span overflows (every input scaled to 0) or is subnormal
        # (every probability NaN): probabilities silently wrong.
        raise _fail(where, f"{field}.max", "gives a span past float32's range or under its smallest normal")
    if features > 1 and (np.asarray(scaler.maximum) == np.asarray(scaler.minimum)).all():
        # Every input constant over the training windows: no network learns from that; a damaged file.
        raise _fail(where, f"{field}.max", "equals its min for every feature")


def _check_number(value: object, where: str, field: str, low: float, high: float, *, open_ends: bool) -> None:
    try:
        finite = not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
    except OverflowError:  # an integer past float's range (JSON holds any)
        finite = False
    if not finite or not isinstance(value, int | float):
        raise _fail(where, field, f"must be a finite number, got {value!r:.40}")
    inside = low < value < high if open_ends else low <= value <= high
    if not inside:
        ends = f"({low:g}, {high:g})" if open_ends else f"[{low:g}, {high:g}]"
        raise _fail(where, field, f"is {value!r}, outside {ends}")


def check_predictor(model: FallPredictor, where: str = "model") -> None:
    """Raise :class:`PredictorCheckError` naming the first field a monitor must not run on."""
    features = FEATURE_SETS.get(model.feature_set)
    if features is None:
        raise _fail(where, "feature_set", f"{model.feature_set!r} is not one of {sorted(FEATURE_SETS)}")
    for field, frame in (("classifier.frame", model.classifier_frame), ("lead_time.frame", model.lead_time_frame)):
        if frame not in FRAMES:
            raise _fail(where, field, f"{frame!r} is not one of {list(FRAMES)}")
    _check_number(
        model.sample_rate_hz, where, "sample_rate_hz", MIN_SAMPLE_RATE_HZ, MAX_SAMPLE_RATE_HZ, open_ends=False
    )
    if isinstance(model.window, bool) or not isinstance(model.window, int) or model.window < 2:
        raise _fail(where, "window", f"must be a whole number of samples of at least 2, got {model.window!r}")
    # The probability threshold: 0 alarms on everything, 1 (or more) on nothing.
    _check_number(model.threshold, where, "classifier.threshold", 0.0, 1.0, open_ends=True)
    _check_number(model.logistic_threshold, where, "baselines.logistic_threshold", 0.0, 1.0, open_ends=True)
    for name, value in model.baseline_thresholds.items():
        if name not in BASELINE_RULES:  # a typo: the rule it meant would have no threshold
            raise _fail(where, f"baselines.{name}", f"is no baseline rule (those are {', '.join(BASELINE_RULES)})")
        _check_number(value, where, f"baselines.{name}", -math.inf, math.inf, open_ends=True)
    _check_number(model.horizon_s, where, "lead_time.horizon_s", 0.0, MAX_HORIZON_S, open_ends=True)
    if len(model.interval_offsets) != 3:
        raise _fail(where, "lead_time.interval_offsets", "must be three numbers")
    for value in model.interval_offsets:
        _check_number(value, where, "lead_time.interval_offsets", -1e3, 1e3, open_ends=False)
    # (weights prefix, parameters, architecture, its field in model.json, features, outputs)
    nets = (
        ("classifier", model.classifier, model.classifier_config, "classifier.architecture", features.classifier, 1),
        (
            "lead_time_classifier",
            model.lead_time_classifier,
            model.lead_time_config,
            "lead_time.classifier_architecture",
            features.lead_time,
            3,
        ),
        (
            "regressor",
            model.regressor,
            model.regressor_config,
            "lead_time.regressor_architecture",
            features.lead_time,
            1,
        ),
    )
    for name, params, config, field, names, outputs in nets:
        n_features = len(names)
        if config.features != n_features:
            raise _fail(where, f"{field}.features", f"is {config.features}, the {features.name} set has {n_features}")
        if config.window != model.window:
            raise _fail(where, f"{field}.window", f"is {config.window}, the model's window {model.window}")
        if config.outputs != outputs:
            raise _fail(where, f"{field}.outputs", f"is {config.outputs}, expected {outputs}")
        check_arrays(params, cnn_shapes(config), where, name)
    logistic_inputs = model.window * len(features.classifier)
    check_arrays(model.logistic, {"weight": (1, logistic_inputs), "bias": (1,)}, where, "logistic")
    _check_scaler(model.classifier_scaler, len(features.classifier), where, "classifier.scaler")
    _check_scaler(model.lead_time_scaler, len(features.lead_time), where, "lead_time.scaler")
    if model.false_alarm_curve is not None:
        _check_curve(model.false_alarm_curve, model.threshold, where)


def _check_curve(curve: FalseAlarmCurve, threshold: float, where: str) -> None:
    """Rates increasing in (0, 1), one threshold each in (0, threshold], none rising with the rate:
    a curve that breaks these would hand a fallback a threshold that means another rate."""
    field = "classifier.false_alarm_curve"
    count = curve.safe_trajectories
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise _fail(where, f"{field}.safe_trajectories", f"must be a positive whole number, got {count!r}")
    if not curve.fpr or len(curve.fpr) != len(curve.threshold):
        raise _fail(
            where,
            field,
            f"must hold as many thresholds as rates, at least one ({len(curve.fpr)} rates, "
            f"{len(curve.threshold)} thresholds)",
        )
    for rate in curve.fpr:
        _check_number(rate, where, f"{field}.fpr", 0.0, 1.0, open_ends=True)
    for value in curve.threshold:
        _check_number(value, where, f"{field}.threshold", 0.0, 1.0, open_ends=True)
        if value > threshold:
            raise _fail(where, f"{field}.threshold", f"holds {value!r}, above the classifier's threshold {threshold!r}")
    if any(b <= a for a, b in zip(curve.fpr, curve.fpr[1:], strict=False)):
        raise _fail(where, f"{field}.fpr", "must increase")
    if any(b > a for a, b in zip(curve.threshold, curve.threshold[1:], strict=False)):
        raise _fail(where, f"{field}.threshold", "must not rise as the rate does")
