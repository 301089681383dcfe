"""An episode whose robot is still going down when its settling time is over runs on until the
outcome is known, so that a slow topple is not labelled safe."""

from __future__ import annotations

import pytest

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.standing_qp import StandingQP
from robots import TALOS
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.episode import simulate_episode
from safety_monitor.data.protocol import EpisodeSpec, calibrated_protocol, protocol_push
from safety_monitor.data.runner import MOVING_MPS, com_horizontal_speed_mps, going_down


def _episode(settle_s: float, undecided_s: float, severity: float) -> dict[str, object]:
    protocol = calibrated_protocol(TALOS, settle_s=settle_s, undecided_s=undecided_s)
    warmup = protocol_push(protocol, "abrupt", 0.2, 0.0, 0.0, 0.0)
    fault = protocol_push(protocol, "abrupt", 0.5, severity * threshold_n("talos", "abrupt", 90.0), 0.0, 90.0)
    return simulate_episode("talos", protocol, EpisodeSpec(0, 1, "abrupt", "nominal", warmup, (fault,), 0.5)).meta


def test_an_episode_still_falling_at_its_end_is_extended_until_it_falls() -> None:
    # Settling 0.8 s after a 1.5 x lateral push (the fall comes 1.0 s after it ends): the robot
    # is going down, not down yet.
    cut = _episode(0.8, 0.0, 1.5)
    assert cut["fell"] is False and cut["extended"] is True  # without the extension: "safe"
    extended = _episode(0.8, 3.0, 1.5)
    assert extended["fell"] is True and extended["extended"] is True
    assert extended["fall_time_s"] > 0.5 + 0.075 + 0.8  # type: ignore[operator]


def test_a_standing_robot_is_not_extended() -> None:
    meta = _episode(1.5, 3.0, 0.4)
    assert meta["fell"] is False and meta["extended"] is False


def _standing_loop() -> ControlLoop:
    scene = build_scene(TALOS)
    controller = StandingQP(TALOS, gains_for("talos"))
    loop = ControlLoop(scene, controller)
    loop.reset(standing_configuration(TALOS, controller.model))
    for t in (0.0, 0.05):  # two ticks at the same height: not low, not sinking
        loop.record.time_s.append(t)
        loop.record.com_height_m.append(0.88)
    return loop


def test_a_robot_still_moving_sideways_is_going_down_though_its_com_height_holds() -> None:
    # The topple the height rules missed: over a sole's edge, CoM height unchanged, the CoM moving.
    loop = _standing_loop()
    assert not going_down(loop)
    loop.data.qvel[1] = 0.3  # the floating base (and so the CoM) at 0.3 m/s along y
    assert com_horizontal_speed_mps(loop) == pytest.approx(0.3, rel=1e-6)
    assert going_down(loop)
    loop.data.qvel[1] = 0.5 * MOVING_MPS
    assert not going_down(loop)


def test_a_sinking_robot_is_going_down_and_a_rising_one_is_not() -> None:
    """The sinking rule of going_down (0.17 m/s down); the sideways-speed rule is tested above."""
    from safety_monitor.data.runner import going_down

    loop = _standing_loop()
    loop.record.time_s[:] = [0.0, 0.03]
    loop.record.com_height_m[:] = [0.88, 0.875]
    assert going_down(loop)
    loop.record.com_height_m[:] = [0.86, 0.88]
    assert not going_down(loop)
