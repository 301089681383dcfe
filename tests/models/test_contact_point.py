"""The contact point rule, on hand-made soles: the ZMP while flat, the pivot edge once tilted."""

from __future__ import annotations

import numpy as np
import pytest

from models.contact_point import contact_point

# Two 0.2 x 0.1 m soles, 0.2 m apart, flat on the ground at z = 0.
FLAT = [
    [(x, y, 0.0) for x, y in ((0.1, 0.15), (0.1, 0.05), (-0.1, 0.05), (-0.1, 0.15))],
    [(x, y, 0.0) for x, y in ((0.1, -0.05), (0.1, -0.15), (-0.1, -0.15), (-0.1, -0.05))],
]
COPS = [(0.02, 0.1, 0.0), (0.03, -0.1, 0.0)]
ZMP = (0.025, 0.0, 0.0)


def test_flat_soles_give_the_zmp() -> None:
    result = contact_point((True, True), (400.0, 400.0), FLAT, COPS, ZMP, 0.004)
    assert result.point == ZMP
    assert result.on_ground == ((True,) * 4, (True,) * 4)


def test_nothing_loaded_gives_the_zmp_stand_in_and_no_corners() -> None:
    result = contact_point((False, False), (0.0, 0.0), FLAT, (None, None), ZMP, 0.004)
    assert result.point == ZMP and result.on_ground == (None, None)


def test_a_sole_on_its_toes_pivots_on_its_front_edge() -> None:
    """Left sole tilted forward onto its toe edge (heel 5 cm up), right sole flat: the force-
    weighted mean of the left toe edge's midpoint and the right CoP."""
    tilted = [[(x, y, 0.0 if x > 0 else 0.05) for x, y, _ in FLAT[0]], FLAT[1]]
    result = contact_point((True, True), (600.0, 200.0), tilted, COPS, ZMP, 0.004)
    assert result.on_ground[0] == (True, True, False, False)
    toe = np.array([0.1, 0.1, 0.0])
    expected = (600.0 * toe + 200.0 * np.array(COPS[1])) / 800.0
    np.testing.assert_allclose(result.point, expected, atol=1e-15)


def test_an_unloaded_sole_does_not_count() -> None:
    lifted = [FLAT[0], [(x, y, 0.3) for x, y, _ in FLAT[1]]]  # the right foot in the air, tilted
    result = contact_point((True, False), (800.0, 0.0), lifted, (COPS[0], None), COPS[0], 0.004)
    assert result.point == COPS[0] and result.on_ground[1] is None


@pytest.mark.parametrize("tolerance_m", [0.001, 0.004])
def test_the_tolerance_decides_which_corners_touch(tolerance_m: float) -> None:
    rocking = [[(x, y, 0.002 if x < 0 else 0.0) for x, y, _ in FLAT[0]], FLAT[1]]  # heel 2 mm up
    result = contact_point((True, False), (800.0, 0.0), rocking, (COPS[0], None), ZMP, tolerance_m)
    flat = tolerance_m > 0.002
    assert all(result.on_ground[0] or ()) is flat
    assert (result.point == ZMP) is flat


def test_a_sole_rolled_onto_its_side_pivots_on_that_edge_and_nothing_loaded_keeps_the_zmps_height() -> None:
    """Left sole rolled onto its inner (-y) edge, its outer corners 2 cm up, alone loaded: the
    pivot is that edge's midpoint, y from the touching corners only (a toe edge tests x alone);
    with no sole loaded the stand-in is the ZMP, its height too (a floor on a step)."""
    rolled = [[(x, y, 0.02 if y > 0.1 else 0.0) for x, y, _ in FLAT[0]], FLAT[1]]
    result = contact_point((True, False), (800.0, 0.0), rolled, (COPS[0], None), ZMP, 0.004)
    assert result.on_ground[0] == (False, True, True, False)
    np.testing.assert_allclose(result.point, (0.0, 0.05, 0.0), atol=1e-15)
    raised = (0.025, 0.0, 0.12)
    assert contact_point((False, False), (0.0, 0.0), FLAT, (None, None), raised, 0.004).point == raised


def test_a_pivot_at_minus_zero_stays_minus_zero_as_numpy_sums_it() -> None:
    """The sums start from their first term, not 0.0, so the pure-float path and NumPy's agree to
    the bit, sign of zero included."""
    import math

    edge = [[(-0.0, y, 0.0 if x > 0 else 0.05) for x, y, _ in FLAT[0]], FLAT[1]]  # toes at x = -0.0
    result = contact_point((True, False), (800.0, 0.0), edge, (COPS[0], None), ZMP, 0.004)
    assert math.copysign(1.0, result.point[0]) == -1.0
