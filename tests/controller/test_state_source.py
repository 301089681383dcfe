"""The estimator in the loop: standing targets, leg odometry against MuJoCo, the hook's rules."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.standing_qp import StandingQP
from controller.state_source import EstimatedState
from models.simulated_sensors import HARDWARE_LIKE_SENSORS, IDEAL_SENSORS
from robots import TALOS, RobotSpec
from robots.errors import InvalidConfigError
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene


def _stand(spec: RobotSpec, source: EstimatedState, duration_s: float, push_n: float = 0.0) -> ControlLoop:
    scene = build_scene(spec)
    loop = ControlLoop(scene, StandingQP(spec, gains_for(spec.name)), state_source=source)
    loop.reset(standing_configuration(spec, loop.controller.model))

    def push(time_s: float) -> tuple[int, np.ndarray] | None:
        return (scene.torso_body_id, np.array([push_n, 0.0, 0.0])) if 1.0 <= time_s < 1.075 else None

    loop.run(duration_s, push if push_n else None)
    return loop


def test_standing_on_hardware_like_sensors_meets_the_velocity_targets(spec: RobotSpec) -> None:
    """The issue's targets: base and CoM velocity RMS errors at most 0.02 m/s standing; the
    accelerometer's bias is found."""
    source = EstimatedState(build_scene(spec), HARDWARE_LIKE_SENSORS, np.random.default_rng(5))
    loop = _stand(spec, source, 3.0)
    errors = source.errors.summary(start_s=0.5)
    assert errors["base_velocity_mps_rms"] <= 0.02
    assert errors["com_velocity_mps_rms"] <= 0.02
    assert errors["base_orientation_rad_max"] < 0.03
    assert errors["com_position_m_max"] < 0.01
    # Found to within 0.015 m/s^2 (Talos 0.003, G1 0.013 off) on each axis, and at least 2/3 of the
    # way from zero on the two that the draw made large (0.04 and -0.08 m/s^2 on both robots).
    found, true = source.estimator.accelerometer_bias_mps2, source.sensors._accelerometer_bias
    np.testing.assert_allclose(found, true, atol=0.015)
    large = np.abs(true) > 0.03
    assert large.sum() == 2 and np.all(np.abs(found - true)[large] < np.abs(true)[large] / 3)
    assert loop.counters.solver_failures == 0
    assert source.estimator.contacts == [True, True]


def test_leg_odometry_follows_the_simulator_through_a_push() -> None:
    """Ideal sensors: while both soles stay flat, the estimate is the kinematics of the true
    state (an independent implementation: MuJoCo's free joint against Pinocchio's legs)."""
    source = EstimatedState(build_scene(TALOS), IDEAL_SENSORS)
    _stand(TALOS, source, 2.5, push_n=200.0)
    pushed = source.errors.summary(start_s=1.0, end_s=2.5)
    assert pushed["base_velocity_mps_rms"] < 0.005
    assert pushed["base_velocity_mps_max"] < 0.03
    assert pushed["com_velocity_mps_max"] < 0.03
    # MuJoCo's sensors describe the state one plant step (1 ms) old: at the push's 0.6 rad/s.
    assert pushed["base_orientation_rad_max"] < 2e-3


def test_the_loop_takes_sensors_or_a_state_source_not_both() -> None:
    from safety_monitor.data.domain import HardwareLikeConfig, NoisySensors

    scene = build_scene(TALOS)
    with pytest.raises(InvalidConfigError) as err:
        ControlLoop(
            scene,
            StandingQP(TALOS, gains_for("talos")),
            sensors=NoisySensors(HardwareLikeConfig(), np.random.default_rng(0), len(scene.joint_names)),
            state_source=EstimatedState(scene),
        )
    assert err.value.field == "state_source"


def test_the_standing_controller_holds_30_s_on_the_estimate() -> None:
    """The issue's target: 30 s on hardware-like sensors without a solver failure, the CoM where
    it started, the estimate not drifting away from the truth (leg odometry anchors it)."""
    source = EstimatedState(build_scene(TALOS), HARDWARE_LIKE_SENSORS, np.random.default_rng(30))
    loop = _stand(TALOS, source, 30.0)
    heights = np.array(loop.record.com_height_m)
    assert loop.counters.solver_failures == 0
    assert np.ptp(heights[500:]) < 0.01
    late = source.errors.summary(start_s=25.0)
    assert late["base_velocity_mps_rms"] <= 0.02 and late["com_velocity_mps_rms"] <= 0.02
    assert late["com_position_m_max"] < 0.01


def test_leg_odometry_survives_a_lateral_push_that_rocks_the_feet() -> None:
    """A 370 N push to the right lifts the left sole, which lands rocking on its edge and
    slipping: loaded, yet moving. Without the gate the base velocity error reached 1.05 m/s.
    The feet rock when the soles' yaw torque is unbounded; with the bound (the default) torso
    pushes of 370-420 N at 225-315 deg, up to the threshold, gated nothing out, so this runs the
    standing QP without it: the gate is for what a user's own controller may do."""
    source = EstimatedState(build_scene(TALOS), IDEAL_SENSORS)
    scene = build_scene(TALOS)
    gains = replace(gains_for("talos"), torsion_limit=False)
    loop = ControlLoop(scene, StandingQP(TALOS, gains), state_source=source)
    loop.reset(standing_configuration(TALOS, loop.controller.model))
    push = np.array([0.0, -370.0, 0.0])
    loop.run(1.7, lambda t: (scene.torso_body_id, push) if 1.0 <= t < 1.075 else None)
    errors = source.errors.summary(start_s=1.0)
    assert errors["base_velocity_mps_max"] < 0.1 and errors["com_velocity_mps_max"] < 0.1
    assert source.estimator.rejected_odometry > 0
