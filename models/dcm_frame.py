"""Feature windows in the frame of the DCM's motion: "along" the way the robot is pushed and "across" it.

The horizontal pairs of a window (CoM, CoM velocity, torso tilt and its rate, contact point;
mid-sole frame) are taken as deviations from the first sample of the run and turned about the
vertical by the azimuth of the divergent component of motion's displacement since then (of the
deviation: exact for a run that starts at rest), read at the window's last sample. A push at any
azimuth then looks like one along +x, and a network trained on pushes from every side sees one
problem instead of eight. Tilt is the horizontal vector (pitch, -roll), which turns with the azimuth
as a position does. The other features (joint angles, rates and torques, the capture point's margin)
are left as they are: they are the robot's own, left and right, and not symmetric.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from models.capture_point import GRAVITY_MPS2, MIN_HEIGHT_M
from robots.errors import InvalidConfigError

FRAMES = ("midsole", "dcm")
# (x name, y name, sign of y): the pairs that turn with the push's azimuth.
_PAIRS = (
    ("com_x_m", "com_y_m", 1.0),
    ("com_vel_x_mps", "com_vel_y_mps", 1.0),
    ("torso_pitch_rad", "torso_roll_rad", -1.0),
    ("torso_pitch_rate_radps", "torso_roll_rate_radps", -1.0),
    ("contact_point_x_m", "contact_point_y_m", 1.0),
)
_DCM = ("com_x_m", "com_y_m", "com_z_m", "com_vel_x_mps", "com_vel_y_mps")


def check_frame(frame: str, field: str) -> str:
    """``frame`` if it is one of :data:`FRAMES`; a clear error naming ``field`` otherwise."""
    if frame not in FRAMES:
        raise InvalidConfigError(f"{field} must be one of {', '.join(FRAMES)}, not {frame!r}", field)
    return frame


@dataclass(frozen=True)
class DcmFrame:
    """Where the pairs and the DCM's inputs sit in one feature set's columns."""

    x_columns: np.ndarray  # (P,) int
    y_columns: np.ndarray  # (P,) int
    y_signs: np.ndarray  # (P,) +1 or -1
    dcm_columns: np.ndarray  # com x, y, z, com velocity x, y

    @classmethod
    def of(cls, names: Sequence[str]) -> DcmFrame:
        """The frame of a feature set listed by ``names``; it must hold the CoM and its velocity."""
        names = list(names)
        missing = [n for n in _DCM if n not in names]
        if missing:
            raise InvalidConfigError(f"the DCM frame needs the features {missing}", "features")
        pairs = [(names.index(a), names.index(b), s) for a, b, s in _PAIRS if a in names and b in names]
        return cls(
            np.array([p[0] for p in pairs]),
            np.array([p[1] for p in pairs]),
            np.array([p[2] for p in pairs]),
            np.array([names.index(n) for n in _DCM]),
        )

    def azimuth_rad(self, last: np.ndarray, initial: np.ndarray) -> np.ndarray:
        """The azimuth [rad] of the DCM's displacement from ``initial`` (one row) to each row of
        ``last``: the CoM's displacement plus its velocity's change over omega0 at ``last``'s height
        (the DCM of the deviation; for a robot that starts at rest, the DCM's own displacement).
        It turns exactly with the pairs."""
        now = np.asarray(last, dtype=np.float64)[..., self.dcm_columns]
        then = np.asarray(initial, dtype=np.float64)[self.dcm_columns]
        omega = np.sqrt(GRAVITY_MPS2 / np.maximum(now[..., 2], MIN_HEIGHT_M))
        d = now[..., 0:2] - then[0:2] + (now[..., 3:5] - then[3:5]) / omega[..., None]
        return np.asarray(np.arctan2(d[..., 1], d[..., 0]))

    def rotate(self, windows: np.ndarray, initial: np.ndarray) -> np.ndarray:
        """``windows`` (..., W, F) in this frame, float32 as given; ``initial``: the run's first
        sample (F,), zeros for features that already had it subtracted. Computed in float64, so
        one window online and the same window offline give the same numbers."""
        x = np.array(windows, dtype=np.float64)
        start = np.asarray(initial, dtype=np.float64)
        theta = self.azimuth_rad(x[..., -1, :], start)[..., None, None]
        cos, sin = np.cos(theta), np.sin(theta)
        a = x[..., self.x_columns] - start[self.x_columns]
        b = (x[..., self.y_columns] - start[self.y_columns]) * self.y_signs
        x[..., self.x_columns] = cos * a + sin * b
        x[..., self.y_columns] = cos * b - sin * a
        return x.astype(np.float32)


def frame_of(frame: str, names: Sequence[str]) -> DcmFrame | None:
    """The :class:`DcmFrame` of the features ``names`` for ``frame`` "dcm"; None for "midsole"
    (the features as recorded)."""
    return DcmFrame.of(names) if check_frame(frame, "frame") == "dcm" else None
