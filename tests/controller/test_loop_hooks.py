"""The loop survives throwing plugins and failed solves, and hands over to a fallback."""

from __future__ import annotations

import numpy as np
import pytest

from controller.gains import gains_for
from controller.interface import ControlOutput
from controller.loop import ControlLoop
from controller.plugins import Alarm, Tick
from controller.qp_solvers import DaqpBackend, OsqpBackend, QPResult, QpsolversBackend
from controller.standing_qp import StandingQP
from robots import TALOS
from robots.errors import InvalidConfigError
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene


def _loop(**kwargs) -> ControlLoop:  # type: ignore[no-untyped-def]
    controller = StandingQP(TALOS, gains_for("talos"))
    loop = ControlLoop(build_scene(TALOS), controller, **kwargs)
    loop.reset(standing_configuration(TALOS, controller.model))
    return loop


class Thrower:
    name = "thrower"

    def on_tick(self, tick: Tick) -> None:
        raise RuntimeError("boom")


class Counter:
    name = "counter"

    def __init__(self) -> None:
        self.ticks = 0

    def on_tick(self, tick: Tick) -> None:
        self.ticks += 1


def test_throwing_plugin_is_counted_and_the_loop_goes_on(caplog) -> None:  # type: ignore[no-untyped-def]
    counter = Counter()
    loop = _loop(plugins=(Thrower(), counter))
    loop.run(0.2)
    assert loop.counters.plugin_errors == {"thrower": 100}
    assert counter.ticks == 100  # the plugin after the thrower still ran every tick
    assert "boom" in loop.counters.errors["plugin thrower"]
    assert sum("thrower" in r.message for r in caplog.records) == 1  # reported once


class FailingBackend:
    name = "failing"

    def solve(self, H, g, A, l, u) -> QPResult:  # type: ignore[no-untyped-def]
        return QPResult(None, "primal infeasible", 0)


class TickRecorder:
    """Keeps each tick's measured state and the command it carried."""

    name = "tick-recorder"

    def __init__(self) -> None:
        self.ticks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def on_tick(self, tick: Tick) -> None:
        self.ticks.append((tick.q.copy(), tick.v.copy(), tick.command.copy()))


def test_solver_failure_gives_the_safe_command() -> None:
    """On a failed solve the tick's command is gravity compensation plus 20 N m s/rad of joint
    damping on that tick's state: against Pinocchio's gravity on a model of its own."""
    import pinocchio as pin

    from robots.pinocchio_model import build_pinocchio_model

    recorder = TickRecorder()
    loop = _loop(plugins=(recorder,))
    loop.run(0.1)
    assert loop.counters.solver_failures == 0
    loop.controller.backend = FailingBackend()
    loop.run(0.1)
    assert loop.counters.solver_failures == 50
    assert loop.record.command_source[-1] == "safe"
    model = build_pinocchio_model(TALOS)
    data = model.createData()
    for q, v, command in recorder.ticks[-50:]:
        expected = pin.computeGeneralizedGravity(model, data, q)[6:] - 20.0 * v[6:]
        np.testing.assert_allclose(command, expected, rtol=1e-12, atol=1e-9)
    assert np.abs(recorder.ticks[-1][2]).max() > 10  # gravity's torques, not zeros
    assert np.isfinite(loop.data.qpos).all()


class CountingBackend:
    """Fails while ``failing`` is set; counts the solves it was asked for."""

    name = "counting"

    def __init__(self, real) -> None:  # type: ignore[no-untyped-def]
        self.real = real
        self.failing = True
        self.calls = 0

    def solve(self, H, g, A, l, u) -> QPResult:  # type: ignore[no-untyped-def]
        self.calls += 1
        return QPResult(None, "primal infeasible", 0) if self.failing else self.real.solve(H, g, A, l, u)


def test_a_failure_streak_backs_off_and_a_success_ends_it() -> None:
    loop = _loop(failure_backoff_ticks=10, backoff_below_com_fraction=2.0)  # "fallen" from the start
    backend = CountingBackend(loop.controller.backend)
    loop.controller.backend = backend
    loop.run(0.2)  # 100 ticks: 10 failed solves, then one solve every 10 ticks
    assert backend.calls == 10 + 9
    assert loop.counters.solver_failures == 19 and loop.counters.solver_skipped == 81
    assert set(loop.record.command_source) == {"safe"}
    backend.failing = False
    loop.run(0.1)  # the next retry succeeds and the controller commands every tick again
    assert loop.record.command_source[-1] == "controller"
    assert loop.counters.solver_skipped < 81 + 10


def test_an_upright_failure_streak_keeps_solving() -> None:
    loop = _loop(failure_backoff_ticks=10)  # the robot stands: its CoM is far above half height
    backend = CountingBackend(loop.controller.backend)
    loop.controller.backend = backend
    loop.run(0.1)
    assert backend.calls == 50 and loop.counters.solver_skipped == 0


class AlarmAt:
    name = "alarm-at"

    def __init__(self, time_s: float) -> None:
        self.time_s = time_s

    def on_tick(self, tick: Tick) -> None:
        if tick.time_s >= self.time_s:
            tick.raise_alarm(self.name, "test alarm")


class Freeze:
    """A fallback that commands a recognisable torque."""

    name = "freeze"

    def __init__(self, nj: int) -> None:
        self.engaged_at: float | None = None
        self.torque = np.full(nj, 0.5)

    def engage(self, tick: Tick, alarm: Alarm) -> None:
        self.engaged_at = tick.time_s

    def command(self, tick: Tick) -> np.ndarray:
        return self.torque


def test_fallback_takes_over_on_the_tick_after_the_alarm() -> None:
    fallback = Freeze(32)
    loop = _loop(plugins=(AlarmAt(0.1),), fallback=fallback)
    loop.run(0.2)
    sources = loop.record.command_source
    times = np.array(loop.record.time_s)
    alarm_tick = int(np.argmax(times >= 0.1 - 1e-9))
    assert loop.alarm is not None and abs(loop.alarm.time_s - times[alarm_tick]) < 1e-9
    assert fallback.engaged_at == loop.alarm.time_s
    assert sources[alarm_tick] == "controller"
    assert all(s == "fallback freeze" for s in sources[alarm_tick + 1 :])
    np.testing.assert_allclose(loop._command, fallback.torque)
    # Once the fallback commands, the QP is no longer solved.
    calls = []
    original = loop.controller.compute
    loop.controller.compute = lambda q, v: calls.append(1) or original(q, v)  # type: ignore[method-assign]
    loop.run(0.05)
    assert calls == []


class BrokenFallback(Freeze):
    def command(self, tick: Tick) -> np.ndarray:
        raise ValueError("no torque today")


def test_broken_fallback_degrades_to_the_safe_command() -> None:
    loop = _loop(plugins=(AlarmAt(0.05),), fallback=BrokenFallback(32))
    loop.run(0.1)
    assert loop.counters.fallback_errors > 0
    assert loop.record.command_source[-1] == "safe"


class PostureController:
    """Not a QP: gravity compensation plus joint PD, through the loop's Controller interface."""

    rate_hz = 250.0

    def __init__(self) -> None:
        from controller.posture_pd import PosturePD
        from robots.pinocchio_model import build_pinocchio_model

        self.model = build_pinocchio_model(TALOS)
        self.nv = self.model.nv
        self.nj = self.nv - 6
        self.pd = PosturePD(self.model, np.zeros(self.model.nq), TALOS.pd_kp, TALOS.pd_kd)
        self.resets = 0

    def reset(self, q_ref: np.ndarray) -> None:
        self.pd.q_ref = np.array(q_ref[7:])
        self.resets += 1

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        return ControlOutput(self.pd.torques(q, v), True, "solved", 0, 0.0, 0.0)


def test_the_loop_runs_any_controller_with_the_interface() -> None:
    controller = PostureController()
    loop = ControlLoop(build_scene(TALOS), controller)
    loop.reset(standing_configuration(TALOS, controller.model))
    loop.run(0.2)
    assert controller.resets == 1 and loop.steps_per_tick == 4
    assert loop.counters.ticks == 50 and set(loop.record.command_source) == {"controller"}
    assert min(loop.record.com_height_m) > 0.95 * loop.record.com_height_m[0]


def test_the_collector_is_paused_during_a_run_and_restored_after() -> None:
    import gc

    collections: list[int] = []
    inside = [False]

    def watch(phase: str, info: dict[str, int]) -> None:
        if phase == "start" and inside[0]:
            collections.append(info["generation"])

    loop = ControlLoop(build_scene(TALOS), StandingQP(TALOS, gains_for("talos")), gc_period_ticks=100)
    loop.reset(standing_configuration(TALOS, loop.controller.model))
    gc.callbacks.append(watch)
    try:
        inside[0] = True
        loop.run(0.5)  # 250 ticks
        inside[0] = False
    finally:
        gc.callbacks.remove(watch)
    assert gc.isenabled()
    assert collections == [0, 0]  # only the loop's own, every 100 ticks, of the young generation


def test_a_changed_hessian_is_sent_to_osqp() -> None:
    """The backend skips re-sending an unchanged Hessian; a changed one must reach the solver."""
    from controller.qp_solvers import OsqpBackend

    backend = OsqpBackend(2, 1)
    A, l, u = np.array([[1.0, 1.0]]), np.array([1.0]), np.array([1.0])
    g = np.zeros(2)
    first = backend.solve(np.diag([1.0, 1.0]), g, A, l, u)
    again = backend.solve(np.diag([1.0, 1.0]), g, A, l, u)
    changed = backend.solve(np.diag([1.0, 3.0]), g, A, l, u)
    assert first.x is not None and again.x is not None and changed.x is not None
    np.testing.assert_allclose(first.x, [0.5, 0.5], atol=1e-3)
    np.testing.assert_allclose(again.x, [0.5, 0.5], atol=1e-3)
    np.testing.assert_allclose(changed.x, [0.75, 0.25], atol=1e-3)  # min x1^2 + 3 x2^2 on x1 + x2 = 1


class RaisingController:
    """The standing QP, but its compute raises between ``start_s`` and ``end_s`` of loop time."""

    def __init__(self, loop_time, start_s: float, end_s: float) -> None:  # type: ignore[no-untyped-def]
        self.inner = StandingQP(TALOS, gains_for("talos"))
        self.loop_time = loop_time
        self.start_s, self.end_s = start_s, end_s

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        return getattr(self.inner, name)

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        if self.start_s <= self.loop_time() < self.end_s:
            raise ZeroDivisionError("controller bug")
        return self.inner.compute(q, v)


def test_a_controller_that_raises_is_counted_and_the_robot_stands_on() -> None:
    scene = build_scene(TALOS)
    holder: list[ControlLoop] = []
    controller = RaisingController(lambda: float(holder[0].data.time), 0.5, 0.6)
    loop = ControlLoop(scene, controller)  # type: ignore[arg-type]
    holder.append(loop)
    loop.reset(standing_configuration(TALOS, controller.inner.model))
    loop.run(1.5)
    assert loop.counters.solver_failures == 50  # 0.1 s at 500 Hz on the safe command
    assert "ZeroDivisionError: controller bug" in loop.counters.errors["controller"]
    assert loop.record.command_source[-1] == "controller"  # back in command after the stretch
    assert min(loop.record.com_height_m) > 0.95 * loop.record.com_height_m[0]  # it never sagged


def test_a_solver_failing_for_a_stretch_then_recovering_keeps_the_robot_up() -> None:
    loop = _loop()
    real = loop.controller.backend
    loop.run(0.3)
    loop.controller.backend = FailingBackend()
    loop.run(0.04)  # 20 ticks on the safe command
    loop.controller.backend = real
    loop.run(1.5)
    assert loop.counters.solver_failures == 20
    sources = loop.record.command_source
    assert sources.count("safe") == 20 and sources[-1] == "controller"
    assert min(loop.record.com_height_m) > 0.95 * loop.record.com_height_m[0]


def test_a_backend_is_chosen_by_name_and_the_qps_agree() -> None:
    loop = _loop()
    loop.run(0.1)
    f = loop.controller.formulation
    problem = (f.H, f.g, f.A, f.l, f.u)
    solutions = {}
    for name, kind in (("osqp", OsqpBackend), ("daqp", DaqpBackend), ("qpsolvers:osqp", QpsolversBackend)):
        controller = StandingQP(TALOS, gains_for("talos"), solver=name)
        assert isinstance(controller.backend, kind)
        solutions[name] = controller.backend.solve(*problem).x
    assert all(x is not None for x in solutions.values())
    # The same optimum: DAQP exact on its active set, both OSQPs to their 1e-4 tolerance (their
    # answers leave the dynamics' rows by up to 0.07 N or N m here, their objectives 4e-5 apart).
    H = f.H.toarray() if hasattr(f.H, "toarray") else np.asarray(f.H)
    A = f.A.toarray() if hasattr(f.A, "toarray") else np.asarray(f.A)
    exact = solutions["daqp"]
    assert np.all(A @ exact >= f.l - 1e-9) and np.all(A @ exact <= f.u + 1e-9)
    best = 0.5 * exact @ H @ exact + f.g @ exact
    for name, x in solutions.items():
        assert 0.5 * x @ H @ x + f.g @ x == pytest.approx(best, rel=1e-3), name
        assert np.all(A @ x >= f.l - 0.2) and np.all(A @ x <= f.u + 0.2), name
        np.testing.assert_allclose(x[f.layout.dv], exact[f.layout.dv], atol=0.03, err_msg=name)
        for sole, columns in f.layout.wrenches.items():
            wrench, reference = x[columns], exact[columns]
            assert reference[2] > 400  # each sole carries half of Talos's weight
            np.testing.assert_allclose(wrench[:3], reference[:3], atol=1.0, err_msg=f"{name} {sole}")
    with pytest.raises(InvalidConfigError) as unknown:
        StandingQP(TALOS, gains_for("talos"), solver="no-such-solver")
    assert unknown.value.field == "solver"


class Latching:
    """A monitor-like plugin: latches an alarm on its first tick past ``at_s`` until reset."""

    name = "latching"

    def __init__(self, at_s: float, fail_reset: bool = False) -> None:
        self.at_s, self.fail_reset = at_s, fail_reset
        self.latched = False
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1
        if self.fail_reset:
            raise RuntimeError("reset failed")
        self.latched = False

    def on_tick(self, tick: Tick) -> None:
        if not self.latched and tick.time_s >= self.at_s:
            self.latched = True
            tick.raise_alarm(self.name, "latched")


def test_the_loops_reset_resets_its_plugins_and_counts_what_their_reset_raises() -> None:
    """One loop over two episodes: a latched plugin must alarm again in the second (before, the
    loop's reset cleared the loop's alarm and left the plugin latched, so the second episode's
    alarm never came); a reset that raises is counted, never out of the loop's reset."""
    latching, broken = Latching(0.05), Latching(0.05, fail_reset=True)
    broken.name = "broken"
    loop = _loop(plugins=[latching, broken])
    assert latching.resets == 1 and loop.counters.plugin_errors == {"broken": 1}
    loop.run(0.1)
    assert loop.alarm is not None and latching.latched
    loop.reset(standing_configuration(TALOS, loop.controller.model))
    assert loop.alarm is None and not latching.latched and latching.resets == 2
    loop.run(0.1)
    assert loop.alarm is not None and loop.alarm.source == "latching"
    assert loop.counters.plugin_errors == {"broken": 2} and "reset failed" in loop.counters.errors["plugin broken"]


def test_a_plant_that_blows_up_raises_instead_of_running_on_from_mujocos_reset() -> None:
    """A NaN push makes MuJoCo reset the state and its clock to 0: a loop that ran on from
    there, with the push scheduled by time, never ended. It raises, naming the time."""
    from robots.errors import SimulationDivergedError

    loop = _loop()
    torso = loop.scene.model.body(TALOS.torso_link).id

    def nan_push(time_s: float) -> tuple[int, np.ndarray] | None:
        return (torso, np.full(3, np.nan)) if 0.1 <= time_s < 0.2 else None

    with pytest.raises(SimulationDivergedError, match=r"blew up at 0\.1\d\d s") as blew:
        loop.run(0.5, nan_push)
    assert blew.value.field == "plant"
    for duration in (float("inf"), float("nan"), -1.0, True):
        with pytest.raises(InvalidConfigError) as bad:
            _loop().run(duration)  # type: ignore[arg-type]
        assert bad.value.field == "duration_s"


def test_a_fallback_built_for_another_robot_is_refused_by_the_loop() -> None:
    from controller.fallbacks import CrouchFallback
    from robots import G1

    with pytest.raises(InvalidConfigError, match="built for 'g1'") as refused:
        _loop(fallback=CrouchFallback(G1))
    assert refused.value.field == "fallback"
    assert _loop(fallback=CrouchFallback(TALOS)).fallback is not None
    from controller.fallbacks import make_fallback

    with pytest.raises(InvalidConfigError) as name:
        make_fallback("crouch", "talos")  # type: ignore[arg-type]
    assert name.value.field == "spec"


@pytest.mark.parametrize(
    ("config", "kwargs", "field"),
    [
        ("step", {"swing_s": float("inf")}, "swing_s"),
        ("step", {"settle_s": float("nan")}, "settle_s"),
        ("step", {"wait_s": -1.0}, "wait_s"),
        ("step", {"touchdown_fraction": 5.0}, "touchdown_fraction"),
        ("step", {"max_steps": 2.5}, "max_steps"),
        ("step", {"capture_point_reflex": "yes"}, "capture_point_reflex"),
        ("crouch", {"kp": float("nan")}, "kp"),
        ("recover", {"dcm_gain": -5.0}, "dcm_gain"),
        ("recover", {"torso_weight": -1.0}, "torso_weight"),
    ],
)
def test_a_fallback_config_refuses_nan_infinities_and_wrong_types_by_name(
    config: str, kwargs: dict[str, object], field: str
) -> None:
    from controller.fallbacks import CrouchConfig, RecoverConfig
    from controller.step_fallback import StepConfig

    kind = {"step": StepConfig, "crouch": CrouchConfig, "recover": RecoverConfig}[config]
    with pytest.raises(InvalidConfigError) as refused:
        kind(**kwargs)  # type: ignore[arg-type]
    assert refused.value.field == field


def test_a_monitor_or_reflex_built_for_another_robot_is_refused_by_the_loop() -> None:
    """A plugin with a robot spec is that robot's: G1's monitor or reflex in a Talos loop would
    read every Talos state as a malformed G1 one (degraded every tick, never an alarm: a loop
    that looks monitored and is not). Refused when the loop is built, naming the plugins; the
    same plugins built for Talos are taken, and so is a plugin without a spec."""
    from robots import G1
    from safety_monitor.pretrained import pretrained_dir
    from safety_monitor.runtime.capture_point_reflex import CapturePointReflex
    from safety_monitor.runtime.monitor import FallMonitor

    for plugin in (FallMonitor(pretrained_dir("g1"), G1), CapturePointReflex(G1)):
        with pytest.raises(InvalidConfigError, match="built for 'g1'") as refused:
            _loop(plugins=[plugin])
        assert refused.value.field == "plugins"
    talos = [FallMonitor(pretrained_dir("talos"), TALOS), CapturePointReflex(TALOS), Thrower()]
    assert len(_loop(plugins=talos).plugins) == 3


def test_a_plugin_whose_spec_is_no_robot_spec_is_taken() -> None:
    """A ``spec`` that is not a RobotSpec (a plugin loaded from a file keeps its ModuleSpec) says
    nothing about the robot."""
    import importlib.machinery

    class FilePlugin:
        name = "user-logger"

        def __init__(self) -> None:
            self.spec = importlib.machinery.ModuleSpec("my_logger", None)

        def on_tick(self, tick: Tick) -> None:
            pass

    assert len(_loop(plugins=[FilePlugin()]).plugins) == 1


class LatePacket:
    """A sensor model whose read at 50 ms raises, or gives a configuration one short."""

    def __init__(self, short: bool = False) -> None:
        self.short = short

    def measure(self, time_s: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if abs(time_s - 0.05) < 1e-9:
            if self.short:
                return q[:-1], v[:-1]
            raise TimeoutError("IMU packet late")
        return q, v


class RejectingDriver:
    def apply(self, tau: np.ndarray) -> np.ndarray:
        raise OverflowError("driver rejected the frame")


def test_a_hook_that_raises_is_counted_and_the_loop_runs_on() -> None:
    """A sensor model that raised, or gave a short state (the controller's error was caught, then
    the safe command raised), and an actuator model that raised all ended run() with the robot
    given no command. Now the tick holds the last command, or sends the command as it was."""
    late = _loop(sensors=LatePacket())
    late.run(0.1)
    assert late.counters.ticks == 50 and late.counters.state_errors == 1
    assert late.record.command_source[25] == "held" and "IMU packet late" in late.counters.errors["sensors"]
    short = _loop(sensors=LatePacket(short=True))
    short.run(0.1)
    assert short.counters.ticks == 50 and short.record.command_source[25] == "safe"
    assert "controller" in short.counters.errors and "safe command" in short.counters.errors
    driver = _loop(actuators=RejectingDriver())
    driver.run(0.1)
    assert driver.counters.actuator_errors == 50 and "driver rejected" in driver.counters.errors["actuators"]
    assert driver.data.qpos[2] > 0.9 * standing_configuration(TALOS)[2]  # the commands went out as they were


def test_a_state_source_built_for_another_robot_is_refused() -> None:
    from controller.state_source import EstimatedState
    from robots import G1

    with pytest.raises(InvalidConfigError) as refused:
        ControlLoop(
            build_scene(TALOS), StandingQP(TALOS, gains_for("talos")), state_source=EstimatedState(build_scene(G1))
        )
    assert refused.value.field == "state_source"


def test_a_refused_reset_leaves_the_loop_unrun_not_half_reset() -> None:
    """A q0 past a joint's range was refused after the plant and the hooks were reset, and the
    loop ran on with the last episode's alarm and fallback."""
    loop = _loop()
    loop.run(0.02)
    bad = standing_configuration(TALOS).copy()
    bad[7] = 10.0
    with pytest.raises(InvalidConfigError):
        loop.reset(bad)
    assert loop.data.time > 0.0  # the plant untouched
    with pytest.raises(InvalidConfigError, match="reset"):
        loop.run(0.02)


def test_a_run_far_into_the_clock_gives_the_ticks_asked() -> None:
    """The end was tested against the plant's summed 1 ms steps, which drift past the 1e-9 s
    margin far into a run: from 300000 s on, run(1.0) gave 501 ticks."""
    loop = _loop()
    loop.data.time = 300000.0
    loop.run(1.0)
    assert loop.counters.ticks == 500
    loop.run(0.003)  # between two ticks: to the next
    assert loop.counters.ticks == 502


def test_the_runner_refuses_a_run_whose_state_could_not_be_read() -> None:
    """The loop holds the command through a state source that raises; a run of the library's
    runner that went limp on it read as the push's fall (fell True, solver_failures 0, a data
    set's label). The runner refuses it, with the first error."""
    from controller.state_source import EstimatedState
    from robots.errors import InvalidStateError
    from safety_monitor.data.runner import run_pushes
    from safety_monitor.data.simulate import make_push

    class Broken(EstimatedState):
        def read(self, data):  # type: ignore[no-untyped-def]
            raise KeyError("estimator bug")

    scene = build_scene(TALOS)
    with pytest.raises(InvalidStateError, match="estimator bug") as refused:
        run_pushes(
            TALOS, (make_push(TALOS, "abrupt", 10.0, 0.2),), duration_s=0.3, scene=scene, state_source=Broken(scene)
        )
    assert refused.value.field == "state_source"


def test_a_held_tick_under_a_fallback_is_a_fallback_tick_and_a_short_velocity_no_torques() -> None:
    from controller.fallbacks import CrouchFallback

    class AlarmAt:
        name = "alarm-at"

        def on_tick(self, tick: Tick) -> None:
            if abs(tick.time_s - 0.02) < 1e-9:
                tick.raise_alarm(self.name, "test")

    class LateAt:
        def measure(self, time_s: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if abs(time_s - 0.05) < 1e-9:
                raise TimeoutError("IMU packet late")
            return q, v

    loop = _loop(plugins=(AlarmAt(),), fallback=CrouchFallback(TALOS), sensors=LateAt())
    loop.run(0.1)
    assert loop.record.command_source[25] == "fallback crouch (held)" and loop.counters.state_errors == 1
    held = loop._command.copy()
    q = standing_configuration(TALOS)
    torques = loop.safe_command(q, np.ones(7))  # v[6:] of one velocity broadcast over 32 joints
    np.testing.assert_array_equal(torques, held)
    assert "safe command" in loop.counters.errors


class UnprintableError(Exception):
    def __str__(self) -> str:
        raise RuntimeError("no message")


class UnprintableThrower:
    name = "unprintable"

    def on_tick(self, tick: Tick) -> None:
        raise UnprintableError()


def test_an_exception_whose_message_raises_is_counted_and_the_loop_goes_on() -> None:
    """The handler built the exception's message: a plugin's exception whose __str__ raised went
    out of run(), through the handler meant to keep it in."""
    loop = _loop(plugins=(UnprintableThrower(),))
    loop.run(0.01)
    assert loop.counters.plugin_errors == {"unprintable": 5}
    assert loop.counters.errors["plugin unprintable"] == "UnprintableError: (its message raised)"


@pytest.mark.parametrize("name", [["monitor"], None, 3])
def test_a_plugin_whose_name_is_no_string_is_refused_when_the_loop_is_built(name: object) -> None:
    """Its errors are counted under its name: a list raised a TypeError out of the loop."""
    plugin = Thrower()
    plugin.name = name  # type: ignore[assignment]
    with pytest.raises(InvalidConfigError, match="name must be a string") as refused:
        _loop(plugins=(plugin,))
    assert refused.value.field == "plugins"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"safe_damping_nms": 10**400}, "safe_damping_nms"),
        ({"backoff_below_com_fraction": 10**400}, "backoff_below_com_fraction"),
    ],
)
def test_an_integer_past_a_floats_range_is_refused_by_name(kwargs: dict[str, object], field: str) -> None:
    """math.isfinite(10**400) raises an OverflowError: it went out of the checks unnamed."""
    with pytest.raises(InvalidConfigError) as refused:
        _loop(**kwargs)
    assert refused.value.field == field
    loop = _loop()
    with pytest.raises(InvalidConfigError) as refused:
        loop.run(10**400)
    assert refused.value.field == "duration_s"
