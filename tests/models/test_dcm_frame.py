"""The DCM frame: a push from any azimuth reads as the same push along +x."""

from __future__ import annotations

import numpy as np
import pytest

from models.capture_point import capture_point
from models.dcm_frame import DcmFrame, frame_of
from models.features import FEATURE_SETS
from robots.errors import InvalidConfigError

NAMES = FEATURE_SETS["omni-cp"].lead_time
# Stated here on their own, not imported: a wrong pair or sign in the module must fail these tests.
_PAIRS = (
    ("com_x_m", "com_y_m", 1.0),
    ("com_vel_x_mps", "com_vel_y_mps", 1.0),
    ("torso_pitch_rad", "torso_roll_rad", -1.0),
    ("torso_pitch_rate_radps", "torso_roll_rate_radps", -1.0),
    ("contact_point_x_m", "contact_point_y_m", 1.0),
)


def _window(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A run's first sample and a 10-sample window after a push, every feature random, the CoM at a
    standing height."""
    start = rng.normal(0.0, 0.05, len(NAMES))
    start[NAMES.index("com_z_m")] = 0.9
    window = start + rng.normal(0.0, 0.1, (10, len(NAMES))).cumsum(axis=0)
    window[:, NAMES.index("com_z_m")] = 0.9 - np.linspace(0.0, 0.05, 10)
    return start, window


def _turned(start: np.ndarray, window: np.ndarray, azimuth_rad: float) -> np.ndarray:
    """The same run pushed ``azimuth_rad`` further round: every pair's deviation from the first
    sample turned about the vertical; the rest left alone."""
    out = window.copy()
    c, s = np.cos(azimuth_rad), np.sin(azimuth_rad)
    for x_name, y_name, sign in _PAIRS:
        i, j = NAMES.index(x_name), NAMES.index(y_name)
        a, b = window[:, i] - start[i], sign * (window[:, j] - start[j])
        out[:, i] = start[i] + c * a - s * b
        out[:, j] = start[j] + sign * (s * a + c * b)
    return out


@pytest.mark.parametrize("azimuth_deg", [30.0, 90.0, 180.0, 247.0])
def test_a_push_turned_about_the_vertical_reads_the_same(azimuth_deg: float) -> None:
    frame = DcmFrame.of(NAMES)
    start, window = _window(np.random.default_rng(int(azimuth_deg)))
    turned = _turned(start, window, np.radians(azimuth_deg))
    assert not np.allclose(turned, window)
    np.testing.assert_allclose(
        frame.rotate(turned.astype(np.float32), start), frame.rotate(window.astype(np.float32), start), atol=1e-5
    )


def test_the_dcm_displacement_lies_along_x_at_the_window_end() -> None:
    """At the last sample the DCM has moved by (d, 0), d > 0: its frame's x axis is the push's way."""
    frame = DcmFrame.of(NAMES)
    start, window = _window(np.random.default_rng(3))
    out = frame.rotate(window.astype(np.float32), start).astype(np.float64)
    i, j, k = (NAMES.index(n) for n in ("com_x_m", "com_y_m", "com_z_m"))
    vi, vj = NAMES.index("com_vel_x_mps"), NAMES.index("com_vel_y_mps")

    def dcm(row: np.ndarray, com_z: float) -> np.ndarray:
        return capture_point(np.array([row[i], row[j], com_z]), np.array([row[vi], row[vj], 0.0]))

    # The rotated pairs are deviations: the start's DCM is the origin, the height is unchanged.
    moved = dcm(out[-1], float(window[-1, k])) - capture_point(np.array([0.0, 0.0, 0.9]), np.zeros(3))
    assert moved[0] > 0
    assert abs(moved[1]) < 1e-5 * max(1.0, moved[0])
    # The features that are not pairs pass through untouched.
    untouched = [n for n, name in enumerate(NAMES) if all(name not in p[:2] for p in _PAIRS)]
    np.testing.assert_array_equal(out[:, untouched], window.astype(np.float32)[:, untouched])


def test_batches_equal_single_windows_and_midsole_is_none() -> None:
    frame = DcmFrame.of(NAMES)
    rng = np.random.default_rng(1)
    start, _ = _window(rng)
    windows = np.stack([_window(rng)[1] for _ in range(4)]).astype(np.float32)
    batch = frame.rotate(windows, start)
    for n in range(4):
        np.testing.assert_array_equal(batch[n], frame.rotate(windows[n], start))
    assert frame_of("midsole", NAMES) is None
    same = frame_of("dcm", NAMES)
    assert same is not None and np.array_equal(same.x_columns, frame.x_columns)


def test_a_frame_without_the_com_or_an_unknown_name_is_refused() -> None:
    with pytest.raises(InvalidConfigError, match="com_vel_y_mps") as err:
        DcmFrame.of(FEATURE_SETS["sagittal"].lead_time)
    assert err.value.field == "features"
    with pytest.raises(InvalidConfigError, match="heading") as err:
        frame_of("heading", NAMES)
    assert err.value.field == "frame"
