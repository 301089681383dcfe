"""Push faults on a robot body: abrupt (rectangular impulse) and incipient (trapezoid) profiles.

An intermittent fault is two of these (see :mod:`safety_monitor.data.protocol`).

Abrupt: ``force_n`` held for ``duration_s`` (0.075 s in the paper). Incipient: a ramp at
``slope_nps`` up to ``force_n``, held for ``hold_s`` (1 s), then back down at the same slope.
The force acts at the pushed body's centre of mass, horizontally, at azimuth ``direction_deg``
(0 = +x, forward; 90 = +y, to the robot's left; 180 = backward); ``body`` names the pushed link
(None: the robot spec's torso).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidConfigError
from robots.numbers import finite_float

ABRUPT_DURATION_S = 0.075
INCIPIENT_HOLD_S = 1.0
# The paper's Digit (48 kg) incipient slope, 480 N/s, scaled by mass: 10 N/s per kg.
INCIPIENT_SLOPE_NPS_PER_KG = 10.0


@dataclass(frozen=True)
class Push:
    """One push fault. ``kind`` is ``abrupt`` or ``incipient``; times in [s], forces in [N]."""

    kind: str
    start_s: float
    force_n: float
    direction_deg: float = 0.0
    duration_s: float = ABRUPT_DURATION_S
    slope_nps: float = 480.0
    hold_s: float = INCIPIENT_HOLD_S
    edge_s: float = 0.0  # raised-cosine rise and fall of an abrupt push (a pole, not a hammer)
    body: str | None = None  # the pushed link (MuJoCo body name); None: the robot's torso

    def __post_init__(self) -> None:
        if self.kind not in ("abrupt", "incipient"):
            raise InvalidConfigError(f"unknown fault type {self.kind!r}; use abrupt or incipient", "fault")
        # A string raised a bare TypeError out of np.isfinite, True was a 1 N push.
        if not ((force := finite_float(self.force_n)) is not None and force >= 0):
            raise InvalidConfigError(
                f"force must be a finite non-negative number [N], got {self.force_n!r:.40}", "force"
            )
        # Each time and rate finite, by its own name: a NaN slope made a push of 0 N that never
        # acted, an infinite duration or start one the runner refused under another field's name.
        for name in ("start_s", "duration_s", "slope_nps", "hold_s", "edge_s", "direction_deg"):
            if finite_float(getattr(self, name)) is None:
                raise InvalidConfigError(f"{name} must be a finite number, got {getattr(self, name)!r:.40}", name)
        if self.body is not None and not (isinstance(self.body, str) and self.body):
            # "" pushed the torso (read as no body), 5 raised a bare TypeError in MuJoCo's lookup.
            raise InvalidConfigError(f"body must be a link's name or None, got {self.body!r:.40}", "body")
        if not self.start_s >= 0:
            raise InvalidConfigError("start_s must be non-negative", "start_s")
        if not self.duration_s > 0:
            raise InvalidConfigError("duration_s must be positive", "duration_s")
        if not self.slope_nps > 0:
            raise InvalidConfigError("slope_nps must be positive", "slope_nps")
        if not self.hold_s >= 0:
            raise InvalidConfigError("hold_s must be non-negative", "hold_s")
        if not 0 <= self.edge_s <= self.duration_s / 2:
            raise InvalidConfigError("edge_s must be in [0, duration_s / 2]", "edge_s")

    @property
    def ramp_s(self) -> float:
        return self.force_n / self.slope_nps if self.kind == "incipient" else 0.0

    @property
    def end_s(self) -> float:
        if self.kind == "abrupt":
            return self.start_s + self.duration_s
        return self.start_s + 2 * self.ramp_s + self.hold_s

    def magnitude_n(self, time_s: float) -> float:
        t = time_s - self.start_s
        if t < 0 or time_s >= self.end_s:
            return 0.0
        if self.kind == "abrupt":
            edge = self.edge_s
            if edge > 0:
                ramp = min(t, self.duration_s - t)
                if ramp < edge:
                    return self.force_n * 0.5 * (1.0 - np.cos(np.pi * ramp / edge))
            return self.force_n
        ramp = self.ramp_s
        if t < ramp:
            return self.slope_nps * t
        if t < ramp + self.hold_s:
            return self.force_n
        return max(0.0, self.force_n - self.slope_nps * (t - ramp - self.hold_s))

    def force(self, time_s: float) -> np.ndarray:
        """The force vector [N] in the world frame at ``time_s``."""
        angle = np.deg2rad(self.direction_deg)
        return self.magnitude_n(time_s) * np.array([np.cos(angle), np.sin(angle), 0.0])
