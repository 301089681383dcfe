"""The robot state the whole-body model reads: what a real robot's estimator and F/T sensors give.

Conventions (Pinocchio's): ``q = [base position (3), base quaternion x y z w (4), joints]``,
``v = [base linear velocity (3), base angular velocity (3), joints]`` with the base twist in the
base frame. Joints follow Pinocchio's order (``WholeBodyModel.joint_names``). Sole wrenches are
``[fx, fy, fz, tx, ty, tz]`` in the sole frame, about the sole frame origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidStateError


@dataclass(frozen=True)
class RobotState:
    """One sample of the robot's state at ``time_s`` [s].

    Attributes
    ----------
    q: configuration, size nq [m, -, rad].
    v: velocity, size nv [m/s, rad/s].
    sole_wrenches: shape (2, 6), left then right sole [N, N m].
    tau: joint torques [N m], size nv - 6 (zeros where unmeasured).
    """

    time_s: float
    q: np.ndarray
    v: np.ndarray
    sole_wrenches: np.ndarray
    tau: np.ndarray

    def validate(self, nq: int, nv: int) -> None:
        """Raise :class:`InvalidStateError` naming the first field of wrong size or non-finite."""
        if not np.isfinite(self.time_s):
            raise InvalidStateError("time_s is not finite", "time_s")
        for name, value, shape in (
            ("q", self.q, (nq,)),
            ("v", self.v, (nv,)),
            ("sole_wrenches", self.sole_wrenches, (2, 6)),
            ("tau", self.tau, (nv - 6,)),
        ):
            if np.shape(value) != shape:
                raise InvalidStateError(f"{name} has shape {np.shape(value)}, expected {shape}", name)
            if not np.isfinite(value).all():
                raise InvalidStateError(f"{name} has a NaN or infinite value", name)
        norm = float(np.linalg.norm(self.q[3:7]))
        if abs(norm - 1.0) > 1e-3:
            raise InvalidStateError(f"q's base quaternion has norm {norm:.4f}, not 1", "q")
