"""ONNX export: the three graphs run by onnxruntime on real windows equal the NumPy runtime."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest

from models.features import FEATURE_SETS
from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.onnx_export import INPUT_NAME, NETWORKS, OPSET, export_onnx
from safety_monitor.learning.windows import episodes_from, make_windows
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.numpy_cnn import NumpyCnn
from safety_monitor.runtime.predictor_files import load_predictor

ort = pytest.importorskip("onnxruntime")
onnx = pytest.importorskip("onnx")


def _session(path: Path) -> object:
    return ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])


@pytest.mark.parametrize("source", ["pretrained", "trained"])
def test_the_onnx_graphs_match_the_numpy_runtime_on_real_windows(
    source: str, trained: Path, small_dataset: Path, tmp_path: Path
) -> None:
    model_dir = pretrained_dir("talos") if source == "pretrained" else trained
    model = load_predictor(model_dir)
    written = export_onnx(model_dir, tmp_path / "onnx")
    assert sorted(p.name for p in written) == sorted([*(f"{n}.onnx" for n in NETWORKS), "predictor.json"])
    description = json.loads((tmp_path / "onnx" / "predictor.json").read_text())
    assert description["opset"] == OPSET and description["robot"] == "talos"

    # Real windows, raw: only the JSON's scaler and the ONNX graphs turn them into verdicts.
    dataset = load_dataset(small_dataset)
    features = FEATURE_SETS[model.feature_set]
    windows = make_windows(episodes_from(dataset, features.lead_time), from_fault=True, subtract_initial=False)
    assert len(windows.x) > 200
    nets = description["networks"]
    assert nets["classifier"]["features"] == list(features.classifier)
    assert nets["lead_time_classifier"]["features"] == list(features.lead_time)
    assert nets["classifier"]["frame"]["name"] == model.classifier_frame
    assert nets["lead_time_classifier"]["frame"]["name"] == model.lead_time_frame == "dcm"
    # The DCM frame as predictor.json describes it, implemented from its names alone, turns the
    # windows as the library does (first sample of the run = each window's own first here).
    frame = nets["lead_time_classifier"]["frame"]
    names = list(features.lead_time)
    x = windows.x[:50].astype(np.float64)
    start = x[:, 0, :]
    cx, cy, cz, vx, vy = (names.index(n) for n in frame["dcm_inputs"])
    last = x[:, -1, :]
    omega = np.sqrt(9.81 / last[:, cz])
    dx = last[:, cx] - start[:, cx] + (last[:, vx] - start[:, vx]) / omega
    dy = last[:, cy] - start[:, cy] + (last[:, vy] - start[:, vy]) / omega
    theta = np.arctan2(dy, dx)[:, None]
    by_hand = x.copy()
    for a_name, b_name, sign in frame["pairs"]:
        a, b = names.index(a_name), names.index(b_name)
        u, w = x[:, :, a] - start[:, None, a], sign * (x[:, :, b] - start[:, None, b])
        by_hand[:, :, a] = np.cos(theta) * u + np.sin(theta) * w
        by_hand[:, :, b] = np.cos(theta) * w - np.sin(theta) * u
    dcm = model.lead_time_dcm_frame
    assert dcm is not None
    library = np.stack([dcm.rotate(windows.x[k], start[k]) for k in range(50)])
    np.testing.assert_allclose(by_hand, library, atol=1e-6)
    raw_lead = windows.x
    raw_clf = raw_lead[:, :, : len(features.classifier)]

    def scaled(raw: np.ndarray, scaler: dict[str, list[float]]) -> np.ndarray:
        minimum, span = np.array(scaler["minimum"], np.float32), np.array(scaler["span"], np.float32)
        return ((raw - minimum) / span).astype(np.float32)

    x_clf = scaled(raw_clf, nets["classifier"]["scaler"])
    x_lead = scaled(raw_lead, nets["lead_time_classifier"]["scaler"])
    np.testing.assert_array_equal(x_clf, model.classifier_scaler.transform(raw_clf))
    np.testing.assert_array_equal(x_lead, model.lead_time_scaler.transform(raw_lead))
    for name, x in (("classifier", x_clf), ("lead_time_classifier", x_lead), ("regressor", x_lead)):
        session = _session(tmp_path / "onnx" / nets[name]["file"])
        (got,) = session.run(None, {INPUT_NAME: x})  # type: ignore[attr-defined]
        expected = NumpyCnn(getattr(model, name), model.window)(x)
        assert got.shape == expected.shape == (len(x), nets[name]["output"]["shape"][1])
        # float32 sums in another order. On 1595 real windows both runtimes lie 1.2e-5 (NumPy) and
        # 1.7e-5 (onnxruntime) from a float64 evaluation of the same weights (logits up to 54,
        # whose float32 spacing is 3.8e-6): 1e-5 between them is below float32's reach here.
        np.testing.assert_allclose(got, expected, rtol=1e-5, atol=3e-5)
        if name == "classifier":
            p_onnx = 1.0 / (1.0 + np.exp(-got[:, 0].astype(np.float64)))
            p_numpy = 1.0 / (1.0 + np.exp(-expected[:, 0].astype(np.float64)))
            np.testing.assert_allclose(p_onnx, p_numpy, atol=1e-5)
            threshold = nets["classifier"]["threshold"]
            assert threshold == model.threshold
            assert np.array_equal(p_onnx >= threshold, p_numpy >= threshold)
            curve = model.false_alarm_curve  # the eager thresholds travel with it, where there are any
            assert nets["classifier"].get("false_alarm_curve") == (None if curve is None else curve.to_json())
        if name == "lead_time_classifier":
            offsets = np.array(nets[name]["interval_offsets"])
            np.testing.assert_array_equal(np.argmax(got + offsets, axis=1), model.lead_time_interval(expected))


def test_export_refuses_what_is_not_a_model_directory(tmp_path: Path) -> None:
    from safety_monitor.runtime.predictor_files import PredictorFileError

    with pytest.raises(PredictorFileError) as refused:
        export_onnx(tmp_path, tmp_path / "out")
    assert refused.value.field == "model"
    assert not (tmp_path / "out").exists()  # nothing written


def test_the_cli_exports_the_shipped_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from safety_monitor.cli import main

    assert main(["export", "--robot", "g1", "--onnx", str(tmp_path / "g1")]) == 0
    printed = capsys.readouterr().out.split()
    assert [Path(p).name for p in printed] == [
        "classifier.onnx",
        "lead_time_classifier.onnx",
        "regressor.onnx",
        "predictor.json",
    ]
    for name in NETWORKS:
        onnx.checker.check_model(str(tmp_path / "g1" / f"{name}.onnx"), full_check=True)
    # G1's shipped model carries its false-alarm curve: step's threshold is there for a C++ stack too.
    description = json.loads((tmp_path / "g1" / "predictor.json").read_text())
    assert description["networks"]["classifier"]["false_alarm_curve"]["fpr"][0] == 0.01


def test_export_never_overwrites_a_folder_that_is_no_export_and_replaces_all_four_or_none(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from robots.errors import InvalidConfigError

    data_set = tmp_path / "a-data-set"
    (data_set / "meta").mkdir(parents=True)
    with pytest.raises(InvalidConfigError, match="'meta'") as refused:
        export_onnx(pretrained_dir("talos"), data_set)
    assert refused.value.field == "onnx" and sorted(p.name for p in data_set.iterdir()) == ["meta"]
    (tmp_path / "a-file").write_text("")
    with pytest.raises(InvalidConfigError) as refused:
        export_onnx(pretrained_dir("talos"), tmp_path / "a-file" / "sub")
    assert refused.value.field == "onnx"
    export = tmp_path / "export"
    export_onnx(pretrained_dir("g1"), export)
    before = {p.name: p.read_bytes() for p in export.iterdir()}
    (export / ".predictor.json.swp").write_text("an editor's")  # not ours: refused, and kept
    with pytest.raises(InvalidConfigError, match="swp"):
        export_onnx(pretrained_dir("talos"), export)
    (export / ".predictor.json.swp").unlink()
    (export / ".regressor.onnx.ab_c1234").write_text("")  # an interrupted export's temporary: removed
    real_mkstemp = tempfile.mkstemp
    calls: list[object] = []

    def failing_mkstemp(*args: object, **kwargs: object) -> tuple[int, str]:  # the disk fills on the third file
        calls.append(kwargs.get("prefix"))
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real_mkstemp(*args, **kwargs)  # type: ignore[call-overload,no-any-return]

    monkeypatch.setattr(tempfile, "mkstemp", failing_mkstemp)
    with pytest.raises(InvalidConfigError, match="nothing replaced"):
        export_onnx(pretrained_dir("talos"), export)
    monkeypatch.setattr(tempfile, "mkstemp", real_mkstemp)
    assert {p.name: p.read_bytes() for p in export.iterdir()} == before  # G1's export whole, no temporaries
    export_onnx(pretrained_dir("talos"), export)  # an earlier export is replaced
    assert json.loads((export / "predictor.json").read_text())["robot"] == "talos"
    calls.clear()
    monkeypatch.setattr(tempfile, "mkstemp", failing_mkstemp)
    with pytest.raises(InvalidConfigError, match="nothing replaced"):
        export_onnx(pretrained_dir("talos"), tmp_path / "new" / "deeper")
    assert not (tmp_path / "new").exists()  # the folders it made removed again: as they were


def test_the_export_says_subtract_initial_takes_off_the_runs_first_sample() -> None:
    """As the offline windows and the monitor do; it said the window's first sample."""
    import safety_monitor.learning.onnx_export as onnx_export

    doc = " ".join((onnx_export.__doc__ or "").split())
    assert "run's first sample" in doc and "not each window's first" in doc
    assert "after subtracting the window's first sample" not in doc


def test_the_exported_frame_says_how_the_com_height_is_bounded() -> None:
    """A window less its first sample has com_z near 0: the frame divides by max(com_z, 1 mm), as
    models.dcm_frame does; the description left the bound out (a runtime of one's own divided by 0)."""
    from models.capture_point import MIN_HEIGHT_M
    from safety_monitor.learning.onnx_export import export_description
    from safety_monitor.runtime.predictor_files import load_predictor

    def meanings(node: object) -> list[str]:
        if isinstance(node, dict):
            own = [str(node["meaning"])] if node.get("name") == "dcm" else []
            return own + [m for value in node.values() for m in meanings(value)]
        return [m for value in node for m in meanings(value)] if isinstance(node, list) else []

    found = meanings(export_description(load_predictor(pretrained_dir("talos"))))
    assert found and all(f"max(com_z, {MIN_HEIGHT_M})" in meaning for meaning in found)
