"""The trajectory metrics and the window cut on episodes made by hand, each figure worked out
here: a mutation test found these rules unchecked (each assertion fails on its mutant)."""

from __future__ import annotations

import numpy as np
import pytest

from safety_monitor.learning.metrics import just_over, lowest_threshold_with_zero_fpr, outcomes, summarise
from safety_monitor.learning.windows import Episode, make_windows


def _episode(
    fell: bool = True, fault: float = 1.0, recorded: float | None = None, fall: float = 2.0, n: int = 100
) -> Episode:
    """40 Hz samples from 0 s, zero features; the fault at ``fault`` [s], logged at ``recorded``."""
    t = np.arange(n) * 0.025
    logged = fault if recorded is None else recorded
    return Episode(
        0, "abrupt", "nominal", t, np.zeros((n, 2)), np.ones(n), fault, logged, fell, fall if fell else None, {}
    )


def test_an_alarm_after_the_fall_is_a_miss() -> None:
    """Counted, it would give a negative lead and a lower FNR to a predictor that fires too late."""
    (outcome,) = outcomes([_episode()], [2.5])
    assert outcome.alarm_time_s is None and outcome.lead_time_s is None
    assert summarise([outcome]).fnr == 1.0


def test_hardware_like_onsets_the_early_rule_and_the_response_time() -> None:
    """The early-alarm rule reads the true onset (an alarm between it and the keyboard's logged
    onset is a detection), the response time the logged one (the module's definition)."""
    (outcome,) = outcomes([_episode(fault=1.0, recorded=1.2)], [1.1])
    assert not outcome.early and outcome.lead_time_s == pytest.approx(0.9)
    (outcome,) = outcomes([_episode(fault=1.0, recorded=1.2)], [1.5])
    assert outcome.response_time_s == pytest.approx(0.3)


def test_the_worst_lead_is_the_smallest() -> None:
    summary = summarise(outcomes([_episode(), _episode()], [1.2, 1.8]))
    assert summary.min_lead_time_s == pytest.approx(0.2) and summary.mean_lead_time_s == pytest.approx(0.5)


def test_a_debounced_zero_fpr_threshold_is_over_the_highest_run_minimum() -> None:
    """Two samples in a row must cross: the binding value is 0.2 (0.9 stands alone), not 0.9."""
    safe = _episode(fell=False, n=4)
    scores = np.array([0.1, 0.9, 0.2, 0.3])
    threshold = lowest_threshold_with_zero_fpr(scores, np.arange(4.0), np.zeros(4, int), [safe], debounce=2)
    assert threshold == just_over(0.2)


def test_windows_from_the_onset_start_at_it_and_are_labelled_by_the_true_onset() -> None:
    """The first window ends on the fault's sample (0.25 s), and every window after the true onset
    is a fault's, also those before the logged onset (0.30 s) of a hardware-like set."""
    windows = make_windows([_episode(fault=0.25, recorded=0.30, fall=0.45, n=30)], from_fault=True)
    np.testing.assert_allclose(windows.end_time_s, np.arange(10, 19) * 0.025)
    assert (windows.label == 1).all()


def test_a_debounced_alarm_comes_at_the_sample_that_completes_its_run() -> None:
    """With three in a row, the alarm is the third's time: a centred sum ("same") fired one
    sample early, looking ahead, and lengthened every lead."""
    from safety_monitor.learning.metrics import first_alarms

    scores = np.array([0.0, 1.0, 1.0, 1.0, 1.0])
    times = np.arange(5) * 0.025
    assert first_alarms(scores, times, np.zeros(5, int), 1, 0.5, debounce=3) == [pytest.approx(0.075)]
    assert first_alarms(scores, times, np.zeros(5, int), 1, 0.5, debounce=4) == [pytest.approx(0.1)]


def test_an_alarm_at_the_fall_is_a_lead_of_zero_not_a_miss() -> None:
    (outcome,) = outcomes([_episode()], [2.0])
    assert outcome.alarm_time_s == 2.0 and outcome.lead_time_s == 0.0


def test_the_lead_time_classes_end_at_one_and_two_seconds_inclusive() -> None:
    from safety_monitor.runtime.predictor import lead_time_class

    leads = np.array([0.0, 0.5, 1.0, 1.0001, 2.0, 2.1, np.inf])
    assert lead_time_class(leads).tolist() == [0, 0, 0, 1, 1, 2, 2]


def test_an_episode_exactly_one_window_long_gives_one_window() -> None:
    windows = make_windows([_episode(fell=False, n=10)], from_fault=False)
    assert len(windows.x) == 1 and windows.end_time_s.tolist() == [pytest.approx(0.225)]


def test_windows_less_their_first_sample_start_at_zero_and_turn_about_zero() -> None:
    """With subtract_initial each window is the episode less its first sample (the first
    window's first row all zeros), and the DCM frame turns it about zeros, as the monitor does
    (its origin is zeros then): the monitor's windows and the offline ones are the same inputs."""
    from models.dcm_frame import DcmFrame
    from models.features import FEATURE_SETS

    names = FEATURE_SETS["omni"].lead_time
    rng = np.random.default_rng(3)
    n = 14
    features = rng.normal(0.0, 0.05, (n, len(names)))
    features[:, names.index("com_z_m")] = 0.9 + rng.normal(0.0, 0.01, n)  # a standing CoM height
    t = np.arange(n) * 0.025
    e = Episode(0, "abrupt", "nominal", t, features, np.ones(n), 0.0, 0.0, False, None, {})
    plain = make_windows([e], from_fault=False, subtract_initial=True)
    expected = np.lib.stride_tricks.sliding_window_view(features - features[0], 10, axis=0).transpose(0, 2, 1)
    np.testing.assert_array_equal(plain.x, expected.astype(np.float32))
    assert not plain.x[0, 0].any()
    frame = DcmFrame.of(names)
    turned = make_windows([e], from_fault=False, subtract_initial=True, frame=frame)
    np.testing.assert_array_equal(turned.x, frame.rotate(plain.x, np.zeros(len(names))).astype(np.float32))
