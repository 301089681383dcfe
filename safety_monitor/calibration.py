"""Measured push-recovery thresholds of the standing QP: the calibration of the fault ranges.

Produced by ``safety-monitor thresholds --robot NAME`` (bisection to 2 %, push at 1.0 s on the
torso); each entry is the (stood, fell) bracket [N]. Abrupt: 0.075 s impulse amplitude;
incipient: trapezoid plateau at 10 N/s per kg, held 1 s. Re-measure after changing the controller.
"""

from __future__ import annotations

# robot -> (fault, direction_deg) -> (largest force that stood, smallest that fell) [N]
MEASURED_THRESHOLDS_N: dict[str, dict[tuple[str, float], tuple[float, float]]] = {
    "talos": {
        ("abrupt", 0.0): (293.4, 299.0),
        ("abrupt", 180.0): (293.4, 299.0),
        ("incipient", 0.0): (43.2, 44.0),
        ("incipient", 180.0): (43.2, 44.0),
    },
    "g1": {
        ("abrupt", 0.0): (104.2, 106.3),
        ("abrupt", 180.0): (80.2, 81.3),
        ("incipient", 0.0): (15.9, 16.3),
        ("incipient", 180.0): (15.0, 15.2),
    },
}


def threshold_n(robot: str, fault: str, direction_deg: float = 0.0) -> float:
    """Midpoint of the measured bracket [N]."""
    stood, fell = MEASURED_THRESHOLDS_N[robot][(fault, direction_deg)]
    return 0.5 * (stood + fell)
