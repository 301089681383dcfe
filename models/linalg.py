"""Small 3D vector helpers: numpy's general routines cost tens of microseconds on 3-vectors."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of 3-vectors, or row-wise of (n, 3) arrays."""
    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim == 1 and b.ndim == 1:
        return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))
    a, b = np.broadcast_arrays(np.atleast_2d(a), np.atleast_2d(b))
    return np.stack(
        (
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ),
        axis=1,
    )


def heading_rad(rotation: Sequence[Sequence[float]] | np.ndarray) -> float:
    """Heading (yaw about world z) of a rotation matrix, robust to its pitch and roll.

    The angle of the planar rotation nearest to the matrix's upper-left 2 x 2 block,
    atan2(R10 - R01, R00 + R11), i.e. the twist about z, 2 atan2(qz, qw) of its quaternion. It is
    the yaw of a yaw followed by any pitch, or by any roll, short of pi (unlike atan2(R10, R00),
    the heading of the x axis, which flips when that axis tips past the vertical); with pitch and
    roll together it differs from the ZYX yaw by atan2(sin p sin r, cos p + cos r), second order
    in the tilt, and it is 0 for a half turn about a horizontal axis. Continuous in the rotation
    away from those half turns. Takes a numpy matrix or nested lists.
    """
    r = rotation
    return math.atan2(float(r[1][0]) - float(r[0][1]), float(r[0][0]) + float(r[1][1]))
