"""Robot specs (Talos, G1) and the MuJoCo scenes built from their example-robot-data URDFs."""

from __future__ import annotations

from robots.errors import (
    InvalidConfigError,
    InvalidStateError,
    RobotDataNotFoundError,
    SafetyMonitorError,
    UnknownRobotError,
)
from robots.g1 import G1
from robots.spec import LegJoints, RobotSpec, SoleSpec
from robots.talos import TALOS

ROBOTS: dict[str, RobotSpec] = {TALOS.name: TALOS, G1.name: G1}


def load_spec(name: str) -> RobotSpec:
    """The spec of a robot by name (``talos`` or ``g1``)."""
    try:
        return ROBOTS[name]
    except (KeyError, TypeError):  # TypeError: an unhashable name (a list)
        raise UnknownRobotError(f"unknown robot {name!r}; known robots: {', '.join(sorted(ROBOTS))}", "robot") from None


__all__ = [
    "G1",
    "ROBOTS",
    "TALOS",
    "InvalidConfigError",
    "InvalidStateError",
    "LegJoints",
    "RobotDataNotFoundError",
    "RobotSpec",
    "SafetyMonitorError",
    "SoleSpec",
    "UnknownRobotError",
    "load_spec",
]
