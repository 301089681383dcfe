"""Gravity compensation plus joint PD toward a posture: the simplest standing controller.

It is the safe command of the control loop (with zero stiffness it is gravity compensation plus
joint damping) and the reference that tests the scenes stand.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robots.errors import InvalidConfigError
from robots.numbers import finite_float


class PosturePD:
    """tau = g_joints(q) + kp (q_ref - q) - kd v, per actuated joint [N m]."""

    def __init__(self, model: pin.Model, q_ref: np.ndarray, kp: float, kd: float) -> None:
        for name, gain in (("kp", kp), ("kd", kd)):
            if not (finite_float(gain) is not None and gain >= 0):  # kd NaN: NaN torques
                raise InvalidConfigError(f"{name} must be a non-negative finite number, got {gain!r}", name)
        reference = np.asarray(q_ref, dtype=float)
        if reference.shape != (model.nq,) or not np.isfinite(reference).all():
            # A shorter one broadcast one angle to every joint.
            raise InvalidConfigError(f"q_ref must be {model.nq} finite numbers, got shape {reference.shape}", "q_ref")
        self.model = model
        self.data = model.createData()
        self.q_ref = reference[7:].copy()
        self.kp = float(kp)
        self.kd = float(kd)

    def torques(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        gravity = pin.computeGeneralizedGravity(self.model, self.data, q)[6:]
        return gravity + self.kp * (self.q_ref - q[7:]) - self.kd * v[6:]
