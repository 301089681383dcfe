from __future__ import annotations

import numpy as np
import pytest

from robots import TALOS, InvalidConfigError
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.faults import Push
from safety_monitor.data.protocol import calibrated_protocol, draw_episode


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
    [
        ({"kind": "shove"}, "fault"),
        ({"force_n": -1.0}, "force"),
        ({"force_n": float("nan")}, "force"),
        # A NaN slope made an incipient push of 0 N that never acted; infinite times were refused
        # later, by the runner, under duration_s.
        ({"kind": "incipient", "slope_nps": float("nan")}, "slope_nps"),
        ({"kind": "incipient", "hold_s": float("nan")}, "hold_s"),
        ({"kind": "incipient", "slope_nps": -1.0}, "slope_nps"),
        ({"duration_s": float("inf")}, "duration_s"),
        ({"start_s": float("inf")}, "start_s"),
        ({"edge_s": float("nan")}, "edge_s"),
        # A string raised a bare TypeError out of np.isfinite, True was a 1 N push, 10**400 an
        # OverflowError; "" pushed the torso, 5 raised in MuJoCo's lookup.
        ({"force_n": "100"}, "force"),
        ({"force_n": True}, "force"),
        ({"force_n": 10**400}, "force"),
        ({"start_s": None}, "start_s"),
        ({"direction_deg": "90"}, "direction_deg"),
        ({"body": ""}, "body"),
        ({"body": 5}, "body"),
    ],
)
def test_bad_push_names_the_field(kwargs: dict[str, object], field: str) -> None:
    args: dict[str, object] = {"kind": "abrupt", "start_s": 0.0, "force_n": 10.0} | kwargs
    with pytest.raises(InvalidConfigError) as err:
        Push(**args)  # type: ignore[arg-type]
    assert err.value.field == field


def test_calibrated_ranges_double_the_measured_thresholds() -> None:
    protocol = calibrated_protocol(TALOS, "sagittal")
    assert protocol.abrupt_range_n[1] == pytest.approx(2 * threshold_n("talos", "abrupt"))
    assert protocol.incipient_range_n[1] == pytest.approx(2 * threshold_n("talos", "incipient"))
    assert protocol.abrupt_safe_range_n[1] < threshold_n("talos", "abrupt")
    assert protocol.incipient_slope_nps == pytest.approx(10.0 * 90.27, rel=1e-3)


def test_episode_draw_follows_the_protocol_and_the_seed() -> None:
    protocol = calibrated_protocol(TALOS, "sagittal")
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


def test_omni_draws_cover_every_azimuth_and_link_within_their_thresholds() -> None:
    protocol = calibrated_protocol(TALOS, "omni")
    assert protocol.links == TALOS.pushed_links
    azimuths, links = [], []
    for seed in range(400):
        episode = draw_episode(protocol, "intermittent" if seed % 4 == 0 else "abrupt", 0, seed, "nominal")
        assert episode.warmup.body == TALOS.torso_link
        warmup_limit = 0.4 * threshold_n("talos", "abrupt", episode.warmup.direction_deg)
        assert episode.warmup.force_n <= warmup_limit + 1e-9
        for k, fault in enumerate(episode.faults):
            assert fault.body in TALOS.pushed_links and 0.0 <= fault.direction_deg < 360.0
            scale = 0.8 if len(episode.faults) == 2 and k == 0 else 2.0
            assert fault.force_n <= scale * threshold_n("talos", fault.kind, fault.direction_deg, fault.body) + 1e-9
            azimuths.append(fault.direction_deg)
            links.append(fault.body)
        if len(episode.faults) == 2:  # the two faults of an intermittent episode draw their own
            assert episode.faults[0].direction_deg != episode.faults[1].direction_deg
    counts = np.histogram(azimuths, bins=8, range=(0.0, 360.0))[0]
    assert counts.min() > 0.6 * len(azimuths) / 8  # uniform: no empty or starved sector
    assert {link: links.count(link) > 0.15 * len(links) for link in TALOS.pushed_links} == dict.fromkeys(
        TALOS.pushed_links, True
    )


def test_sagittal_draws_are_forward_on_the_torso_and_those_of_before() -> None:
    protocol = calibrated_protocol(TALOS, "sagittal")
    episode = draw_episode(protocol, "intermittent", 0, 3, "nominal")
    assert {p.direction_deg for p in (episode.warmup, *episode.faults)} == {0.0}
    assert {p.body for p in (episode.warmup, *episode.faults)} == {None}
    # The same random numbers as the library drew before the omni protocol (commit 576db45: the
    # forces as fractions of their ranges, which moved with the re-measured thresholds).
    first, second = episode.faults
    assert episode.warmup.force_n / protocol.warmup_range_n[1] == pytest.approx(0.08564916714362436, rel=1e-12)
    assert (first.kind, first.start_s) == ("incipient", pytest.approx(2.93021575989415, rel=1e-12))
    assert first.force_n / protocol.incipient_safe_range_n[1] == pytest.approx(0.5821620360643678, rel=1e-12)
    assert (second.kind, second.start_s) == ("abrupt", pytest.approx(5.975203726549319, rel=1e-12))
    assert second.force_n / protocol.abrupt_range_n[1] == pytest.approx(0.4331269402364738, rel=1e-12)


def test_thresholds_interpolate_between_measured_azimuths_and_wrap_around() -> None:
    at_0, at_45 = threshold_n("talos", "abrupt", 0.0), threshold_n("talos", "abrupt", 45.0)
    at_315 = threshold_n("talos", "abrupt", 315.0)
    assert threshold_n("talos", "abrupt", 22.5) == pytest.approx(0.5 * (at_0 + at_45))
    assert threshold_n("talos", "abrupt", 337.5) == pytest.approx(0.5 * (at_0 + at_315))
    assert threshold_n("talos", "abrupt", -45.0) == pytest.approx(at_315)
    assert threshold_n("talos", "abrupt", 90.0, "base_link") != threshold_n("talos", "abrupt", 90.0)
    with pytest.raises(InvalidConfigError) as err:
        threshold_n("talos", "abrupt", 0.0, "no_such_link")
    assert err.value.field == "body"


def test_an_omni_protocol_without_a_links_thresholds_is_refused() -> None:
    with pytest.raises(InvalidConfigError) as err:
        calibrated_protocol(TALOS, "omni", link_thresholds_n={})
    assert err.value.field == "link_thresholds_n"
    with pytest.raises(InvalidConfigError) as err:
        calibrated_protocol(TALOS, "diagonal")
    assert err.value.field == "directions"


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: threshold_n("talos", "intermittent"), "fault"),  # blamed the torso's body before
        (lambda: threshold_n("talos", "bogus"), "fault"),
        (lambda: threshold_n("talos", "abrupt", "90"), "direction_deg"),  # a bare TypeError
        (lambda: threshold_n("talos", "abrupt", None), "direction_deg"),
        (lambda: threshold_n("talos", "abrupt", True), "direction_deg"),  # read as 1 deg
        (lambda: threshold_n("talos", "abrupt", 0.0, ""), "body"),  # read as the torso
        (lambda: threshold_n("atlas", "abrupt"), "robot"),
    ],
)
def test_a_threshold_lookup_names_what_is_wrong(call, field: str) -> None:  # type: ignore[no-untyped-def]
    from robots.errors import SafetyMonitorError

    with pytest.raises(SafetyMonitorError) as refused:
        call()
    assert refused.value.field == field


def test_the_threshold_sweep_refuses_before_simulating_and_writes_brackets_that_hold() -> None:
    """A misspelt second link was found after the first link's sweeps; a string of faults or
    links was read letter by letter; the literal rounded both ends to the nearest 0.1 N."""
    from safety_monitor.scenarios.thresholds import Threshold, azimuth_grid, calibration_literal, threshold_map

    for kwargs, field in (
        ({"links": ("torso_2_link", "nosuch")}, "body"),
        ({"links": "torso_2_link"}, "links"),
        ({"faults": "abrupt"}, "faults"),
        ({"tolerance": "0.02"}, "tolerance"),
        ({"workers": 0}, "workers"),
    ):
        with pytest.raises(InvalidConfigError) as refused:
            threshold_map(TALOS, **kwargs)  # type: ignore[arg-type]  # refused on the call, not the first row
        assert refused.value.field == field, kwargs
    with pytest.raises(InvalidConfigError) as refused:
        threshold_map("talos")  # type: ignore[arg-type]
    assert refused.value.field == "spec"
    with pytest.raises(InvalidConfigError):
        azimuth_grid(2.5)  # type: ignore[arg-type]
    literal = calibration_literal("g1", [Threshold("g1", "incipient", 90.0, 16.06, 16.07, 9)], "cmd")
    assert "(16.0, 16.1)" in literal  # to the nearest: (16.1, 16.1), a bracket of nothing


@pytest.mark.parametrize(
    "tamper",
    ["unsorted", "nan azimuth", "azimuth 360", "three numbers", "string threshold", "zero threshold", "no points"],
)
def test_a_link_threshold_grid_that_cannot_be_interpolated_is_refused(tamper: str) -> None:
    """Unsorted azimuths were taken and interpolated wrong (160 N for 200 N at 45 deg); a NaN
    azimuth was taken; three numbers or a string raised ValueError or TypeError."""
    nominal = calibrated_protocol(TALOS, "omni").link_thresholds_n
    grids = {
        kind: {link: [list(p) for p in grid] for link, grid in by_link.items()} for kind, by_link in nominal.items()
    }
    grid = grids["abrupt"][TALOS.torso_link]
    if tamper == "unsorted":
        grid[0], grid[1] = grid[1], grid[0]
    elif tamper == "nan azimuth":
        grid[1][0] = float("nan")
    elif tamper == "azimuth 360":
        grid[-1][0] = 360.0
    elif tamper == "three numbers":
        grid[1] = [*grid[1], 1.0]
    elif tamper == "string threshold":
        grid[1][1] = "200"
    elif tamper == "zero threshold":
        grid[1][1] = 0.0
    else:
        grids["abrupt"][TALOS.torso_link] = []
    calibrated_protocol(TALOS, "omni", link_thresholds_n=nominal)  # the untampered grids are taken
    with pytest.raises(InvalidConfigError) as err:
        calibrated_protocol(TALOS, "omni", link_thresholds_n=grids)
    assert err.value.field == "link_thresholds_n"


def test_a_push_on_no_body_of_the_robot_is_refused() -> None:
    """The body "world" (MuJoCo's id 0) passed the lookup: a push on it moved nothing, and a
    check of a fallback's trigger on a 2x push read "recovered", its alarms "never fired"."""
    from safety_monitor.data.runner import run_pushes
    from safety_monitor.scenarios.scenario import Scenario

    for call in (
        lambda: run_pushes(TALOS, [Push("abrupt", 0.5, 100.0, body="world")], duration_s=0.6),
        lambda: run_pushes(TALOS, [Push("abrupt", 0.5, 100.0)], default_body="world", duration_s=0.6),
        lambda: Scenario("talos", "abrupt", 100.0, body="world"),
    ):
        with pytest.raises(InvalidConfigError, match="no body 'world'") as refused:
            call()
        assert refused.value.field == "body"


@pytest.mark.parametrize(
    "pushes",
    [
        (Push("abrupt", 5.0, 250.0), Push("abrupt", 1.0, 10.0)),  # the later one first: never acted
        (Push("abrupt", 1.0, 100.0), Push("abrupt", 1.05, 100.0, direction_deg=90.0)),  # overlapping
        (Push("abrupt", 1.0, 100.0), "push"),
    ],
    ids=["out-of-order", "overlapping", "no-push"],
)
def test_pushes_out_of_time_order_or_overlapping_are_refused(pushes: tuple[object, ...]) -> None:
    """Out of order, the run ended after the list's last push and a 2.4x push later in time never
    acted (the run read "did not fall"); overlapping, the schedule applied the first alone."""
    from safety_monitor.data.simulate import simulate_push

    with pytest.raises(InvalidConfigError) as refused:
        simulate_push(TALOS, pushes, duration_s=0.1)  # type: ignore[arg-type]
    assert refused.value.field == "push"


def test_a_list_of_pushes_is_taken_as_a_tuple_is() -> None:
    """A list raised an AttributeError (taken as one push)."""
    from safety_monitor.data.simulate import simulate_push

    pushes = [Push("abrupt", 0.1, 20.0), Push("abrupt", 0.3, 20.0)]
    _, as_list = simulate_push(TALOS, pushes, duration_s=0.4)  # type: ignore[arg-type]
    _, as_tuple = simulate_push(TALOS, tuple(pushes), duration_s=0.4)
    np.testing.assert_array_equal(as_list.data.qpos, as_tuple.data.qpos)  # both pushes acted alike


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"settle_s": float("inf")}, "settle_s"),  # refused later as duration_s
        ({"settle_s": 10**400}, "settle_s"),  # an OverflowError
        ({"after_fall_s": "3"}, "after_fall_s"),  # a bare TypeError
        ({"undecided_s": True}, "undecided_s"),  # ran as 1 s
        ({"undecided_s": -1.0}, "undecided_s"),
    ],
)
def test_run_rules_refuse_what_is_no_finite_duration(change: dict[str, object], field: str) -> None:
    from safety_monitor.data.runner import RunRules

    with pytest.raises(InvalidConfigError) as refused:
        RunRules(**change)  # type: ignore[arg-type]
    assert refused.value.field == field
