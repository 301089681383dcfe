"""Where to step: the swing foot and its landing point from the capture point (DCM).

Under the linear inverted pendulum the capture point xi = c + c_dot / omega diverges from the ZMP p
as xi(t) = p + (xi_0 - p) e^(omega t) (Pratt et al. 2006; Englsberger et al. 2015). With one foot
on the ground the ZMP can go no further than that sole's edge, so the plan puts it at the point of
the stance sole nearest the capture point, predicts the capture point at touchdown, and lands the
swing sole's centre there, within the leg's reach: at most ``max_forward_m`` ahead of and
``max_backward_m`` behind the stance sole, and between ``min_width_m`` and ``max_width_m`` to its
own side (the legs never cross). Both feet are tried as the swing foot; the one whose landing
leaves the predicted capture point closer to the landing sole wins; a tie goes to the foot on the
side of the feet's midpoint that the capture point is on (the side it is falling to: the other
foot's step toward it would cross the legs, or stop at ``min_width_m``), and one right between them
to the less loaded foot, the quicker to lift. The lighter foot alone (before 2026-12-20) was the
wrong one when a push toward the front left loads the left foot: G1, engaged at the onset of a 196
N push at 33 deg, stepped its right foot and fell. Reach and landing heading are in the robot's
heading frame, ``heading_rad`` (the floating base's yaw; by default the stance sole's): a sole that
a push has turned in the air lands turned (51 deg seen on Talos 0.12 s after a 750 N lateral push),
and a plan in its frame steps the wrong way."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidConfigError
from robots.numbers import finite_float

# The least gap [m] between a landing sole and a stance sole turned from the robot's heading.
FOOT_CLEARANCE_M = 0.01


@dataclass(frozen=True)
class StepLimits:
    """Reach of a step, relative to the stance sole's centre in its heading frame [m]."""

    max_forward_m: float
    max_backward_m: float
    min_width_m: float
    max_width_m: float

    def __post_init__(self) -> None:
        for name in ("max_forward_m", "max_backward_m", "min_width_m", "max_width_m"):
            value = getattr(self, name)  # an infinite reach planned landings no leg reaches
            if not (finite_float(value) is not None and value > 0):
                raise InvalidConfigError(f"{name} must be a positive finite number [m], got {value!r}", name)
        if not self.min_width_m < self.max_width_m:
            raise InvalidConfigError("need 0 < min_width_m < max_width_m", "min_width_m")


@dataclass(frozen=True)
class Foot:
    """A sole on the ground: its name, centre (x, y) [m], heading [rad], size [m] and load [N]."""

    name: str
    center: np.ndarray
    yaw_rad: float
    length_m: float
    width_m: float
    side: float  # +1 for a left foot, -1 for a right one
    normal_force_n: float = 0.0


@dataclass(frozen=True)
class StepPlan:
    """Swing ``swing`` (a sole name) onto ``landing`` (x, y) [m]; ``capture_point_td`` is the
    predicted capture point at touchdown [m], ``miss_m`` its distance to the landing sole's
    rectangle (0: inside, the step captures the motion)."""

    swing: str
    stance: str
    landing: np.ndarray
    yaw_rad: float
    capture_point_td: np.ndarray
    miss_m: float


def _rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def stance_zmp(xi: np.ndarray, stance: Foot) -> np.ndarray:
    """The point of the stance sole nearest the capture point: where the ZMP slows it most."""
    to_world = _rotation(stance.yaw_rad)
    local = to_world.T @ (xi - stance.center)
    half = np.array([stance.length_m, stance.width_m]) / 2
    return stance.center + to_world @ np.clip(local, -half, half)


def predicted_capture_point(xi: np.ndarray, stance: Foot, omega: float, duration_s: float) -> np.ndarray:
    """The capture point after ``duration_s`` [s] on ``stance``, the ZMP held at the stance sole's
    point nearest the capture point."""
    zmp = stance_zmp(xi, stance)
    return zmp + (xi - zmp) * math.exp(omega * duration_s)


def _miss_m(point: np.ndarray, center: np.ndarray, yaw: float, foot: Foot) -> float:
    local = np.abs(_rotation(yaw).T @ (point - center)) - np.array([foot.length_m, foot.width_m]) / 2
    return float(np.linalg.norm(np.maximum(local, 0.0)))


def _clear_of_stance(swing: Foot, stance: Foot, yaw: float, x: float, limits: StepLimits) -> float:
    """The least lateral offset [m] (heading frame, from the stance sole's centre) at which the
    swing sole, landing at ``x`` ahead with the heading ``yaw``, keeps ``FOOT_CLEARANCE_M`` from a
    stance sole turned from that heading (0 where ``x`` alone keeps it clear). ``min_width_m``
    clears a stance sole along the heading; one turned 45 deg reaches 0.117 m sideways (Talos),
    and a landing at 0.17 m overlapped it by 1.2 cm (the scene's robot geoms do not collide)."""
    turn = stance.yaw_rad - yaw
    c, s = abs(math.cos(turn)), abs(math.sin(turn))
    reach_x = 0.5 * (stance.length_m * c + stance.width_m * s)  # the stance sole's half extents
    reach_y = 0.5 * (stance.length_m * s + stance.width_m * c)
    if abs(x) >= reach_x + swing.length_m / 2 + FOOT_CLEARANCE_M:
        return 0.0
    return min(reach_y + swing.width_m / 2 + FOOT_CLEARANCE_M, limits.max_width_m)


def plan_for(
    swing: Foot,
    stance: Foot,
    xi: np.ndarray,
    omega: float,
    duration_s: float,
    limits: StepLimits,
    overshoot_m: float = 0.0,
    heading_rad: float | None = None,
) -> StepPlan:
    """The step of ``swing`` around ``stance`` (see the module docstring); the landing goes
    ``overshoot_m`` beyond the predicted capture point along its motion, so that the ZMP can be
    put ahead of the capture point on the new sole and stop it. ``heading_rad``: the frame of the
    reach limits and the landing sole's heading [rad] (None: the stance sole's heading)."""
    xi_td = predicted_capture_point(xi, stance, omega, duration_s)
    motion = xi_td - stance_zmp(xi, stance)
    norm = float(np.linalg.norm(motion))
    target = xi_td + (overshoot_m / norm) * motion if norm > 1e-9 else xi_td
    yaw = stance.yaw_rad if heading_rad is None else heading_rad
    to_world = _rotation(yaw)
    local = to_world.T @ (target - stance.center)
    x = float(np.clip(local[0], -limits.max_backward_m, limits.max_forward_m))
    lateral = float(np.clip(swing.side * local[1], limits.min_width_m, limits.max_width_m))
    lateral = max(lateral, _clear_of_stance(swing, stance, yaw, x, limits))
    landing = stance.center + to_world @ np.array([x, swing.side * lateral])
    return StepPlan(swing.name, stance.name, landing, yaw, xi_td, _miss_m(xi_td, landing, yaw, swing))


def plan_step(
    feet: tuple[Foot, Foot],
    xi: np.ndarray,
    omega: float,
    duration_s: float,
    limits: StepLimits,
    only: str | None = None,
    overshoot_m: float = 0.0,
    heading_rad: float | None = None,
) -> StepPlan:
    """The better of the two steps (or the step of foot ``only``); ``xi`` the capture point (x, y)
    [m] now, ``omega`` the pendulum's natural frequency [1/s], ``duration_s`` the swing time [s],
    ``heading_rad`` the robot's heading [rad] (see :func:`plan_for`). A non-finite capture point
    (a NaN state) or a non-positive frequency or swing time is refused: a NaN landing was planned."""
    xi = np.asarray(xi, dtype=float)
    if xi.shape != (2,) or not np.isfinite(xi).all():
        raise InvalidConfigError(f"xi must be the capture point's finite (x, y) [m], got {xi!r}", "xi")
    for name, value in (("omega", omega), ("duration_s", duration_s)):
        if not ((number := finite_float(value)) is not None and number > 0):
            raise InvalidConfigError(f"{name} must be a finite positive number, got {value!r}", name)
    if not ((over := finite_float(overshoot_m)) is not None and over >= 0):  # NaN or inf: a NaN landing
        raise InvalidConfigError(
            f"overshoot_m must be a finite non-negative number [m], got {overshoot_m!r}", "overshoot_m"
        )
    if heading_rad is not None and finite_float(heading_rad) is None:
        raise InvalidConfigError(
            f"heading_rad must be a finite number [rad] or None, got {heading_rad!r}", "heading_rad"
        )
    a, b = feet
    plans = [
        plan_for(a, b, xi, omega, duration_s, limits, overshoot_m, heading_rad),
        plan_for(b, a, xi, omega, duration_s, limits, overshoot_m, heading_rad),
    ]
    if only is not None:
        chosen = [p for p in plans if p.swing == only]
        if not chosen:
            raise InvalidConfigError(f"no foot {only!r}", "swing")
        return chosen[0]
    # A tie goes to the foot on the side the capture point has moved to, then to the lighter foot.
    if heading_rad is None:  # the soles' mean heading, on the circle
        yaw = math.atan2(math.sin(a.yaw_rad) + math.sin(b.yaw_rad), math.cos(a.yaw_rad) + math.cos(b.yaw_rad))
    else:
        yaw = heading_rad
    lateral = float((_rotation(yaw).T @ (xi - (a.center + b.center) / 2))[1])
    side = {f.name: f.side * lateral for f in feet}
    load = {f.name: f.normal_force_n for f in feet}
    return min(plans, key=lambda p: (round(p.miss_m, 3), -side[p.swing], load[p.swing]))
