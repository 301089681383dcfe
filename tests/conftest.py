"""Shared fixtures."""

from __future__ import annotations

import os
import sys

# Headless Linux: offscreen rendering (video tests) needs a software GL context, chosen when mujoco
# is first imported, i.e. before the imports below.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import pytest
from hypothesis import settings

from robots import G1, TALOS, RobotSpec

# Property tests draw their examples from a fixed seed (the same examples on every run and
# machine, as every other random choice here); HYPOTHESIS_PROFILE=explore draws new ones.
settings.register_profile("seeded", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "seeded"))


@pytest.fixture(params=[TALOS, G1], ids=lambda s: s.name)
def spec(request: pytest.FixtureRequest) -> RobotSpec:
    return request.param
