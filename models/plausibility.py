"""A plausibility gate on robot states: what no real robot (simulated or not) can report.

:meth:`RobotState.validate` checks shapes, finiteness and the unit quaternion. A finite state can
still be garbage (boolean arrays read as 0/1, a joint ten radians past its stop, 10^4 N on one
sole of a 90 kg robot) and a monitor fed on it raises false alarms. :class:`StateBounds` refuses
such states with the reason; the monitor then reports DEGRADED and never turns one into an alarm
under its ``hold`` policy.

The bounds are wide on purpose: a fall in MuJoCo is violent. Measured over every sample of our
Talos and G1 training, test and hardware-like sets, true and estimated state (README, "What is
checked, and what is refused"): joints up to 0.83 rad past their URDF limits (MuJoCo's limits
are soft), joint speeds up to 128 rad/s (G1's flailing wrists; 15x Talos's URDF velocity
limits), base speed 4.8 m/s and rate 43 rad/s, a sole's normal force down to -2.0 m g (G1; the F/T
sensor carries the swinging foot's inertia), the soles' normal forces summing to 8.9 m g and a
wrench component of 7.8 kN at impacts, torques at the effort limit. The gate sits well outside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots.errors import InvalidConfigError
from robots.numbers import finite_float

_GRAVITY_MPS2 = 9.81
# x^2 + y^2 of the base quaternion past which its z axis points more than 150 deg from the
# world's (the rotation's zz entry, 1 - 2 (x^2 + y^2), under cos 150 deg). Falls in our data
# reach 107 deg with both soles loaded, 137 deg with one (2026-12-23, scan of 240 episodes).
_TURNED_OVER = (1.0 - math.cos(math.radians(150.0))) / 2.0


@dataclass(frozen=True)
class PlausibilityConfig:
    """Margins of the gate.

    joint_margin_rad: joint positions may leave their URDF limits by this much.
    joint_speed_radps: the largest joint speed [rad/s].
    base_speed_mps, base_rate_radps: the largest base linear and angular speed.
    base_position_m: the base may be this far from the world origin, any axis.
    sole_pull_weight: a sole's normal force may be negative down to this fraction of m g (noise,
        the foot's inertia).
    total_force_weights: the soles' normal forces may sum to this many m g (impacts).
    torque_factor: measured joint torques may reach this multiple of the effort limit.
    """

    joint_margin_rad: float = 1.5
    joint_speed_radps: float = 300.0
    base_speed_mps: float = 20.0
    base_rate_radps: float = 100.0
    base_position_m: float = 1000.0
    sole_pull_weight: float = 2.5
    total_force_weights: float = 20.0
    torque_factor: float = 2.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            # True is no margin; 10**400 raised an OverflowError.
            if not (finite_float(value) is not None and value > 0):
                raise InvalidConfigError(f"{name} must be a positive finite number, got {value!r}", name)


class StateBounds:
    """The gate for one robot, from its Pinocchio model (free-flyer first)."""

    def __init__(self, model: pin.Model, config: PlausibilityConfig | None = None) -> None:
        self.config = c = config or PlausibilityConfig()
        nq, nv = int(model.nq), int(model.nv)
        self.nq, self.nv = nq, nv
        lower = np.full(nq, -c.base_position_m)
        upper = np.full(nq, c.base_position_m)
        lower[3:7], upper[3:7] = -1.01, 1.01  # the quaternion's norm is checked apart
        limited = np.isfinite(model.lowerPositionLimit[7:]) & np.isfinite(model.upperPositionLimit[7:])
        lower[7:] = np.where(limited, model.lowerPositionLimit[7:] - c.joint_margin_rad, -1e3)
        upper[7:] = np.where(limited, model.upperPositionLimit[7:] + c.joint_margin_rad, 1e3)
        self._q_lower, self._q_upper = lower, upper
        speed = np.full(nv, c.joint_speed_radps)
        speed[:3], speed[3:6] = c.base_speed_mps, c.base_rate_radps
        self._v_bound = speed
        effort = np.asarray(model.effortLimit[6:], dtype=float)
        self._tau_bound = np.where(np.isfinite(effort) & (effort > 0), c.torque_factor * effort, 1e4)
        weight_n = float(sum(inertia.mass for inertia in model.inertias)) * _GRAVITY_MPS2
        self.weight_n = weight_n
        self._pull_n = -c.sole_pull_weight * weight_n
        self._total_n = c.total_force_weights * weight_n
        # Both soles each carrying a quarter of the weight or more: the base cannot be turned over.
        self._both_n = 0.25 * weight_n
        # Every per-element bound of one state as one interval per entry of (q, v, tau, wrenches):
        # the monitor's check per sample is then two comparisons (the reason is looked up only
        # for a refused state).
        component = np.full(12, 2 * self._total_n)
        pull = -component
        pull[[2, 8]] = np.maximum(self._pull_n, -2 * self._total_n)
        self._lower = np.concatenate((self._q_lower, -self._v_bound, -self._tau_bound, pull))
        self._upper = np.concatenate((self._q_upper, self._v_bound, self._tau_bound, component))
        # The same intervals in the order of a state packed as [q, v, sole_wrenches, tau]
        # (:meth:`packed_reason`).
        self._packed_lower = np.concatenate((self._q_lower, -self._v_bound, pull, -self._tau_bound))
        self._packed_upper = np.concatenate((self._q_upper, self._v_bound, component, self._tau_bound))

    def reason(self, q: np.ndarray, v: np.ndarray, sole_wrenches: np.ndarray, tau: np.ndarray) -> str | None:
        """Why this (shape-checked, finite) state cannot be real; None when it can."""
        x = np.concatenate((q, v, tau, sole_wrenches.reshape(12)))
        within = not ((x < self._lower).any() or (x > self._upper).any())
        left, right = float(sole_wrenches[0, 2]), float(sole_wrenches[1, 2])
        qx, qy = float(q[3]), float(q[4])
        turned_over = qx * qx + qy * qy > _TURNED_OVER and min(left, right) > self._both_n
        if within and left + right <= self._total_n and not turned_over:
            return None
        return self._explain(q, v, sole_wrenches, tau)

    def packed_reason(self, x: np.ndarray) -> str | None:
        """:meth:`reason` of a finite state packed in one array as [q, v, sole_wrenches (12, left
        then right), tau] (a worker's shared slot): no concatenation on the way, the same answer."""
        nq, nv = self.nq, self.nv
        within = not ((x < self._packed_lower).any() or (x > self._packed_upper).any())
        w = nq + nv
        left, right = float(x[w + 2]), float(x[w + 8])
        qx, qy = float(x[3]), float(x[4])
        turned_over = qx * qx + qy * qy > _TURNED_OVER and min(left, right) > self._both_n
        if within and left + right <= self._total_n and not turned_over:
            return None
        return self._explain(x[:nq], x[nq:w], x[w : w + 12].reshape(2, 6), x[w + 12 :])

    def _explain(self, q: np.ndarray, v: np.ndarray, sole_wrenches: np.ndarray, tau: np.ndarray) -> str | None:
        """:meth:`reason`'s answer, bound by bound: the first one broken, in words."""
        if (q < self._q_lower).any() or (q > self._q_upper).any():
            return f"implausible q: {self._worst(q, self._q_lower, self._q_upper)}"
        if (np.abs(v) > self._v_bound).any():
            k = int(np.argmax(np.abs(v) - self._v_bound))
            return f"implausible v: v[{k}] = {v[k]:.3g}, bound {self._v_bound[k]:.3g}"
        if (np.abs(tau) > self._tau_bound).any():
            k = int(np.argmax(np.abs(tau) - self._tau_bound))
            return f"implausible tau: tau[{k}] = {tau[k]:.3g} N m, bound {self._tau_bound[k]:.3g}"
        fz = sole_wrenches[:, 2]
        if fz.min() < self._pull_n:
            return f"implausible sole_wrenches: normal force {fz.min():.4g} N pulls past {self._pull_n:.4g} N"
        if fz.sum() > self._total_n:
            return f"implausible sole_wrenches: normal forces sum to {fz.sum():.4g} N, over {self._total_n:.4g} N"
        if (np.abs(sole_wrenches) > 2 * self._total_n).any():
            return "implausible sole_wrenches: a component past twice the total normal force bound"
        if float(q[3]) ** 2 + float(q[4]) ** 2 > _TURNED_OVER and fz.min() > self._both_n:
            # The base turned over while both soles carry the robot: seen with MuJoCo's (w, x, y, z)
            # quaternion order handed in as Pinocchio's (x, y, z, w) (a robot facing within 30 deg
            # of the world's x axis reads as turned over about x by 180 deg less its heading).
            return (
                f"implausible q: the base is upside down (tilted {_tilt_deg(q):.0f} deg) on both soles "
                f"loaded ({fz[0]:.4g} and {fz[1]:.4g} N); q's base quaternion is x y z w (MuJoCo's qpos is w x y z)"
            )
        return None

    def first_violation(
        self, q: np.ndarray, v: np.ndarray, sole_wrenches: np.ndarray, tau: np.ndarray
    ) -> tuple[int, str] | None:
        """The first row (of (N, nq), (N, nv), (N, 2, 6), (N, nv - 6) arrays) that :meth:`reason`
        refuses, with its reason; None when every row passes. Vectorised: a whole data set."""
        fz = sole_wrenches[:, :, 2]
        bad = (
            (q < self._q_lower).any(axis=1)
            | (q > self._q_upper).any(axis=1)
            | (np.abs(v) > self._v_bound).any(axis=1)
            | (np.abs(tau) > self._tau_bound).any(axis=1)
            | (fz.min(axis=1) < self._pull_n)
            | (fz.sum(axis=1) > self._total_n)
            | (np.abs(sole_wrenches) > 2 * self._total_n).reshape(len(q), -1).any(axis=1)
            | ((q[:, 3] ** 2 + q[:, 4] ** 2 > _TURNED_OVER) & (fz.min(axis=1) > self._both_n))
        )
        if not bad.any():
            return None
        row = int(np.argmax(bad))
        reason = self.reason(q[row], v[row], sole_wrenches[row], tau[row])
        return row, reason or "implausible state"

    @staticmethod
    def _worst(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> str:
        k = int(np.argmax(np.maximum(lower - x, x - upper)))
        return f"q[{k}] = {x[k]:.3g} outside [{lower[k]:.3g}, {upper[k]:.3g}]"


def _tilt_deg(q: np.ndarray) -> float:
    """The base's tilt from upright [deg]: the angle between its z axis and the world's, from the
    unit quaternion (x y z w) in ``q[3:7]`` (the rotation's zz entry is 1 - 2 (x^2 + y^2))."""
    zz = 1.0 - 2.0 * (float(q[3]) ** 2 + float(q[4]) ** 2)
    return math.degrees(math.acos(min(max(zz, -1.0), 1.0)))


def quaternion_problem(q: np.ndarray) -> str | None:
    """Why ``q``'s base quaternion (``q[3:7]``, finite) is no rotation's: its norm is not 1."""
    x, y, z, w = (float(e) for e in q[3:7])
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return None if abs(norm - 1.0) < 1e-3 else f"bad field q: q's base quaternion has norm {norm:.4f}, not 1"


def floating_point_field(name: str, value: object) -> str | None:
    """Why ``value`` is not a real floating-point array (booleans, integers, complex, objects,
    strings); None when it is. Lists of Python floats count as floating point."""
    dtype = value.dtype if isinstance(value, np.ndarray) else np.asarray(value).dtype
    return None if dtype.kind == "f" else f"bad field {name}: dtype {dtype}, expected real floating point"


def state_arrays_problem(
    q: np.ndarray, v: np.ndarray, sole_wrenches: np.ndarray, tau: np.ndarray, nq: int, nv: int, finite: bool = True
) -> str | None:
    """Why a state's arrays cannot be read as one of a robot with ``nq`` / ``nv``, naming the first
    bad field: the wrong shape (sole wrenches: (2, 6), or flat (12,)), not real floating point
    (booleans or integers would read as 0/1 states), or with ``finite`` a NaN or infinity; None
    when they can. The check a plugin can afford in the control thread, per tick."""
    fields = (("q", q, (nq,)), ("v", v, (nv,)), ("sole_wrenches", sole_wrenches, None), ("tau", tau, (nv - 6,)))
    for name, value, size in fields:
        shape = np.shape(value)
        sized = shape == size if size is not None else shape in ((2, 6), (12,))
        if not sized:
            return f"bad field {name}: shape {shape}, expected {size or (2, 6)}"
        if (bad := floating_point_field(name, value)) is not None:
            return bad
        if finite and not np.isfinite(value).all():
            return f"bad field {name}: a NaN or infinite value"
    return None
