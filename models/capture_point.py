"""The instantaneous capture point (divergent component of motion) of the linear inverted pendulum.

xi = c_xy + c_dot_xy / omega0, omega0 = sqrt(g / (c_z - z_ground))  (Pratt 2006; Hof's XcoM).
"""

from __future__ import annotations

import numpy as np

GRAVITY_MPS2 = 9.81
MIN_HEIGHT_M = 1e-3


def natural_frequency(com_height_m: float, gravity_mps2: float = GRAVITY_MPS2) -> float:
    """omega0 [1/s] of a pendulum of height ``com_height_m`` [m] above the ground."""
    return float(np.sqrt(gravity_mps2 / max(com_height_m, MIN_HEIGHT_M)))


def capture_point(com: np.ndarray, com_velocity: np.ndarray, ground_height_m: float = 0.0) -> np.ndarray:
    """The capture point (x, y) [m] of a CoM at ``com`` [m] moving at ``com_velocity`` [m/s]."""
    omega = natural_frequency(float(com[2]) - ground_height_m)
    return np.asarray(com[:2]) + np.asarray(com_velocity[:2]) / omega
