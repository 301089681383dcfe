"""Fall prediction for standing humanoids: faults, datasets, 1D CNNs, evaluation, online monitor."""

from __future__ import annotations

from robots.errors import SafetyMonitorError

__version__ = "0.1.0"

__all__ = ["SafetyMonitorError", "__version__"]
