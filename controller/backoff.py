"""Back-off after failed solves of a fallen robot: one small object for the loop and the fallbacks."""

from __future__ import annotations

from collections.abc import Callable

from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_integer


class FailureBackoff:
    """Counts failed solves in a row and says when to skip a solve.

    After ``every_ticks`` failed solves in a row with the robot fallen, a solve is tried only
    every ``every_ticks`` ticks until one succeeds; the ticks in between get the safe command.
    With the robot down the contact model no longer holds, and an infeasible QP would run OSQP to
    its iteration limit every tick. A failure streak while upright keeps solving every tick.

    Fallen: the CoM height [m] (world z, ground at 0) under ``fallen_fraction`` of its standing
    value, the one given to :meth:`reset`. The control loop reads the plant's CoM; a fallback,
    which sees only the measured configuration, computes it from q.

    Parameters
    ----------
    every_ticks : streak length before backing off, and the retry period [ticks].
    fallen_fraction : fraction of the standing CoM height under which the robot counts as fallen.
    """

    def __init__(self, every_ticks: int = 50, fallen_fraction: float = 0.5) -> None:
        if not (is_integer(every_ticks) and every_ticks >= 1):
            raise InvalidConfigError(
                "failure_backoff_ticks must be a whole number, at least 1", "failure_backoff_ticks"
            )
        if not (finite_float(fallen_fraction) is not None and fallen_fraction >= 0):
            # NaN: never fallen (as the loop's backoff_below_com_fraction is checked)
            raise InvalidConfigError(
                "fallen_fraction must be a finite non-negative fraction of the standing CoM height",
                "backoff_below_com_fraction",
            )
        self.every_ticks = every_ticks
        self.fallen_fraction = fallen_fraction
        self.standing_height_m = 0.0
        self.streak = 0

    def reset(self, standing_height_m: float) -> None:
        """Forget the streak; ``standing_height_m`` [m] is the reference of the fallen test."""
        self.standing_height_m = standing_height_m
        self.streak = 0

    def fallen(self, height_m: float) -> bool:
        """The fallen test: ``height_m`` [m] under ``fallen_fraction`` of the standing height."""
        return height_m < self.fallen_fraction * self.standing_height_m

    def skip(self, height_m: Callable[[], float]) -> bool:
        """Whether to skip this tick's solve (a skipped tick lengthens the streak).

        ``height_m()`` [m] is called only within a streak, on the ticks it decides.
        """
        streak, every = self.streak, self.every_ticks
        if streak >= every and streak % every != 0 and self.fallen(height_m()):
            self.streak += 1
            return True
        return False

    def record(self, solved: bool) -> None:
        """A solve was tried: a success ends the streak, a failure (or a throw) lengthens it."""
        self.streak = 0 if solved else self.streak + 1
