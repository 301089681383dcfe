"""Exceptions of the safety-monitor library.

Every error the library raises on bad input derives from :class:`SafetyMonitorError` and names the
offending field, so a caller can catch one type and still tell the user what to fix.
"""

from __future__ import annotations


class SafetyMonitorError(Exception):
    """Base class of every error raised by this library."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class UnknownRobotError(SafetyMonitorError, KeyError):
    """A robot name that has no spec."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class RobotDataNotFoundError(SafetyMonitorError, FileNotFoundError):
    """A URDF, SRDF or mesh of example-robot-data that cannot be found on disk."""


class InvalidStateError(SafetyMonitorError, ValueError):
    """A robot state of the wrong size, or with a non-finite value."""


class InvalidConfigError(SafetyMonitorError, ValueError):
    """A configuration value outside its valid range."""


class SimulationDivergedError(SafetyMonitorError):
    """A simulation whose physics blew up (non-finite or absurd state, MuJoCo's own instability
    warnings): its outcome is no result, and is never reported as a fall."""


class WorkerStartError(SafetyMonitorError, RuntimeError):
    """A monitor's worker process that did not start (it died loading, or found other model files
    than the monitor checked)."""
