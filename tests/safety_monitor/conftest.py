"""A small generated Talos dataset and a model trained on it, shared by the predictor tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from safety_monitor.data.dataset import load_dataset
from safety_monitor.data.generate import GenerationRequest, generate
from safety_monitor.learning.evaluate import evaluate
from safety_monitor.learning.train import TrainConfig, train
from safety_monitor.runtime.predictor_files import save_predictor

FAST = {"fault_delay_s": (0.3, 0.5), "settle_s": 1.0, "warmup_time_s": 0.1}
SMALL = TrainConfig(test_count=6, classifier_epochs=3, lead_time_epochs=3, regressor_epochs=3, threads=1)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("small")
    counts = {"abrupt": 12, "incipient": 10, "intermittent": 2}
    request = GenerationRequest("talos", counts, out, seed=5, shard_size=6, protocol_overrides=FAST)
    generate(request, workers=2, progress=False)
    return out


@pytest.fixture(scope="session")
def trained(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    dataset = load_dataset(small_dataset)
    model, _ = train(dataset, SMALL, log=None)
    model.metrics = evaluate(model, [("small", dataset)])
    return save_predictor(model, tmp_path_factory.mktemp("model") / "talos")


@pytest.fixture(scope="session")
def trained_sagittal(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same, on the paper's sagittal features (a selection of the recorded ones)."""
    import dataclasses

    model, _ = train(
        load_dataset(small_dataset),
        dataclasses.replace(SMALL, feature_set="sagittal", lead_time_frame="midsole"),
        log=None,
    )
    return save_predictor(model, tmp_path_factory.mktemp("model-sagittal") / "talos")


@pytest.fixture(scope="session")
def trained_omni_cp(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same, on the omni features and the capture point's margin (a feature past the omni set's)."""
    import dataclasses

    model, _ = train(load_dataset(small_dataset), dataclasses.replace(SMALL, feature_set="omni-cp"), log=None)
    return save_predictor(model, tmp_path_factory.mktemp("model-omni-cp") / "talos")


@pytest.fixture(scope="session")
def trained_dcm(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same, omni-cp, every network on windows in the DCM's frame (models.dcm_frame)."""
    import dataclasses

    config = dataclasses.replace(SMALL, feature_set="omni-cp", classifier_frame="dcm", lead_time_frame="dcm")
    model, _ = train(load_dataset(small_dataset), config, log=None)
    return save_predictor(model, tmp_path_factory.mktemp("model-dcm") / "talos")
