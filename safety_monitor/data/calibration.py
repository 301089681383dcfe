"""Measured push-recovery thresholds of the standing QP: the calibration of the fault ranges.

Produced by the command above each robot's entry (bisection to 2 %, push at 1.0 s; see
:mod:`safety_monitor.scenarios.thresholds`); each entry is the (stood, fell) bracket [N] of one fault type,
pushed link and azimuth (0 deg = forward, 90 deg = to the robot's left). Abrupt: 0.075 s impulse
amplitude; incipient: trapezoid plateau at 10 N/s per kg, held 1 s. Between the measured azimuths
the threshold is interpolated linearly (periodically). Re-measure after changing the controller.
"""

from __future__ import annotations

import math
from itertools import pairwise

from robots import load_spec
from robots.errors import InvalidConfigError

# robot -> (fault, link, azimuth_deg) -> (largest force that stood, smallest that fell) [N]
MEASURED_THRESHOLDS_N: dict[str, dict[tuple[str, str, float], tuple[float, float]]] = {
    # safety-monitor thresholds --robot talos --azimuths 8 --workers 2
    "talos": {
        ("abrupt", "torso_2_link", 0.0): (293.4, 298.6),
        ("abrupt", "torso_2_link", 45.0): (301.5, 307.1),
        ("abrupt", "torso_2_link", 90.0): (384.2, 389.9),
        ("abrupt", "torso_2_link", 135.0): (353.6, 359.1),
        ("abrupt", "torso_2_link", 180.0): (294.7, 299.8),
        ("abrupt", "torso_2_link", 225.0): (353.0, 358.5),
        ("abrupt", "torso_2_link", 270.0): (395.8, 402.5),
        ("abrupt", "torso_2_link", 315.0): (298.2, 302.6),
        ("abrupt", "base_link", 0.0): (350.7, 355.9),
        ("abrupt", "base_link", 45.0): (379.8, 386.4),
        ("abrupt", "base_link", 90.0): (469.3, 476.5),
        ("abrupt", "base_link", 135.0): (459.2, 466.0),
        ("abrupt", "base_link", 180.0): (355.9, 362.5),
        ("abrupt", "base_link", 225.0): (453.5, 460.2),
        ("abrupt", "base_link", 270.0): (474.0, 482.6),
        ("abrupt", "base_link", 315.0): (374.8, 381.7),
        ("abrupt", "arm_left_3_link", 0.0): (314.2, 319.4),
        ("abrupt", "arm_left_3_link", 45.0): (496.8, 504.5),
        ("abrupt", "arm_left_3_link", 90.0): (399.6, 406.8),
        ("abrupt", "arm_left_3_link", 135.0): (368.3, 374.1),
        ("abrupt", "arm_left_3_link", 180.0): (307.0, 312.3),
        ("abrupt", "arm_left_3_link", 225.0): (247.1, 251.6),
        ("abrupt", "arm_left_3_link", 270.0): (421.4, 429.3),
        ("abrupt", "arm_left_3_link", 315.0): (364.0, 370.1),
        ("abrupt", "arm_right_3_link", 0.0): (319.4, 324.6),
        ("abrupt", "arm_right_3_link", 45.0): (394.5, 400.5),
        ("abrupt", "arm_right_3_link", 90.0): (357.4, 363.1),
        ("abrupt", "arm_right_3_link", 135.0): (257.1, 261.1),
        ("abrupt", "arm_right_3_link", 180.0): (322.3, 327.1),
        ("abrupt", "arm_right_3_link", 225.0): (379.5, 385.6),
        ("abrupt", "arm_right_3_link", 270.0): (389.7, 396.9),
        ("abrupt", "arm_right_3_link", 315.0): (511.3, 520.9),
        ("incipient", "torso_2_link", 0.0): (43.2, 44.0),
        ("incipient", "torso_2_link", 45.0): (61.0, 62.0),
        ("incipient", "torso_2_link", 90.0): (54.4, 55.3),
        ("incipient", "torso_2_link", 135.0): (61.0, 62.0),
        ("incipient", "torso_2_link", 180.0): (43.2, 43.9),
        ("incipient", "torso_2_link", 225.0): (60.9, 61.9),
        ("incipient", "torso_2_link", 270.0): (54.3, 55.2),
        ("incipient", "torso_2_link", 315.0): (60.9, 62.0),
        ("incipient", "base_link", 0.0): (50.3, 51.0),
        ("incipient", "base_link", 45.0): (68.3, 69.5),
        ("incipient", "base_link", 90.0): (58.0, 59.0),
        ("incipient", "base_link", 135.0): (64.0, 65.1),
        ("incipient", "base_link", 180.0): (50.6, 51.5),
        ("incipient", "base_link", 225.0): (63.5, 64.4),
        ("incipient", "base_link", 270.0): (58.4, 59.3),
        ("incipient", "base_link", 315.0): (68.8, 69.9),
        ("incipient", "arm_left_3_link", 0.0): (45.6, 46.4),
        ("incipient", "arm_left_3_link", 45.0): (58.0, 58.9),
        ("incipient", "arm_left_3_link", 90.0): (55.9, 56.8),
        ("incipient", "arm_left_3_link", 135.0): (60.6, 61.6),
        ("incipient", "arm_left_3_link", 180.0): (45.6, 46.3),
        ("incipient", "arm_left_3_link", 225.0): (52.0, 52.9),
        ("incipient", "arm_left_3_link", 270.0): (55.4, 56.4),
        ("incipient", "arm_left_3_link", 315.0): (59.0, 60.1),
        ("incipient", "arm_right_3_link", 0.0): (45.6, 46.4),
        ("incipient", "arm_right_3_link", 45.0): (59.7, 60.9),
        ("incipient", "arm_right_3_link", 90.0): (56.0, 56.8),
        ("incipient", "arm_right_3_link", 135.0): (53.1, 54.0),
        ("incipient", "arm_right_3_link", 180.0): (45.8, 46.6),
        ("incipient", "arm_right_3_link", 225.0): (62.3, 63.5),
        ("incipient", "arm_right_3_link", 270.0): (55.6, 56.5),
        ("incipient", "arm_right_3_link", 315.0): (59.2, 60.3),
    },
    # safety-monitor thresholds --robot g1 --azimuths 8 --workers 2
    "g1": {
        ("abrupt", "torso_link", 0.0): (96.7, 98.1),
        ("abrupt", "torso_link", 45.0): (89.0, 90.4),
        ("abrupt", "torso_link", 90.0): (113.2, 114.9),
        ("abrupt", "torso_link", 135.0): (76.4, 77.6),
        ("abrupt", "torso_link", 180.0): (69.2, 70.3),
        ("abrupt", "torso_link", 225.0): (76.3, 77.6),
        ("abrupt", "torso_link", 270.0): (111.3, 113.2),
        ("abrupt", "torso_link", 315.0): (80.1, 81.4),
        ("abrupt", "pelvis", 0.0): (123.7, 125.7),
        ("abrupt", "pelvis", 45.0): (138.7, 141.1),
        ("abrupt", "pelvis", 90.0): (195.5, 198.9),
        ("abrupt", "pelvis", 135.0): (132.0, 134.2),
        ("abrupt", "pelvis", 180.0): (110.1, 112.0),
        ("abrupt", "pelvis", 225.0): (136.0, 138.1),
        ("abrupt", "pelvis", 270.0): (204.9, 208.2),
        ("abrupt", "pelvis", 315.0): (149.7, 152.0),
        ("abrupt", "left_shoulder_yaw_link", 0.0): (110.3, 112.2),
        ("abrupt", "left_shoulder_yaw_link", 45.0): (98.4, 100.0),
        ("abrupt", "left_shoulder_yaw_link", 90.0): (129.0, 131.4),
        ("abrupt", "left_shoulder_yaw_link", 135.0): (88.6, 90.0),
        ("abrupt", "left_shoulder_yaw_link", 180.0): (75.1, 76.4),
        ("abrupt", "left_shoulder_yaw_link", 225.0): (91.4, 92.8),
        ("abrupt", "left_shoulder_yaw_link", 270.0): (158.6, 161.5),
        ("abrupt", "left_shoulder_yaw_link", 315.0): (98.3, 100.0),
        ("abrupt", "right_shoulder_yaw_link", 0.0): (110.3, 112.2),
        ("abrupt", "right_shoulder_yaw_link", 45.0): (111.2, 113.3),
        ("abrupt", "right_shoulder_yaw_link", 90.0): (143.9, 146.0),
        ("abrupt", "right_shoulder_yaw_link", 135.0): (92.2, 93.8),
        ("abrupt", "right_shoulder_yaw_link", 180.0): (74.2, 75.6),
        ("abrupt", "right_shoulder_yaw_link", 225.0): (88.9, 90.3),
        ("abrupt", "right_shoulder_yaw_link", 270.0): (142.7, 144.9),
        ("abrupt", "right_shoulder_yaw_link", 315.0): (94.7, 96.3),
        ("incipient", "torso_link", 0.0): (16.3, 16.5),
        ("incipient", "torso_link", 45.0): (20.1, 20.4),
        ("incipient", "torso_link", 90.0): (26.8, 27.3),
        ("incipient", "torso_link", 135.0): (20.2, 20.5),
        ("incipient", "torso_link", 180.0): (15.0, 15.2),
        ("incipient", "torso_link", 225.0): (20.4, 20.7),
        ("incipient", "torso_link", 270.0): (26.7, 27.2),
        ("incipient", "torso_link", 315.0): (20.1, 20.4),
        ("incipient", "pelvis", 0.0): (18.6, 18.9),
        ("incipient", "pelvis", 45.0): (25.2, 25.7),
        ("incipient", "pelvis", 90.0): (31.2, 31.7),
        ("incipient", "pelvis", 135.0): (24.2, 24.6),
        ("incipient", "pelvis", 180.0): (18.8, 19.1),
        ("incipient", "pelvis", 225.0): (24.3, 24.6),
        ("incipient", "pelvis", 270.0): (31.3, 31.8),
        ("incipient", "pelvis", 315.0): (25.2, 25.6),
        ("incipient", "left_shoulder_yaw_link", 0.0): (17.4, 17.7),
        ("incipient", "left_shoulder_yaw_link", 45.0): (22.5, 22.8),
        ("incipient", "left_shoulder_yaw_link", 90.0): (29.4, 30.0),
        ("incipient", "left_shoulder_yaw_link", 135.0): (21.2, 21.5),
        ("incipient", "left_shoulder_yaw_link", 180.0): (15.7, 16.0),
        ("incipient", "left_shoulder_yaw_link", 225.0): (19.7, 20.0),
        ("incipient", "left_shoulder_yaw_link", 270.0): (30.2, 30.7),
        ("incipient", "left_shoulder_yaw_link", 315.0): (20.0, 20.4),
        ("incipient", "right_shoulder_yaw_link", 0.0): (17.4, 17.7),
        ("incipient", "right_shoulder_yaw_link", 45.0): (19.9, 20.2),
        ("incipient", "right_shoulder_yaw_link", 90.0): (27.5, 28.0),
        ("incipient", "right_shoulder_yaw_link", 135.0): (19.8, 20.1),
        ("incipient", "right_shoulder_yaw_link", 180.0): (15.6, 15.9),
        ("incipient", "right_shoulder_yaw_link", 225.0): (21.3, 21.7),
        ("incipient", "right_shoulder_yaw_link", 270.0): (27.5, 27.9),
        ("incipient", "right_shoulder_yaw_link", 315.0): (22.9, 23.3),
    },
}


def link_grid(robot: str, fault: str, link: str) -> list[tuple[float, float]]:
    """[(azimuth_deg in [0, 360), threshold_n)] of ``fault`` on ``link``, in azimuth order."""
    table = MEASURED_THRESHOLDS_N.get(robot)
    if table is None:
        raise InvalidConfigError(f"no measured thresholds for robot {robot!r}", "robot")
    grid = sorted(
        (az % 360.0, 0.5 * (stood + fell))
        for (f, body, az), (stood, fell) in table.items()
        if (f, body) == (fault, link)
    )
    if not grid:
        raise InvalidConfigError(f"no measured {fault} threshold of robot {robot!r} on link {link!r}", "body")
    return grid


def interpolate_azimuth(grid: list[tuple[float, float]], direction_deg: float) -> float:
    """The value at ``direction_deg`` of ``grid`` [(azimuth_deg, value)] in azimuth order, linear
    between its points and periodic over 360 deg."""
    if not math.isfinite(direction_deg):
        raise InvalidConfigError("direction_deg must be finite", "direction_deg")
    azimuth = direction_deg % 360.0
    points = [*grid, (grid[0][0] + 360.0, grid[0][1])]
    if azimuth < points[0][0]:
        azimuth += 360.0
    for (a0, t0), (a1, t1) in pairwise(points):
        if a0 <= azimuth <= a1:
            return t0 if a1 == a0 else t0 + (t1 - t0) * (azimuth - a0) / (a1 - a0)
    return grid[0][1]


def threshold_n(robot: str, fault: str, direction_deg: float = 0.0, body: str | None = None) -> float:
    """The push-recovery threshold [N] of ``fault`` on ``body`` (default: the torso) at azimuth
    ``direction_deg``: the midpoint of the measured bracket, interpolated between azimuths."""
    return interpolate_azimuth(link_grid(robot, fault, body or load_spec(robot).torso_link), direction_deg)


def thresholds_by_link(robot: str, fault: str) -> dict[str, list[tuple[float, float]]]:
    """link -> [(azimuth_deg, threshold_n)] of ``fault``, in azimuth order (for plots and tables)."""
    links = sorted({body for (f, body, _) in MEASURED_THRESHOLDS_N.get(robot, {}) if f == fault})
    return {link: link_grid(robot, fault, link) for link in links}
