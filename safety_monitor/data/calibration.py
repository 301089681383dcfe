"""Measured push-recovery thresholds of the standing QP: the calibration of the fault ranges.

Produced by the command above each robot's entry (bisection to 2 %, push at 1.0 s; see
:mod:`safety_monitor.scenarios.thresholds`); each entry is the (stood, fell) bracket [N] of one fault type,
pushed link and azimuth (0 deg = forward, 90 deg = to the robot's left). Abrupt: 0.075 s impulse
amplitude; incipient: trapezoid plateau at 10 N/s per kg, held 1 s. Between the measured azimuths
the threshold is interpolated linearly (periodically). Re-measure after changing the controller.
Measured with each standing sole's yaw torque bounded by friction (``StandingGains.torsion_limit``).
"""

from __future__ import annotations

from itertools import pairwise

from robots import load_spec
from robots.errors import InvalidConfigError
from robots.numbers import finite_float

# robot -> (fault, link, azimuth_deg) -> (largest force that stood, smallest that fell) [N]
MEASURED_THRESHOLDS_N: dict[str, dict[tuple[str, str, float], tuple[float, float]]] = {
    # safety-monitor thresholds --robot talos --azimuths 8 --workers 2
    "talos": {
        ("abrupt", "torso_2_link", 0.0): (293.4, 298.6),
        ("abrupt", "torso_2_link", 45.0): (413.6, 420.9),
        ("abrupt", "torso_2_link", 90.0): (405.2, 411.2),
        ("abrupt", "torso_2_link", 135.0): (415.9, 423.5),
        ("abrupt", "torso_2_link", 180.0): (294.9, 299.6),
        ("abrupt", "torso_2_link", 225.0): (415.4, 422.6),
        ("abrupt", "torso_2_link", 270.0): (406.9, 413.0),
        ("abrupt", "torso_2_link", 315.0): (417.6, 425.3),
        ("abrupt", "base_link", 0.0): (350.7, 355.9),
        ("abrupt", "base_link", 45.0): (519.5, 528.1),
        ("abrupt", "base_link", 90.0): (471.0, 478.5),
        ("abrupt", "base_link", 135.0): (501.4, 510.3),
        ("abrupt", "base_link", 180.0): (355.5, 361.1),
        ("abrupt", "base_link", 225.0): (500.7, 509.4),
        ("abrupt", "base_link", 270.0): (468.6, 475.9),
        ("abrupt", "base_link", 315.0): (516.6, 525.4),
        ("abrupt", "arm_left_3_link", 0.0): (314.2, 319.4),
        ("abrupt", "arm_left_3_link", 45.0): (458.2, 465.9),
        ("abrupt", "arm_left_3_link", 90.0): (428.7, 435.4),
        ("abrupt", "arm_left_3_link", 135.0): (448.3, 456.4),
        ("abrupt", "arm_left_3_link", 180.0): (317.8, 322.9),
        ("abrupt", "arm_left_3_link", 225.0): (362.4, 368.4),
        ("abrupt", "arm_left_3_link", 270.0): (433.9, 440.8),
        ("abrupt", "arm_left_3_link", 315.0): (393.2, 399.5),
        ("abrupt", "arm_right_3_link", 0.0): (314.2, 319.4),
        ("abrupt", "arm_right_3_link", 45.0): (394.0, 400.0),
        ("abrupt", "arm_right_3_link", 90.0): (434.2, 441.7),
        ("abrupt", "arm_right_3_link", 135.0): (381.1, 387.4),
        ("abrupt", "arm_right_3_link", 180.0): (317.8, 323.3),
        ("abrupt", "arm_right_3_link", 225.0): (455.8, 463.6),
        ("abrupt", "arm_right_3_link", 270.0): (426.5, 433.1),
        ("abrupt", "arm_right_3_link", 315.0): (462.1, 470.1),
        ("incipient", "torso_2_link", 0.0): (43.2, 44.0),
        ("incipient", "torso_2_link", 45.0): (61.0, 62.0),
        ("incipient", "torso_2_link", 90.0): (53.5, 54.4),
        ("incipient", "torso_2_link", 135.0): (61.0, 62.0),
        ("incipient", "torso_2_link", 180.0): (43.2, 43.9),
        ("incipient", "torso_2_link", 225.0): (60.9, 62.0),
        ("incipient", "torso_2_link", 270.0): (54.3, 55.2),
        ("incipient", "torso_2_link", 315.0): (61.0, 62.0),
        ("incipient", "base_link", 0.0): (50.3, 51.0),
        ("incipient", "base_link", 45.0): (70.8, 72.0),
        ("incipient", "base_link", 90.0): (58.0, 59.0),
        ("incipient", "base_link", 135.0): (70.6, 71.7),
        ("incipient", "base_link", 180.0): (50.8, 51.6),
        ("incipient", "base_link", 225.0): (70.3, 71.5),
        ("incipient", "base_link", 270.0): (58.6, 59.6),
        ("incipient", "base_link", 315.0): (70.2, 71.3),
        ("incipient", "arm_left_3_link", 0.0): (45.6, 46.4),
        ("incipient", "arm_left_3_link", 45.0): (67.6, 68.7),
        ("incipient", "arm_left_3_link", 90.0): (55.4, 56.4),
        ("incipient", "arm_left_3_link", 135.0): (64.2, 65.3),
        ("incipient", "arm_left_3_link", 180.0): (45.5, 46.2),
        ("incipient", "arm_left_3_link", 225.0): (63.0, 64.1),
        ("incipient", "arm_left_3_link", 270.0): (55.3, 56.2),
        ("incipient", "arm_left_3_link", 315.0): (63.1, 64.1),
        ("incipient", "arm_right_3_link", 0.0): (45.6, 46.4),
        ("incipient", "arm_right_3_link", 45.0): (63.1, 64.2),
        ("incipient", "arm_right_3_link", 90.0): (55.4, 56.3),
        ("incipient", "arm_right_3_link", 135.0): (63.2, 64.2),
        ("incipient", "arm_right_3_link", 180.0): (45.5, 46.2),
        ("incipient", "arm_right_3_link", 225.0): (65.2, 66.3),
        ("incipient", "arm_right_3_link", 270.0): (56.2, 57.2),
        ("incipient", "arm_right_3_link", 315.0): (66.3, 67.4),
    },
    # safety-monitor thresholds --robot g1 --azimuths 8 --workers 2
    "g1": {
        ("abrupt", "torso_link", 0.0): (104.5, 106.4),
        ("abrupt", "torso_link", 45.0): (147.4, 150.0),
        ("abrupt", "torso_link", 90.0): (193.3, 196.9),
        ("abrupt", "torso_link", 135.0): (147.9, 150.1),
        ("abrupt", "torso_link", 180.0): (104.7, 106.3),
        ("abrupt", "torso_link", 225.0): (147.5, 150.0),
        ("abrupt", "torso_link", 270.0): (193.4, 197.0),
        ("abrupt", "torso_link", 315.0): (145.8, 148.0),
        ("abrupt", "pelvis", 0.0): (123.7, 125.7),
        ("abrupt", "pelvis", 45.0): (174.3, 177.3),
        ("abrupt", "pelvis", 90.0): (225.2, 228.5),
        ("abrupt", "pelvis", 135.0): (181.1, 184.3),
        ("abrupt", "pelvis", 180.0): (126.4, 128.4),
        ("abrupt", "pelvis", 225.0): (181.1, 184.2),
        ("abrupt", "pelvis", 270.0): (227.2, 230.6),
        ("abrupt", "pelvis", 315.0): (173.5, 176.1),
        ("abrupt", "left_shoulder_yaw_link", 0.0): (114.1, 116.1),
        ("abrupt", "left_shoulder_yaw_link", 45.0): (160.8, 163.6),
        ("abrupt", "left_shoulder_yaw_link", 90.0): (210.9, 214.9),
        ("abrupt", "left_shoulder_yaw_link", 135.0): (163.8, 166.8),
        ("abrupt", "left_shoulder_yaw_link", 180.0): (116.1, 118.0),
        ("abrupt", "left_shoulder_yaw_link", 225.0): (157.9, 160.7),
        ("abrupt", "left_shoulder_yaw_link", 270.0): (214.9, 218.8),
        ("abrupt", "left_shoulder_yaw_link", 315.0): (157.2, 159.6),
        ("abrupt", "right_shoulder_yaw_link", 0.0): (114.1, 116.1),
        ("abrupt", "right_shoulder_yaw_link", 45.0): (158.0, 160.8),
        ("abrupt", "right_shoulder_yaw_link", 90.0): (215.0, 218.9),
        ("abrupt", "right_shoulder_yaw_link", 135.0): (159.7, 162.1),
        ("abrupt", "right_shoulder_yaw_link", 180.0): (116.6, 118.4),
        ("abrupt", "right_shoulder_yaw_link", 225.0): (164.2, 167.1),
        ("abrupt", "right_shoulder_yaw_link", 270.0): (209.1, 212.3),
        ("abrupt", "right_shoulder_yaw_link", 315.0): (162.1, 165.1),
        ("incipient", "torso_link", 0.0): (16.3, 16.5),
        ("incipient", "torso_link", 45.0): (22.9, 23.3),
        ("incipient", "torso_link", 90.0): (29.6, 30.1),
        ("incipient", "torso_link", 135.0): (22.9, 23.4),
        ("incipient", "torso_link", 180.0): (16.3, 16.5),
        ("incipient", "torso_link", 225.0): (22.9, 23.3),
        ("incipient", "torso_link", 270.0): (29.6, 30.1),
        ("incipient", "torso_link", 315.0): (23.0, 23.4),
        ("incipient", "pelvis", 0.0): (18.6, 18.9),
        ("incipient", "pelvis", 45.0): (26.1, 26.6),
        ("incipient", "pelvis", 90.0): (32.8, 33.3),
        ("incipient", "pelvis", 135.0): (26.4, 26.8),
        ("incipient", "pelvis", 180.0): (18.7, 19.0),
        ("incipient", "pelvis", 225.0): (26.3, 26.8),
        ("incipient", "pelvis", 270.0): (32.5, 33.0),
        ("incipient", "pelvis", 315.0): (26.2, 26.6),
        ("incipient", "left_shoulder_yaw_link", 0.0): (17.1, 17.4),
        ("incipient", "left_shoulder_yaw_link", 45.0): (24.1, 24.5),
        ("incipient", "left_shoulder_yaw_link", 90.0): (30.3, 30.7),
        ("incipient", "left_shoulder_yaw_link", 135.0): (23.9, 24.3),
        ("incipient", "left_shoulder_yaw_link", 180.0): (17.2, 17.5),
        ("incipient", "left_shoulder_yaw_link", 225.0): (24.2, 24.7),
        ("incipient", "left_shoulder_yaw_link", 270.0): (30.4, 30.9),
        ("incipient", "left_shoulder_yaw_link", 315.0): (23.6, 24.0),
        ("incipient", "right_shoulder_yaw_link", 0.0): (17.1, 17.4),
        ("incipient", "right_shoulder_yaw_link", 45.0): (23.7, 24.1),
        ("incipient", "right_shoulder_yaw_link", 90.0): (30.6, 31.1),
        ("incipient", "right_shoulder_yaw_link", 135.0): (24.2, 24.6),
        ("incipient", "right_shoulder_yaw_link", 180.0): (17.4, 17.7),
        ("incipient", "right_shoulder_yaw_link", 225.0): (24.1, 24.5),
        ("incipient", "right_shoulder_yaw_link", 270.0): (30.3, 30.7),
        ("incipient", "right_shoulder_yaw_link", 315.0): (23.9, 24.3),
    },
}


def _table(robot: str) -> dict[tuple[str, str, float], tuple[float, float]]:
    table = MEASURED_THRESHOLDS_N.get(robot) if isinstance(robot, str) else None
    if table is None:
        raise InvalidConfigError(f"no measured thresholds for robot {robot!r}", "robot")
    return table


def link_grid(robot: str, fault: str, link: str) -> list[tuple[float, float]]:
    """[(azimuth_deg in [0, 360), threshold_n)] of ``fault`` on ``link``, in azimuth order."""
    table = _table(robot)
    faults = sorted({f for f, _, _ in table})
    if fault not in faults:  # an intermittent episode's pushes are abrupt ones
        raise InvalidConfigError(f"no measured thresholds of fault {fault!r}; measured: {', '.join(faults)}", "fault")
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
    if finite_float(direction_deg) is None:
        raise InvalidConfigError(f"direction_deg must be a finite number [deg], got {direction_deg!r}", "direction_deg")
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
    if body is not None and not (isinstance(body, str) and body):  # "" read as the torso before
        raise InvalidConfigError(f"body must be a link's name or None (the torso), got {body!r}", "body")
    return interpolate_azimuth(link_grid(robot, fault, body or load_spec(robot).torso_link), direction_deg)


def thresholds_by_link(robot: str, fault: str) -> dict[str, list[tuple[float, float]]]:
    """link -> [(azimuth_deg, threshold_n)] of ``fault``, in azimuth order (for plots and tables)."""
    links = sorted({body for (f, body, _) in _table(robot) if f == fault})
    if not links:
        raise InvalidConfigError(f"no measured thresholds of fault {fault!r} for robot {robot!r}", "fault")
    return {link: link_grid(robot, fault, link) for link in links}
