"""A swing foot's path: minimum-jerk from lift-off to landing, with a clearance bump on top.

Horizontal and vertical progress follow the minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4
+ 6 tau^5 (zero velocity and acceleration at both ends); the height adds the bump
64 h tau^3 (1 - tau)^3 (h at mid-swing, flat at both ends). The horizontal part may end early,
at ``horizontal_fraction`` of the swing, so that the foot comes down over its landing point with
no horizontal speed left (a robot falling onto its swing leg meets the ground before the swing's
end: G1's sole, still sweeping outward at 2.6 m/s, slid 9 cm past its landing point and drove the
ankle 0.10 rad past its roll range). After the swing the reference keeps descending at
``descent_mps`` so that a landing that comes late still meets the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidConfigError
from robots.numbers import finite_float


@dataclass(frozen=True)
class SwingTrajectory:
    """From ``start`` to ``end`` (3,) [m] in ``duration_s`` [s], ``clearance_m`` [m] above the
    straight line at mid-swing."""

    start: np.ndarray
    end: np.ndarray
    duration_s: float
    clearance_m: float
    descent_mps: float = 0.1
    horizontal_fraction: float = 1.0

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            point = np.asarray(getattr(self, name), dtype=float)
            if point.shape != (3,) or not np.isfinite(point).all():
                raise InvalidConfigError(
                    f"swing {name} must be 3 finite numbers [m], got {getattr(self, name)!r}", name
                )
        # NaN and infinity failed none of the comparisons below (a NaN or infinite reference).
        # A string or None raised a bare TypeError, 10**400 an OverflowError, True a 1 s swing.
        if not (finite_float(self.duration_s) is not None and self.duration_s > 0):
            raise InvalidConfigError("swing duration_s must be a positive finite number [s]", "duration_s")
        if not (finite_float(self.clearance_m) is not None and self.clearance_m >= 0):
            raise InvalidConfigError("swing clearance_m must be a non-negative finite number [m]", "clearance_m")
        # Negative: rising after the swing.
        if not (finite_float(self.descent_mps) is not None and self.descent_mps >= 0):
            raise InvalidConfigError("swing descent_mps must be a non-negative finite number [m/s]", "descent_mps")
        if not (finite_float(self.horizontal_fraction) is not None and 0 < self.horizontal_fraction <= 1):
            raise InvalidConfigError("swing horizontal_fraction must be in (0, 1]", "horizontal_fraction")

    def at(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at ``time_s`` after lift-off."""
        T = self.duration_s
        if time_s >= T:
            late = time_s - T
            position = self.end - np.array([0.0, 0.0, self.descent_mps * late])
            return position, np.array([0.0, 0.0, -self.descent_mps]), np.zeros(3)
        tau = max(time_s, 0.0) / T
        s, ds, dds = _minimum_jerk(tau, T)
        Th = self.horizontal_fraction * T
        sh, dsh, ddsh = _minimum_jerk(min(max(time_s, 0.0) / Th, 1.0), Th)
        h = self.clearance_m
        bump = 64 * h * tau**3 * (1 - tau) ** 3
        dbump = 192 * h * tau**2 * (1 - tau) ** 2 * (1 - 2 * tau) / T
        ddbump = 192 * h * tau * (1 - tau) * (2 * (1 - 2 * tau) ** 2 - 2 * tau * (1 - tau)) / T**2
        delta = self.end - self.start
        profile = np.array([sh, sh, s]), np.array([dsh, dsh, ds]), np.array([ddsh, ddsh, dds])
        up = np.array([0.0, 0.0, 1.0])
        return (
            self.start + profile[0] * delta + bump * up,
            profile[1] * delta + dbump * up,
            profile[2] * delta + ddbump * up,
        )


def _minimum_jerk(tau: float, duration_s: float) -> tuple[float, float, float]:
    """Progress s(tau) in [0, 1] and its first two time derivatives over ``duration_s`` [s]."""
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    T = duration_s
    return (
        tau**3 * (10 - 15 * tau + 6 * tau**2),
        30 * tau**2 * (1 - tau) ** 2 / T,
        60 * tau * (1 - tau) * (1 - 2 * tau) / T**2,
    )
