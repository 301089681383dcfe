"""The monitor's lean feature path equals the full balance model's features, standing and falling."""

from __future__ import annotations

import numpy as np

from controller.plugins import Tick
from models.feature_extractor import FeatureExtractor
from models.features import LEAD_TIME_FEATURES, lead_time_features
from models.state import RobotState
from models.whole_body import WholeBodyModel
from robots import RobotSpec
from safety_monitor.calibration import threshold_n
from safety_monitor.simulate import make_push, simulate_push


class _Collect:
    name = "collect"

    def __init__(self) -> None:
        self.states: list[RobotState] = []

    def on_tick(self, tick: Tick) -> None:
        if len(self.states) < 10_000 and round(tick.time_s * 500) % 5 == 0:
            self.states.append(tick.state())


def test_lean_features_equal_the_full_model_through_a_fall(spec: RobotSpec) -> None:
    collect = _Collect()
    push = make_push(spec, "abrupt", 1.6 * threshold_n(spec.name, "abrupt"), 0.5)
    result, _ = simulate_push(spec, push, duration_s=3.0, plugins=(collect,))
    assert result.fell  # the states cover standing, tipping on an edge, and lying on the floor
    body = WholeBodyModel(spec)
    lean = FeatureExtractor(spec)
    sagittal = np.array([body.joint_index(j) for j in spec.sagittal_joints])
    out = np.full(len(LEAD_TIME_FEATURES), np.nan)
    flat_seen = edge_seen = unloaded_seen = False
    for state in collect.states:
        balance = body.update(state)
        expected = lead_time_features(balance, state.tau[sagittal])
        np.testing.assert_allclose(
            lean.extract(state.q, state.v, state.sole_wrenches, state.tau, out), expected, rtol=0, atol=1e-9
        )
        loaded = balance.sole_normal_forces_n > body.config.contact_force_n
        flat_seen |= bool(loaded.any() and balance.sole_flat[loaded].all())
        edge_seen |= bool(loaded.any() and not balance.sole_flat[loaded].all())
        unloaded_seen |= not bool(loaded.any())
    assert flat_seen and edge_seen  # both branches of the contact point were compared
    assert unloaded_seen  # and the no-contact fallback (the CoM projection)


def test_a_spec_naming_a_missing_frame_is_refused(spec: RobotSpec) -> None:
    import dataclasses

    import pytest

    from robots.errors import InvalidConfigError

    with pytest.raises(InvalidConfigError) as err:
        FeatureExtractor(dataclasses.replace(spec, torso_link="no_such_link"))
    assert err.value.field == "torso_link"
