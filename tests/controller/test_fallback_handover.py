"""The loop's hand-over to a fallback and its hooks: a fallback engaged on a NaN reading, a
robot standing away from the origin, reused loops, and hooks of the wrong kind."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.fallbacks import CrouchConfig, CrouchFallback, RecoverFallback
from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.plugins import Alarm, Tick
from controller.sole_release import SoleRelease
from controller.standing_qp import StandingQP
from controller.step_fallback import StepFallback
from robots import TALOS
from robots.errors import InvalidConfigError
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene

TALOS_NQ = 39


class AlarmAt:
    name = "alarm-at"

    def __init__(self, time_s: float) -> None:
        self.time_s = time_s

    def on_tick(self, tick: Tick) -> None:
        if tick.time_s >= self.time_s - 1e-9:
            tick.raise_alarm(self.name, "test alarm")


class NanAt:
    """The true state, but a NaN joint angle in the readings at the given times [s]."""

    def __init__(self, *times_s: float) -> None:
        self.times_s = times_s

    def measure(self, time_s: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if any(abs(time_s - t) < 1e-9 for t in self.times_s):
            q = q.copy()
            q[10] = np.nan
        return q, v


def _loop(q0: np.ndarray | None = None, **kwargs) -> ControlLoop:  # type: ignore[no-untyped-def]
    controller = StandingQP(TALOS, gains_for("talos"))
    loop = ControlLoop(build_scene(TALOS), controller, **kwargs)
    loop.reset(standing_configuration(TALOS, controller.model) if q0 is None else q0)
    return loop


def _ticks_from(loop: ControlLoop, time_s: float) -> list[str]:
    times = np.array(loop.record.time_s)
    return [s for t, s in zip(times, loop.record.command_source, strict=True) if t >= time_s - 1e-9]


class EngagesSecondTime:
    name = "second-time"

    def __init__(self) -> None:
        self.calls: list[float] = []

    def engage(self, tick: Tick, alarm: Alarm) -> None:
        self.calls.append(tick.time_s)
        if len(self.calls) == 1:
            raise ValueError("not this tick")

    def command(self, tick: Tick) -> np.ndarray:
        return np.zeros(32)


def test_an_engage_that_raises_leaves_the_controller_on_and_is_asked_again() -> None:
    fallback = EngagesSecondTime()
    loop = _loop(plugins=(AlarmAt(0.1),), fallback=fallback)
    loop.run(0.2)
    assert fallback.calls == pytest.approx([0.1, 0.102])
    assert loop.fallback_engaged_time_s == pytest.approx(0.102)
    assert loop.counters.fallback_errors == 1
    after = _ticks_from(loop, 0.1)
    assert after[:2] == ["controller", "controller"]  # the alarm's tick and the failed engagement's next
    assert set(after[2:]) == {"fallback second-time"}


@pytest.mark.parametrize("make", [StepFallback, RecoverFallback], ids=["step", "recover"])
def test_a_nan_reading_on_the_alarms_tick_engages_the_fallback_a_tick_later(make) -> None:  # type: ignore[no-untyped-def]
    """Engaged on the NaN reading, the fallback broke for the rest of the run (every command
    refused: the safe one, and the unpushed robot fell)."""
    fallback = make(TALOS)
    loop = _loop(plugins=(AlarmAt(0.1),), fallback=fallback, sensors=NanAt(0.1))
    loop.run(0.6)
    assert loop.counters.fallback_errors == 1
    assert loop.fallback_engaged_time_s == pytest.approx(0.102)
    assert set(_ticks_from(loop, 0.104)) == {f"fallback {fallback.name}"}
    assert loop.record.com_height_m[-1] > 0.85


def test_nan_readings_in_a_steps_swing_change_no_phase_and_the_step_lands() -> None:
    """A NaN reading on the touchdown's tick left the step in its swing for good (its contact
    put back, the support from the NaN refused, every later tick refused)."""
    controller = StandingQP(TALOS, gains_for("talos"))
    step = StepFallback(TALOS)
    scene = build_scene(TALOS)
    readings = NanAt(*np.arange(0.33, 0.39, 0.002))  # every tick about the touchdown (0.36 s)
    plugins = (SoleRelease(controller), AlarmAt(0.15))
    loop = ControlLoop(scene, controller, plugins=plugins, fallback=step, sensors=readings)
    loop.reset(standing_configuration(TALOS, controller.model))
    torso = scene.torso_body_id

    def push(time_s: float) -> tuple[int, np.ndarray] | None:
        return (torso, np.array([0.0, 350.0, 0.0])) if 0.1 <= time_s < 0.25 else None

    loop.run(1.5, push)
    assert loop.counters.fallback_errors == len(readings.times_s)
    assert len(step.touchdowns_s) >= 1 and step.phase.name in ("STANDING", "LANDED")
    # Both soles contacts again, in whichever order the steps left them (one step since the
    # stance sole's rows are the contact wrench cone's; two before, which put them back in order).
    assert sorted(c.name for c in step.controller.formulation.contacts) == sorted(s.frame for s in TALOS.soles)
    assert loop.record.com_height_m[-1] > 0.85


def _placed(dx_m: float, yaw_deg: float) -> np.ndarray:
    q0 = standing_configuration(TALOS, StandingQP(TALOS, gains_for("talos")).model).copy()
    turn = pin.rpy.rpyToMatrix(0.0, 0.0, np.radians(yaw_deg))
    q0[:3] = turn @ q0[:3] + np.array([dx_m, 0.0, 0.0])
    q0[3:7] = pin.Quaternion(turn @ pin.Quaternion(q0[6], q0[3], q0[4], q0[5]).matrix()).coeffs()
    return q0


@pytest.mark.parametrize("make", [StepFallback, RecoverFallback], ids=["step", "recover"])
def test_a_fallback_stands_the_robot_where_it_stands_not_at_the_origin(make) -> None:  # type: ignore[no-untyped-def]
    """Reset 0.3 m ahead and turned 90 deg, engaged with no push: it stands there, facing there
    (recover's support box was the origin's, and it floored the robot; both twisted the base
    towards yaw 0)."""
    fallback = make(TALOS)
    loop = _loop(_placed(0.3, 90.0), plugins=(AlarmAt(0.1),), fallback=fallback)
    loop.run(1.0)
    q = loop.reader.configuration(loop.data)
    yaw_deg = np.degrees(pin.rpy.matrixToRpy(pin.Quaternion(q[6], q[3], q[4], q[5]).matrix())[2])
    assert fallback.failures == 0
    assert loop.record.com_height_m[-1] > 0.85
    assert abs(yaw_deg - 90.0) < 1.0
    assert abs(q[0] - 0.3) < 0.05  # no drift back towards x = 0


class LatentSensors:
    """A few ticks' latency, no noise: the reading stamped by the clock, as NoisySensors'."""

    def __init__(self) -> None:
        from safety_monitor.data.domain import HardwareLikeConfig, NoisySensors

        self.inner = NoisySensors(HardwareLikeConfig(), np.random.default_rng(0), 32)

    def measure(self, time_s: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.measure(time_s, q, v)

    def reset(self) -> None:
        self.inner.reset()


class SeenBaseX:
    name = "seen-base-x"

    def __init__(self) -> None:
        self.x: list[float] = []

    def on_tick(self, tick: Tick) -> None:
        self.x.append(float(tick.q[0]))


def test_a_reused_loop_resets_its_sensors_latency_buffer() -> None:
    """The buffer of readings stamped by the episode before's clock was never passed by the new
    episode's: the controller saw the episode before's last state on every tick."""
    seen = SeenBaseX()
    sensors = LatentSensors()
    loop = _loop(_placed(0.5, 0.0), plugins=(seen,), sensors=sensors)
    loop.run(0.3)
    assert np.mean(seen.x) == pytest.approx(0.5, abs=0.05)
    seen.x.clear()
    loop.reset(_placed(0.0, 0.0))
    loop.run(0.3)
    assert np.max(np.abs(seen.x)) < 0.05
    assert loop.record.com_height_m[-1] > 0.85


def test_a_reset_forgets_the_command_of_the_episode_before() -> None:
    loop = _loop()
    loop.run(0.1)
    loop.reset(_placed(0.0, 0.0))
    nan = np.full(TALOS_NQ, np.nan)
    np.testing.assert_array_equal(loop.safe_command(nan, np.zeros(TALOS_NQ - 1)), np.zeros(32))


class Halving:
    name = "halving"

    def on_tick(self, tick: Tick) -> None:
        tick.command *= 0.5  # in place, as a careless plugin would


class Freeze:
    name = "freeze"

    def __init__(self) -> None:
        self.torque = np.full(32, 0.5)

    def engage(self, tick: Tick, alarm: Alarm) -> None:
        pass

    def command(self, tick: Tick) -> np.ndarray:
        return self.torque


def test_a_plugin_writing_into_the_command_leaves_the_fallbacks_array_alone() -> None:
    fallback = Freeze()
    loop = _loop(plugins=(AlarmAt(0.02), Halving()), fallback=fallback)
    loop.run(0.1)
    np.testing.assert_array_equal(fallback.torque, np.full(32, 0.5))
    np.testing.assert_array_equal(loop._command, np.full(32, 0.5))


class ToComplex:
    name = "to-complex"

    def on_tick(self, tick: Tick) -> None:
        tick.command = tick.command.astype(complex)


def test_a_command_of_complex_numbers_is_a_bad_command_not_a_crash() -> None:
    loop = _loop(plugins=(ToComplex(),))
    loop.run(0.02)
    assert loop.counters.bad_commands == 10
    assert set(loop.record.command_source) == {"safe"}


class RatedController:
    def __init__(self, rate_hz: object) -> None:
        inner = StandingQP(TALOS, gains_for("talos"))
        self.model, self.nv, self.nj = inner.model, inner.nv, inner.nj
        self.rate_hz = rate_hz
        self.compute, self.reset = inner.compute, inner.reset


@pytest.mark.parametrize("rate_hz", [0, -500.0, float("nan"), "500", None])
def test_a_controller_rate_that_is_no_positive_number_is_refused_by_name(rate_hz: object) -> None:
    with pytest.raises(InvalidConfigError) as error:
        ControlLoop(build_scene(TALOS), RatedController(rate_hz))  # type: ignore[arg-type]
    assert error.value.field == "rate_hz"


@pytest.mark.parametrize(
    ("argument", "value"),
    [
        ("fallback", "recover"),
        ("fallback", object()),
        ("sensors", object()),
        ("actuators", object()),
        ("state_source", object()),
    ],
)
def test_hooks_without_their_methods_are_refused_at_construction(argument: str, value: object) -> None:
    """They raised AttributeError out of run(), at the alarm or on the first tick."""
    with pytest.raises(InvalidConfigError) as error:
        ControlLoop(build_scene(TALOS), StandingQP(TALOS, gains_for("talos")), **{argument: value})
    assert error.value.field == argument


def test_a_deep_crouch_keeps_its_targets_in_the_joints_ranges() -> None:
    crouch = CrouchFallback(TALOS, CrouchConfig(depth_rad=2.0))
    model = crouch.model
    q = standing_configuration(TALOS, model)
    tick = Tick(0.0, q, np.zeros(model.nv), np.zeros(32), lambda: None)  # type: ignore[arg-type,return-value]
    crouch.engage(tick, Alarm(0.0, "test", "test"))
    crouch.command(Tick(1.0, q, np.zeros(model.nv), np.zeros(32), lambda: None))  # type: ignore[arg-type,return-value]
    reference = crouch._pd.q_ref
    assert (reference >= model.lowerPositionLimit[7:] - 1e-12).all()
    assert (reference <= model.upperPositionLimit[7:] + 1e-12).all()
    knee = model.joints[model.getJointId(TALOS.legs[0].knee_pitch)].idx_q - 7
    assert reference[knee] == pytest.approx(model.upperPositionLimit[7 + knee])  # 2 rad past standing: at the limit


def test_a_squat_deeper_than_the_standing_com_height_is_refused() -> None:
    """RecoverConfig(squat_m=2.0) was taken: the CoM height reference went to -1.1 m."""
    from controller.fallbacks import RecoverConfig, RecoverFallback

    with pytest.raises(InvalidConfigError, match=r"squat_m 2\.0 m leaves under 0\.2 m") as error:
        RecoverFallback(TALOS, RecoverConfig(squat_m=2.0))
    assert error.value.field == "squat_m"
    RecoverFallback(TALOS, RecoverConfig(squat_m=0.1))  # a squat that leaves the robot its legs
