"""A scenario's fields, refused by name when they would be ignored."""

from __future__ import annotations

import pytest

from robots.errors import InvalidConfigError
from safety_monitor.scenarios.scenario import Scenario


def test_a_first_push_is_refused_for_a_fault_with_one_push() -> None:
    """``simulate --fault abrupt --first-force 150`` ran the abrupt push and ignored the 150 N."""
    Scenario("talos", "intermittent", 300.0, first_force_n=100.0)
    with pytest.raises(InvalidConfigError) as err:
        Scenario("talos", "abrupt", 300.0, first_force_n=100.0)
    assert err.value.field == "first_force_n"
