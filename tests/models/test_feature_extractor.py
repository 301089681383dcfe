"""The monitor's lean feature path equals the full balance model's features, standing and falling."""

from __future__ import annotations

import numpy as np
import pytest

from controller.plugins import Tick
from models.feature_extractor import FeatureExtractor
from models.features import ALL_FEATURES, all_features
from models.state import RobotState
from models.whole_body import WholeBodyModel
from robots import RobotSpec
from robots.errors import InvalidConfigError
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push, simulate_push


class _Collect:
    name = "collect"

    def __init__(self) -> None:
        self.states: list[RobotState] = []

    def on_tick(self, tick: Tick) -> None:
        if len(self.states) < 10_000 and round(tick.time_s * 500) % 5 == 0:
            self.states.append(tick.state())


@pytest.mark.parametrize("direction_deg", [0.0, 120.0], ids=["forward", "back-left"])
def test_lean_features_equal_the_full_model_through_a_fall(spec: RobotSpec, direction_deg: float) -> None:
    collect = _Collect()
    force = 2.0 * threshold_n(spec.name, "abrupt", direction_deg)
    push = make_push(spec, "abrupt", force, 0.5, direction_deg)
    result, _ = simulate_push(spec, push, duration_s=3.0, plugins=(collect,))
    assert result.fell  # the states cover standing, tipping on an edge, and lying on the floor
    body = WholeBodyModel(spec)
    lean = FeatureExtractor(spec)
    sagittal = np.array([body.joint_index(j) for j in spec.sagittal_joints])
    frontal = np.array([body.joint_index(j) for j in spec.frontal_joints])
    out = np.full(len(ALL_FEATURES), np.nan)
    flat_seen = edge_seen = unloaded_seen = False
    for state in collect.states:
        balance = body.update(state)
        expected = all_features(balance, state.tau[sagittal], state.tau[frontal])
        np.testing.assert_allclose(
            lean.extract(state.q, state.v, state.sole_wrenches, state.tau, out), expected, rtol=0, atol=1e-9
        )
        # The reflex's margin-only path: the same number, to the bit.
        assert lean.support_margin(state.q, state.v, state.sole_wrenches) == out[-1]
        loaded = balance.sole_normal_forces_n > body.config.contact_force_n
        flat_seen |= bool(loaded.any() and balance.sole_flat[loaded].all())
        edge_seen |= bool(loaded.any() and not balance.sole_flat[loaded].all())
        unloaded_seen |= not bool(loaded.any())
    assert flat_seen and edge_seen  # both branches of the contact point were compared
    # Without the capture point's margin: the other features the same, the margin NaN.
    skip = FeatureExtractor(spec, capture_point_margin=False)
    state = collect.states[-1]
    without = skip.extract(state.q, state.v, state.sole_wrenches, state.tau, np.zeros(len(ALL_FEATURES)))
    np.testing.assert_array_equal(
        without[:-1], lean.extract(state.q, state.v, state.sole_wrenches, state.tau, out)[:-1]
    )
    assert ALL_FEATURES[-1] == "capture_point_margin_m" and np.isnan(without[-1])
    with pytest.raises(InvalidConfigError, match="capture_point_margin=False") as refused:
        skip.support_margin(state.q, state.v, state.sole_wrenches)
    assert refused.value.field == "capture_point_margin"
    assert unloaded_seen  # and the no-contact fallback (the CoM projection)
    # The frontal features moved: the lateral component of the push was seen.
    if direction_deg != 0.0:
        roll = np.array([body.update(s).torso_roll_rad for s in collect.states])
        assert np.ptp(roll) > 0.05


def test_a_spec_naming_a_missing_frame_is_refused(spec: RobotSpec) -> None:
    import dataclasses

    import pytest

    from robots.errors import InvalidConfigError

    with pytest.raises(InvalidConfigError) as err:
        FeatureExtractor(dataclasses.replace(spec, torso_link="no_such_link"))
    assert err.value.field == "torso_link"
