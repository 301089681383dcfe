"""Each robot's shipped model predicts falls it has never seen, from every side, early, and stays
quiet on safe pushes from every side."""

from __future__ import annotations

import pytest

from models.features import FEATURE_SETS
from robots import RobotSpec
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.episode import Trajectory, simulate_episode
from safety_monitor.data.protocol import EpisodeSpec, calibrated_protocol, protocol_push
from safety_monitor.learning.metrics import first_alarms
from safety_monitor.learning.windows import episode_from_columns, make_windows
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.numpy_cnn import fault_probability
from safety_monitor.runtime.predictor_files import load_predictor
from safety_monitor.scenarios.scenario import Scenario, run_scenario


def _episode(spec: RobotSpec, kind: str, severity: float, azimuth: float, body: str | None, seed: int) -> Trajectory:
    protocol = calibrated_protocol(spec, "omni", settle_s=2.0)
    warmup = protocol_push(protocol, "abrupt", 0.5, 0.2 * threshold_n(spec.name, "abrupt", azimuth), 0.0, azimuth)
    force = severity * threshold_n(spec.name, kind, azimuth, body)
    fault = protocol_push(protocol, kind, 3.1, force, 0.0, azimuth, body)
    episode = EpisodeSpec(0, seed, kind, "nominal", warmup, (fault,), fault.start_s)
    return simulate_episode(spec.name, protocol, episode)


def _alarm(spec: RobotSpec, trajectory: Trajectory) -> tuple[float | None, float | None]:
    """The first alarm over the whole trajectory (the warm-up included) and the fall time."""
    model = load_predictor(pretrained_dir(spec.name), robot=spec.name)  # its absence is a failure
    assert model.feature_set == "omni-cp"  # sees every direction, and the capture point's margin
    features = FEATURE_SETS[model.feature_set].classifier
    episode = episode_from_columns(trajectory.columns, trajectory.meta, features)
    windows = make_windows([episode], from_fault=False)
    probability = fault_probability(model.classifier, model.classifier_scaler.transform(windows.x))
    (alarm,) = first_alarms(probability, windows.end_time_s, windows.episode, 1, model.threshold)
    return alarm, episode.fall_time_s


@pytest.mark.parametrize(("azimuth", "link"), [(0.0, 0), (180.0, 1), (100.0, 2), (260.0, 0)])
def test_strong_pushes_from_every_side_are_predicted_early(spec: RobotSpec, azimuth: float, link: int) -> None:
    body = spec.pushed_links[link]
    alarm, fall = _alarm(spec, _episode(spec, "abrupt", 1.7, azimuth, body, seed=123))
    assert fall is not None, "the push must topple the robot"
    assert alarm is not None and alarm >= 3.1, f"alarm at {alarm} s"
    assert fall - alarm >= 0.2


@pytest.mark.parametrize("azimuth", [0.0, 90.0, 200.0])
def test_safe_pushes_from_every_side_raise_no_alarm(spec: RobotSpec, azimuth: float) -> None:
    for kind, severity in (("abrupt", 0.5), ("incipient", 0.5)):
        alarm, fall = _alarm(spec, _episode(spec, kind, severity, azimuth, None, seed=7))
        assert fall is None
        assert alarm is None, f"false alarm at {alarm} s on a safe {kind} push at {azimuth} deg"


def test_a_hard_push_from_behind_is_alarmed_in_the_loop(spec: RobotSpec) -> None:
    # The check, online: Talos at 2000 N backward; G1 at the same multiple of its threshold.
    force = 2000.0 * threshold_n(spec.name, "abrupt", 180.0) / threshold_n("talos", "abrupt", 180.0)
    result = run_scenario(Scenario(spec.name, "abrupt", force, direction_deg=180.0), model=pretrained_dir(spec.name))
    assert result.fell and result.fall_time_s is not None
    assert result.alarm_time_s is not None, "no alarm before a fall from behind"
    assert result.fall_time_s - result.alarm_time_s >= 0.2
