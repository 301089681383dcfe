"""What the control loop needs of a controller, and what one controller tick gives back."""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np
import pinocchio as pin


class ControlOutput(NamedTuple):
    """One controller tick: joint torques [N m] (Pinocchio joint order) and solver figures.

    A named tuple, immutable like a frozen dataclass but built in under half the time (0.3
    against 0.8 us; it is made every tick)."""

    tau: np.ndarray
    solved: bool
    status: str
    iterations: int
    solve_time_s: float
    total_time_s: float


class Controller(Protocol):
    """A torque controller the :class:`~controller.loop.ControlLoop` runs.

    ``rate_hz``: its rate [Hz] (it must divide the plant's); ``model``: its Pinocchio model (the
    loop's safe command, gravity compensation plus damping, is computed on it); ``nv``, ``nj``:
    velocity dofs and actuated joints; ``reset(q_ref)`` takes the references from a
    configuration; ``compute(q, v)`` gives the torques of a state, ``solved`` False on failure.
    """

    @property
    def rate_hz(self) -> float: ...

    @property
    def model(self) -> pin.Model: ...

    @property
    def nv(self) -> int: ...

    @property
    def nj(self) -> int: ...

    def reset(self, q_ref: np.ndarray) -> None: ...

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput: ...
