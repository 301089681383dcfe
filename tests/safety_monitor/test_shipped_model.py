"""The shipped Talos model predicts a fall it has never seen, early, and stays quiet on a safe push."""

from __future__ import annotations

from models.features import CLASSIFIER_FEATURES
from models.shipped import shipped_model_dir
from robots import TALOS
from safety_monitor.artifacts import load_model
from safety_monitor.calibration import threshold_n
from safety_monitor.episode import Trajectory, simulate_episode
from safety_monitor.metrics import first_alarms
from safety_monitor.numpy_cnn import fault_probability
from safety_monitor.protocol import EpisodeSpec, calibrated_protocol, protocol_push
from safety_monitor.windows import episode_from_columns, make_windows

SHIPPED = shipped_model_dir("talos")  # installed with the package; its absence is a failure


def _episode(kind: str, force_n: float, seed: int) -> Trajectory:
    protocol = calibrated_protocol(TALOS, settle_s=2.0)
    warmup = protocol_push(protocol, "abrupt", 0.5, 0.2 * threshold_n("talos", "abrupt"))
    fault = protocol_push(protocol, kind, 3.1, force_n)
    spec = EpisodeSpec(0, seed, kind, "nominal", warmup, (fault,), fault.start_s)
    return simulate_episode("talos", protocol, spec)


def _alarm(trajectory: Trajectory) -> tuple[float | None, float | None]:
    """The first alarm over the whole trajectory (the warm-up included) and the fall time."""
    model = load_model(SHIPPED, robot="talos")
    episode = episode_from_columns(trajectory.columns, trajectory.meta, CLASSIFIER_FEATURES)
    windows = make_windows([episode], from_fault=False)
    probability = fault_probability(model.classifier, model.classifier_scaler.transform(windows.x))
    (alarm,) = first_alarms(probability, windows.end_time_s, windows.episode, 1, model.threshold)
    return alarm, episode.fall_time_s


def test_strong_push_is_predicted_early() -> None:
    alarm, fall = _alarm(_episode("abrupt", 1.7 * threshold_n("talos", "abrupt"), seed=123))
    assert fall is not None, "the push must topple the robot"
    assert alarm is not None and alarm >= 3.1
    assert fall - alarm >= 0.2


def test_safe_pushes_raise_no_alarm() -> None:
    for kind, force in (
        ("abrupt", 0.4 * threshold_n("talos", "abrupt")),
        ("incipient", 0.5 * threshold_n("talos", "incipient")),
    ):
        alarm, fall = _alarm(_episode(kind, force, seed=7))
        assert fall is None
        assert alarm is None, f"false alarm at {alarm} s on a safe {kind} push"
