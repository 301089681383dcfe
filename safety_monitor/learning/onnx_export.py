"""ONNX export of a predictor directory: the three networks, for a C++ control stack.

Each network becomes one ONNX graph (opset :data:`OPSET`) built from the saved weights, with no
torch involved: input ``window``, float32 ``(batch, window, features)``, the features already
min-max scaled; output ``logits``, float32 ``(batch, outputs)``. The graph is
Transpose -> Conv -> Relu -> MaxPool(2) -> Flatten -> Gemm -> Relu -> Gemm, the same network as
:class:`safety_monitor.learning.cnn.Cnn1d` and :class:`safety_monitor.runtime.numpy_cnn.NumpyCnn`.

``predictor.json`` beside them holds what the networks do not: the feature names in input
order, each scaler's minimum and span (``x_scaled = (x - minimum) / span``, after subtracting the
run's first sample from every sample when ``subtract_initial``, not each window's first: offline
the episode's, in the monitor the first since it started, was reset or restarted after a gap),
the alarm threshold on the classifier's
sigmoid, the lead-time intervals and the offsets added to their logits before the argmax, and
the sample rate, and each network's ``frame``: "midsole" (the window as recorded) or "dcm" (the
horizontal pairs turned into the DCM's frame before scaling, :mod:`models.dcm_frame`: the pairs and
the DCM's inputs are listed by name). onnx and onnxruntime are the ``onnx`` extra: ``pip install safety-monitor[onnx]``.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from models.capture_point import GRAVITY_MPS2, MIN_HEIGHT_M
from models.dcm_frame import DcmFrame
from models.features import FEATURE_SETS
from robots.errors import InvalidConfigError
from safety_monitor.runtime.cnn_config import CnnConfig
from safety_monitor.runtime.predictor import INTERVALS, FallPredictor
from safety_monitor.runtime.predictor_files import MODEL_FORMAT, load_predictor

OPSET = 17
EXPORT_FORMAT = "safety-monitor-onnx/1"
INPUT_NAME = "window"
OUTPUT_NAME = "logits"
NETWORKS = ("classifier", "lead_time_classifier", "regressor")


def _onnx() -> Any:
    try:
        import onnx
    except ImportError:
        raise InvalidConfigError("ONNX export needs onnx: pip install 'safety-monitor[onnx]'", "onnx") from None
    return onnx


def cnn_graph(params: dict[str, np.ndarray], config: CnnConfig, name: str) -> Any:
    """The ONNX model of one 1D CNN (parameters named as in the torch state dict)."""
    onnx = _onnx()
    helper, numpy_helper = onnx.helper, onnx.numpy_helper
    expected = {
        "conv.weight": (config.filters, config.features, config.kernel),
        "conv.bias": (config.filters,),
        "fc1.weight": (config.hidden, config.filters * config.pooled),
        "fc1.bias": (config.hidden,),
        "fc2.weight": (config.outputs, config.hidden),
        "fc2.bias": (config.outputs,),
    }
    initialisers = []
    for key, shape in expected.items():
        value = np.asarray(params.get(key), dtype=np.float32)
        if value.shape != shape:
            raise InvalidConfigError(f"{name}: {key} has shape {value.shape}, its architecture {shape}", key)
        initialisers.append(numpy_helper.from_array(value, key))
    nodes = [
        helper.make_node("Transpose", [INPUT_NAME], ["channels"], perm=[0, 2, 1]),
        helper.make_node("Conv", ["channels", "conv.weight", "conv.bias"], ["conv"], kernel_shape=[config.kernel]),
        helper.make_node("Relu", ["conv"], ["conv_relu"]),
        helper.make_node("MaxPool", ["conv_relu"], ["pooled"], kernel_shape=[2], strides=[2]),
        helper.make_node("Flatten", ["pooled"], ["flat"], axis=1),
        helper.make_node("Gemm", ["flat", "fc1.weight", "fc1.bias"], ["fc1"], transB=1),
        helper.make_node("Relu", ["fc1"], ["fc1_relu"]),
        helper.make_node("Gemm", ["fc1_relu", "fc2.weight", "fc2.bias"], [OUTPUT_NAME], transB=1),
    ]
    float32 = onnx.TensorProto.FLOAT
    graph = helper.make_graph(
        nodes,
        name,
        [helper.make_tensor_value_info(INPUT_NAME, float32, ["batch", config.window, config.features])],
        [helper.make_tensor_value_info(OUTPUT_NAME, float32, ["batch", config.outputs])],
        initialisers,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="safety-monitor")
    model.ir_version = 8  # readable by onnxruntime 1.14 and later
    onnx.checker.check_model(model, full_check=True)
    return model


def export_description(model: FallPredictor) -> dict[str, object]:
    """``predictor.json``: everything beside the three graphs (see the module docstring)."""
    features = FEATURE_SETS[model.feature_set]

    def io(config: CnnConfig) -> dict[str, object]:
        return {
            "input": {"name": INPUT_NAME, "shape": ["batch", config.window, config.features], "dtype": "float32"},
            "output": {"name": OUTPUT_NAME, "shape": ["batch", config.outputs], "dtype": "float32"},
        }

    return {
        "format": EXPORT_FORMAT,
        "source_format": MODEL_FORMAT,
        "opset": OPSET,
        "robot": model.robot,
        "sample_rate_hz": model.sample_rate_hz,
        "window": model.window,
        "subtract_initial": model.subtract_initial,
        "feature_set": model.feature_set,
        "networks": {
            "classifier": {
                "file": "classifier.onnx",
                **io(model.classifier_config),
                "features": list(features.classifier),
                "frame": _frame(model.classifier_frame, features.classifier),
                "scaler": _scaler(model.classifier_scaler.minimum, model.classifier_scaler.span),
                "output_meaning": "critical-fault logit: p = sigmoid(logit); alarm when p >= threshold",
                "threshold": model.threshold,
                # Thresholds by false-alarm rate (an eager monitor's, say a stepping fallback's).
                **({} if model.false_alarm_curve is None else {"false_alarm_curve": model.false_alarm_curve.to_json()}),
            },
            "lead_time_classifier": {
                "file": "lead_time_classifier.onnx",
                **io(model.lead_time_config),
                "features": list(features.lead_time),
                "frame": _frame(model.lead_time_frame, features.lead_time),
                "scaler": _scaler(model.lead_time_scaler.minimum, model.lead_time_scaler.span),
                "output_meaning": "logits of the lead-time intervals; interval = argmax(logits + interval_offsets)",
                "intervals": list(INTERVALS),
                "interval_offsets": list(model.interval_offsets),
            },
            "regressor": {
                "file": "regressor.onnx",
                **io(model.regressor_config),
                "features": list(features.lead_time),
                "frame": "as lead_time_classifier",
                "scaler": "as lead_time_classifier",
                "output_meaning": "lead time [s], used (clipped to [0, 1]) when the interval is [0,1]",
            },
        },
        "horizon_s": model.horizon_s,
    }


def _frame(frame: str, names: tuple[str, ...]) -> dict[str, Any]:
    if frame == "midsole":
        return {"name": "midsole"}
    dcm = DcmFrame.of(names)
    return {
        "name": "dcm",
        "pairs": [
            [names[a], names[b], float(s)] for a, b, s in zip(dcm.x_columns, dcm.y_columns, dcm.y_signs, strict=True)
        ],
        "dcm_inputs": [names[k] for k in dcm.dcm_columns],
        "meaning": "each (x, s*y) pair minus the run's first sample (0), turned by -theta, theta the azimuth of "
        f"(com_xy - com_xy(0)) + (com_vel_xy - com_vel_xy(0)) / sqrt({GRAVITY_MPS2} / max(com_z, {MIN_HEIGHT_M})) "
        "at the window's last sample",
    }


def _scaler(minimum: np.ndarray, span: np.ndarray) -> dict[str, list[float]]:
    return {"minimum": [float(v) for v in minimum], "span": [float(v) for v in span]}


def export_onnx(model_dir: str | Path, out: str | Path) -> list[Path]:
    """Write the three ONNX graphs and ``predictor.json`` of the predictor in ``model_dir`` into
    the directory ``out``; returns the written paths. ``out`` is missing, empty or an earlier
    export (only these four files): anything else there is refused, never overwritten. All
    four are written whole to temporary names first, then renamed: a failed export leaves the
    folder as it was (the renames, one file each, are the only window)."""
    model = load_predictor(model_dir)
    out = Path(out)
    payloads = {
        f"{name}.onnx": cnn_graph(getattr(model, name), getattr(model, _config_name(name)), name).SerializeToString()
        for name in NETWORKS
    }
    payloads["predictor.json"] = (json.dumps(export_description(model), indent=2) + "\n").encode()
    _check_out(out, set(payloads))
    made = [folder for folder in (out, *out.parents) if not folder.exists()]  # removed again on failure
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidConfigError(f"cannot make the export folder {out}: {exc.strerror or exc}", "onnx") from None
    umask = os.umask(0)
    os.umask(umask)
    temporaries: dict[str, str] = {}
    replaced: list[str] = []
    try:
        for file, payload in payloads.items():
            fd, temporaries[file] = tempfile.mkstemp(dir=out, prefix=f".{file}.")
            with os.fdopen(fd, "wb") as handle:
                handle.write(payload)
            os.chmod(temporaries[file], 0o666 & ~umask)  # mkstemp makes it private; these are for others to read
        for file, tmp in temporaries.items():
            os.replace(tmp, out / file)
            replaced.append(file)
    except OSError as exc:
        done = f"{', '.join(replaced)} replaced, the rest not: export again" if replaced else "nothing replaced"
        raise InvalidConfigError(f"export to {out} failed ({exc.strerror or exc}); {done}", "onnx") from None
    finally:
        for tmp in temporaries.values():
            Path(tmp).unlink(missing_ok=True)
        if made and not replaced:  # the folders it made, innermost first, each only if empty
            with contextlib.suppress(OSError):
                for folder in made:
                    folder.rmdir()
    return [out / file for file in payloads]


def _check_out(out: Path, files: set[str]) -> None:
    """Refuse an export folder that is a file, or that holds anything but an earlier export."""
    if out.exists() and not out.is_dir():
        raise InvalidConfigError(f"{out} is a file; --onnx takes a directory", "onnx")
    if not out.is_dir():
        return
    stale = []
    for path in sorted(out.iterdir()):
        if path.is_file() and any(re.fullmatch(rf"\.{re.escape(file)}\.[a-z0-9_]{{8}}", path.name) for file in files):
            stale.append(path)  # mkstemp's name for a temporary of an interrupted export
            continue
        if path.name not in files or not path.is_file():
            raise InvalidConfigError(
                f"{out} holds {path.name!r}, which no export of this library has: export into a new or empty folder "
                "(or an earlier export, whose four files are replaced)",
                "onnx",
            )
    for path in stale:  # only once the folder is accepted
        path.unlink(missing_ok=True)


def _config_name(network: str) -> str:
    return {
        "classifier": "classifier_config",
        "lead_time_classifier": "lead_time_config",
        "regressor": "regressor_config",
    }[network]
