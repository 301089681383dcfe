"""Shared fixtures."""

from __future__ import annotations

import pytest

from robots import G1, TALOS, RobotSpec


@pytest.fixture(params=[TALOS, G1], ids=lambda s: s.name)
def spec(request: pytest.FixtureRequest) -> RobotSpec:
    return request.param
