"""The floating-base estimator: accelerometer integration, contacts, its refusals (in the loop:
tests/controller/test_state_source.py)."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from models.mujoco_adapter import MujocoStateReader
from models.sensor_readings import SensorReadings
from models.simulated_sensors import SimulatedSensors
from models.state import RobotState
from models.state_estimator import StateEstimator, StateEstimatorConfig
from robots import TALOS
from robots.errors import InvalidConfigError, InvalidStateError
from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg, standing_configuration
from robots.scene import build_scene


def _at_rest(
    time_s: float, joints: np.ndarray, sole_wrenches: np.ndarray, joint_velocities: np.ndarray | None = None
) -> SensorReadings:
    """Readings of an upright, unmoving IMU (g up), these joints and sole wrenches."""
    nj = len(joints)
    return SensorReadings(
        time_s,
        np.array([0.0, 0.0, 0.0, 1.0]),
        np.zeros(3),
        np.array([0.0, 0.0, 9.81]),
        np.array(joints, dtype=float),
        np.zeros(nj) if joint_velocities is None else joint_velocities,
        np.zeros(nj),
        sole_wrenches,
    )


def _held_copy_of(state: RobotState, last: RobotState | None) -> bool:
    """Whether ``state`` is the estimate ``last`` handed back again: its arrays and time, marked
    held (so that a monitor fed it past a gap reports it stale)."""
    return (
        last is not None
        and state.held
        and not last.held
        and state.time_s == last.time_s
        and all(getattr(state, f) is getattr(last, f) for f in ("q", "v", "sole_wrenches", "tau"))
    )


def test_without_contacts_it_integrates_the_accelerometer() -> None:
    """In the air no sole is loaded: the estimate falls with g, as the robot does."""
    scene = build_scene(TALOS)
    data = scene.make_data()
    q = standing_configuration(TALOS)
    q[2] += 2.0
    MujocoStateReader(scene).write_configuration(data, q, np.zeros(len(q) - 1))
    sensors = SimulatedSensors(scene)
    estimator = StateEstimator(TALOS)
    estimator.reset(q[:3])
    for _ in range(300):
        mujoco.mj_step(scene.model, data)
        state = estimator.update(sensors.read(data))
    assert estimator.contacts == [False, False]
    # The sensors describe the state one step old: the estimate at 0.299 s of fall.
    assert state.v[2] == pytest.approx(-9.81 * 0.299, rel=1e-3)
    assert state.q[2] == pytest.approx(q[2] - 0.5 * 9.81 * 0.299**2, abs=2e-3)


def test_contacts_switch_with_hysteresis() -> None:
    estimator = StateEstimator(TALOS, StateEstimatorConfig(contact_on_fraction=0.1, contact_off_fraction=0.05))
    weight = robot_mass_kg(TALOS) * 9.81
    q0 = standing_configuration(TALOS)
    seen = []
    for fraction in (0.0, 0.07, 0.11, 0.07, 0.06, 0.04, 0.07):
        wrenches = np.zeros((2, 6))
        wrenches[:, 2] = fraction * weight
        estimator.update(_at_rest(0.002 * len(seen), q0[7:], wrenches))
        seen.append(estimator.contacts[0])
    assert seen == [False, False, True, True, True, False, False]


def test_the_estimator_refuses_bad_readings_and_config() -> None:
    estimator = StateEstimator(TALOS)
    nj = estimator.nj
    good = _at_rest(0.0, np.zeros(nj), np.zeros((2, 6)))
    with pytest.raises(InvalidStateError) as err:
        estimator.update(dataclasses.replace(good, joint_positions_rad=np.zeros(nj - 1)))
    assert err.value.field == "joint_positions_rad"
    with pytest.raises(InvalidConfigError) as cfg:
        StateEstimatorConfig(contact_on_fraction=0.01, contact_off_fraction=0.02)
    assert cfg.value.field == "contact_off_fraction"
    with pytest.raises(InvalidConfigError):
        estimator.com()  # no estimate yet


def test_a_bad_reading_after_the_first_holds_the_estimate_and_is_counted() -> None:
    """In the loop one bad packet must not stop the robot: it is not fused, the last estimate comes
    back unchanged (its own time, which a monitor skips as a repeated stamp), the refusal is
    counted by field, and the next good reading is fused as if the bad one had not come."""
    q0 = standing_configuration(TALOS, build_pinocchio_model(TALOS))
    weight = robot_mass_kg(TALOS) * 9.81
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * weight
    held, plain = StateEstimator(TALOS), StateEstimator(TALOS)
    for k in range(5):
        reading = _at_rest(0.002 * k, q0[7:], wrenches)
        held.update(reading)
        plain.update(reading)
    last = held.last_state
    bad_gyro = _at_rest(0.010, q0[7:], wrenches)
    bad_gyro.imu_angular_velocity_radps[1] = np.nan
    assert _held_copy_of(held.update(bad_gyro), last)
    assert _held_copy_of(held.update(dataclasses.replace(bad_gyro, time_s=np.float32(0.011))), last)  # its NaN
    assert held.refused == {"imu_angular_velocity_radps": 2}
    assert "NaN" in (held.last_refusal or "")
    good = _at_rest(0.012, q0[7:], wrenches)
    after, reference = held.update(good), plain.update(good)
    assert after.time_s == 0.012
    np.testing.assert_array_equal(after.q, reference.q)
    np.testing.assert_array_equal(after.v, reference.v)
    float32_time = dataclasses.replace(good, time_s=np.float32(0.014))
    assert held.update(float32_time).time_s == np.float32(0.014)  # a number of another type is a time


def test_a_sole_that_moves_while_loaded_is_left_out_and_counted() -> None:
    """Leg odometry assumes a loaded sole stands still; one whose kinematics say otherwise
    (slipping, rocking on an edge) must not drag the estimate: the gate skips it."""
    estimator = StateEstimator(TALOS)
    nj = estimator.nj
    q0 = standing_configuration(TALOS)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 400.0
    left_leg = [estimator.model.joints[estimator.model.getJointId(f"leg_left_{i}_joint")].idx_v - 6 for i in (3, 4)]

    def readings(time_s: float, rocking: bool) -> SensorReadings:
        velocities = np.zeros(nj)
        if rocking:
            velocities[left_leg] = (2.0, -2.0)  # the left leg flexes fast while "loaded"
        return _at_rest(time_s, q0[7:], wrenches, velocities)

    estimator.reset(q0[:3])
    for k in range(50):
        estimator.update(readings(0.002 * k, False))
    for k in range(50, 100):
        state = estimator.update(readings(0.002 * k, True))
    assert estimator.rejected_odometry >= 45
    assert np.linalg.norm(state.v[:3]) < 0.02  # the right sole says: still


def _after_an_accelerometer_spike(
    config: StateEstimatorConfig, clock_back_s: float = 0.0
) -> tuple[StateEstimator, list[RobotState]]:
    """A Talos at rest, both soles loaded, whose accelerometer reads 80 m/s^2 forward for 3 ticks
    (6 ms) at 0.2 s, its clock set back ``clock_back_s`` at 0.22 s; the estimates at 0.3 s and
    2.0 s of the run."""
    estimator = StateEstimator(TALOS, config)
    q0 = standing_configuration(TALOS)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 400.0
    estimator.reset(q0[:3])
    states = []
    for k in range(1001):
        readings = _at_rest(0.002 * k - (clock_back_s if k >= 110 else 0.0), q0[7:], wrenches)
        if k in (100, 101, 102):
            readings = dataclasses.replace(readings, imu_specific_force_mps2=np.array([80.0, 0.0, 9.81]))
        state = estimator.update(readings)
        if k in (150, 1000):
            states.append(state)
    return estimator, states


def test_the_velocity_comes_back_from_the_soles_after_an_accelerometer_spike() -> None:
    """A spike puts a velocity error in the prediction that nothing later undoes, and the gate then
    refuses every loaded sole's odometry: without the resync the standing robot is believed to move
    at 0.47 m/s for seconds (0.8 m away after 2 s)."""
    estimator, (soon, late) = _after_an_accelerometer_spike(StateEstimatorConfig())
    q0 = standing_configuration(TALOS)
    assert estimator.odometry_resyncs == 1
    assert np.linalg.norm(soon.v[:3]) < 0.01
    assert np.linalg.norm(late.v[:3]) < 0.005
    assert np.linalg.norm(late.q[:3] - q0[:3]) < 0.04  # the 0.05 s before the resync: 2.5 cm
    # The clock set back during the refusals (three readings in a row make it the new clock):
    # the resync counts the run of refusals in the new clock, not 10 s more.
    reset, (_, settled) = _after_an_accelerometer_spike(StateEstimatorConfig(), clock_back_s=10.0)
    assert reset.clock_resyncs == 1 and reset.odometry_resyncs == 1
    assert np.linalg.norm(settled.q[:3] - q0[:3]) < 0.04
    never, (_, stale) = _after_an_accelerometer_spike(StateEstimatorConfig(odometry_resync_s=math.inf))
    assert never.odometry_resyncs == 0
    assert np.linalg.norm(stale.v[:3]) > 0.3
    assert np.linalg.norm(stale.q[:3] - q0[:3]) > 0.5


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_the_base_quaternion_conversion_allocates_nothing_that_stays() -> None:
    """pin.Quaternion built from a matrix leaked ~70 bytes a call (2.4 MB a minute at 500 Hz)."""
    from models.state_estimator import _quat_xyzw

    def rss_kb() -> int:
        line = next(x for x in Path("/proc/self/status").read_text().splitlines() if x.startswith("VmRSS:"))
        return int(line.split()[1])

    rotation = pin.exp3(np.array([0.3, -0.2, 1.1]))
    quaternion = _quat_xyzw(rotation)
    np.testing.assert_allclose(pin.Quaternion(quaternion).matrix(), rotation, atol=1e-12)
    before = rss_kb()
    for _ in range(200_000):
        _quat_xyzw(rotation)
    assert rss_kb() - before < 4_000  # the leak: 14 MB


def test_levelling_removes_the_imus_tilt_from_the_flat_soles_then_stops_learning() -> None:
    """Standing on a level floor with the soles flat, an IMU whose attitude is off by a constant
    tilt: levelling takes the tilt out within the first update; after ``level_start_s`` a new
    tilt is the robot's own and passes through (the correction is no longer learnt)."""
    q0 = standing_configuration(TALOS)
    weight = robot_mass_kg(TALOS) * 9.81
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * weight
    tilt = np.array([0.01, -0.006, 0.0])  # roll, pitch error [rad]
    levelled = StateEstimator(TALOS)
    # The base's true orientation: the standing posture's, whose soles are flat on the floor.
    base = pin.Quaternion(q0[3:7]).normalized().matrix()

    def tilted(time_s: float, rotation_vector: np.ndarray) -> SensorReadings:
        imu = pin.exp3(rotation_vector) @ base @ levelled._imu_in_base
        return dataclasses.replace(_at_rest(time_s, q0[7:], wrenches), imu_orientation=pin.Quaternion(imu).coeffs())

    def tilt_of(state_q: np.ndarray) -> float:
        """The estimate's orientation error against the true one [rad]."""
        rotation = pin.Quaternion(state_q[3:7]).normalized().matrix()
        return float(np.linalg.norm(pin.log3(rotation @ base.T)))

    plain = StateEstimator(TALOS, StateEstimatorConfig(level_start_s=0.0))
    for estimator in (levelled, plain):
        estimator.reset(q0[:3])
    for k in range(300):  # 0.6 s at 500 Hz: past level_start_s
        a = levelled.update(tilted(0.002 * k, tilt))
        b = plain.update(tilted(0.002 * k, tilt))
        if k >= 1:
            assert tilt_of(a.q) < 1e-9
    assert tilt_of(b.q) == pytest.approx(np.linalg.norm(tilt), rel=1e-6)
    # Learning has stopped: the robot leaning 0.02 rad further reads as 0.02 rad of lean.
    lean = np.array([0.02, 0.0, 0.0])
    a = levelled.update(tilted(0.6, pin.log3(pin.exp3(lean) @ pin.exp3(tilt))))
    assert tilt_of(a.q) == pytest.approx(0.02, abs=1e-6)
    with pytest.raises(InvalidConfigError) as err:
        StateEstimatorConfig(level_start_s=-1.0)
    assert err.value.field == "level_start_s"


def _standing_readings() -> tuple[np.ndarray, np.ndarray]:
    q0 = standing_configuration(TALOS, build_pinocchio_model(TALOS))
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * robot_mass_kg(TALOS) * 9.81
    return q0, wrenches


def test_a_stamp_before_the_last_is_refused_and_a_clock_set_back_is_followed() -> None:
    """A stamp out of order (or one glitched back) is refused and held like a bad packet: fused,
    the filter would move its clock back and predict over the jump again. Three in a row, each
    later than the one before, are a clock set back: taken as the new clock."""
    q0, wrenches = _standing_readings()
    held, plain = StateEstimator(TALOS), StateEstimator(TALOS)
    for k in range(5):
        held.update(_at_rest(0.002 * k, q0[7:], wrenches))
        plain.update(_at_rest(0.002 * k, q0[7:], wrenches))
    last = held.last_state
    assert _held_copy_of(held.update(_at_rest(0.003, q0[7:], wrenches)), last) and last.time_s == 0.008
    assert held.refused == {"time_s": 1} and "before the last fused" in (held.last_refusal or "")
    good = _at_rest(0.010, q0[7:], wrenches)
    np.testing.assert_array_equal(held.update(good).q, plain.update(good).q)  # as if it had not come
    for k, t in enumerate((0.001, 0.002, 0.003)):  # the clock set back to ~0
        state = held.update(_at_rest(t, q0[7:], wrenches))
        assert (state.q is held.last_state.q) and (state.time_s == (0.010 if k < 2 else t))
    assert held.clock_resyncs == 1 and held.refused["time_s"] == 3
    assert held.update(_at_rest(0.005, q0[7:], wrenches)).time_s == 0.005


def test_an_orientation_in_the_other_quaternion_order_is_refused_while_levelling() -> None:
    """w x y z handed in as x y z w turns an upright IMU half a turn: levelling, which removes a
    mounting tilt of a few mrad, would have learnt a 180 deg correction and put the base under
    the floor. The soles' normals say the orientation is impossible for a standing robot."""
    q0, wrenches = _standing_readings()
    upright = _at_rest(0.0, q0[7:], wrenches)
    wxyz = dataclasses.replace(upright, imu_orientation=np.roll(upright.imu_orientation, 1))
    with pytest.raises(InvalidStateError, match="x y z w") as refused:
        StateEstimator(TALOS).update(wxyz)
    assert refused.value.field == "imu_orientation"
    # Unloaded at first, the mistake is caught when the soles load; three in a row, and it is
    # held from then on, even once the levelling window has passed.
    estimator = StateEstimator(TALOS)
    first = estimator.update(dataclasses.replace(wxyz, sole_wrenches=np.zeros((2, 6))))
    for k in range(1, 4):
        assert _held_copy_of(estimator.update(dataclasses.replace(wxyz, time_s=0.002 * k)), first)
    assert _held_copy_of(estimator.update(dataclasses.replace(upright, time_s=0.5)), first)
    assert estimator.refused == {"imu_orientation": 4}
    # One glitched orientation while levelling is refused, and the next good one fused.
    glitched = StateEstimator(TALOS)
    glitched.update(upright)
    assert glitched.update(dataclasses.replace(wxyz, time_s=0.002)).time_s == 0.0  # held
    assert glitched.refused == {"imu_orientation": 1}
    assert glitched.update(dataclasses.replace(upright, time_s=0.004)).time_s == 0.004
    # In a row means in a row: refused first readings do not count toward the latch, and a
    # reading fused without levelling (one sole unloaded) ends a run. Before, two refused
    # first readings and one glitch froze the estimate at t = 0 for good.
    counted = StateEstimator(TALOS)
    for _ in range(2):
        with pytest.raises(InvalidStateError):
            counted.update(wxyz)
    counted.update(dataclasses.replace(upright, sole_wrenches=np.zeros((2, 6))))
    for k, bad in enumerate((True, False, True, True, False)):
        counted.update(dataclasses.replace(wxyz if bad else upright, time_s=0.002 * (k + 1)))
    assert counted.update(dataclasses.replace(upright, time_s=0.5)).time_s == 0.5
    assert counted.refused == {"imu_orientation": 3}
    # A first reading that is wrong raises each time, and a good one after it starts the estimate.
    fresh = StateEstimator(TALOS)
    for _ in range(4):
        with pytest.raises(InvalidStateError):
            fresh.update(wxyz)
    assert fresh.update(dataclasses.replace(upright, time_s=0.002)).time_s == 0.002
    # A tilt within what levelling is for (0.1 rad) is learnt, not refused.
    tilted = pin.Quaternion(pin.utils.rpyToMatrix(0.1, 0.0, 0.0)).coeffs()
    StateEstimator(TALOS).update(dataclasses.replace(upright, imu_orientation=np.array(tilted)))


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"accelerometer_noise_mps2": "0.5"}, "accelerometer_noise_mps2"),
        ({"level_start_s": None}, "level_start_s"),
        ({"odometry_gate": True}, "odometry_gate"),
        ({"weight_by_load": "no"}, "weight_by_load"),
        ({"level_max_rad": 2.0}, "level_max_rad"),
        ({"clock_resync_readings": 0}, "clock_resync_readings"),
        ({"odometry_resync_s": 0.0}, "odometry_resync_s"),
        ({"odometry_resync_s": float("nan")}, "odometry_resync_s"),
        ({"odometry_resync_s": -0.05}, "odometry_resync_s"),
    ],
)
def test_the_estimator_config_refuses_wrong_types_by_name(change: dict[str, object], field: str) -> None:
    with pytest.raises(InvalidConfigError) as refused:
        StateEstimatorConfig(**change)  # type: ignore[arg-type]
    assert refused.value.field == field


def test_the_estimator_refuses_a_bad_spec_and_base_position() -> None:
    with pytest.raises(InvalidConfigError) as refused:
        StateEstimator("talos")  # type: ignore[arg-type]
    assert refused.value.field == "spec"
    estimator = StateEstimator(TALOS)
    for bad in (np.array([np.nan, 0.0, 1.0]), np.array([0.0, 0.0]), "origin"):
        with pytest.raises(InvalidConfigError) as refused:
            estimator.reset(bad)  # type: ignore[arg-type]
        assert refused.value.field == "base_position"


def test_a_bool_is_no_time() -> None:
    q0, wrenches = _standing_readings()
    with pytest.raises(InvalidStateError) as refused:
        StateEstimator(TALOS).update(_at_rest(True, q0[7:], wrenches))  # type: ignore[arg-type]
    assert refused.value.field == "time_s"


def test_the_estimate_keeps_no_array_of_the_callers_and_is_float64() -> None:
    """A driver that refilled its buffers rewrote the held estimate (a refused NaN packet came
    back inside it); float16 readings gave a state the whole-body model refused."""
    q0 = standing_configuration(TALOS, build_pinocchio_model(TALOS))
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * robot_mass_kg(TALOS) * 9.81
    estimator = StateEstimator(TALOS)
    first = _at_rest(0.0, q0[7:], wrenches)
    held = estimator.update(first)
    wrenches[0, 2] = np.nan  # the driver's buffer, refilled with a glitch
    first.joint_torques_nm[0] = 1e9
    assert _held_copy_of(estimator.update(dataclasses.replace(first, time_s=0.002)), held)  # refused, held
    assert np.isfinite(held.sole_wrenches).all() and held.tau[0] == 0.0
    loads = np.zeros((2, 6), dtype=np.float16)
    loads[:, 2] = 0.5 * robot_mass_kg(TALOS) * 9.81
    narrow = dataclasses.replace(_at_rest(0.004, q0[7:], loads), joint_torques_nm=np.zeros(32, dtype=np.float16))
    state = estimator.update(narrow)
    assert state.sole_wrenches.dtype == np.float64 and state.tau.dtype == np.float64
    state.validate(len(q0), len(q0) - 1)


@pytest.mark.parametrize("scale", [1.5, 0.0])
def test_writing_a_configuration_with_no_unit_quaternion_is_refused(scale: float) -> None:
    """Scaled by 1.5 it was written, and the base velocity with it 2.25 times over."""
    scene = build_scene(TALOS)
    q = standing_configuration(TALOS, build_pinocchio_model(TALOS)).copy()
    q[3:7] *= scale
    with pytest.raises(InvalidStateError) as refused:
        MujocoStateReader(scene).write_configuration(scene.make_data(), q, np.zeros(len(q) - 1))
    assert refused.value.field == "q"


@pytest.mark.parametrize("lever_arm", [True, False])
def test_an_imu_off_the_base_origin_has_its_turning_terms_taken_out(lever_arm: bool) -> None:
    """G1 in the air (3 m up), spinning at 4.6 rad/s, 0.3 s of MuJoCo's sensors: its IMU sits 9.5
    cm from the pelvis origin, and the accelerometer's centripetal and tangential terms went
    into the base origin's velocity (0.23 m/s off after 0.3 s). Taken out, the estimate follows
    the simulator's to about a centimetre per second."""
    from robots import G1

    spec = G1
    scene = build_scene(spec)
    data = scene.make_data()
    reader = MujocoStateReader(scene)
    q = standing_configuration(spec)
    q[2] += 3.0
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.0, 1.0)).coeffs()
    v = np.zeros(build_pinocchio_model(spec).nv)
    v[3:6] = [1.0, 2.0, 4.0]
    reader.write_configuration(data, q, v)
    sensors = SimulatedSensors(scene)
    estimator = StateEstimator(spec, StateEstimatorConfig(imu_lever_arm=lever_arm))
    estimator.reset(q[:3])
    for _ in range(300):
        mujoco.mj_step(scene.model, data)
        state = estimator.update(sensors.read(data))
    true_q, true_v = reader.configuration(data), reader.velocity(data)
    estimated = pin.Quaternion(state.q[3:7]).matrix() @ state.v[:3]
    true = pin.Quaternion(true_q[3:7]).matrix() @ true_v[:3]
    error = float(np.linalg.norm(estimated - true))
    if lever_arm:
        assert error < 0.03, error
    else:
        assert error > 0.15, error  # what the filter made of it before


@pytest.mark.parametrize(
    ("field", "index", "value", "refused_as"),
    [
        ("imu_specific_force_mps2", 2, 1e4, "imu_specific_force_mps2"),  # 1 m of base height 2 s later
        ("imu_angular_velocity_radps", 0, 1e300, "imu_angular_velocity_radps"),  # the base at 6e294 m next
        ("time_s", None, 10**400, "time_s"),  # OverflowError, no field named
    ],
    ids=["accelerometer", "gyro", "stamp"],
)
def test_a_reading_no_imu_or_clock_can_give_is_refused_and_held(
    field: str, index: int | None, value: float, refused_as: str
) -> None:
    """A garbled packet that is finite: past any IMU's range (MuJoCo's falls read at most 349
    m/s^2 and 32 rad/s) or a stamp past a float's range. Refused and counted; the estimate held
    and the next good reading fused as if it had not come."""
    q0 = standing_configuration(TALOS, build_pinocchio_model(TALOS))
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * robot_mass_kg(TALOS) * 9.81
    held, plain = StateEstimator(TALOS), StateEstimator(TALOS)
    for k in range(5):
        reading = _at_rest(0.002 * k, q0[7:], wrenches)
        held.update(reading)
        plain.update(reading)
    bad = _at_rest(0.010, q0[7:], wrenches)
    if index is None:
        bad = dataclasses.replace(bad, time_s=value)
    else:
        getattr(bad, field)[index] = value
    last = held.last_state
    assert _held_copy_of(held.update(bad), last) and held.refused == {refused_as: 1}
    good = _at_rest(0.012, q0[7:], wrenches)
    np.testing.assert_array_equal(held.update(good).q, plain.update(good).q)


def test_readings_in_long_double_are_refused_by_name() -> None:
    """Accepted, they gave a float128 state that the whole-body model then refused."""
    estimator = StateEstimator(TALOS)
    reading = _at_rest(0.0, np.zeros(estimator.nj), np.zeros((2, 6)))
    long_double = dataclasses.replace(reading, joint_positions_rad=reading.joint_positions_rad.astype(np.longdouble))
    with pytest.raises(InvalidStateError, match="float64 or float32") as err:
        estimator.update(long_double)
    assert err.value.field == "joint_positions_rad"


def test_a_state_stamped_past_a_floats_range_is_refused_by_name() -> None:
    model = build_pinocchio_model(TALOS)
    q0 = standing_configuration(TALOS, model)
    state = RobotState(10**400, q0, np.zeros(model.nv), np.zeros((2, 6)), np.zeros(model.nv - 6))  # type: ignore[arg-type]
    with pytest.raises(InvalidStateError) as err:
        state.validate(model.nq, model.nv)
    assert err.value.field == "time_s"


def test_a_reading_stamped_far_ahead_is_refused_and_a_clock_moved_on_is_taken_unpredicted() -> None:
    """One packet stamped in nanoseconds read as seconds (1.7e9 s ahead): the filter predicted
    over it, its covariance went past 1e71, and every later update raised a LinAlgError until
    reset. Refused as a glitch now; three in a row are a clock moved on, not predicted over."""
    q0, wrenches = _standing_readings()
    estimator = StateEstimator(TALOS)
    for k in range(100):
        last = estimator.update(_at_rest(0.002 * k, q0[7:], wrenches))
    glitch = estimator.update(_at_rest(0.2 + 1.7e9, q0[7:], wrenches))
    assert _held_copy_of(glitch, last) and estimator.refused == {"time_s": 1}
    assert "over max_step_s" in str(estimator.last_refusal)
    for k in range(100, 200):
        state = estimator.update(_at_rest(0.002 * k, q0[7:], wrenches))
        assert not state.held and state.time_s == 0.002 * k
    assert np.abs(state.v[:3]).max() < 0.01
    for k in range(3):  # a clock moved on by 10 s
        state = estimator.update(_at_rest(10.4 + 0.002 * k, q0[7:], wrenches))
    assert estimator.clock_resyncs == 1 and not state.held and np.abs(state.v[:3]).max() < 0.01


def test_what_is_no_reading_is_refused_by_name_and_reset_starts_the_counts_over() -> None:
    q0, wrenches = _standing_readings()
    estimator = StateEstimator(TALOS)
    with pytest.raises(InvalidStateError) as refused:
        estimator.update(None)  # type: ignore[arg-type]
    assert refused.value.field == "readings"
    first = estimator.update(_at_rest(0.0, q0[7:], wrenches))
    assert _held_copy_of(estimator.update({"time_s": 0.002}), first)  # type: ignore[arg-type]
    estimator.update(_at_rest(-1.0, q0[7:], wrenches))
    assert estimator.refused == {"readings": 1, "time_s": 1}
    estimator.reset()
    assert not estimator.refused and estimator.last_refusal is None
    assert (estimator.rejected_odometry, estimator.odometry_resyncs, estimator.clock_resyncs) == (0, 0, 0)
    with pytest.raises(InvalidConfigError) as bad:  # no sole is ever loaded standing
        StateEstimatorConfig(contact_on_fraction=0.6, contact_off_fraction=0.5)
    assert bad.value.field == "contact_on_fraction"
