"""The failed-solve back-off: when it skips, when it stops, its fallen test; and the recover
fallback backing off with it (the loop's use is in test_loop_hooks)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.backoff import FailureBackoff
from controller.fallbacks import RecoverFallback
from controller.plugins import Alarm, Tick
from controller.qp_solvers import QPResult
from robots import TALOS
from robots.errors import InvalidConfigError


class Heights:
    """A height [m] that counts how often it is read."""

    def __init__(self, height_m: float) -> None:
        self.height_m = height_m
        self.reads = 0

    def __call__(self) -> float:
        self.reads += 1
        return self.height_m


def _run(backoff: FailureBackoff, height: Heights, ticks: int) -> list[bool]:
    """``ticks`` ticks of failing solves: which were skipped."""
    skipped = []
    for _ in range(ticks):
        skip = backoff.skip(height)
        if not skip:
            backoff.record(False)
        skipped.append(skip)
    return skipped


def test_a_fallen_streak_retries_every_period_until_a_success() -> None:
    backoff = FailureBackoff(every_ticks=5, fallen_fraction=0.5)
    backoff.reset(standing_height_m=0.9)
    height = Heights(0.3)
    skipped = _run(backoff, height, 20)
    # 5 failed solves, then a retry every 5th tick of the streak (streak 5, 10, 15, ...).
    assert skipped == [False] * 6 + [True] * 4 + [False] + [True] * 4 + [False] + [True] * 4
    assert height.reads == 12  # read only inside the streak, on the ticks it decides
    backoff.record(True)
    assert backoff.streak == 0 and not backoff.skip(height)


def test_an_upright_streak_keeps_solving() -> None:
    backoff = FailureBackoff(every_ticks=5)
    backoff.reset(0.9)
    assert not any(_run(backoff, Heights(0.46), 30))
    assert backoff.streak == 30


def test_the_fallen_test_is_a_height_under_the_fraction_of_its_standing_value() -> None:
    backoff = FailureBackoff(fallen_fraction=0.5)
    backoff.reset(0.8)
    assert backoff.fallen(0.399) and not backoff.fallen(0.4)
    backoff.reset(1.0)
    assert backoff.fallen(0.45) and not backoff.fallen(0.55) and backoff.streak == 0


def test_the_period_is_validated() -> None:
    with pytest.raises(InvalidConfigError) as err:
        FailureBackoff(every_ticks=0)
    assert err.value.field == "failure_backoff_ticks"


class CountingFailure:
    """A backend whose every solve fails (``raises``: with an exception, as a singular matrix)."""

    name = "failing"

    def __init__(self, raises: bool = False) -> None:
        self.calls = 0
        self.raises = raises

    def solve(self, H, g, A, l, u) -> QPResult:  # type: ignore[no-untyped-def]
        self.calls += 1
        if self.raises:
            raise np.linalg.LinAlgError("singular matrix")
        return QPResult(None, "primal infeasible", 0)


def _tick(q: np.ndarray, nv: int, k: int) -> Tick:
    return Tick(0.002 * k, q, np.zeros(nv), np.zeros(nv - 6), lambda: None)  # type: ignore[arg-type,return-value]


def test_recover_fallback_backs_off_only_once_the_com_is_down() -> None:
    import pinocchio as pin

    fallback = RecoverFallback(TALOS)
    controller = fallback.controller
    backend = CountingFailure()
    nv = controller.nv
    q_stand = controller.q_ref.copy()
    com_m = float(pin.centerOfMass(controller.model, controller.model.createData(), q_stand)[2])
    fallback.engage(_tick(q_stand, nv, 0), Alarm(0.0, "test", "test"))
    controller.backend = backend  # after engage: the workspace is kept, never rebuilt per tick
    crouched = q_stand.copy()
    crouched[2] -= 0.49 * com_m  # the CoM at 51 % of its height, not quite fallen: every tick is solved (and fails)
    for k in range(120):
        tau = fallback.command(_tick(crouched, nv, k))
        assert np.isfinite(tau).all()
    assert backend.calls == 120 and fallback.failures == 120
    lying = q_stand.copy()
    lying[2] -= 0.51 * com_m  # the CoM under half its standing height
    for k in range(100):
        fallback.command(_tick(lying, nv, 120 + k))
    assert backend.calls == 120 + 2  # streak 120 -> 220: solves at streaks 150 and 200 only
    assert fallback.backoff.streak == 220


def test_a_raising_solve_is_a_failed_one_counted_and_backed_off() -> None:
    import pinocchio as pin

    fallback = RecoverFallback(TALOS)
    controller = fallback.controller
    nv = controller.nv
    q_stand = controller.q_ref.copy()
    com_m = float(pin.centerOfMass(controller.model, controller.model.createData(), q_stand)[2])
    fallback.engage(_tick(q_stand, nv, 0), Alarm(0.0, "test", "test"))
    backend = CountingFailure(raises=True)
    controller.backend = backend
    expected = fallback.guard._safe.torques(q_stand, np.zeros(nv))
    tau = fallback.command(_tick(q_stand, nv, 1))  # the safe command, not an exception into the loop
    np.testing.assert_array_equal(tau, expected)
    assert fallback.failures == 1 and fallback.guard.last_error == "LinAlgError: singular matrix"
    lying = q_stand.copy()
    lying[2] -= 0.51 * com_m
    for k in range(99):
        assert np.isfinite(fallback.command(_tick(lying, nv, 2 + k))).all()
    # The raising solves made the streak: 50 in a row, then one solve in 50 (at streak 50 only).
    assert fallback.backoff.streak == 100 and backend.calls == 51 and fallback.failures == 51


def test_the_smallest_settings_are_taken_and_a_reset_forgets_the_streak() -> None:
    """every_ticks 1 and fallen_fraction 0 (never fallen) are valid; the next episode inherited a
    streak when reset kept it, and skipped its solves."""
    assert FailureBackoff(every_ticks=1).every_ticks == 1
    never = FailureBackoff(fallen_fraction=0.0)
    never.reset(0.9)
    assert not never.fallen(0.0)
    backoff = FailureBackoff(every_ticks=5)
    backoff.reset(0.9)
    for _ in range(7):
        backoff.record(False)
    backoff.reset(1.0)
    assert backoff.streak == 0 and backoff.skip(Heights(0.1)) is False
