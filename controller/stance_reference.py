"""The standing reference where the robot stands.

A fallback stands the robot to the nominal standing configuration's posture, CoM height and
torso orientation. Taken as it is, that configuration stands at the origin facing +x: a robot
reset elsewhere, turned, or whose feet slid under a push, would be pulled back to it (its
support box at the origin, its torso twisted towards yaw 0). :func:`standing_reference_at`
moves it in the ground plane onto the robot's soles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from models.linalg import heading_rad


def soles_midpoint_and_heading(
    model: pin.Model, data: pin.Data, q: np.ndarray, sole_frame_ids: Sequence[int]
) -> tuple[np.ndarray, float]:
    """The soles' mean position in x, y [m] and their mean heading [rad] (the circular mean of
    each sole's heading) at configuration ``q``; ``data``'s joint and sole placements are
    updated."""
    pin.forwardKinematics(model, data, q)
    placements = [pin.updateFramePlacement(model, data, frame) for frame in sole_frame_ids]
    midpoint = np.mean([p.translation[:2] for p in placements], axis=0)
    headings = [heading_rad(p.rotation) for p in placements]
    heading = math.atan2(sum(math.sin(h) for h in headings), sum(math.cos(h) for h in headings))
    return midpoint, heading


def standing_reference_at(
    model: pin.Model, data: pin.Data, q_nominal: np.ndarray, q: np.ndarray, sole_frame_ids: Sequence[int]
) -> np.ndarray:
    """``q_nominal`` (a standing configuration, Pinocchio convention) turned about the vertical
    and moved in x, y so that its soles' midpoint and heading are those of ``q``'s soles; its
    joints, base height and base tilt are the nominal's."""
    nominal_mid, nominal_heading = soles_midpoint_and_heading(model, data, q_nominal, sole_frame_ids)
    mid, heading = soles_midpoint_and_heading(model, data, q, sole_frame_ids)
    turn = heading - nominal_heading
    c, s = math.cos(turn), math.sin(turn)
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    placed = np.array(q_nominal, dtype=float)
    placed[:2] = mid + yaw[:2, :2] @ (placed[:2] - nominal_mid)
    base = pin.Quaternion(placed[6], placed[3], placed[4], placed[5]).matrix()
    turned = pin.Quaternion(yaw @ base)
    turned.normalize()
    placed[3:7] = turned.coeffs()  # x, y, z, w
    return placed
