"""Shared fixtures."""

from __future__ import annotations

import os
import sys

# Headless Linux: offscreen rendering (video tests) needs a software GL context, chosen when mujoco
# is first imported, i.e. before the imports below.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from robots import G1, TALOS, RobotSpec


@pytest.fixture(params=[TALOS, G1], ids=lambda s: s.name)
def spec(request: pytest.FixtureRequest) -> RobotSpec:
    return request.param
