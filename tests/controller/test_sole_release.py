"""A sole the robot lifts leaves the standing QP's contacts and comes back when it bears weight
again: held as a contact, the QP put on it a force the ground did not give and flung the leg up
(a Talos foot 0.94 m up before the fall on the push below, 0.16 m with the release)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.plugins import Tick
from controller.sole_release import SoleRelease, SoleReleaseConfig
from controller.standing_qp import StandingQP
from models.state import RobotState
from robots import TALOS
from robots.errors import InvalidConfigError
from robots.pinocchio_model import robot_mass_kg, standing_configuration
from robots.scene import build_scene
from safety_monitor.data.faults import Push
from safety_monitor.data.simulate import incipient_slope_nps, simulate_push

LEFT, RIGHT = (sole.frame for sole in TALOS.soles)


@pytest.fixture(scope="module")
def qp() -> StandingQP:
    return StandingQP(TALOS, gains_for("talos"))


def _stand(qp: StandingQP) -> np.ndarray:
    q0 = standing_configuration(TALOS, qp.model)
    qp.reset(q0)
    return q0


def test_a_released_sole_is_put_back_down_and_restored(qp: StandingQP) -> None:
    q0 = _stand(qp)
    v = np.zeros(qp.nv)
    box, com_ref = qp.support_box.copy(), qp.com_ref.copy()
    lifted = q0.copy()
    lifted[2] += 0.03  # the whole robot 3 cm up: the left sole 3 cm over the ground
    qp.release_sole(LEFT, lifted)
    assert [c.name for c in qp.formulation.contacts] == [RIGHT]
    assert qp.released == [LEFT]
    # The hold task aims at the sole's ground point below where it was, level.
    hold = next(t for t in qp.formulation.tasks if t.name == f"hold {LEFT}")
    pin.framesForwardKinematics(qp.model, qp.data, q0)
    at_q0 = qp.data.oMf[qp.model.getFrameId(LEFT)]
    np.testing.assert_allclose(hold.position_ref[:2], at_q0.translation[:2], atol=1e-9)
    # At the other sole's height where it was released (the robot 3 cm up: 3 cm up), not the
    # support's at the last reset (an estimated base's drift would hold the foot off the ground).
    pin.framesForwardKinematics(qp.model, qp.data, lifted)
    right_z = qp.data.oMf[qp.model.getFrameId(RIGHT)].translation[2]
    assert hold.position_ref[2] == pytest.approx(right_z, abs=5e-4)
    assert hold.position_ref[2] == pytest.approx(qp.com_task.ground_z_m + 0.03, abs=5e-4)
    np.testing.assert_allclose(hold.rotation_ref[2], [0.0, 0.0, 1.0], atol=1e-12)
    # The support stays both soles': a robot rocked onto one foot is brought back onto both.
    np.testing.assert_array_equal(qp.support_box, box)
    np.testing.assert_array_equal(qp.com_ref, com_ref)
    assert qp.compute(q0, v).solved
    qp.restore_sole(LEFT, q0)
    assert [c.name for c in qp.formulation.contacts] == [LEFT, RIGHT]  # the spec's order again
    assert qp.released == []
    assert all(not t.name.startswith("hold") for t in qp.formulation.tasks)
    assert qp.compute(q0, v).solved
    qp.release_sole(RIGHT, q0)
    qp.reset(q0)  # a new episode stands on both soles
    assert [c.name for c in qp.formulation.contacts] == [LEFT, RIGHT]
    assert qp.released == []


def test_release_refusals_name_the_sole(qp: StandingQP) -> None:
    q0 = _stand(qp)
    with pytest.raises(InvalidConfigError, match="no sole 'foot'") as info:
        qp.release_sole("foot", q0)
    assert info.value.field == "sole"
    with pytest.raises(InvalidConfigError, match="is not released"):
        qp.restore_sole(LEFT, q0)
    qp.release_sole(LEFT, q0)
    with pytest.raises(InvalidConfigError, match="already released"):
        qp.release_sole(LEFT, q0)
    with pytest.raises(InvalidConfigError, match="last sole") as info:
        qp.release_sole(RIGHT, q0)
    assert info.value.field == "contact"
    assert qp.released == [LEFT]  # the refusal changed nothing
    with pytest.raises(InvalidConfigError, match="warm up with every sole"):
        qp.warm_up_releases()
    bad = q0.copy()
    bad[7] = np.nan
    with pytest.raises(InvalidConfigError, match="q must be"):
        qp.restore_sole(LEFT, bad)
    assert qp.released == [LEFT]
    qp.reset(q0)


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        ({"unloaded_fraction": 0.0}, "unloaded_fraction"),
        ({"unloaded_fraction": 0.2, "loaded_fraction": 0.1}, "loaded_fraction"),
        ({"loaded_fraction": 1.0}, "loaded_fraction"),
        ({"lifted_m": -0.005}, "lifted_m"),
        ({"release_s": -0.01}, "release_s"),
        ({"release_s": float("nan")}, "release_s"),
        ({"release_s": "0.01"}, "release_s"),
        ({"landed_m": 0.005}, "landed_m"),
        ({"landed_m": -0.001}, "landed_m"),
        ({"lifted_m": float("inf")}, "lifted_m"),
    ],
)
def test_config_refusals(fields: dict[str, object], field: str) -> None:
    with pytest.raises(InvalidConfigError) as info:
        SoleReleaseConfig(**fields)  # type: ignore[arg-type]
    assert info.value.field == field


def test_config_takes_numpy_numbers_as_python_floats() -> None:
    config = SoleReleaseConfig(lifted_m=np.float32(0.006), release_s=np.float64(0.02))  # type: ignore[arg-type]
    assert type(config.lifted_m) is float and config.lifted_m == pytest.approx(0.006)
    assert type(config.release_s) is float


def test_the_loop_refuses_another_controllers_release_and_a_second_one() -> None:
    from robots.scene import build_scene

    mine, other = StandingQP(TALOS, gains_for("talos")), StandingQP(TALOS, gains_for("talos"))
    scene = build_scene(TALOS)
    with pytest.raises(InvalidConfigError, match="another controller") as info:
        ControlLoop(scene, mine, plugins=[SoleRelease(other)])
    assert info.value.field == "plugins"
    with pytest.raises(InvalidConfigError, match="2 SoleRelease plugins") as info:
        ControlLoop(scene, mine, plugins=[SoleRelease(mine), SoleRelease(mine)])
    assert info.value.field == "plugins"
    ControlLoop(scene, mine, plugins=[SoleRelease(mine)])


def test_plugin_refuses_what_is_no_standing_qp() -> None:
    with pytest.raises(InvalidConfigError, match="StandingQP") as info:
        SoleRelease(object())  # type: ignore[arg-type]
    assert info.value.field == "controller"


def _tick(time_s: float, q: np.ndarray, nv: int, left_n: float, right_n: float, fallback: str | None = None) -> Tick:
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = (left_n, right_n)
    state = RobotState(time_s, q, np.zeros(nv), wrenches, np.zeros(nv - 6))
    return Tick(time_s, q, np.zeros(nv), np.zeros(nv - 6), lambda: state, fallback=fallback)


def _rolled(q0: np.ndarray, angle_rad: float) -> np.ndarray:
    """q0 turned about the base's x axis: the left sole (at +y) lifted off the right one's plane."""
    q = q0.copy()
    q[3:7] = (np.sin(angle_rad / 2), 0.0, 0.0, np.cos(angle_rad / 2))  # x, y, z, w
    return q


def test_clearance_is_the_lowest_corner_over_the_other_sole(qp: StandingQP) -> None:
    q0 = _stand(qp)
    flat = qp.sole_clearance_m(LEFT, q0)
    assert flat == pytest.approx(0.0, abs=5e-4)  # the standing configuration's soles: 0.3 mm apart
    lifted = q0.copy()
    lifted[2] += 0.05  # the whole robot up: both soles alike
    assert qp.sole_clearance_m(LEFT, lifted) == pytest.approx(flat, abs=1e-12)
    rolled = _rolled(q0, np.radians(3.0))
    # Both soles turn with the base: each one's lowest corner on its -y edge, the left one's
    # (its inner edge) over the right's (its outer edge) by sin(3 deg) times their distance.
    pin.framesForwardKinematics(qp.model, qp.data, q0)
    y_left, y_right = (qp.data.oMf[qp.model.getFrameId(f)].translation[1] for f in (LEFT, RIGHT))
    expected = np.sin(np.radians(3.0)) * (y_left - y_right)
    assert qp.sole_clearance_m(LEFT, rolled) == pytest.approx(expected, abs=5e-4)
    assert qp.sole_clearance_m(RIGHT, rolled) < 0
    with pytest.raises(InvalidConfigError, match="no sole"):
        qp.sole_clearance_m("foot", q0)


def test_plugin_releases_a_lifted_unloaded_sole_and_restores_it() -> None:
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    plugin = SoleRelease(qp)  # 2 % of Talos's weight: 17.7 N; 10 %: 88.6 N; lifted 5 mm, landed 2 mm
    weight = robot_mass_kg(TALOS) * 9.81
    assert 0.019 * weight < 17.8 < 0.021 * weight
    nv = qp.nv
    up = _rolled(q0, np.radians(3.0))  # the left sole's lowest corner 8.9 mm up
    assert 0.008 < qp.sole_clearance_m(LEFT, up) < 0.01
    plugin.on_tick(_tick(1.000, up, nv, 10.0, 800.0))
    plugin.on_tick(_tick(1.008, up, nv, 10.0, 800.0))
    assert qp.released == []  # unloaded for 8 ms of 10
    plugin.on_tick(_tick(1.010, up, nv, 10.0, 800.0))
    assert qp.released == [LEFT]
    assert (plugin.releases, plugin.restores) == (1, 0)
    plugin.on_tick(_tick(1.100, up, nv, 80.0, 800.0))
    assert qp.released == [LEFT]  # under 10 % and still up: released (no switching at the edge)
    plugin.on_tick(_tick(1.102, up, nv, 120.0, 800.0))
    assert qp.released == []  # loaded again
    assert (plugin.releases, plugin.restores) == (1, 1)
    plugin.on_tick(_tick(1.2, up, nv, 0.0, 800.0))
    assert qp.released == []  # unloaded again: it waits its 10 ms again
    for k in range(1, 6):
        plugin.on_tick(_tick(1.2 + 0.002 * k, up, nv, 0.0, 800.0))
    assert qp.released == [LEFT]
    down = _rolled(q0, np.radians(0.5))
    assert 0.001 < qp.sole_clearance_m(LEFT, down) < 0.002
    plugin.on_tick(_tick(1.3, down, nv, 0.0, 800.0))
    assert qp.released == []  # back within 2 mm of the ground, unloaded still: a contact again
    assert (plugin.releases, plugin.restores) == (2, 2)
    # An unloaded sole on the ground stays a contact: the ground gives what the QP asks of it.
    for k in range(50):
        plugin.on_tick(_tick(2.0 + 0.002 * k, q0, nv, 0.0, 800.0))
    assert qp.released == []
    assert (plugin.releases, plugin.restores) == (2, 2)  # not released and restored tick after tick
    # One whose load comes back within release_s is never released.
    plugin.on_tick(_tick(2.998, q0, nv, 400.0, 400.0))
    plugin.on_tick(_tick(3.000, up, nv, 5.0, 800.0))
    plugin.on_tick(_tick(3.006, up, nv, 30.0, 800.0))
    plugin.on_tick(_tick(3.012, up, nv, 5.0, 800.0))
    plugin.on_tick(_tick(3.020, up, nv, 5.0, 800.0))
    assert qp.released == []  # 8 ms since it unloaded again
    # Both soles unloaded (in the air, lying down), or the other carrying under 10 % of the
    # weight: nothing is released.
    for k in range(10):
        plugin.on_tick(_tick(4.0 + 0.002 * k, up, nv, 1.0, 1.0))
        plugin.on_tick(_tick(4.0 + 0.002 * k + 0.001, up, nv, 1.0, 50.0))
    assert qp.released == []
    plugin.on_tick(_tick(5.000, up, nv, 0.0, 800.0))
    plugin.reset()  # the timer goes with the episode
    plugin.on_tick(_tick(5.010, up, nv, 0.0, 800.0))
    assert qp.released == []
    plugin.on_tick(_tick(5.020, up, nv, 0.0, 800.0))
    assert qp.released == [LEFT]


def _sole_peak_before_fall(sole_release: bool) -> tuple[float, bool, ControlLoop]:
    """The highest sole before the fall under an arm push that rocks Talos onto its left foot
    (an episode of talos-omni-test: a warm-up, then 733 N on the right upper arm at 115 deg)."""
    slope = incipient_slope_nps(TALOS)
    pushes = (
        Push("abrupt", 0.5, 63.99, 268.54, slope_nps=slope, body=TALOS.torso_link),
        Push("abrupt", 2.956, 733.15, 115.12, slope_nps=slope, body="arm_right_3_link"),
    )
    heights: list[tuple[float, float]] = []

    def watch(loop: ControlLoop) -> None:
        data = loop.data
        heights.append((float(data.time), max(float(data.site_xpos[s][2]) for s in loop.scene.sole_site_ids)))

    result, loop = simulate_push(TALOS, pushes, on_plant_step=watch, sole_release=sole_release)
    end = result.fall_time_s if result.fall_time_s is not None else np.inf
    return max(z for t, z in heights if t <= end), result.fell, loop


def test_a_lifted_sole_is_not_flung_up() -> None:
    peak_without, fell_without, _ = _sole_peak_before_fall(False)
    peak_with, fell_with, loop = _sole_peak_before_fall(True)
    assert fell_without and fell_with  # the push floors Talos either way
    assert peak_without > 0.5  # 0.94 m measured
    assert peak_with < 0.3  # 0.16 m measured
    release = next(p for p in loop.plugins if isinstance(p, SoleRelease))
    assert release.releases >= 1


def test_a_push_that_unloads_no_sole_runs_as_without() -> None:
    """The plugin only reads until a sole unloads: the same trajectory, bit for bit."""
    push = Push("abrupt", 1.0, 150.0, 90.0, slope_nps=incipient_slope_nps(TALOS))
    runs = [simulate_push(TALOS, push, duration_s=2.5, sole_release=flag) for flag in (True, False)]
    (with_result, with_loop), (_, without_loop) = runs
    assert not with_result.fell
    release = next(p for p in with_loop.plugins if isinstance(p, SoleRelease))
    assert release.releases == 0
    np.testing.assert_array_equal(with_loop.data.qpos, without_loop.data.qpos)
    np.testing.assert_array_equal(with_loop.data.qvel, without_loop.data.qvel)


def test_a_nan_reading_is_skipped_not_raised() -> None:
    """The plugin runs in the loop and inside the recover fallback's command: a NaN reading when
    a switch is due is counted and judged again on the next tick."""
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    plugin = SoleRelease(qp)
    up = _rolled(q0, np.radians(3.0))
    bad = up.copy()
    bad[10] = np.nan
    plugin.on_tick(_tick(1.000, up, qp.nv, 0.0, 800.0))
    plugin.on_tick(_tick(1.010, bad, qp.nv, 0.0, 800.0))
    assert (qp.released, plugin.skipped) == ([], 1)
    plugin.on_tick(_tick(1.012, up, qp.nv, 0.0, 800.0))
    assert qp.released == [LEFT]
    plugin.on_tick(_tick(1.014, bad, qp.nv, 500.0, 500.0))
    assert (qp.released, plugin.skipped) == ([LEFT], 2)
    plugin.on_tick(_tick(1.016, q0, qp.nv, 500.0, 500.0))
    assert qp.released == []


def test_the_recover_fallback_releases_its_own_soles() -> None:
    from controller.fallbacks import RecoverFallback
    from controller.plugins import Alarm

    fallback = RecoverFallback(TALOS)
    q0 = standing_configuration(TALOS, fallback.controller.model)
    up = _rolled(q0, np.radians(3.0))
    fallback.engage(_tick(1.0, up, fallback.controller.nv, 400.0, 400.0), Alarm(1.0, "test", "test"))
    for k in range(6):  # the ticks as the loop hands them over while recover commands
        fallback.command(_tick(1.0 + 0.002 * k, up, fallback.controller.nv, 0.0, 800.0, fallback="recover"))
    assert fallback.controller.released == [LEFT]
    fallback.engage(_tick(2.0, q0, fallback.controller.nv, 400.0, 400.0), Alarm(2.0, "test", "test"))
    assert fallback.controller.released == []  # a second engagement stands on both soles


def test_the_loops_controller_is_left_alone_while_a_fallback_commands() -> None:
    """Once a fallback commands, the loop's controller computes nothing until a reset: its
    soles are neither released nor restored (through a step, its kinematics and rebuilds cost up
    to 0.86 ms of a G1 swing tick), and no timer runs for them; ``follow`` still switches."""
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    plugin = SoleRelease(qp)
    up = _rolled(q0, np.radians(3.0))
    heights: list[str] = []
    clearance = qp.sole_clearance_m
    qp.sole_clearance_m = lambda name, q: heights.append(name) or clearance(name, q)  # type: ignore[method-assign]
    for k in range(10):
        plugin.on_tick(_tick(1.0 + 0.002 * k, up, qp.nv, 0.0, 800.0, fallback="step"))
    assert (qp.released, plugin.releases, heights) == ([], 0, [])
    plugin.on_tick(_tick(1.020, up, qp.nv, 0.0, 800.0))  # a reset handed back: it starts anew
    assert qp.released == []
    plugin.follow(_tick(1.030, up, qp.nv, 0.0, 800.0, fallback="recover"))
    assert qp.released == [LEFT]
    for k in range(3):
        plugin.on_tick(_tick(1.1 + 0.002 * k, q0, qp.nv, 400.0, 400.0, fallback="step"))
    assert qp.released == [LEFT]  # loaded again, but not restored while the fallback commands


@pytest.mark.parametrize("estimated", [False, True], ids=["simulator's state", "state source"])
def test_the_loop_says_which_fallback_commands(estimated: bool) -> None:
    """``Tick.fallback``: None while the loop's controller commands, the fallback's name from
    the tick after it engaged on; on either of the loop's paths to a tick (the simulator's state
    read, or a state source's estimate)."""
    from controller.plugins import Alarm
    from controller.state_source import EstimatedState
    from models.simulated_sensors import IDEAL_SENSORS

    class Engage:
        name = "engage at 0.1 s"

        def on_tick(self, tick: Tick) -> None:
            seen.append((round(tick.time_s, 3), tick.fallback))
            if tick.time_s >= 0.1 - 1e-9:
                tick.raise_alarm(self.name, "test")

    class Hold:
        name = "hold"

        def engage(self, tick: Tick, alarm: Alarm) -> None:
            self.tau = tick.command.copy()

        def command(self, tick: Tick) -> np.ndarray:
            return self.tau

    seen: list[tuple[float, str | None]] = []
    qp = StandingQP(TALOS, gains_for("talos"))
    scene = build_scene(TALOS)
    source = EstimatedState(scene, IDEAL_SENSORS) if estimated else None
    loop = ControlLoop(scene, qp, plugins=(Engage(),), fallback=Hold(), state_source=source)
    loop.reset(standing_configuration(TALOS, qp.model))
    loop.run(0.11)
    rate = qp.rate_hz
    assert [f for t, f in seen if t < 0.1] == [None] * round(0.1 * rate)
    assert seen[round(0.1 * rate)] == (0.1, None)  # the tick it engaged on
    assert {f for t, f in seen if t > 0.1 + 1e-9} == {"hold"}


def test_recheck_s_spaces_the_kinematics_out() -> None:
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    heights: list[float] = []
    clearance = qp.sole_clearance_m

    def counted(name: str, q: np.ndarray) -> float:
        heights.append(q[0])
        return clearance(name, q)

    qp.sole_clearance_m = counted  # type: ignore[method-assign]
    every_tick = SoleRelease(qp)
    for k in range(20):  # unloaded on the ground for 40 ms: worked out on every tick from 10 ms on
        every_tick.on_tick(_tick(1.0 + 0.002 * k, q0, qp.nv, 0.0, 800.0))
    assert len(heights) == 15
    heights.clear()
    spaced = SoleRelease(qp, SoleReleaseConfig(recheck_s=0.005))
    for k in range(20):
        spaced.on_tick(_tick(2.0 + 0.002 * k, q0, qp.nv, 0.0, 800.0))
    assert len(heights) == 5  # at 10, 16, 22, 28 and 34 ms
    up = _rolled(q0, np.radians(3.0))
    spaced.on_tick(_tick(2.040, up, qp.nv, 0.0, 800.0))
    assert qp.released == [LEFT]  # the check due at 40 ms finds it lifted


def test_the_data_path_carries_the_flag(monkeypatch: pytest.MonkeyPatch) -> None:
    """The protocol's flag reaches run_pushes; bad flags are refused by name."""
    from safety_monitor.data import episode as episode_module
    from safety_monitor.data.protocol import calibrated_protocol, draw_episode
    from safety_monitor.data.runner import run_pushes

    protocol = calibrated_protocol(TALOS, sole_release=np.True_)
    assert protocol.sole_release is True  # a NumPy bool taken as Python's (the protocol is JSON)
    assert protocol.to_json()["sole_release"] is True
    for bad in ("yes", 1, None):
        with pytest.raises(InvalidConfigError) as info:
            calibrated_protocol(TALOS, sole_release=bad)
        assert info.value.field == "sole_release"
    with pytest.raises(InvalidConfigError) as info:
        run_pushes(TALOS, [Push("abrupt", 1.0, 10.0)], sole_release="no")  # type: ignore[arg-type]
    assert info.value.field == "sole_release"
    run = run_pushes(TALOS, [Push("abrupt", 0.05, 10.0)], duration_s=0.05, sole_release=np.True_)  # type: ignore[arg-type]
    assert any(isinstance(p, SoleRelease) for p in run.loop.plugins)

    seen: list[bool] = []

    class StopError(Exception):
        pass

    def fake_run_pushes(*args: object, sole_release: bool, **kwargs: object) -> None:
        seen.append(sole_release)
        raise StopError

    monkeypatch.setattr(episode_module, "run_pushes", fake_run_pushes)
    for flag in (True, False):
        without = calibrated_protocol(TALOS, sole_release=flag)
        with pytest.raises(StopError):
            episode_module.simulate_episode("talos", without, draw_episode(without, "abrupt", 0, 5, "nominal", "true"))
    assert seen == [True, False]


def _turned(q0: np.ndarray, yaw_rad: float, roll_rad: float) -> np.ndarray:
    """q0 with the base turned by yaw then rolled (about its own x axis)."""
    q = q0.copy()
    rotation = pin.utils.rpyToMatrix(roll_rad, 0.0, yaw_rad)
    q[3:7] = pin.Quaternion(rotation).coeffs()  # x, y, z, w
    return q


def test_the_right_sole_and_a_yawed_tilted_foot() -> None:
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    plugin = SoleRelease(qp)
    nv = qp.nv
    down_left = _turned(q0, np.radians(30.0), np.radians(-3.0))  # the right sole up, the base yawed
    assert qp.sole_clearance_m(RIGHT, down_left) > 0.008
    for k in range(6):
        plugin.on_tick(_tick(1.0 + 0.002 * k, down_left, nv, 800.0, 0.0))
    assert qp.released == [RIGHT]
    hold = next(t for t in qp.formulation.tasks if t.name == f"hold {RIGHT}")
    pin.framesForwardKinematics(qp.model, qp.data, q0)
    standing = qp.data.oMf[qp.model.getFrameId(RIGHT)].rotation
    yaw = np.radians(30.0) + np.arctan2(standing[1, 0], standing[0, 0])
    expected = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
    np.testing.assert_allclose(hold.rotation_ref, expected, atol=1e-9)  # level, at the sole's heading
    # With the right sole released, the left one unloaded and up: no release of the last sole
    # (it raised), and the right one, loaded again, restored.
    up_left = _turned(q0, 0.0, np.radians(3.0))
    plugin.on_tick(_tick(1.1, up_left, nv, 0.0, 800.0))
    assert qp.released == []
    assert [c.name for c in qp.formulation.contacts] == [LEFT, RIGHT]
    # The same with no wait at all: the left sole is judged before the right one is restored.
    eager = SoleRelease(qp, SoleReleaseConfig(release_s=0.0))
    qp.release_sole(RIGHT, down_left)
    eager.on_tick(_tick(1.2, up_left, nv, 0.0, 800.0))
    assert qp.released == []


def test_a_foot_on_its_edge_is_not_lifted() -> None:
    """The lowest corner decides: a foot turned 20 deg on its ankle has its frame 6.5 mm up and a
    corner 16 mm under the other sole; it is on the ground (released, a G1 fell)."""
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    plugin = SoleRelease(qp)
    edge = q0.copy()
    edge[12] += np.radians(20.0)  # leg_left_6_joint, the left ankle's roll
    pin.framesForwardKinematics(qp.model, qp.data, q0)
    origin_before = qp.data.oMf[qp.model.getFrameId(LEFT)].translation[2]
    pin.framesForwardKinematics(qp.model, qp.data, edge)
    assert qp.data.oMf[qp.model.getFrameId(LEFT)].translation[2] - origin_before > 0.005
    assert qp.sole_clearance_m(LEFT, edge) < -0.01
    for k in range(10):
        plugin.on_tick(_tick(1.0 + 0.002 * k, edge, qp.nv, 0.0, 800.0))
    assert qp.released == []


def test_the_support_after_a_restore_and_a_reset() -> None:
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    box = qp.support_box.copy()
    qp.release_sole(LEFT, _rolled(q0, np.radians(3.0)))
    moved = q0.copy()
    moved[0] += 0.05  # the robot 5 cm forward when the sole lands: the support goes with it
    qp.restore_sole(LEFT, moved)
    np.testing.assert_allclose(qp.support_box, box + np.array([0.05, 0.0]), atol=1e-9)
    qp.release_sole(LEFT, _rolled(q0, np.radians(3.0)))
    qp.reset(q0)  # both soles again before the support is taken: both soles' box
    np.testing.assert_allclose(qp.support_box, box, atol=1e-12)


def test_the_recover_fallback_starts_from_the_loops_release() -> None:
    from controller.fallbacks import RecoverFallback
    from controller.plugins import Alarm

    fallback = RecoverFallback(TALOS)
    q0 = standing_configuration(TALOS, fallback.controller.model)
    up = _rolled(q0, np.radians(3.0))
    nv = fallback.controller.nv
    fallback.command(_tick(0.99, q0, nv, 0.0, 800.0))  # a timer started before engaging
    fallback.engage(_tick(1.0, q0, nv, 400.0, 400.0), Alarm(1.0, "test", "test"))
    fallback.command(_tick(1.002, up, nv, 0.0, 800.0))
    assert fallback.controller.released == []  # the timer went with the engagement
    # Engaged with a sole already up and unloaded (the loop's QP had released it): at once.
    fallback.engage(_tick(2.0, up, nv, 0.0, 800.0), Alarm(2.0, "test", "test"))
    assert fallback.controller.released == [LEFT]


def test_loads_that_cannot_be_read_are_skipped_and_said() -> None:
    """Inside the recover fallback's command a raise would cost the tick its command."""
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    plugin = SoleRelease(qp)
    plugin.on_tick(Tick(1.0, q0, np.zeros(qp.nv), np.zeros(qp.nj), lambda: None))  # type: ignore[arg-type,return-value]
    assert plugin.skipped == 1 and "AttributeError" in str(plugin.last_error)
    plugin.on_tick(Tick(1.0, q0, np.zeros(qp.nv), np.zeros(qp.nj), lambda: None, lambda: np.zeros(3)))  # type: ignore[arg-type,return-value]
    assert plugin.skipped == 2 and "(3,)" in str(plugin.last_error)


def test_the_load_and_height_bounds_are_strict_where_the_docstring_says_so() -> None:
    """A sole carrying exactly unloaded_fraction of the weight is not unloaded, the other at exactly
    loaded_fraction bears weight; a released sole at exactly loaded_fraction is not restored by
    its load. A lowest corner exactly lifted_m up is not lifted; exactly landed_m is not landed."""
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    up, down = _rolled(q0, np.radians(3.0)), _rolled(q0, np.radians(0.5))
    lifted, landed = qp.sole_clearance_m(LEFT, up), qp.sole_clearance_m(LEFT, down)
    plugin = SoleRelease(qp)
    unloaded, loaded = plugin._unloaded_n, plugin._loaded_n
    for k in range(10):  # at the unloaded bound: never unloaded
        plugin.on_tick(_tick(1.0 + 0.002 * k, up, qp.nv, unloaded, 800.0))
    assert qp.released == []
    for k in range(10):  # the other at exactly the loaded bound: bears weight
        plugin.on_tick(_tick(2.0 + 0.002 * k, up, qp.nv, 0.0, loaded))
    assert qp.released == [LEFT]
    plugin.on_tick(_tick(2.1, up, qp.nv, loaded, 800.0))
    assert qp.released == [LEFT]  # at the loaded bound, in the air: still released
    qp.reset(q0)
    at_the_bounds = SoleRelease(qp, SoleReleaseConfig(lifted_m=lifted, landed_m=landed))
    for k in range(10):
        at_the_bounds.on_tick(_tick(3.0 + 0.002 * k, up, qp.nv, 0.0, 800.0))
    assert qp.released == []  # exactly lifted_m up: not lifted
    higher = _rolled(q0, np.radians(3.5))
    at_the_bounds.on_tick(_tick(3.1, higher, qp.nv, 0.0, 800.0))
    assert qp.released == [LEFT]
    at_the_bounds.on_tick(_tick(3.2, down, qp.nv, 0.0, 800.0))
    assert qp.released == [LEFT]  # exactly landed_m up: not landed
    at_the_bounds.on_tick(_tick(3.3, q0, qp.nv, 0.0, 800.0))
    assert qp.released == []


def test_a_restore_drops_the_height_check_it_was_waiting_for() -> None:
    """Restored by its load while a height check waited recheck_s (50 ms here, longer than
    release_s): unloaded and lifted again, the sole is released release_s later, not at the
    check the released sole had scheduled."""
    qp = StandingQP(TALOS, gains_for("talos"))
    q0 = _stand(qp)
    up = _rolled(q0, np.radians(3.0))
    plugin = SoleRelease(qp, SoleReleaseConfig(recheck_s=0.05))
    for k in range(6):
        plugin.on_tick(_tick(1.0 + 0.002 * k, up, qp.nv, 0.0, 800.0))
    assert qp.released == [LEFT]
    plugin.on_tick(_tick(1.012, up, qp.nv, 0.0, 800.0))  # released, in the air: a check until 1.062
    plugin.on_tick(_tick(1.014, up, qp.nv, 400.0, 400.0))
    assert qp.released == []  # restored by its load
    for k in range(1, 7):
        plugin.on_tick(_tick(1.014 + 0.002 * k, up, qp.nv, 0.0, 800.0))
    assert qp.released == [LEFT]  # 10 ms after it unloaded again
