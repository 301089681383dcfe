"""The capture-point reflex: a step engaged a tick after the capture point leaves the soles saves a
lateral push the monitor's alarm comes too late for; quiet standing never fires it; bad input
degrades it, never the loop."""

from __future__ import annotations

import numpy as np
import pytest

from controller.plugins import Tick
from models.state import RobotState
from robots import G1, TALOS
from robots.errors import InvalidConfigError
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.capture_point_reflex import REFLEX_REASON, CapturePointReflex
from safety_monitor.scenarios.parallel import ScenarioJob, _run
from safety_monitor.scenarios.scenario import Scenario, push_scenario, run_scenario

# A G1 study draw (`fallbacks --robot g1 --count 30`): 284 N at 108 deg on the torso, 1.60x the
# threshold there; the shipped model at step's threshold alarms 0.10 s after the onset, the reflex
# 0.02 s. (The draws these tests used before, 226 N at 113 deg and 249 N at 93 deg, G1's models
# since then catch in time with the monitor alone.)
LATERAL = Scenario("g1", "abrupt", 283.65846199697404, direction_deg=107.53060781481213, seed=426303516)


def test_the_reflex_engages_step_in_time_for_a_lateral_push_the_monitor_alarms_too_late_for() -> None:
    model = str(pretrained_dir("g1"))
    alone = _run(ScenarioJob(LATERAL, model))
    assert alone.fell and alone.alarm_time_s is not None
    monitor = _run(ScenarioJob(LATERAL, model, "step", trigger="monitor"))
    both = _run(ScenarioJob(LATERAL, model, "step", trigger="monitor+reflex"))
    onset = LATERAL.pushes(G1)[-1].start_s
    assert monitor.fallback_time_s is not None and both.fallback_time_s is not None
    assert both.alarm_source == CapturePointReflex.name
    assert both.fallback_time_s - onset < 0.05 < monitor.fallback_time_s - onset
    assert monitor.fell  # the step on the monitor's alarm comes too late
    assert not both.fell and both.recovered  # the same step 0.1 s sooner stands


def test_step_asks_for_the_reflex_and_gets_it_by_default() -> None:
    """``step``'s trigger policy: its eager threshold and the reflex. run_scenario's default (the
    fallback's ask) engages on the reflex and stands; ``reflex=False`` is the monitor alone, too
    late; a fallback that does not ask for it (``recover``) runs without it."""
    from controller.fallbacks import fallback_wants_reflex, make_fallback

    model = str(pretrained_dir("g1"))
    step = make_fallback("step", G1)
    assert getattr(step, "capture_point_reflex", False) and fallback_wants_reflex("step", G1)
    assert not fallback_wants_reflex("recover", G1) and not fallback_wants_reflex("crouch", TALOS)
    default = run_scenario(LATERAL, model=model, fallback="step")
    onset = LATERAL.pushes(G1)[-1].start_s
    assert default.alarm_source == CapturePointReflex.name and not default.fell
    assert default.fallback_time_s is not None and default.fallback_time_s - onset < 0.05
    # A job's "policy" trigger (its default) is the fallback's ask: the same run.
    assert _run(ScenarioJob(LATERAL, model, "step")).fallback_time_s == default.fallback_time_s
    without = run_scenario(LATERAL, model=model, fallback="step", reflex=False)
    assert without.alarm_source != CapturePointReflex.name and without.fell
    plain = run_scenario(LATERAL, model=model, fallback="recover")
    assert plain.alarm_source != CapturePointReflex.name


def test_a_reflex_of_the_callers_is_not_doubled_and_the_reflex_needs_a_fallback() -> None:
    """A caller's own reflex (here one that would need the capture point 10 m out) replaces the
    default one: the step waits for the monitor, too late, as with ``reflex=False``."""
    model = str(pretrained_dir("g1"))
    mine = CapturePointReflex(G1, margin_m=10.0)
    result = run_scenario(LATERAL, model=model, fallback="step", plugins=(mine,))
    assert mine.armed and mine.margin is not None and mine.alarm_time_s is None  # it looked, never fired
    assert result.alarm_source == "fall-monitor" and result.fell
    with pytest.raises(InvalidConfigError, match="give a fallback") as refused:
        run_scenario(LATERAL, model=model, reflex=True)
    assert refused.value.field == "reflex"


def test_quiet_standing_never_fires_it_and_the_capture_point_stays_inside() -> None:
    reflex = CapturePointReflex(TALOS)
    result = run_scenario(push_scenario("talos", "abrupt", 0.0, seed=0, duration_s=2.5), plugins=(reflex,))
    assert not result.fell and result.alarm_time_s is None and reflex.alarm_time_s is None
    assert reflex.armed and reflex.margin is not None and reflex.margin > 0.05  # well inside the soles
    assert not reflex.degraded


def _tick(state: RobotState) -> Tick:
    return Tick(state.time_s, state.q, state.v, np.zeros(len(state.tau)), lambda: state)


def test_bad_states_are_counted_and_skipped_never_raised() -> None:
    from robots.pinocchio_model import build_pinocchio_model, standing_configuration

    reflex = CapturePointReflex(TALOS)
    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    good = RobotState(0.0, q, np.zeros(model.nv), np.zeros((2, 6)), np.zeros(model.nv - 6))
    bad_v = good.v.copy()
    bad_v[0] = np.nan
    reflex.on_tick(_tick(RobotState(0.0, q, bad_v, good.sole_wrenches, good.tau)))
    reflex.on_tick(_tick(RobotState(0.0, q[:-1], good.v, good.sole_wrenches, good.tau)))
    short = f"bad field q: shape ({model.nq - 1},), expected ({model.nq},)"
    assert reflex.degraded == {"bad field v": 1, "bad field q": 1} and reflex.last_reason == short
    booleans = good.tau.astype(bool)
    reflex.on_tick(_tick(RobotState(0.0, q, good.v, good.sole_wrenches, booleans)))
    assert reflex.degraded["bad field tau"] == 1
    assert reflex.last_reason == "bad field tau: dtype bool, expected real floating point"
    transposed = RobotState(0.0, q, good.v, good.sole_wrenches.T, good.tau)
    reflex.on_tick(_tick(transposed))  # (6, 2): checked, not reshaped into a state
    assert reflex.degraded["bad field sole_wrenches"] == 1
    assert reflex.last_reason == "bad field sole_wrenches: shape (6, 2), expected (2, 6)"
    assert reflex.alarm_time_s is None and reflex.margin is None

    def dead() -> RobotState:
        raise RuntimeError("the sensor thread died")

    reflex.on_tick(Tick(0.0, q, good.v, np.zeros(model.nv - 6), dead))  # the loop's state source raised
    assert reflex.degraded["error: RuntimeError"] == 1 and "sensor thread died" in str(reflex.last_reason)
    # Still: a capture point far outside (the CoM moving at 2 m/s) fires it on the next good tick,
    # once both soles have been loaded.
    fast = good.v.copy()
    fast[0] = 2.0
    unloaded = _tick(RobotState(0.1, q, fast, good.sole_wrenches, good.tau))
    reflex.on_tick(unloaded)
    assert not reflex.armed and reflex.alarm_time_s is None and not unloaded.alarms
    loaded = np.zeros((2, 6))
    loaded[:, 2] = 400.0
    tick = _tick(RobotState(0.2, q, fast, loaded, good.tau))
    reflex.on_tick(tick)
    assert reflex.armed and reflex.alarm_time_s == 0.2 and tick.alarms and tick.alarms[0].reason == REFLEX_REASON
    assert reflex.margin is not None and reflex.margin < -0.3


@pytest.mark.parametrize("field", ["margin_m", "period_s"])
@pytest.mark.parametrize(
    "value", [-0.01, float("nan"), float("inf"), True, 10**400], ids=["negative", "nan", "inf", "bool", "huge"]
)
def test_a_margin_or_period_that_is_no_number_is_refused(field: str, value: float) -> None:
    with pytest.raises(InvalidConfigError) as err:
        CapturePointReflex(TALOS, **{field: value})
    assert err.value.field == field


def _count_looks(reflex: CapturePointReflex) -> list[int]:
    """A list that grows by one each time ``reflex`` computes its margin (a look)."""
    looks: list[int] = []
    original = reflex._extractor.support_margin

    def counted(*args):  # type: ignore[no-untyped-def]
        looks.append(1)
        return original(*args)

    reflex._extractor.support_margin = counted  # type: ignore[method-assign]
    return looks


def test_with_a_period_it_looks_that_often() -> None:
    reflex = CapturePointReflex(TALOS, period_s=0.01)
    looks = _count_looks(reflex)
    run_scenario(push_scenario("talos", "abrupt", 0.0, seed=0, duration_s=2.5), plugins=(reflex,))
    assert reflex.alarm_time_s is None and len(looks) == pytest.approx(2.5 / 0.01, abs=2)


def test_a_state_no_robot_can_report_is_counted_never_alarmed_on() -> None:
    """The reflex sits before ``step``: one glitched state must not engage it. Each of these is a
    state the fall monitor's gate refuses; armed on a standing state (the capture point inside),
    the reflex counts each, never alarms, and still looks at the next good state."""
    from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg, standing_configuration

    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    half = 0.5 * robot_mass_kg(TALOS) * 9.81
    wrenches = np.array([[0.0, 0.0, half, 0.0, 0.0, 0.0]] * 2)
    good = RobotState(0.0, q, np.zeros(model.nv), wrenches, np.zeros(model.nv - 6))
    reflex = CapturePointReflex(TALOS)
    reflex.on_tick(_tick(good))
    assert reflex.armed and reflex.margin is not None and reflex.margin > 0

    def edited(t: float, q_edit: dict[int, float] | None = None, v0: float = 0.0, fz: float = half) -> RobotState:
        q2, v2, w2 = q.copy(), good.v.copy(), wrenches.copy()
        for k, value in (q_edit or {}).items():
            q2[k] = value
        v2[0], w2[0, 2] = v0, fz
        return RobotState(t, q2, v2, w2, good.tau)

    glitches = {
        "implausible v": edited(0.002, v0=25.0),  # 25 m/s: the margin would be metres outside
        "bad field q": edited(0.004, {6: 0.0}),  # a zero quaternion
        "implausible sole_wrenches": edited(0.006, fz=-1e5),
    }
    twice = edited(0.008, {6: 2.0})  # norm 2
    wxyz = edited(0.010, {3: q[6], 4: q[3], 5: q[4], 6: q[5]})  # MuJoCo's order: upside down on its soles
    for state in (*glitches.values(), twice, wxyz):
        tick = _tick(state)
        reflex.on_tick(tick)
        assert not tick.alarms and reflex.alarm_time_s is None
    assert reflex.degraded == {"implausible v": 1, "bad field q": 2, "implausible sole_wrenches": 1, "implausible q": 1}
    assert reflex.last_reason is not None and "upside down" in reflex.last_reason
    fast = edited(0.012, v0=2.0)  # a real 2 m/s push: the capture point far outside, the alarm
    tick = _tick(fast)
    reflex.on_tick(tick)
    assert reflex.alarm_time_s == pytest.approx(0.012) and tick.alarms


@pytest.mark.parametrize("period_s", [0.0, 0.01])
def test_a_clock_set_back_is_counted_and_looked_at_not_waited_out(period_s: float) -> None:
    """After ticks at 10 s, ticks from 0 s again: the reflex waited, blind and counting nothing,
    until the clock passed 10 s."""
    from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg, standing_configuration

    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    half = 0.5 * robot_mass_kg(TALOS) * 9.81
    wrenches = np.array([[0.0, 0.0, half, 0.0, 0.0, 0.0]] * 2)
    reflex = CapturePointReflex(TALOS, period_s=period_s)
    looks = _count_looks(reflex)

    def state(t: float) -> RobotState:
        return RobotState(t, q, np.zeros(model.nv), wrenches, np.zeros(model.nv - 6))

    for k in range(50):
        reflex.on_tick(_tick(state(10.0 + 0.002 * k)))
    before = len(looks)
    for k in range(50):
        reflex.on_tick(_tick(state(0.002 * k)))
    assert reflex.degraded["clock set back"] == 1
    assert len(looks) - before == pytest.approx(50 if period_s == 0 else 0.1 / period_s, abs=1)


@pytest.mark.parametrize(
    "stamp", [float("nan"), float("inf"), None, "0.5", 10**400], ids=["nan", "inf", "none", "text", "huge"]
)
def test_a_tick_stamped_with_no_finite_time_is_counted_never_alarmed_on_or_raised(stamp: object) -> None:
    """A capture point far outside (the CoM at 2 m/s, both soles loaded) on a tick whose time is
    NaN, infinite or no number: the reflex latched an alarm stamped NaN (or raised on a
    string); now it counts the tick and alarms on the next one with a time."""
    from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg, standing_configuration

    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * robot_mass_kg(TALOS) * 9.81
    fast = np.zeros(model.nv)
    fast[0] = 2.0
    state = RobotState(0.1, q, fast, wrenches, np.zeros(model.nv - 6))
    reflex = CapturePointReflex(TALOS)
    glitched = Tick(stamp, q, fast, np.zeros(model.nv - 6), lambda: state)  # type: ignore[arg-type]
    reflex.on_tick(glitched)
    assert reflex.alarm_time_s is None and not glitched.alarms and reflex.degraded == {"bad field time_s": 1}
    tick = _tick(state)
    reflex.on_tick(tick)  # the next tick: no "clock set back" after an infinite stamp
    assert reflex.alarm_time_s == 0.1 and tick.alarms and reflex.degraded == {"bad field time_s": 1}


def test_reset_clears_the_last_reason() -> None:
    from robots.pinocchio_model import build_pinocchio_model, standing_configuration

    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    v = np.zeros(model.nv)
    v[0] = 25.0  # implausible
    reflex = CapturePointReflex(TALOS)
    reflex.on_tick(_tick(RobotState(0.0, q, v, np.zeros((2, 6)), np.zeros(model.nv - 6))))
    assert reflex.last_reason is not None
    reflex.reset()
    assert reflex.last_reason is None


def test_a_state_source_holding_its_last_state_is_counted_not_looked_at() -> None:
    """A dead IMU: the estimator hands back its last estimate, marked held, tick after tick. The
    reflex looked at it as new (never alarming, never saying so); past 0.1 s it is counted as a
    stale state."""
    from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg, standing_configuration

    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * robot_mass_kg(TALOS) * 9.81
    held = RobotState(0.0, q, np.zeros(model.nv), wrenches, np.zeros(model.nv - 6), held=True)
    reflex = CapturePointReflex(TALOS)
    looks = _count_looks(reflex)
    for k in range(300):
        reflex.on_tick(Tick(0.002 * k, q, held.v, np.zeros(model.nv - 6), lambda: held))
    assert reflex.degraded["stale state"] == 300 - 51  # from 0.102 s on (0.1 s not past)
    assert len(looks) == 51  # the stale ones not looked at
    reflex.reset()
    assert reflex.last_reason is None
    # Nor alarmed on: held for 0.15 s, then (still held) with the CoM at 2 m/s, the capture point
    # far out, which a look would alarm on.
    fast = held.v.copy()
    fast[0] = 2.0
    gone = RobotState(0.0, q, fast, wrenches, held.tau, held=True)
    for k in range(300):
        state = held if k < 75 else gone
        reflex.on_tick(Tick(0.002 * k, q, state.v, np.zeros(model.nv - 6), lambda state=state: state))
    assert reflex.alarm_time_s is None and reflex.degraded["stale state"] == 2 * (300 - 51)
