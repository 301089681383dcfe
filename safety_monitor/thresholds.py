"""Push-recovery thresholds: the smallest push that makes the standing robot fall, by bisection.

For the abrupt fault the searched force is the 0.075 s impulse's amplitude; for the incipient
fault it is the trapezoid's plateau (fixed slope, plateau held 1 s). Both are searched forward
(0 deg) and backward (180 deg). These thresholds calibrate the fault ranges of the dataset.
"""

from __future__ import annotations

from dataclasses import dataclass

from robots.errors import InvalidConfigError
from robots.pinocchio_model import robot_mass_kg
from robots.spec import RobotSpec
from safety_monitor.simulate import make_push, simulate_push

PUSH_START_S = 1.0


@dataclass(frozen=True)
class Threshold:
    """Bracket of the fall threshold [N]: ``survived_n`` stood, ``fell_n`` fell."""

    robot: str
    fault: str
    direction_deg: float
    survived_n: float
    fell_n: float
    simulations: int

    @property
    def threshold_n(self) -> float:
        return 0.5 * (self.survived_n + self.fell_n)


def falls(spec: RobotSpec, fault: str, force_n: float, direction_deg: float) -> bool:
    result, _ = simulate_push(spec, make_push(spec, fault, force_n, PUSH_START_S, direction_deg))
    return result.fell


def find_threshold(
    spec: RobotSpec,
    fault: str,
    direction_deg: float = 0.0,
    initial_n: float | None = None,
    tolerance: float = 0.02,
    max_force_n: float = 20000.0,
) -> Threshold:
    """Bisect the force between a survived and a fallen push until they are within
    ``tolerance`` (relative) of each other."""
    if not 0 < tolerance < 1:
        raise InvalidConfigError("tolerance must be in (0, 1)", "tolerance")
    runs = 0
    low = 0.0
    high = initial_n or (4.0 if fault == "abrupt" else 0.6) * robot_mass_kg(spec)
    while True:
        runs += 1
        if falls(spec, fault, high, direction_deg):
            break
        low, high = high, 2 * high
        if high > max_force_n:
            raise InvalidConfigError(f"no fall below {max_force_n} N", "max_force_n")
    while high - low > tolerance * high:
        middle = 0.5 * (low + high)
        runs += 1
        if falls(spec, fault, middle, direction_deg):
            high = middle
        else:
            low = middle
    return Threshold(spec.name, fault, direction_deg, low, high, runs)


def push_recovery_thresholds(spec: RobotSpec, tolerance: float = 0.02) -> list[Threshold]:
    """Abrupt and incipient, forward and backward."""
    return [
        find_threshold(spec, fault, direction, tolerance=tolerance)
        for fault in ("abrupt", "incipient")
        for direction in (0.0, 180.0)
    ]
