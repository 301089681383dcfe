"""Floating-base state estimation from IMU, joint encoders and sole F/T (filterpy Kalman filter).

In the spirit of Bloesch et al. (2012) and Flayols et al. (2017, "Experimental evaluation of
simple estimators for humanoid robots"):

- Orientation: the IMU's orientation output, moved to the base through the IMU's fixed placement;
  angular velocity: the gyro, rotated into the base frame. Levelling: for ``level_start_s`` after
  the first update, while both soles are loaded, the soles' normals (forward kinematics of the
  measured joints through the IMU's orientation) are averaged; taking the floor under a standing
  robot as level, the rotation that turns their mean back to vertical is the IMU's roll and pitch
  error (a mounting tilt, an attitude filter's offset), removed from then on.
- Contact: a sole is loaded while its normal force is above ``contact_on_fraction`` of the
  robot's weight, and unloaded once under ``contact_off_fraction`` (hysteresis).
- Leg odometry: a loaded sole does not move. Its position is anchored when it becomes loaded;
  while it stays loaded, the base position is the anchor minus the sole's offset from the base
  (forward kinematics of the measured joints, in world axes through the estimated orientation)
  and the base velocity is minus the sole's velocity relative to the base, ``w x r + R J qdot``.
- Fusion: a linear Kalman filter on [base position, base velocity (world), accelerometer bias
  (IMU frame)] predicts with the accelerometer (rotated to the world, gravity added back) and
  corrects with the leg odometry of the loaded soles. With no sole loaded (a fall, a flight) it
  integrates the accelerometer alone: the estimate is worst exactly where the contacts break.

``StateEstimator.update(readings) -> RobotState`` is the one entry point; the CoM and its
velocity on top (``com()``) come from Pinocchio on the estimate.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin
from filterpy.kalman import KalmanFilter

from models.sensor_readings import SensorReadings
from models.state import RobotState
from robots.errors import InvalidConfigError, InvalidStateError
from robots.numbers import finite_float, is_number
from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg
from robots.spec import RobotSpec

GRAVITY_MPS2 = 9.81
# Levelling updates in a row whose soles say the orientation is impossible, after which every
# reading is refused until reset (one is a glitch; the first reading, with no estimate to hold,
# raises each time instead).
LEVEL_STRIKES = 3


@dataclass(frozen=True)
class StateEstimatorConfig:
    """Noise model and contact thresholds of the estimator.

    accelerometer_noise_mps2: process noise of the velocity (the accelerometer's noise plus what
        the constant-acceleration model misses) [m/s^2]; accelerometer_bias_walk_mps2_per_sqrt_s:
        how fast the bias state may move [m/s^2/sqrt(s)].
    odometry_position_noise_m, odometry_velocity_noise_mps: leg odometry's measurement noise per
        loaded sole [m, m/s] (encoder noise through the legs, sole rocking and slip).
    contact_on_fraction, contact_off_fraction: normal force, as fractions of the robot's weight,
        above which a sole becomes loaded and under which it is unloaded again [-].
    odometry_gate: a loaded sole's odometry is used only while its base velocity's squared
        Mahalanobis distance to the prediction is under this (16.3: chi-square, 3 dof, 99.9 %);
        one over it is slipping or rocking on an edge, and is anchored anew once it agrees again.
    weight_by_load: each sole's odometry noise scaled by the inverse of its share of the load
        (floor 5 %), else the same for both.
    level_start_s: how long after the first update the IMU's roll and pitch error is learnt
        from the loaded soles, the floor taken as level [s] (0: off; a robot started on a slope
        sets 0, or it would take the slope for the IMU's error).
    level_max_rad: the largest IMU error levelling may remove [rad]: the loaded soles' normals
        further than this from vertical through the IMU's orientation are no mounting tilt but
        an orientation in another convention (w x y z for x y z w) or frame, and are refused.
    clock_resync_readings: readings in a row stamped before the last fused one, or more than
        ``max_step_s`` after it, each later than the one before, after which the stamps are taken
        as the new clock (a clock set back or moved on; the filter is not predicted over the
        jump); fewer are refused as out of order, or as a glitch.
    max_step_s: the longest time from the last fused reading that the filter is predicted over
        [s] (math.inf: any): one packet stamped in nanoseconds read as seconds had it predict
        over 1.7e9 s, its covariance past 1e71, and every later update raise until reset.
    odometry_resync_s: how long every loaded sole's odometry may be refused by the gate in a row
        before the prediction is taken as what went wrong [s] (math.inf: never). An
        accelerometer spike (a glitch, a knock on the IMU) integrates into a velocity error that
        no later prediction undoes, and the gate then refuses every correction for as long as
        the robot stands: 3 ticks of 80 m/s^2 on a Talos at rest had it believed moving at
        0.40-0.47 m/s for 2 s, 0.8 m away by then and 1.7 m once the estimate settled. Past
        this the velocity is taken from the loaded soles' odometry (weighted by load), its
        variance reset to the odometry's, the soles anchored anew, and ``odometry_resyncs``
        counted.
    imu_lever_arm: the accelerometer's specific force taken to the base's origin before it is
        integrated, f + alpha x r + omega x (omega x r) (r from the IMU to the base origin, omega
        the gyro, alpha its change since the last reading): the filter's velocity is the base
        origin's, and an IMU off it reads the turning terms too (G1's, 9.5 cm from the pelvis
        origin, spinning at 4.5 rad/s in the air for 0.3 s: 0.23 m/s of velocity error; its
        falls' base-velocity error RMS 0.19 m/s without, 0.03 m/s with). No effect for an IMU at
        the base's origin (Talos's).
    """

    accelerometer_noise_mps2: float = 0.5
    accelerometer_bias_walk_mps2_per_sqrt_s: float = 0.01
    odometry_position_noise_m: float = 0.005
    odometry_velocity_noise_mps: float = 0.05
    contact_on_fraction: float = 0.08
    contact_off_fraction: float = 0.04
    odometry_gate: float = 16.3
    weight_by_load: bool = True
    level_start_s: float = 0.1
    level_max_rad: float = 0.35
    clock_resync_readings: int = 3
    max_step_s: float = 1.0
    odometry_resync_s: float = 0.05
    imu_lever_arm: bool = True

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if name in ("weight_by_load", "imu_lever_arm"):
                if not isinstance(value, bool | np.bool_):
                    raise InvalidConfigError(f"{name} must be True or False, got {value!r}", name)
                continue
            if not is_number(value):
                raise InvalidConfigError(f"{name} must be a number, got {value!r}", name)
            if name == "clock_resync_readings" and not (isinstance(value, int | np.integer) and value >= 1):
                raise InvalidConfigError(f"{name} must be a whole number >= 1, got {value!r}", name)
            if name == "level_start_s":
                if not (finite_float(value) is not None and value >= 0):
                    raise InvalidConfigError(f"{name} must be >= 0", name)
                continue
            if name in ("odometry_resync_s", "max_step_s"):  # math.inf: never, any
                if not value > 0:
                    raise InvalidConfigError(f"{name} must be positive (math.inf: never)", name)
                continue
            if not (finite_float(value) is not None and value > 0):
                raise InvalidConfigError(f"{name} must be positive", name)
        if not self.level_max_rad < math.pi / 2:
            raise InvalidConfigError("level_max_rad must be under pi/2 (a quarter turn)", "level_max_rad")
        if self.contact_off_fraction > self.contact_on_fraction:
            raise InvalidConfigError("contact_off_fraction must not exceed contact_on_fraction", "contact_off_fraction")
        if not self.contact_on_fraction < 0.5:  # each sole carries about half standing: never loaded
            raise InvalidConfigError(
                "contact_on_fraction must be under 0.5 (a sole's share of the weight in double support)",
                "contact_on_fraction",
            )


def _quat_xyzw(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (x y z w, w >= 0) of a rotation matrix.

    Not ``pin.Quaternion(rotation)``: built from a matrix, Pinocchio 4.1's Python quaternion leaks
    about 70 bytes per call (measured: 20 MB per 300,000 calls; the one-hour soak's 2.4 MB a
    minute at 500 Hz), where MuJoCo's conversion allocates nothing that outlives the call.
    """
    wxyz = np.empty(4)
    mujoco.mju_mat2Quat(wxyz, np.ascontiguousarray(rotation, dtype=float).ravel())
    w, x, y, z = wxyz
    q = np.array([x, y, z, w]) if w >= 0 else np.array([-x, -y, -z, -w])
    return q / math.sqrt(float(q @ q))


class StateEstimator:
    """Estimates :class:`RobotState` from :class:`SensorReadings` of robot ``spec``."""

    def __init__(self, spec: RobotSpec, config: StateEstimatorConfig | None = None) -> None:
        if not isinstance(spec, RobotSpec):
            raise InvalidConfigError(f"spec must be a RobotSpec (robots.load_spec), got {spec!r:.60}", "spec")
        if config is not None and not isinstance(config, StateEstimatorConfig):
            raise InvalidConfigError(f"config must be a StateEstimatorConfig, got {type(config).__name__}", "config")
        self.spec = spec
        self.config = config or StateEstimatorConfig()
        self.model = build_pinocchio_model(spec)
        self.data = self.model.createData()
        self.nq, self.nv = self.model.nq, self.model.nv
        self.nj = self.nv - 6
        self._sole_ids = [self.model.getFrameId(s.frame) for s in spec.soles]
        if spec.imu_frame is None:
            self._imu_in_base = np.eye(3)
            self._imu_to_base = np.zeros(3)
        else:
            placement = self.model.frames[self.model.getFrameId(spec.imu_frame)].placement
            self._imu_in_base = placement.rotation.copy()
            # The base's origin seen from the IMU, in the IMU's axes [m] (imu_lever_arm).
            self._imu_to_base = placement.rotation.T @ -placement.translation
        self._lever = self.config.imu_lever_arm and bool(np.any(self._imu_to_base))
        self._imu_to_base_xyz = tuple(self._imu_to_base.tolist())
        self._last_gyro: list[float] | None = None  # the last fused reading's, for alpha
        weight = robot_mass_kg(spec) * GRAVITY_MPS2
        self._force_on_n = self.config.contact_on_fraction * weight
        self._force_off_n = self.config.contact_off_fraction * weight
        self._filter = KalmanFilter(dim_x=9, dim_z=6)
        self._filter.H = np.hstack([np.eye(6), np.zeros((6, 3))])
        self._q_kin = np.zeros(self.nq)
        self._v_kin = np.zeros(self.nv)
        self.contacts = [False, False]
        self._anchors = np.zeros((2, 3))
        self._anchored = [False, False]
        self.rejected_odometry = 0  # loaded-sole updates refused by the gate (slip, rocking), counted
        self.odometry_resyncs = 0  # velocity taken back from the odometry (see odometry_resync_s)
        self._refused_since_s: float | None = None  # start of a run of ticks refusing every loaded sole
        self.refused = Counter[str]()  # readings not fused, by field (see update)
        self.last_refusal: str | None = None
        self._time_s: float | None = None
        self._cached_dt: float | None = None
        self._F = self._B = self._Q = np.zeros((0, 0))
        self._base_position: np.ndarray | None = None
        self.last_state: RobotState | None = None
        self._level = np.eye(3)  # world-side correction of the IMU's orientation (levelling)
        self._normal_sum = np.zeros(3)
        self._start_s = 0.0
        self._level_refusal: str | None = None  # why levelling refused the IMU's orientation
        self._level_strikes = 0  # levelling updates in a row that refused it
        self._behind: list[float] = []  # stamps in a row before the clock (see clock_resync_readings)
        self.clock_resyncs = 0  # times the stamps were taken as a new clock

    # -- set-up --------------------------------------------------------------------------------------

    def reset(self, base_position: np.ndarray | None = None) -> None:
        """Start over. ``base_position`` [m] (world): the base's position at the first update;
        None puts the loaded soles' mean on the floor (z = 0) under the world origin (x, y = 0)."""
        if base_position is None:
            self._base_position = None
        else:
            try:
                position = np.array(base_position, dtype=float)
            except (TypeError, ValueError):
                position = np.full(1, np.nan)
            if position.shape != (3,) or not np.isfinite(position).all():
                raise InvalidConfigError(
                    f"base_position must be 3 finite numbers [m], got {base_position!r}", "base_position"
                )
            self._base_position = position
        self._time_s = None
        self.contacts = [False, False]
        self.last_state = None
        self._level = np.eye(3)
        self._normal_sum = np.zeros(3)
        self._level_refusal = None
        self._level_strikes = 0
        self._behind = []
        self._refused_since_s = None
        self._last_gyro = None
        # The counters are the episode's: a per-episode tally built on them added up across resets.
        self.refused = Counter[str]()
        self.last_refusal = None
        self.rejected_odometry = 0
        self.odometry_resyncs = 0
        self.clock_resyncs = 0

    # -- the estimate --------------------------------------------------------------------------------

    @property
    def accelerometer_bias_mps2(self) -> np.ndarray:
        """The estimated accelerometer bias, IMU frame [m/s^2]."""
        return self._filter.x[6:9, 0].copy()

    def update(self, readings: SensorReadings) -> RobotState:
        """Fuse one tick of readings; the estimate at ``readings.time_s``.

        A reading that fails its checks (:meth:`SensorReadings.validate`: a NaN gyro, a short
        joint array, a broken quaternion) is not fused: it is counted in ``refused`` by field
        (``last_refusal`` says why) and the last estimate is returned as it was, with its own
        time, so that one bad packet never stops a control loop (a monitor fed the estimate's
        own stamps skips the repeated one; one fed the loop's clock, as a ``ControlLoop``
        plugin is, takes the held estimate for that tick). Refused the same way: a stamp before
        the last fused one (``time_s``; see ``clock_resync_readings`` for a clock set back) and,
        while levelling, an orientation that puts the loaded soles past ``level_max_rad`` from
        vertical (``imu_orientation``: another quaternion order or frame); three such in a row
        hold every later reading until :meth:`reset`. Before any estimate there is none to hold: the first
        reading's refusal raises :class:`~robots.errors.InvalidStateError` naming the field.
        """
        if not isinstance(readings, SensorReadings):  # an AttributeError naming nothing
            return self._refuse(
                InvalidStateError(f"readings must be SensorReadings, got {type(readings).__name__}", "readings")
            )
        try:
            readings.validate(self.nj)
            if self._level_refusal is not None:
                raise InvalidStateError(self._level_refusal, "imu_orientation")
            self._check_clock(readings.time_s)
        except InvalidStateError as exc:
            return self._refuse(exc)
        try:
            return self._fuse(readings)
        except InvalidStateError as exc:  # levelling refused the orientation: nothing was fused
            return self._refuse(exc)

    def _refuse(self, exc: InvalidStateError) -> RobotState:
        """Hold the last estimate, counting why; before any estimate there is none to hold. The
        estimate comes back marked ``held`` (its arrays, its time): a monitor fed it for longer
        than a gap reports it stale, where it took it as new (a dead IMU: OK to the fall)."""
        if self.last_state is None:
            raise exc
        self.refused[exc.field or "readings"] += 1
        self.last_refusal = str(exc)
        return dataclasses.replace(self.last_state, held=True)

    def _check_clock(self, time_s: float) -> None:
        """Refuse a stamp before the last fused one (out of order, or a glitch) or more than
        ``max_step_s`` after it, unless it is the ``clock_resync_readings``-th in a row so, each
        later than the one before: a clock set back or moved on, taken as the new clock (the
        filter is not predicted over the jump)."""
        if self._time_s is None or 0.0 <= time_s - self._time_s <= self.config.max_step_s:
            self._behind.clear()
            return
        if self._behind and time_s <= self._behind[-1]:
            self._behind.clear()
        self._behind.append(time_s)
        if len(self._behind) < self.config.clock_resync_readings:
            if time_s > self._time_s:
                raise InvalidStateError(
                    f"time_s {time_s:.6f} s is {time_s - self._time_s:.3g} s after the last fused reading's, over "
                    f"max_step_s {self.config.max_step_s:g} s",
                    "time_s",
                )
            raise InvalidStateError(
                f"time_s {time_s:.6f} s is before the last fused reading's {self._time_s:.6f} s", "time_s"
            )
        self._behind.clear()
        # Neither the levelling window nor a run of refused odometry starts again (set back by
        # 10 s during such a run, the resync waited the 10 s out: the base 0.65 m away).
        self._start_s += time_s - self._time_s
        if self._refused_since_s is not None:
            self._refused_since_s += time_s - self._time_s
        self._time_s = time_s
        self.clock_resyncs += 1

    def _fuse(self, readings: SensorReadings) -> RobotState:
        measured = pin.Quaternion(np.asarray(readings.imu_orientation, dtype=float)).normalized().matrix()
        imu_rotation = self._level @ measured
        base_rotation = imu_rotation @ self._imu_in_base.T
        base_quaternion = _quat_xyzw(base_rotation)
        omega_base = self._imu_in_base @ readings.imu_angular_velocity_radps
        offsets, relative_velocities = self._sole_kinematics(readings, base_quaternion, omega_base)
        self._detect_contacts(readings.sole_wrenches[:, 2])
        elapsed_s = 0.0 if self._time_s is None else readings.time_s - self._start_s
        if elapsed_s < self.config.level_start_s and all(self.contacts):
            self._learn_level()
        if self._time_s is None:
            self._start(offsets, readings.time_s)
        else:
            dt = readings.time_s - self._time_s
            self._time_s = readings.time_s
            if dt > 0:
                self._predict(dt, imu_rotation, self._specific_force_at_base(readings, dt))
        if self._lever:
            self._last_gyro = readings.imu_angular_velocity_radps.tolist()
        self._correct(readings.time_s, offsets, relative_velocities, readings.sole_wrenches[:, 2])
        position = self._filter.x[0:3, 0]
        velocity_world = self._filter.x[3:6, 0]
        q = np.concatenate((position, base_quaternion, readings.joint_positions_rad))
        v = np.concatenate((base_rotation.T @ velocity_world, omega_base, readings.joint_velocities_radps))
        # Copies in float64: a driver that refills its buffers must not rewrite the state held (a
        # refused glitch came back inside the "held" estimate), and float16 readings gave a state
        # the whole-body model refused.
        wrenches = np.array(readings.sole_wrenches, dtype=np.float64)
        torques = np.array(readings.joint_torques_nm, dtype=np.float64)
        state = RobotState(readings.time_s, q, v, wrenches, torques)
        self.last_state = state
        self._level_strikes = 0  # in a row: any reading fused (levelling or not) ends a run of refusals
        return state

    def com(self) -> tuple[np.ndarray, np.ndarray]:
        """CoM position [m] and velocity [m/s] (world) of the last estimate."""
        if self.last_state is None:
            raise InvalidConfigError("no estimate yet: call update first", "update")
        pin.centerOfMass(self.model, self.data, self.last_state.q, self.last_state.v)
        return self.data.com[0].copy(), self.data.vcom[0].copy()

    # -- steps ----------------------------------------------------------------------------------------

    def _sole_kinematics(
        self, readings: SensorReadings, base_quaternion: np.ndarray, omega_base: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each sole's offset from the base and velocity relative to it, world axes [m, m/s]."""
        q, v = self._q_kin, self._v_kin
        q[:3] = 0.0
        q[3:7] = base_quaternion
        q[7:] = readings.joint_positions_rad
        v[:3] = 0.0
        v[3:6] = omega_base
        v[6:] = readings.joint_velocities_radps
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v)
        offsets = np.empty((2, 3))
        velocities = np.empty((2, 3))
        for k, frame in enumerate(self._sole_ids):
            offsets[k] = pin.updateFramePlacement(model, data, frame).translation
            velocities[k] = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear
        return offsets, velocities

    def _learn_level(self) -> None:
        """Fold the soles' normals of this update into the levelling correction. They were
        computed through the corrected orientation; ``self._level.T`` takes them back to the IMU's
        own, whose mean m is E e_z for the IMU's world-side error E (the soles flat, the floor
        level). The correction is E's inverse, E the shortest rotation from e_z to m."""
        normals = self._normal_sum.copy()
        for frame in self._sole_ids:  # added one by one, in this order: the same bits as ever
            normals += self._level.T @ self.data.oMf[frame].rotation[:, 2]
        m = normals / np.linalg.norm(normals)
        tilt = math.acos(min(1.0, max(-1.0, float(m[2]))))
        if tilt > self.config.level_max_rad:  # no mounting tilt: a wrong convention or frame
            reason = (
                f"imu_orientation puts the loaded soles {math.degrees(tilt):.0f} deg from vertical while levelling "
                f"(level_max_rad {self.config.level_max_rad:g}): an orientation in another convention or frame? "
                "SensorReadings takes x y z w (MuJoCo's order is w x y z)"
            )
            if self.last_state is not None:  # a first reading refused never counts toward the latch
                self._level_strikes += 1
                if self._level_strikes >= LEVEL_STRIKES:
                    self._level_refusal = reason  # not one glitch: every reading from now on, until reset
            raise InvalidStateError(reason, "imu_orientation")
        self._normal_sum = normals
        skew = pin.skew(np.array([-m[1], m[0], 0.0]))  # [e_z x m]x
        error = np.eye(3) + skew + skew @ skew / (1.0 + m[2])
        self._level = error.T
        # The soles' anchors were placed through the old correction: placed anew where the filter
        # has the base now, or the base would carry the tilt times the leg's length.
        self._anchored = [False, False]

    def _detect_contacts(self, normal_forces_n: np.ndarray) -> None:
        for k, force in enumerate(normal_forces_n):
            if self.contacts[k]:
                self.contacts[k] = bool(force > self._force_off_n)
            else:
                self.contacts[k] = bool(force > self._force_on_n)

    def _start(self, offsets: np.ndarray, time_s: float) -> None:
        if self._base_position is not None:
            position = self._base_position
        else:
            loaded = [k for k in range(2) if self.contacts[k]] or [0, 1]
            position = -offsets[loaded].mean(axis=0)
            position[:2] = 0.0
        kf = self._filter
        kf.x = np.concatenate((position, np.zeros(6)))[:, None]
        kf.P = np.diag([1e-6] * 3 + [1e-4] * 3 + [0.1**2] * 3)
        self._time_s = self._start_s = time_s
        self._anchors = position + offsets
        self._anchored = list(self.contacts)

    def _transition(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """F, B and Q of a step of dt [s], cached for the last dt (the rate is fixed in a loop);
        F's bias columns are filled per step."""
        if self._cached_dt == dt:
            return self._F, self._B, self._Q
        c = self.config
        F = np.eye(9)
        F[0:3, 3:6] = np.eye(3) * dt
        B = np.vstack([np.eye(3) * (0.5 * dt * dt), np.eye(3) * dt, np.zeros((3, 3))])
        var_a = c.accelerometer_noise_mps2**2
        Q = np.zeros((9, 9))
        Q[0:3, 0:3] = np.eye(3) * (dt**4 / 4 * var_a)
        Q[0:3, 3:6] = Q[3:6, 0:3] = np.eye(3) * (dt**3 / 2 * var_a)
        Q[3:6, 3:6] = np.eye(3) * (dt**2 * var_a)
        Q[6:9, 6:9] = np.eye(3) * (c.accelerometer_bias_walk_mps2_per_sqrt_s**2 * dt)
        self._cached_dt, self._F, self._B, self._Q = dt, F, B, Q
        return F, B, Q

    def _specific_force_at_base(self, readings: SensorReadings, dt: float) -> np.ndarray:
        """The accelerometer's reading taken from the IMU to the base's origin, IMU axes [m/s^2]
        (``imu_lever_arm``; the reading itself for an IMU at the origin)."""
        f = readings.imu_specific_force_mps2
        if not self._lever:
            return f
        rx, ry, rz = self._imu_to_base_xyz
        wx, wy, wz = readings.imu_angular_velocity_radps.tolist()
        if self._last_gyro is None:
            ax = ay = az = 0.0
        else:
            px, py, pz = self._last_gyro
            ax, ay, az = (wx - px) / dt, (wy - py) / dt, (wz - pz) / dt
        # (f + alpha x r) + omega x (omega x r), each product as np.cross forms it (the same bits)
        # on floats: np.cross costs 15 us a call.
        ux, uy, uz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
        fx, fy, fz = f.tolist()
        return np.array(
            (
                (fx + (ay * rz - az * ry)) + (wy * uz - wz * uy),
                (fy + (az * rx - ax * rz)) + (wz * ux - wx * uz),
                (fz + (ax * ry - ay * rx)) + (wx * uy - wy * ux),
            )
        )

    def _predict(self, dt: float, imu_rotation: np.ndarray, specific_force: np.ndarray) -> None:
        F, B, Q = self._transition(dt)
        F[0:3, 6:9] = (-0.5 * dt * dt) * imu_rotation
        F[3:6, 6:9] = -dt * imu_rotation
        acceleration = imu_rotation @ specific_force
        acceleration[2] -= GRAVITY_MPS2
        self._filter.predict(u=acceleration[:, None], B=B, F=F, Q=Q)

    def _correct(
        self, time_s: float, offsets: np.ndarray, relative_velocities: np.ndarray, normal_forces_n: np.ndarray
    ) -> None:
        """One Kalman update per loaded sole whose odometry agrees with the prediction; the
        velocity taken back from the odometry when none has for ``odometry_resync_s``."""
        loaded = [k for k in range(2) if self.contacts[k]]
        for k in range(2):
            if not self.contacts[k]:
                self._anchored[k] = False  # lifted: anchored anew where it next touches down
        if not loaded:
            self._refused_since_s = None  # nothing to compare the prediction with
            return
        total = float(np.maximum(normal_forces_n[loaded], 0.0).sum())
        shares = {
            k: max(float(normal_forces_n[k]) / total, 0.05) if self.config.weight_by_load and total > 0 else 1.0
            for k in loaded
        }
        if self._fuse_odometry(loaded, shares, offsets, relative_velocities):
            self._refused_since_s = None
            return
        if self._refused_since_s is None:
            self._refused_since_s = time_s
        elif time_s - self._refused_since_s >= self.config.odometry_resync_s:
            self._resync_velocity(loaded, shares, relative_velocities)
            self._fuse_odometry(loaded, shares, offsets, relative_velocities)
            self._refused_since_s = None

    def _fuse_odometry(
        self, loaded: list[int], shares: dict[int, float], offsets: np.ndarray, relative_velocities: np.ndarray
    ) -> bool:
        """The gated updates of the loaded soles; whether any was let through."""
        c, kf = self.config, self._filter
        fused = False
        for k in loaded:
            share = shares[k]
            variance_v = c.odometry_velocity_noise_mps**2 / share
            velocity = -relative_velocities[k]
            innovation = velocity - kf.x[3:6, 0]
            # The gate uses the unscaled noise: a lightly loaded sole is not let through for it.
            spread = kf.P[3:6, 3:6] + np.eye(3) * c.odometry_velocity_noise_mps**2
            if float(innovation @ np.linalg.solve(spread, innovation)) > c.odometry_gate:
                self._anchored[k] = False  # slipping or rocking on an edge: not a fixed point now
                self.rejected_odometry += 1
                continue
            if not self._anchored[k]:
                self._anchors[k] = kf.x[0:3, 0] + offsets[k]  # where it stands now
                self._anchored[k] = True
            z = np.concatenate((self._anchors[k] - offsets[k], velocity))
            R = np.diag([c.odometry_position_noise_m**2 / share] * 3 + [variance_v] * 3)
            kf.update(z[:, None], R=R)
            fused = True
        return fused

    def _resync_velocity(self, loaded: list[int], shares: dict[int, float], relative_velocities: np.ndarray) -> None:
        """Take the velocity from the loaded soles' odometry, forgetting its correlations (the
        position and bias blocks of the covariance, a principal submatrix, stay as they were)."""
        kf = self._filter
        weights = np.array([shares[k] for k in loaded])
        velocity = -(weights[:, None] * relative_velocities[loaded]).sum(axis=0) / weights.sum()
        kf.x[3:6, 0] = velocity
        kf.P[3:6, :] = 0.0
        kf.P[:, 3:6] = 0.0
        kf.P[3:6, 3:6] = np.eye(3) * self.config.odometry_velocity_noise_mps**2
        self._anchored = [False, False]
        self.odometry_resyncs += 1
