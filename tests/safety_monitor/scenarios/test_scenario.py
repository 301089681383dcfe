"""A scenario's fields, refused by name when they would be ignored; a run cut short has no outcome."""

from __future__ import annotations

from dataclasses import replace

import pytest

from robots import load_spec
from robots.errors import InvalidConfigError
from safety_monitor.scenarios.scenario import Scenario, push_scenario, run_scenario
from safety_monitor.testing import TriggerReport, assert_fired_before_fall, assert_recovered


def test_a_first_push_is_refused_for_a_fault_with_one_push() -> None:
    """``simulate --fault abrupt --first-force 150`` ran the abrupt push and ignored the 150 N."""
    Scenario("talos", "intermittent", 300.0, first_force_n=100.0)
    with pytest.raises(InvalidConfigError) as err:
        Scenario("talos", "abrupt", 300.0, first_force_n=100.0)
    assert err.value.field == "first_force_n"


def test_a_run_cut_short_while_the_robot_goes_down_has_no_outcome() -> None:
    """A 1.8x push stopped 0.3 s after it ends, the robot still toppling (CoM over 75 % of its
    height, moving): it was reported fell False, recovered True, and ``assert_recovered`` passed
    a fallback that did not save the robot. The same push run to its end falls."""
    spec = load_spec("talos")
    scenario = push_scenario("talos", "abrupt", 1.8, seed=3)
    end_s = scenario.pushes(spec)[-1].end_s
    short = run_scenario(replace(scenario, duration_s=round(end_s + 0.3, 3)), model=None)
    assert short.undecided and not short.fell and not short.recovered
    assert short.to_json()["undecided"] is True
    full = run_scenario(scenario, model=None)
    assert full.fell and not full.undecided and not full.recovered
    report = TriggerReport(replace(scenario, duration_s=round(end_s + 0.3, 3)), short, short)
    with pytest.raises(AssertionError, match="still moving or going down: no outcome"):
        assert_recovered(report)
    with pytest.raises(AssertionError, match="still moving or going down: no outcome"):
        assert_fired_before_fall(report)


def test_a_run_that_ends_standing_still_at_its_duration_is_decided() -> None:
    spec = load_spec("talos")
    scenario = push_scenario("talos", "abrupt", 0.5, seed=3)
    result = run_scenario(replace(scenario, duration_s=scenario.pushes(spec)[-1].end_s + 2.5), model=None)
    assert not result.undecided and result.recovered and not result.fell


def test_a_robot_standing_still_but_low_is_decided() -> None:
    """The runner extends a run whose CoM is under 95 % of its start (going down), but a run of
    fixed duration that ends crouched or squatting and still would be undecided however long it
    ran: its outcome reads the motion alone (still_moving)."""
    from types import SimpleNamespace

    import mujoco

    from models.mujoco_adapter import MujocoStateReader
    from robots.pinocchio_model import standing_configuration
    from robots.scene import build_scene
    from safety_monitor.data.runner import going_down, still_moving

    spec = load_spec("talos")
    scene = build_scene(spec)
    data = scene.make_data()
    MujocoStateReader(scene).write_configuration(data, standing_configuration(spec))
    mujoco.mj_forward(scene.model, data)
    times = [0.001 * k for k in range(100)]
    for heights, down, moving in (
        ([0.88] * 50 + [0.82] * 50, True, False),  # low and still
        ([0.88] * 100, False, False),
        ([0.88] * 80 + [0.88 - 0.0003 * k for k in range(1, 21)], True, True),  # sinking at 0.3 m/s
    ):
        loop = SimpleNamespace(scene=scene, data=data, record=SimpleNamespace(com_height_m=heights, time_s=times))
        assert going_down(loop) is down
        assert still_moving(loop) is moving


def test_a_run_cut_while_the_com_creeps_is_undecided_not_recovered() -> None:
    """A 300 N Talos push that falls at 4.65 s: cut at 3.0 s its CoM was creeping forward at
    about 0.02 m/s, under the still-moving rule's 0.05, and the run read "recovered". A safe push
    cut as late still recovers."""
    from safety_monitor.scenarios.scenario import Scenario, run_scenario

    creeping = run_scenario(Scenario("talos", "abrupt", 300.0, duration_s=3.0))
    assert not creeping.fell and creeping.undecided and not creeping.recovered
    safe = run_scenario(Scenario("talos", "abrupt", 150.0, duration_s=4.0))
    assert safe.recovered and not safe.undecided


def test_a_reflex_that_engages_while_the_monitor_is_silent_is_not_reported_as_its_alarm() -> None:
    """The monitor at a threshold it never reaches, the capture-point reflex engaging recover: the
    reflex's time and reason were reported as the monitor's alarm (alarm_time_s, response and
    true lead), which the README and reference say are the monitor's."""
    from safety_monitor.pretrained import pretrained_dir
    from safety_monitor.runtime.monitor import MonitorConfig

    config = MonitorConfig(threshold=0.999999999)
    r = run_scenario(
        Scenario("talos", "abrupt", 320.0), model=pretrained_dir("talos"), fallback="recover", reflex=True,
        monitor_config=config,
    )  # fmt: skip
    assert r.fallback_triggered and r.alarm_source == "capture-point-reflex" and r.fallback_time_s is not None
    assert r.alarm_time_s is None and r.alarm_probability is None and r.alarm_reason is None
    assert r.response_time_s is None and r.true_lead_time_s is None


def test_scenario_inputs_of_the_wrong_kind_are_refused_by_their_field() -> None:
    from safety_monitor.scenarios.stand import stand
    from safety_monitor.scenarios.thresholds import find_threshold

    spec = load_spec("g1")
    calls = [
        (lambda: Scenario("g1", "abrupt", 100.0, duration_s=1.2), "duration_s"),  # the push ends at 1.712 s
        (lambda: push_scenario("g1", "abrupt", 1.0, direction_deg="x"), "direction_deg"),
        (lambda: run_scenario(Scenario("g1", "abrupt", 50.0), model=None, video_fps="30"), "video_fps"),  # type: ignore[arg-type]
        (lambda: run_scenario(Scenario("g1", "abrupt", 50.0), monitor_config={"threshold": 0.5}), "monitor_config"),  # type: ignore[arg-type]
        (lambda: stand(spec, duration_s="4"), "duration_s"),  # type: ignore[arg-type]
        (lambda: stand(spec, push_force_n="10"), "push_force_n"),  # type: ignore[arg-type]
        (lambda: stand(spec, push_force_n=-5.0), "push_force_n"),
        # NaN: "high > nan" never held, and a push that never fell was bisected up for ever.
        (lambda: find_threshold(spec, "abrupt", max_force_n=float("nan")), "max_force_n"),
        (lambda: find_threshold(spec, "abrupt", max_force_n=0.0), "max_force_n"),
    ]  # fmt: skip
    for call, field in calls:
        with pytest.raises(InvalidConfigError) as refused:
            call()
        assert refused.value.field == field


def test_a_study_record_counts_the_engagement_from_the_push_it_answered() -> None:
    """An intermittent run engaged 0.09 s after its first push was recorded 2 s before "the onset"
    (counted from the second push, whichever the fallback answered)."""
    from safety_monitor.pretrained import pretrained_dir
    from safety_monitor.scenarios.fallback_study import FallbackStudy, StudyRun, study_rows
    from tests.safety_monitor.scenario_results import scenario_result

    study = FallbackStudy("g1", str(pretrained_dir("g1")), fallbacks=("step",), faults=("intermittent",), count=1)
    scenario = Scenario("g1", "intermittent", 100.0, first_force_n=60.0)
    first, second = (push.start_s for push in scenario.pushes(load_spec("g1")))
    plain = scenario_result(fell=True, recovered=False, fall_time_s=second + 1.0)
    for engaged, push, since in (
        (first + 0.09, 1, 0.09),
        (second + 0.05, 2, 0.05),
        (first - 0.2, 0, -0.2),  # before every onset: a false trigger, counted from the first push
    ):
        step = scenario_result(fallback="step", fallback_triggered=True, fallback_time_s=engaged, fallback_ticks=5)
        rows = study_rows(study, [StudyRun(scenario, "none", plain), StudyRun(scenario, "step", step)])
        assert rows[0]["engaged_push"] is None and rows[0]["engaged_after_onset_s"] is None
        assert rows[1]["engaged_push"] == push
        assert rows[1]["engaged_after_onset_s"] == pytest.approx(since)
        assert rows[1]["last_onset_s"] == second and rows[1]["onset_s"] == plain.fault_time_s
