"""What the controller and the monitor see: the simulator's state, or the estimator's.

``true``: the simulator's state (with the hardware-like domain's noise and latency on q and v);
``estimated``: :class:`~models.state_estimator.StateEstimator` on simulated IMU, encoders and sole
F/T (:mod:`models.simulated_sensors`). The hardware-like domain runs on the estimate by default.
"""

from __future__ import annotations

from robots.errors import InvalidConfigError

STATES = ("true", "estimated")


def default_state(domain: str) -> str:
    """The state a domain runs on unless told: the hardware-like domain on the estimate."""
    return "estimated" if domain == "hardware-like" else "true"


def check_state(state: str) -> str:
    """``state`` if it is one of :data:`STATES`; a clear error naming the field otherwise."""
    if state not in STATES:
        raise InvalidConfigError(f"unknown state {state!r}; use one of {', '.join(STATES)}", "state")
    return state
