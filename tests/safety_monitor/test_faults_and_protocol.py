from __future__ import annotations

import numpy as np
import pytest

from robots import TALOS, InvalidConfigError
from safety_monitor.calibration import threshold_n
from safety_monitor.faults import Push
from safety_monitor.protocol import calibrated_protocol, draw_episode


def test_abrupt_push_is_a_rectangle_of_the_given_length() -> None:
    push = Push("abrupt", 1.0, 200.0)
    assert push.magnitude_n(0.999) == 0.0
    assert push.magnitude_n(1.0) == 200.0
    assert push.magnitude_n(1.074) == 200.0
    assert push.magnitude_n(1.075) == 0.0
    np.testing.assert_allclose(Push("abrupt", 0.0, 100.0, direction_deg=90.0).force(0.01), [0, 100, 0], atol=1e-9)


def test_incipient_push_is_a_trapezoid_at_a_fixed_slope() -> None:
    push = Push("incipient", 2.0, 48.0, slope_nps=480.0, hold_s=1.0)
    assert push.ramp_s == pytest.approx(0.1)
    assert push.magnitude_n(2.05) == pytest.approx(24.0)
    assert push.magnitude_n(2.5) == pytest.approx(48.0)
    assert push.magnitude_n(3.15) == pytest.approx(24.0)
    assert push.end_s == pytest.approx(3.2)
    assert push.magnitude_n(3.2) == 0.0


def test_soft_edges_rise_smoothly() -> None:
    push = Push("abrupt", 0.0, 100.0, edge_s=0.025)
    assert push.magnitude_n(0.0) == pytest.approx(0.0)
    assert push.magnitude_n(0.0125) == pytest.approx(50.0)
    assert push.magnitude_n(0.0375) == pytest.approx(100.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"kind": "shove"}, "fault"), ({"force_n": -1.0}, "force"), ({"force_n": float("nan")}, "force")],
)
def test_bad_push_names_the_field(kwargs: dict[str, object], field: str) -> None:
    args: dict[str, object] = {"kind": "abrupt", "start_s": 0.0, "force_n": 10.0} | kwargs
    with pytest.raises(InvalidConfigError) as err:
        Push(**args)  # type: ignore[arg-type]
    assert err.value.field == field


def test_calibrated_ranges_double_the_measured_thresholds() -> None:
    protocol = calibrated_protocol(TALOS)
    assert protocol.abrupt_range_n[1] == pytest.approx(2 * threshold_n("talos", "abrupt"))
    assert protocol.incipient_range_n[1] == pytest.approx(2 * threshold_n("talos", "incipient"))
    assert protocol.abrupt_safe_range_n[1] < threshold_n("talos", "abrupt")
    assert protocol.incipient_slope_nps == pytest.approx(10.0 * 90.27, rel=1e-3)


def test_episode_draw_follows_the_protocol_and_the_seed() -> None:
    protocol = calibrated_protocol(TALOS)
    for seed in range(30):
        episode = draw_episode(protocol, "intermittent", 0, seed, "nominal")
        assert episode == draw_episode(protocol, "intermittent", 0, seed, "nominal")
        first, second = episode.faults
        delay = first.start_s - episode.warmup.end_s
        assert 2.0 <= delay <= 3.5
        assert second.start_s - first.end_s == pytest.approx(2.0)
        safe = protocol.abrupt_safe_range_n if first.kind == "abrupt" else protocol.incipient_safe_range_n
        assert first.force_n <= safe[1]
        assert episode.warmup.force_n <= protocol.warmup_range_n[1]
    assert draw_episode(protocol, "abrupt", 0, 1, "nominal") != draw_episode(protocol, "abrupt", 0, 2, "nominal")
    hardware = draw_episode(protocol, "abrupt", 0, 5, "hardware-like")
    assert hardware.recorded_fault_time_s != hardware.fault_time_s
    assert hardware.faults[0].edge_s > 0


def test_bad_protocol_values_name_the_field() -> None:
    with pytest.raises(InvalidConfigError) as err:
        calibrated_protocol(TALOS, abrupt_range_n=(-10.0, 100.0))
    assert err.value.field == "abrupt_range_n"
    with pytest.raises(InvalidConfigError) as err:
        draw_episode(calibrated_protocol(TALOS), "sideways", 0, 0, "nominal")
    assert err.value.field == "fault"
