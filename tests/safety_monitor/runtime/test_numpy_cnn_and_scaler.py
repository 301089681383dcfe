"""The run-time monitor's arithmetic without torch: min-max scaling, the logistic function, and
the ensemble merge's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from safety_monitor.runtime.numpy_cnn import NumpyCnn, merge_members, sigmoid
from safety_monitor.runtime.scaler import MinMaxScaler


def test_the_scaler_fits_each_feature_over_every_window_and_sample() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2, 3, 4))  # (windows, samples, features)
    scaler = MinMaxScaler.fit(x)
    np.testing.assert_allclose(scaler.minimum, x.reshape(-1, 4).min(axis=0), rtol=1e-6)
    np.testing.assert_allclose(scaler.maximum, x.reshape(-1, 4).max(axis=0), rtol=1e-6)
    scaled = scaler.transform(x)
    assert scaled.dtype == np.float32 and scaled.min() == pytest.approx(0.0) and scaled.max() == pytest.approx(1.0)


def test_the_scaler_maps_min_to_0_and_max_to_1_and_keeps_a_constant_feature_finite() -> None:
    scaler = MinMaxScaler.fit(np.array([[0.0, 3.0], [2.0, 3.0]]))
    np.testing.assert_allclose(scaler.transform(np.array([[1.0, 4.0]])), [[0.5, 1.0]])  # constant: span 1
    assert np.isfinite(scaler.transform(np.array([[5.0, 3.0]]))).all()
    back = MinMaxScaler.from_json(scaler.to_json())
    np.testing.assert_array_equal(back.minimum, scaler.minimum)
    np.testing.assert_array_equal(back.maximum, scaler.maximum)


def test_sigmoid() -> None:
    np.testing.assert_allclose(sigmoid(np.array([0.0, 2.0, -2.0])), [0.5, 0.8807970779778823, 0.11920292202211769])


def test_an_ensemble_of_none_or_of_incomplete_members_is_refused() -> None:
    member = {
        "conv.weight": np.zeros((2, 3, 3)),
        "conv.bias": np.zeros(2),
        "fc1.weight": np.zeros((4, 8)),
        "fc1.bias": np.zeros(4),
        "fc2.weight": np.zeros((1, 4)),
        "fc2.bias": np.zeros(1),
    }
    with pytest.raises(ValueError, match="at least one member"):
        merge_members([])
    with pytest.raises(ValueError, match=r"member 1 has no fc2\.bias"):
        merge_members([member, {k: v for k, v in member.items() if k != "fc2.bias"}])
    with pytest.raises(ValueError, match="share one architecture"):
        merge_members([member, {**member, "conv.bias": np.zeros(3)}])
    assert merge_members([member, member])["conv.weight"].shape == (4, 3, 3)


def test_one_window_of_another_shape_is_refused() -> None:
    """The online path gathers by a fixed index: a window one sample longer ran on its oldest
    rows (the newest dropped) while the batch path refused it."""
    rng = np.random.default_rng(0)
    params = {
        "conv.weight": rng.normal(size=(4, 3, 3)),
        "conv.bias": rng.normal(size=4),
        "fc1.weight": rng.normal(size=(5, 4 * 4)),  # 10 - 3 + 1 = 8 steps, pooled to 4
        "fc1.bias": rng.normal(size=5),
        "fc2.weight": rng.normal(size=(1, 5)),
        "fc2.bias": rng.normal(size=1),
    }
    net = NumpyCnn(params, 10)
    window = rng.normal(size=(10, 3))
    np.testing.assert_allclose(net.one(window), net(window[None])[0], rtol=1e-5)
    for shape in ((11, 3), (9, 3), (10, 4), (30,)):
        with pytest.raises(ValueError, match="window of shape"):
            net.one(rng.normal(size=shape))
