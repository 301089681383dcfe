"""The robot state the whole-body model reads: what a real robot's estimator and F/T sensors give.

Conventions (Pinocchio's): ``q = [base position (3), base quaternion x y z w (4), joints]``,
``v = [base linear velocity (3), base angular velocity (3), joints]`` with the base twist in the
base frame. Joints follow Pinocchio's order (``WholeBodyModel.joint_names``). Sole wrenches are
``[fx, fy, fz, tx, ty, tz]`` in the sole frame, about the sole frame origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidStateError
from robots.numbers import finite_float, is_number

_FLOAT_CHARS = "df"  # NumPy's type characters of float64 and float32


def _kind(value: object) -> str:
    return f"dtype {value.dtype}" if isinstance(value, np.ndarray) else type(value).__name__


@dataclass(frozen=True)
class RobotState:
    """One sample of the robot's state at ``time_s`` [s].

    Attributes
    ----------
    q: configuration, size nq [m, -, rad].
    v: velocity, size nv [m/s, rad/s].
    sole_wrenches: shape (2, 6), left then right sole, [fx fy fz tx ty tz] [N, N m]: the ground's
        wrench on the sole in the sole frame (``RobotSpec.soles``' frames: the rectangle's centre
        on the contact plane, z up when standing), about that frame's origin, as a 6-axis F/T
        sensor there measures it.
    tau: joint torques [N m], size nv - 6 (zeros where unmeasured).
    held: the source's last state handed back again, no new information (the state estimator
        sets it on the estimate it returns while it refuses readings: a dead IMU); a monitor
        handed held states for longer than a gap reports them stale.
    """

    time_s: float
    q: np.ndarray
    v: np.ndarray
    sole_wrenches: np.ndarray
    tau: np.ndarray
    held: bool = False

    def validate(self, nq: int, nv: int) -> None:
        """Raise :class:`InvalidStateError` naming the first field of wrong size or non-finite."""
        if self._plausible(nq, nv):
            return
        if not is_number(self.time_s):
            raise InvalidStateError(f"time_s must be a number, got {self.time_s!r:.40}", "time_s")
        if finite_float(self.time_s) is None:  # 10**400 too: np.isfinite raised OverflowError
            raise InvalidStateError(f"time_s is not finite, got {self.time_s!r:.40}", "time_s")
        for name, value, shape in (
            ("q", self.q, (nq,)),
            ("v", self.v, (nv,)),
            ("sole_wrenches", self.sole_wrenches, (2, 6)),
            ("tau", self.tau, (nv - 6,)),
        ):
            if not isinstance(value, np.ndarray) or value.dtype.char not in _FLOAT_CHARS:  # what Pinocchio takes
                raise InvalidStateError(f"{name} must be a float64 (or float32) numpy array, got {_kind(value)}", name)
            if np.shape(value) != shape:
                raise InvalidStateError(f"{name} has shape {np.shape(value)}, expected {shape}", name)
            if not np.isfinite(value).all():
                raise InvalidStateError(f"{name} has a NaN or infinite value", name)
        with np.errstate(over="ignore", invalid="ignore"):  # a norm of 1e300s is just "not 1"
            norm = float(np.linalg.norm(self.q[3:7]))
        if abs(norm - 1.0) > 1e-3:
            raise InvalidStateError(f"q's base quaternion has norm {norm:.4f}, not 1", "q")

    def _plausible(self, nq: int, nv: int) -> bool:
        """The fast path of :meth:`validate` (per sample in a 1 kHz loop): right shapes, a finite
        sum of everything (false for any NaN or inf, and for absurd magnitudes near 1e308) and a
        unit quaternion. False sends the state through the field-by-field checks."""
        q, v, w, tau = self.q, self.v, self.sole_wrenches, self.tau
        if not (
            isinstance(q, np.ndarray)
            and isinstance(v, np.ndarray)
            and isinstance(w, np.ndarray)
            and isinstance(tau, np.ndarray)
            and q.shape == (nq,)
            and v.shape == (nv,)
            and w.shape == (2, 6)
            and tau.shape == (nv - 6,)
        ):
            return False
        # float64 or float32 ("d", "f"; Pinocchio refuses float16 and long double), before any
        # arithmetic on the values (a string array raised a bare TypeError from the quaternion's).
        floats = _FLOAT_CHARS
        if not (q.dtype.char in floats and v.dtype.char in floats and w.dtype.char in floats) or not (
            tau.dtype.char in floats and (stamp := finite_float(self.time_s)) is not None
        ):
            return False
        qw = q[3:7].tolist()
        norm_sq = qw[0] * qw[0] + qw[1] * qw[1] + qw[2] * qw[2] + qw[3] * qw[3]
        total = float(q.sum()) + float(v.sum()) + float(w.sum()) + float(tau.sum()) + stamp
        return math.isfinite(total) and abs(norm_sq - 1.0) < 1e-3
