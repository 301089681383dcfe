"""Fallbacks in the loop, through the public test helpers: fired in time, quiet on safe pushes,
a would-fall push survived with the recovery fallback, a softer impact with the crouch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.plugins import Alarm, Tick
from robots import TALOS, RobotSpec
from robots.errors import InvalidConfigError
from robots.pinocchio_model import build_pinocchio_model
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.protocol import FAULT_TYPES
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.scenarios.scenario import Scenario, ScenarioResult
from safety_monitor.testing import (
    TriggerReport,
    assert_fired_before_fall,
    assert_never_fired,
    assert_recovered,
    check_trigger,
    push_scenario,
)


class HoldStill:
    """A user's fallback: gravity compensation plus stiff joint PD toward the alarm posture."""

    name = "hold-still"

    def __init__(self) -> None:
        from controller.posture_pd import PosturePD

        model = build_pinocchio_model(TALOS)
        self.pd = PosturePD(model, np.zeros(model.nq), 800.0, 80.0)
        self.engaged: list[float] = []

    def engage(self, tick: Tick, alarm: Alarm) -> None:
        self.engaged.append(tick.time_s)
        self.pd.q_ref = np.array(tick.q[7:])

    def command(self, tick: Tick) -> np.ndarray:
        return self.pd.torques(tick.q, tick.v)


@pytest.fixture(scope="module")
def unsafe_crouch() -> TriggerReport:
    # A forward push, triggered by the sagittal model (alarm about 1.1 s ahead): what the crouch
    # does with that much warning. The omnidirectional default alarms about 0.7 s ahead here,
    # too late for the crouch to soften this impact (2.68 vs 2.72 m/s, measured).
    model = pretrained_dir("talos-sagittal")
    return check_trigger(push_scenario("talos", "abrupt", 1.5, seed=2), "crouch", model=model)


def test_a_users_fallback_fires_in_time_once() -> None:
    fallback = HoldStill()
    report = check_trigger(push_scenario("talos", "incipient", 1.5, seed=1), fallback)
    assert_fired_before_fall(report, margin_s=0.2)
    assert len(fallback.engaged) == 1 and fallback.engaged[0] == pytest.approx(report.fired_at_s)
    # Until the alarm both runs are the same trajectory: the alarm comes at the same time.
    assert report.with_fallback.alarm_time_s == report.without.alarm_time_s


def test_a_safe_push_never_fires_and_the_helpers_say_why() -> None:
    # 3.5 s: cut at 3.0 s the CoM still settles (4.4 mm in its last 0.25 s), and the run is undecided.
    report = check_trigger(push_scenario("talos", "abrupt", 0.6, seed=4, duration_s=3.5), "crouch")
    assert_never_fired(report)
    assert report.without.fell is False and report.with_fallback.recovered is True
    with pytest.raises(AssertionError, match="does not fall without the fallback"):
        assert_fired_before_fall(report)


def test_crouch_fires_before_the_fall_and_softens_the_impact(unsafe_crouch: TriggerReport) -> None:
    assert_fired_before_fall(unsafe_crouch, margin_s=0.2)
    with pytest.raises(AssertionError, match="fired at"):
        assert_never_fired(unsafe_crouch)
    plain, crouched = unsafe_crouch.without, unsafe_crouch.with_fallback
    assert plain.impact_torso_speed_mps is not None and crouched.impact_torso_speed_mps is not None
    # Measured 4.1 vs 1.9 m/s at this push: the crouch meets the ground lower and slower.
    assert crouched.impact_torso_speed_mps < 0.7 * plain.impact_torso_speed_mps


def test_a_demanding_margin_is_reported_with_the_times(unsafe_crouch: TriggerReport) -> None:
    with pytest.raises(AssertionError, match=r"fired 1\.\d+ s before the fall .* wanted >= 5\.000 s"):
        assert_fired_before_fall(unsafe_crouch, margin_s=5.0)


def test_recover_fallback_saves_a_push_just_over_the_threshold() -> None:
    # With the sagittal model's earlier alarm (about 1.1 s ahead); the omnidirectional default
    # alarms later on this forward push and recover no longer saves it (measured).
    model = pretrained_dir("talos-sagittal")
    report = check_trigger(push_scenario("talos", "abrupt", 1.05, seed=0), "recover", model=model)
    assert report.without.fell and report.fired
    assert report.with_fallback.recovered, report.with_fallback.to_json()
    assert_recovered(report)  # the helper agrees
    assert report.with_fallback.fallback_ticks > 100 and report.with_fallback.fallback_errors == 0


def test_bad_scenarios_name_the_field() -> None:
    with pytest.raises(InvalidConfigError) as err:
        Scenario("talos", "shove", 10.0)
    assert err.value.field == "fault"
    with pytest.raises(InvalidConfigError) as err:
        Scenario("talos", "abrupt", float("nan"))
    assert err.value.field == "force_n"
    with pytest.raises(InvalidConfigError) as err:  # no threshold measured on that link
        push_scenario("talos", "abrupt", 1.0, direction_deg=45.0, body="head_2_link")
    assert err.value.field == "body"
    # Any azimuth scales to the measured thresholds, interpolated between the 45 deg grid.
    lateral = push_scenario("talos", "abrupt", 1.0, direction_deg=67.5, body="base_link")
    assert lateral.force_n == pytest.approx(threshold_n("talos", "abrupt", 67.5, "base_link"))
    from robots.errors import SafetyMonitorError

    for kwargs, field in (
        ({"duration_s": -1.0}, "duration_s"),
        ({"duration_s": float("nan")}, "duration_s"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"direction_deg": "90"}, "direction_deg"),
        ({"body": "no_such_link"}, "body"),  # when built, not when run
        ({"body": 3}, "body"),
    ):
        with pytest.raises(InvalidConfigError) as bad:
            Scenario("talos", "abrupt", 100.0, **kwargs)  # type: ignore[arg-type]
        assert bad.value.field == field, kwargs
    with pytest.raises(SafetyMonitorError) as robot:
        Scenario("atlas", "abrupt", 100.0)
    assert robot.value.field == "robot"
    with pytest.raises(InvalidConfigError) as fault:
        push_scenario("talos", "shove", 1.0)
    assert fault.value.field == "fault"  # not the body its threshold lookup would blame


class Raising:
    """A broken fallback: engages, then raises on every command."""

    name = "raising"

    def engage(self, tick: Tick, alarm: Alarm) -> None:
        pass

    def command(self, tick: Tick) -> np.ndarray:
        raise RuntimeError("my controller crashed")


class WrongSize(Raising):
    name = "wrong-size"

    def command(self, tick: Tick) -> np.ndarray:
        return np.zeros(3)


@pytest.mark.parametrize("broken", [Raising, WrongSize])
def test_a_fallback_that_never_commands_fails_the_helpers_and_is_counted(broken: type[Raising]) -> None:
    """The loop hands over and the fallback fails on every tick (the loop sends its safe command
    instead, a limp fall): triggered in time, but no fallback at all. The result counts its
    failures and the helpers refuse it, with the first message."""
    report = check_trigger(push_scenario("talos", "abrupt", 1.5, seed=2), broken())
    result = report.with_fallback
    assert result.fallback_triggered and result.fallback_ticks == 0
    assert result.fallback_errors > 100 and result.fallback_error is not None
    assert ("my controller crashed" if broken is Raising else "finite torques") in result.fallback_error
    with pytest.raises(AssertionError, match=r"the fallback failed on \d+ tick"):
        assert_fired_before_fall(report, margin_s=0.2)
    with pytest.raises(AssertionError, match="failed on"):
        assert_recovered(report)
    assert report.without.fallback_errors == 0 and report.without.fallback_error is None


def test_a_crouch_softens_a_fall_and_assert_recovered_says_it_did_not_save_it(unsafe_crouch: TriggerReport) -> None:
    with pytest.raises(AssertionError, match="did not save"):
        assert_recovered(unsafe_crouch)  # a protective crouch softens the fall, it does not stop it


def test_a_users_own_trigger_without_the_monitor() -> None:
    from safety_monitor.scenarios.parallel import OnsetTrigger
    from safety_monitor.scenarios.scenario import run_scenario

    scenario = push_scenario("talos", "abrupt", 1.5, seed=2)
    onset = scenario.pushes(TALOS)[0].start_s
    result = run_scenario(scenario, model=None, fallback="crouch", plugins=(OnsetTrigger(onset),))
    assert result.alarm_source == "onset-trigger" and result.fallback_triggered
    assert result.fallback_time_s == pytest.approx(onset, abs=0.002 + 1e-9)
    assert result.monitor_status is None and result.alarm_probability is None


def test_the_step_fallback_asks_for_an_eager_monitor_and_steps_on_its_alarm() -> None:
    """With the shipped model and no threshold given, `step` engages on the eager threshold: a
    1.5x forward push floors the robot alone and is stood after the step."""
    from controller.fallbacks import fallback_alarm_threshold
    from safety_monitor.runtime.predictor_files import load_predictor
    from safety_monitor.scenarios.scenario import push_scenario, run_scenario

    scenario = push_scenario("talos", "abrupt", 1.5, seed=3)
    plain = run_scenario(scenario, model=pretrained_dir("talos"))
    assert plain.fell
    model = load_predictor(pretrained_dir("talos"))
    eager = fallback_alarm_threshold("step", TALOS, model)
    assert eager is not None and eager < model.threshold
    stepped = run_scenario(scenario, model=pretrained_dir("talos"), fallback="step", reflex=False)
    assert stepped.fallback_triggered and stepped.alarm_probability is not None
    assert eager <= stepped.alarm_probability < model.threshold  # the eager threshold, not the model's
    assert (plain.alarm_threshold, stepped.alarm_threshold) == (model.threshold, eager)  # as reported
    assert plain.alarm_time_s is not None and stepped.alarm_time_s is not None
    assert stepped.alarm_time_s < plain.alarm_time_s
    assert not stepped.fell and stepped.recovered


def test_steps_eager_trigger_never_steps_a_robot_standing_still(spec: RobotSpec) -> None:
    """`step`'s own trigger (its eager threshold on the shipped model, and the capture-point reflex)
    on a robot that stands 3 s unpushed: no alarm, no step. The threshold is the model's own at its
    robot's false-alarm rate (or the robot's fixed one, for a model without a curve), under the
    model's calibrated one."""
    from controller.fallbacks import fallback_alarm_threshold
    from safety_monitor.runtime.predictor_files import load_predictor
    from safety_monitor.scenarios.scenario import run_scenario

    model = load_predictor(pretrained_dir(spec.name))
    eager = fallback_alarm_threshold("step", spec, model)
    assert eager is not None and eager < model.threshold
    result = run_scenario(
        push_scenario(spec.name, "abrupt", 0.0, seed=0, duration_s=3.0),
        model=pretrained_dir(spec.name),
        fallback="step",
    )
    assert result.monitor_status is not None  # the monitor ran
    assert result.alarm_time_s is None and not result.fallback_triggered
    assert not result.fell


def test_g1s_step_reads_its_threshold_off_the_models_curve_a_survived_push_steps() -> None:
    """A forward push at 0.85x G1's threshold (a draw of the count-30 study) that the robot survives:
    the calibrated monitor stays quiet; `step`, no threshold given, engages on the monitor at the
    threshold the model's false-alarm curve gives at G1's rate (0.59 on the shipped model), takes a
    needless step and stands. At 0.9, the fixed threshold G1 asked for before curves (the rate's
    threshold on the 2900-episode model, a rate of 0.03 on this one), nothing engages."""
    from controller.fallbacks import fallback_alarm_threshold
    from controller.step_fallback import G1_STEP_ALARM_THRESHOLD
    from robots import G1
    from safety_monitor.runtime.predictor_files import load_predictor
    from safety_monitor.scenarios.parallel import ScenarioJob, _run

    scenario = Scenario("g1", "abrupt", 108.8419795716659, 24.008403156156504, "torso_link", seed=1995236120)
    model = str(pretrained_dir("g1"))
    eager = fallback_alarm_threshold("step", G1, load_predictor(model))
    assert eager is not None and eager < G1_STEP_ALARM_THRESHOLD
    plain = _run(ScenarioJob(scenario, model))
    assert plain.alarm_time_s is None and not plain.fell
    stepped = _run(ScenarioJob(scenario, model, "step"))
    assert stepped.alarm_source == "fall-monitor" and stepped.fallback_time_s is not None
    assert stepped.alarm_probability is not None and eager <= stepped.alarm_probability < G1_STEP_ALARM_THRESHOLD
    assert not stepped.fell and stepped.recovered  # a needless step, not a fall
    fixed = _run(ScenarioJob(scenario, model, "step", threshold=G1_STEP_ALARM_THRESHOLD))
    assert fixed.fallback_time_s is None and not fixed.fell
    assert (stepped.alarm_threshold, fixed.alarm_threshold) == (eager, G1_STEP_ALARM_THRESHOLD)


def test_the_fallback_study_runs_step_on_every_push_and_counts_its_harm() -> None:
    from safety_monitor.scenarios.fallback_study import FallbackStudy, run_study, summarise_study

    study = FallbackStudy(
        "talos", str(pretrained_dir("talos")), fallbacks=("step",), faults=("abrupt",), count=2, directions="omni"
    )
    runs = run_study(study, workers=1, progress=False)
    assert len({r.scenario.direction_deg for r in runs}) == 4  # one azimuth per push
    summary = summarise_study(runs)
    entry = summary["all"]
    assert isinstance(entry, dict)
    assert entry["would_fall"] + entry["safe"] == 4
    step = entry["step"]
    assert set(step) >= {"recovered", "recovery_rate", "engaged_on_safe", "safe_pushes_fallen"}
    standing = [r.result.joint_limit_excess_rad for r in runs if r.fallback == "step" and r.result.recovered]
    assert step["joint_limit_excess_standing_max_rad"] == (max(standing) if standing else None)
    stood_alone = {id(r.scenario) for r in runs if r.fallback == "none" and not r.result.fell}
    fallen = sum(r.result.fell for r in runs if r.fallback == "step" and id(r.scenario) in stood_alone)
    assert step["safe_pushes_fallen"] == fallen  # harm is counted (the push below: stepping floors it)
    # The count itself: the same runs with one safe push's step run turned into a fall count one more.
    assert stood_alone
    k = next(i for i, r in enumerate(runs) if r.fallback == "step" and id(r.scenario) in stood_alone)
    floored = dataclasses.replace(runs[k].result, fell=True, recovered=False)
    harmed = summarise_study([*runs[:k], dataclasses.replace(runs[k], result=floored), *runs[k + 1 :]])
    harmed_step = harmed["all"]["step"]  # type: ignore[index]
    assert harmed_step["safe_pushes_fallen"] == step["safe_pushes_fallen"] + 1
    assert harmed_step["recovered"] == step["recovered"]  # a safe push is not a would-fall one


def test_g1_steps_out_of_a_strong_lateral_push_with_its_upper_body_helping() -> None:
    """G1, 205 N at 264 deg (1.05-2x study draw): alone it falls; stepping 0.08 s after the onset
    with the CoM task's desired ZMP free to leave the stance sole by 0.3 m (the upper body turns,
    the centroidal moment pivot goes past the sole) it stands on both feet; with the ZMP kept on the
    sole box (cmp_margin_m=0, as before 2026-12-20) the same 0.2 s steps do not catch it. (G1's
    0.17 s swing of 2026-12-21 catches this one without the upper body too: the counterfactual is
    the 0.2 s one's.) The step is engaged at a fixed time, where G1's 1900-episode model alarmed
    at 0.3 (its eager threshold then), so that this tests the stepping, not a model: G1's omni-cp
    model alarms later at 0.9 (0.63 s after the onset, still stood in the study), the reflex
    sooner."""
    from dataclasses import replace

    from controller.step_fallback import STEP_CONFIGS, StepFallback
    from robots import load_spec
    from safety_monitor.scenarios.scenario import run_scenario

    spec = load_spec("g1")
    scenario = Scenario("g1", "abrupt", 205.1941526659628, direction_deg=263.5222304363619, seed=950804459)
    assert run_scenario(scenario, model=pretrained_dir("g1")).fell
    assert STEP_CONFIGS["g1"].cmp_margin_m == 0.3

    def engaged(fallback: StepFallback) -> ScenarioResult:
        return run_scenario(scenario, fallback=fallback, plugins=(_EngageAt(1.826),))

    stepped = StepFallback(spec)
    result = engaged(stepped)
    assert result.fallback_triggered and not result.fell and result.recovered
    assert stepped.steps and stepped.controller.com_task.cmp_margin_m == 0.3
    assert result.joint_limit_excess_rad < 0.02
    assert engaged(StepFallback(spec, config=replace(STEP_CONFIGS["g1"], swing_s=0.2))).recovered
    assert engaged(StepFallback(spec, config=replace(STEP_CONFIGS["g1"], cmp_margin_m=0.0, swing_s=0.2))).fell


class _EngageAt:
    """Raises an alarm at a given time: the fallback engaged there, whatever the monitor says."""

    name = "engage-at"

    def __init__(self, time_s: float) -> None:
        self.time_s = time_s
        self.raised = False

    def on_tick(self, tick) -> None:  # type: ignore[no-untyped-def]
        if not self.raised and tick.time_s >= self.time_s:
            self.raised = True
            tick.raise_alarm(self.name, "engaged by the test")


def test_stepping_on_a_survivable_lateral_push_never_floors_the_robot() -> None:
    """Issue 13's harm target on a survivable lateral push (the study's push at 293 deg, 440 N:
    drawn as a would-fall one, 1.06 x the recorded threshold, but survived alone): engaging
    `step` at any of these times never floors it. Before the standing QP bounded the soles' yaw
    torque the thresholds were lower and this draw was 370 N, which `step` floored at 4 of 25
    engagement times from 2.42 s on (the standing controller had let both soles spin on the
    ground); with the bound the 370 N push stands at all 25 (docs/experiments.md) and this one
    at the five below."""
    from safety_monitor.data.calibration import threshold_n
    from safety_monitor.scenarios.fallback_study import FallbackStudy
    from safety_monitor.scenarios.scenario import run_scenario

    study = FallbackStudy(
        "talos", str(pretrained_dir("talos")), fallbacks=("step",), faults=("abrupt",), count=2, directions="omni"
    )
    scenario = next(s for _, s in study.scenarios() if 290 < s.direction_deg < 295)
    assert scenario.force_n > threshold_n("talos", "abrupt", scenario.direction_deg)  # drawn as would-fall
    assert not run_scenario(scenario).fell  # the robot survives the push alone
    for time_s in (2.10, 2.20, 2.30, 2.40, 2.44):
        assert not run_scenario(scenario, fallback="step", plugins=(_EngageAt(time_s),)).fell, time_s


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"fallbacks": ("jump",)}, "fallbacks"),  # found after every run without a fallback, before
        ({"fallbacks": "step"}, "fallbacks"),  # read as s, t, e, p
        ({"faults": "abrupt"}, "faults"),
        ({"fallbacks": ("recover", "crouch", "recover")}, "fallbacks"),  # a second column of the same runs
        ({"faults": ("abrupt", "abrupt")}, "faults"),
        ({"robot": "atlas"}, "robot"),
        ({"count": True}, "count"),
        ({"count": 2.5}, "count"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"unsafe_severity": (1.05, 1.6, 2.0)}, "unsafe_severity"),
        ({"unsafe_severity": "1.05,1.6"}, "unsafe_severity"),
        ({"safe_severity": (0.3, float("inf"))}, "safe_severity"),
        ({"threshold": float("nan")}, "threshold"),
        ({"threshold": 2.0}, "threshold"),
        ({"model": "/no/such/model"}, "model"),
        ({"robot": "g1"}, "robot"),  # the Talos model on G1
    ],
)
def test_a_fallback_study_refuses_its_fields_when_built(change: dict[str, object], field: str) -> None:
    from robots.errors import SafetyMonitorError
    from safety_monitor.scenarios.fallback_study import FallbackStudy

    arguments: dict[str, object] = {"robot": "talos", "model": str(pretrained_dir("talos")), **change}
    with pytest.raises(SafetyMonitorError) as refused:
        FallbackStudy(**arguments)  # type: ignore[arg-type]
    assert refused.value.field == field or field in str(refused.value), (refused.value.field, str(refused.value))


def test_the_joint_limit_watch_reads_the_urdf_ranges_and_the_worst_excess() -> None:
    """The scene's limited hinges carry Pinocchio's URDF ranges (an independent reading); a joint
    put past its range by 0.05 rad is the one reported, by that much, and the worst is kept."""
    from types import SimpleNamespace

    from robots.scene import build_scene
    from safety_monitor.scenarios.scenario import JointLimitWatch

    scene = build_scene(TALOS)
    model = build_pinocchio_model(TALOS)
    watch = JointLimitWatch(scene.model)
    for name, low, high in zip(watch.names, watch.low, watch.high, strict=True):
        idx = model.joints[model.getJointId(name)].idx_q
        assert (low, high) == pytest.approx((model.lowerPositionLimit[idx], model.upperPositionLimit[idx]))
    data = scene.make_data()
    loop = SimpleNamespace(data=data)
    data.qpos[watch.qpos] = 0.5 * (watch.low + watch.high)
    watch(loop)  # type: ignore[arg-type]
    assert watch.excess_rad == 0.0 and watch.joint is None
    k = watch.names.index("leg_left_4_joint")
    data.qpos[watch.qpos[k]] = watch.high[k] + 0.05
    watch(loop)  # type: ignore[arg-type]
    assert watch.joint == "leg_left_4_joint" and watch.excess_rad == pytest.approx(0.05)
    data.qpos[watch.qpos[k]] = watch.high[k] + 0.01  # less than before: the worst is kept
    watch(loop)  # type: ignore[arg-type]
    assert watch.excess_rad == pytest.approx(0.05)


@pytest.mark.parametrize("direction_deg", [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0])
def test_stepping_engaged_at_the_onset_of_a_safe_push_never_floors_the_robot(direction_deg: float) -> None:
    """Issue 13's harm target, the README's claim: `step` engaged at the onset of safe abrupt
    pushes of 0.3, 0.6 and 0.9 x the threshold at the push's azimuth, from every 45 deg, leaves
    Talos standing (a false alarm costs a step, not a fall)."""
    from safety_monitor.scenarios.parallel import OnsetTrigger
    from safety_monitor.scenarios.scenario import run_scenario

    for severity in (0.3, 0.6, 0.9):
        force = severity * threshold_n("talos", "abrupt", direction_deg)
        scenario = Scenario("talos", "abrupt", force, direction_deg=direction_deg, seed=3)
        onset = scenario.pushes(TALOS)[-1].start_s
        result = run_scenario(scenario, fallback="step", plugins=(OnsetTrigger(onset),))
        assert result.fallback_time_s is not None, severity  # it engaged
        assert not result.fell and result.recovered, (direction_deg, severity)


def test_a_run_that_touches_the_floor_with_more_than_its_soles_is_not_recovered(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Recovered means no impact too: a robot that puts a hand or a knee down and gets up again
    stood at the end, and counted as saved it would inflate a study's recovery rate."""
    from safety_monitor.scenarios import scenario as scenario_module
    from safety_monitor.scenarios.scenario import run_scenario

    def touched(self, loop) -> None:  # type: ignore[no-untyped-def]
        if self.time_s is None:
            self.time_s, self.body, self.torso_speed_mps = 1.0, "arm_left_7_link", 0.5

    push = push_scenario("talos", "abrupt", 0.6, seed=4, duration_s=3.5)  # settled by then
    assert run_scenario(push).recovered  # stands, no contact: recovered
    monkeypatch.setattr(scenario_module.GroundContactWatch, "__call__", touched)
    result = run_scenario(push)
    assert result.fell is False and result.recovered is False


def test_a_faults_pushes_in_a_study_do_not_depend_on_the_other_faults_asked() -> None:
    """Drawn in the asked order, ``--fault incipient`` alone had other pushes than beside
    ``--fault abrupt``; the draws follow FAULT_TYPES' order, so the studies run so far (abrupt
    alone, or abrupt and incipient in that order) keep theirs."""
    from safety_monitor.scenarios.fallback_study import FallbackStudy

    def pushes(faults: tuple[str, ...], fault: str) -> list[tuple[bool, float, int, float]]:
        study = FallbackStudy("talos", str(pretrained_dir("talos")), faults=faults, count=3, directions="omni")
        return [(u, s.force_n, s.seed, s.direction_deg) for u, s in study.scenarios() if s.fault == fault]

    both = pushes(("abrupt", "incipient"), "incipient")
    assert len(both) == 6
    assert pushes(("incipient",), "incipient") == both == pushes(("incipient", "abrupt"), "incipient")
    assert pushes(("abrupt",), "abrupt") == pushes(("abrupt", "incipient"), "abrupt")
    assert pushes(("intermittent",), "intermittent") == pushes(FAULT_TYPES, "intermittent")
    study = FallbackStudy("talos", str(pretrained_dir("talos")), faults=("incipient", "abrupt"), count=1)
    assert [s.fault for _, s in study.scenarios()] == ["incipient", "incipient", "abrupt", "abrupt"]


def test_the_demo_refuses_its_fallbacks_before_any_run() -> None:
    """``run_demo(model, fallbacks="step")`` ran the 8 plain pushes, then failed on fallback 's'."""
    from safety_monitor.scenarios.demo import run_demo

    for bad in ("step", ("recover", "bogus"), ()):
        with pytest.raises(InvalidConfigError) as refused:
            run_demo(str(pretrained_dir("talos")), fallbacks=bad)  # type: ignore[arg-type]
        assert refused.value.field == "fallbacks"


@pytest.mark.parametrize("workers", [0, -3, 2.5, "2", True, None])
def test_a_worker_count_that_is_none_is_refused_by_name_before_any_run(workers: object) -> None:
    """0 or -3 ran serially, 2.5 went to the pool, "2" raised a bare TypeError (the CLI checks
    --workers; the library's callers were not)."""
    from safety_monitor.scenarios.demo import run_demo
    from safety_monitor.scenarios.fallback_study import FallbackStudy, run_study
    from safety_monitor.scenarios.parallel import run_jobs

    for call in (
        lambda: run_jobs([], workers),  # type: ignore[arg-type]
        lambda: run_demo(str(pretrained_dir("talos")), workers=workers),  # type: ignore[arg-type]
        lambda: run_study(FallbackStudy("talos", str(pretrained_dir("talos")), count=1), workers, progress=False),  # type: ignore[arg-type]
    ):
        with pytest.raises(InvalidConfigError) as refused:
            call()
        assert refused.value.field == "workers"
